"""Helpers for the remote-world tests: a fast fake world, a raw protocol client, subprocesses
that print their address, and a small JSON Schema checker for docs/protocol.schema.json."""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from hitab_cli.errors import WorldError
from hitab_cli.worlds.base import AgentSlot, World
from hitab_cli.worlds.catalog import ActionInfo, KindInfo, SensorInfo, WorldCatalog, param

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = json.loads((ROOT / "docs" / "protocol.schema.json").read_text(encoding="utf-8"))
DEADLINE = 10.0   # no single wait in these tests lasts longer (seconds of wall time)

BOT = KindInfo(
    sensors={"bump": SensorInfo("categorical", values=("false", "true")),
             "dist": SensorInfo("continuous", unit="m"),
             "bearing": SensorInfo("toroidal", unit="rad", params=("X",)),
             "broken": SensorInfo("continuous", unit="m")},
    actions={"drive": ActionInfo(args={"speed": "m/s"}), "stop": ActionInfo(),
             "kick": ActionInfo(oneshot=True)},
    placements=("a", "b", "c"),
)
CATALOG = WorldCatalog("fake", {"Bot": BOT}, {"episode.seconds": param(30.0, float, "s")},
                       targets={"Things": ("Ball", "Goal")})


class FakeWorld(World):
    """Bots on a line: `drive` moves one at `speed`; `dist` is its position; `kick` keeps it
    busy for 3 ticks; `broken` always fails; `bearing(X)` knows Ball and Goal."""

    catalog = CATALOG

    def __init__(self, n: int = 3, control_dt: float = 0.1) -> None:
        super().__init__({"episode.seconds": 30.0},
                         [AgentSlot(f"bot{i}", "Bot", None) for i in range(n)])
        self._control_dt = control_dt
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.seed = seed
        self.time = 0.0
        self.ticks = 0
        self.x = {a.id: float(seed) for a in self.agents}
        self.speed = {a.id: 0.0 for a in self.agents}
        self.action = {a.id: "stop" for a in self.agents}
        self.kicking = {a.id: 0 for a in self.agents}
        self.log: list[tuple] = []

    def _slot(self, agent):
        if agent not in self.x:
            raise WorldError(f"no agent {agent!r}")

    def read(self, agent, sensor, args=()):
        self._slot(agent)
        if sensor == "bump":
            return "true" if self.x[agent] > 5 else "false"
        if sensor == "dist":
            return self.x[agent]
        if sensor == "bearing":
            if args[0] not in ("Ball", "Goal"):
                raise WorldError(f"no target {args[0]!r}")
            return 0.5 if args[0] == "Ball" else -0.5
        if sensor == "broken":
            raise WorldError("the sensor is unplugged")
        raise WorldError(f"no sensor {sensor!r}")

    def act(self, agent, action, args):
        self._slot(agent)
        if action == "drive":
            speed = float(args["speed"])
            if not math.isfinite(speed):
                raise WorldError("speed must be finite")
            self.speed[agent] = speed
        elif action == "stop":
            self.speed[agent] = 0.0
        elif action == "kick":
            self.kicking[agent] = 3
        self.action[agent] = action
        self.log.append((self.ticks, agent, action, dict(args)))

    def busy(self, agent):
        return self.kicking[agent] > 0

    def tick(self):
        for a in self.x:
            self.x[a] += self.speed[a] * self._control_dt
            if self.kicking[a]:
                self.kicking[a] -= 1
        self.ticks += 1
        self.time = self.ticks * self._control_dt

    def metrics(self):
        return {"mean_x": sum(self.x.values()) / len(self.x)}

    def success(self):
        return all(v > 5 for v in self.x.values())

    def finished(self):
        return self.time >= 30.0

    def truth(self):
        return {"x": dict(self.x), "speed": dict(self.speed), "action": dict(self.action)}


# ============================================================================ a raw client


