"""What the command line calls for remote worlds: serve a spec's world, connect to one, and
put a spec's team into a connected world.

- `serve(spec, address, ...)`: `hitab world SPEC --serve [HOST:]PORT`.
- `connect(url, token, setup, agents)`: `--world tcp://HOST:PORT` on `train`, `run`, `replay`.
- `attach(setup, world, seed)`: the team in a remote world (what `make_team_world` does for a
  built-in one), after checking that the world offers what the spec needs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from hitab_cli.errors import WorldError
from hitab_cli.remote.client import RemoteWorld, robots_under, subscriptions_for
from hitab_cli.remote.protocol import format_url, parse_address, parse_url
from hitab_cli.remote.server import WorldServer

__all__ = ["serve", "connect", "attach", "check_fits", "parse_address", "parse_url",
           "format_url", "robots_under", "subscriptions_for", "FrameRecorder"]


class FrameRecorder:
    """Draws a served world after every `every` ticks; saves the animation when it stops."""

    def __init__(self, path: str | Path, every: int = 1, size: int = 720,
                 max_frames: int = 3000) -> None:
        self.path = Path(path)
        self.every = max(1, int(every))
        self.size = size
        self.max_frames = max_frames
        self.frames: list = []
        self.saved: Path | None = None
        self.error: str | None = None

    def on_tick(self, server: WorldServer) -> None:
        if server.ticks_served % self.every or len(self.frames) >= self.max_frames:
            return
        labels = {agent: f"{who}: {action}" for agent, (who, action)
                  in server.last_action.items()}
        try:
            self.frames.append(server.world.render(labels, self.size))
        except Exception as exc:  # noqa: BLE001 - drawing must never stop the world
            self.error = str(exc)
            self.max_frames = 0

    def on_stop(self, server: WorldServer) -> None:
        if not self.frames:
            return
        from hitab_cli.worlds.render import save_animation

        self.saved = save_animation(self.frames, self.path)


def serve(spec_path: str | Path, address: str = "127.0.0.1:0", token: str | None = None,
          speed: float = 1.0, sets: dict[str, str] | list[str] | None = None,
          render: str | Path | None = None, client_timeout: float = 1.0,
          seed: int | None = None) -> WorldServer:
    """Serve the world of the spec at `spec_path` for its team's robots; returns the server,
    started (its `url` says where). `sets` overrides world parameters (NAME=VALUE strings or a
    dict); `seed` the first episode's seed (default: the world's `seed` parameter); `render`
    draws the whole service into an animation, written when the server stops."""
    from hitab_cli.session.episodes import make_team_world, parse_sets, prepare
    from hitab_cli.spec.check import load_checked
    from hitab_cli.worlds.catalog import catalog, resolve_params

    host, port = parse_address(address)
    index = load_checked(spec_path)
    if isinstance(sets, (list, tuple)):
        sets = parse_sets(list(sets))
    setup = prepare(index, dict(sets or {}))
    params = resolve_params(catalog(setup.world), setup.spec_params, setup.overrides)
    first = int(seed) if seed is not None else int(params.get("seed", 0))
    _, world = make_team_world(setup, first)
    recorder = FrameRecorder(render) if render else None
    server = WorldServer(world, host, port, token=token, speed=speed,
                         client_timeout=client_timeout, name=setup.world,
                         on_tick=recorder.on_tick if recorder else None,
                         on_stop=recorder.on_stop if recorder else None)
    server.seed = first
    server.recorder = recorder
    return server.start()


def connect(url: str, token: str | None, setup, agents: Iterable[str] | None = None,
            timeout: float = 5.0, client: str = "hitab",
            keepalive: bool = False) -> RemoteWorld:
    """Connect to the world at `url` for the team of `setup` (an `episodes.Setup`): claim
    `agents` (default: every robot of the team), subscribe to the sensors their features
    read, and check that the world offers what the spec needs."""
    program = setup.program
    robots = [r.name for r in _team_robots(program)]
    agents = list(robots if agents is None else agents)
    world = RemoteWorld(url, token, timeout=timeout, client=client, keepalive=keepalive)
    try:
        check_fits(setup, world)      # before claiming: say what does not fit first
        world.claim(agents)
        world.subscribe(subscriptions_for(program, agents))
    except WorldError:
        world.close()
        raise
    return world


def _team_robots(program):
    from hitab_cli.spec import model as m

    team = program.index.team
    return [mem for mem in (team.members if team else ()) if isinstance(mem, m.RobotInst)]


def check_fits(setup, world: RemoteWorld) -> None:
    """Raise WorldError unless the remote world is the spec's world, with the team's robots
    of the right kinds offering the sensors and actions the spec uses."""
    from hitab_cli.spec import model as m

    from hitab_cli.hfa.members import has_squads

    where = f"the world at {world.url}"
    if has_squads(setup.program.index):
        raise WorldError("a team with a 'squad { }' block runs on the built-in world only; "
                         f"{where} cannot lay out squads")
    _check_catalog(setup.world, world, where)
    index = setup.program.index
    kinds = {a.id: a.kind for a in world.agents}
    problems: list[str] = []
    for mem in _team_robots(setup.program):
        if mem.name not in kinds:
            problems.append(f"it has no robot {mem.name!r} (it has "
                            f"{', '.join(kinds) or 'none'})")
            continue
        if kinds[mem.name] != mem.kind:
            problems.append(f"its {mem.name} is a {kinds[mem.name]}, the spec's a {mem.kind}")
            continue
        info = world.catalog.kinds.get(mem.kind)
        kind = index.kinds.get(mem.kind)
        if info is None or kind is None:
            continue
        for decl in kind.features.values():
            if isinstance(decl, m.SensorFeature) and decl.sensor is not None \
                    and decl.sensor.name not in info.sensors:
                problems.append(f"its {mem.kind} has no sensor {decl.sensor.name!r} "
                                f"(feature {decl.name})")
        for decl in kind.behaviors.values():
            action = getattr(decl, "action", None)
            if action is not None and action.name not in info.actions:
                problems.append(f"its {mem.kind} has no action {action.name!r} "
                                f"(behavior {decl.name})")
    if problems:
        raise WorldError(f"{where} does not fit the spec: " + "; ".join(dict.fromkeys(problems)))


def _check_catalog(spec_world: str, world: RemoteWorld, where: str) -> None:
    """The served world is the spec's: the same name, and for a world named by a catalog
    file, the same robot kinds, sensors, actions and targets as the file."""
    from hitab_cli.worlds.catalog import catalog, is_catalog_file
    from hitab_cli.worlds.describe import differences

    if not is_catalog_file(spec_world):
        if world.world_name != spec_world:
            raise WorldError(f"{where} serves {world.world_name!r}; the spec is for "
                             f"{spec_world!r}")
        return
    saved = catalog(spec_world)
    if world.world_name != saved.name:
        raise WorldError(f"{where} serves {world.world_name!r}; the spec's catalog file "
                         f"{spec_world} describes {saved.name!r}")
    diff = differences(saved, world.catalog)
    if diff:
        raise WorldError(f"{where} does not match the spec's catalog file {spec_world}: "
                         f"{'; '.join(diff)} (if the robot changed, save its description "
                         f"again: hitab worlds {world.url} --json > {spec_world})")


def attach(setup, world: RemoteWorld, seed: int | None = None) -> tuple[Any, RemoteWorld]:
    """The team of `setup` in the remote `world`, reset with `seed` first unless it is None
    (a shared world is not reset when a session joins it)."""
    from hitab_cli.hfa.runtime import Team

    check_fits(setup, world)
    if seed is not None:
        world.reset(seed)
    return Team(setup.program, world), world