class Raw:
    """A bare protocol client over a blocking socket: send objects or bytes, read messages."""

    def __init__(self, url_or_port, read_hello: bool = True) -> None:
        if isinstance(url_or_port, str):
            host, port = url_or_port.removeprefix("tcp://").rsplit(":", 1)
        else:
            host, port = "127.0.0.1", url_or_port
        self.sock = socket.create_connection((host, int(port)), timeout=DEADLINE)
        self.buf = b""
        self.seen: list[dict] = []
        self.ids = 0
        self.hello = self.next("hello") if read_hello else None

    def send(self, msg) -> None:
        data = msg if isinstance(msg, bytes) else (json.dumps(msg) + "\n").encode()
        self.sock.sendall(data)

    def recv(self, timeout: float = DEADLINE) -> dict | None:
        """The next message, or None when the world closed the connection."""
        end = time.monotonic() + timeout
        while b"\n" not in self.buf:
            left = end - time.monotonic()
            if left <= 0:
                raise TimeoutError("no message from the world")
            self.sock.settimeout(left)
            try:
                data = self.sock.recv(65536)
            except ConnectionResetError:
                data = b""
            if not data:
                return None
            self.buf += data
        line, self.buf = self.buf.split(b"\n", 1)
        msg = json.loads(line)
        self.seen.append(msg)
        return msg

    def next(self, kind: str | None = None, timeout: float = DEADLINE, **match) -> dict:
        """The next message of `type` `kind` (and the given field values), skipping others."""
        end = time.monotonic() + timeout
        while True:
            msg = self.recv(max(0.01, end - time.monotonic()))
            if msg is None:
                raise ConnectionError("the world closed the connection")
            if (kind is None or msg.get("type") == kind) and all(
                    msg.get(k) == v for k, v in match.items()):
                return msg

    def reply(self, msg: dict, timeout: float = DEADLINE) -> dict:
        """Send a request with a fresh id and return the reply to it."""
        self.ids += 1
        rid = self.ids
        self.send({**msg, "id": rid})
        end = time.monotonic() + timeout
        while True:
            got = self.recv(max(0.01, end - time.monotonic()))
            if got is None:
                raise ConnectionError("the world closed the connection")
            if got.get("re") == rid:
                return got

    def closed(self, timeout: float = DEADLINE) -> bool:
        """Whether the world closes the connection within `timeout` (reading what comes)."""
        end = time.monotonic() + timeout
        try:
            while time.monotonic() < end:
                if self.recv(max(0.01, end - time.monotonic())) is None:
                    return True
        except TimeoutError:
            return False
        return False

    def close(self) -> None:
        try:
            self.sock.close()
        except OSError:
            pass


def wait_for(pred, timeout: float = DEADLINE, every: float = 0.01):
    """Poll `pred()` until it returns something true (returned) or `timeout` passes (None)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = pred()
        if got:
            return got
        time.sleep(every)
    return None


def tick_rate(server, seconds: float) -> float:
    """Ticks the server made per wall second over `seconds`."""
    before = server.stats()["ticks"]
    t0 = time.monotonic()
    time.sleep(seconds)
    return (server.stats()["ticks"] - before) / (time.monotonic() - t0)


def drain(raw: Raw, stop: threading.Event) -> threading.Thread:
    """Read (and forget) what the world sends `raw` until `stop` is set."""
    def run():
        raw.sock.settimeout(0.05)
        while not stop.is_set():
            try:
                if not raw.sock.recv(1 << 20):
                    return
            except TimeoutError:
                continue
            except OSError:
                return
    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


# ============================================================================ subprocesses


def start_listening(args: list[str], timeout: float = 30.0) -> tuple[subprocess.Popen, str]:
    """Start a program that prints `... tcp://HOST:PORT` when ready; returns (process, url)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=str(ROOT), env=env)
    end = time.monotonic() + timeout
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    try:
        while time.monotonic() < end:
            if not sel.select(max(0.01, end - time.monotonic())):
                continue
            line = proc.stdout.readline()
            if not line:
                break
            for word in line.split():
                if word.startswith("tcp://"):
                    return proc, word.rstrip(":,;.")
    finally:
        sel.close()
    proc.kill()
    out, err = proc.communicate(timeout=5)
    raise RuntimeError(f"{args} did not start: {err[-2000:]}")


def stop_process(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    try:
        proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:  # pragma: no cover
        pass


PY = sys.executable


# ============================================================================ schema


def schema_errors(instance: Any, schema: dict | None = None, root: dict | None = None,
                  path: str = "$") -> list[str]:
    """The ways `instance` breaks `schema` (the subset of JSON Schema the protocol schema
    uses); jsonschema, where installed, checks it as well in the tests."""
    root = root or SCHEMA
    schema = SCHEMA if schema is None else schema
    out: list[str] = []
    if "$ref" in schema:
        ref = schema["$ref"]
        assert ref.startswith("#/$defs/"), ref
        out += schema_errors(instance, root["$defs"][ref[len("#/$defs/"):]], root, path)
    if "type" in schema:
        types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        if not any(_is(instance, t) for t in types):
            return out + [f"{path}: {instance!r} is not {types}"]
    if "const" in schema and instance != schema["const"]:
        out.append(f"{path}: {instance!r} != {schema['const']!r}")
    if "enum" in schema and instance not in schema["enum"]:
        out.append(f"{path}: {instance!r} not in {schema['enum']}")
    if isinstance(instance, (int, float)) and not isinstance(instance, bool):
        if "minimum" in schema and instance < schema["minimum"]:
            out.append(f"{path}: {instance} < {schema['minimum']}")
        if "exclusiveMinimum" in schema and instance <= schema["exclusiveMinimum"]:
            out.append(f"{path}: {instance} <= {schema['exclusiveMinimum']}")
    if isinstance(instance, str):
        if len(instance) < schema.get("minLength", 0):
            out.append(f"{path}: too short")
        if "maxLength" in schema and len(instance) > schema["maxLength"]:
            out.append(f"{path}: too long")
    if isinstance(instance, list):
        if len(instance) < schema.get("minItems", 0):
            out.append(f"{path}: too few items")
        if "items" in schema:
            for i, item in enumerate(instance):
                out += schema_errors(item, schema["items"], root, f"{path}[{i}]")
    if isinstance(instance, dict):
        for name in schema.get("required", []):
            if name not in instance:
                out.append(f"{path}: missing {name!r}")
        props = schema.get("properties", {})
        for name, value in instance.items():
            if name in props:
                out += schema_errors(value, props[name], root, f"{path}.{name}")
            elif isinstance(schema.get("additionalProperties"), dict):
                out += schema_errors(value, schema["additionalProperties"], root,
                                     f"{path}.{name}")
    for sub in schema.get("allOf", []):
        out += schema_errors(instance, sub, root, path)
    if "anyOf" in schema:
        if not any(not schema_errors(instance, s, root, path) for s in schema["anyOf"]):
            out.append(f"{path}: matches none of anyOf")
    if "oneOf" in schema:
        n = sum(1 for s in schema["oneOf"] if not schema_errors(instance, s, root, path))
        if n != 1:
            out.append(f"{path}: matches {n} of oneOf")
    if "not" in schema and not schema_errors(instance, schema["not"], root, path):
        out.append(f"{path}: matches 'not'")
    return out


def _is(value: Any, t: str) -> bool:
    if t == "object":
        return isinstance(value, dict)
    if t == "array":
        return isinstance(value, list)
    if t == "string":
        return isinstance(value, str)
    if t == "boolean":
        return isinstance(value, bool)
    if t == "null":
        return value is None
    if t == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if t == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    raise AssertionError(t)


def check_schema(msg: dict, side: str) -> None:
    """Assert `msg` is a valid `side` ("client" or "world") message, by both checkers."""
    sub = {"$ref": f"#/$defs/{side}_message"}
    problems = schema_errors(msg, sub)
    assert not problems, (msg, problems)
    validator = _validators.get(side)
    if validator is None:
        try:
            import jsonschema
        except ImportError:
            return
        validator = _validators[side] = jsonschema.Draft202012Validator({**SCHEMA,
                                                                         "anyOf": [sub]})
    validator.validate(msg)


_validators: dict = {}
