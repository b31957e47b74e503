"""A fake environment for driving the runtime without a world."""

from __future__ import annotations

from pathlib import Path

from hitab_cli.hfa.runtime import Program, Team
from hitab_cli.spec.check import load_checked


class FakeEnv:
    """Sensor values set by the test; actions recorded per agent, in order."""

    def __init__(self) -> None:
        self.values: dict[tuple[str, str, tuple], object] = {}
        self.acts: list[tuple[str, str, dict]] = []
        self.busy_agents: set[str] = set()
        self.ticks = 0

    def set(self, agent: str, sensor: str, value, args: tuple = ()) -> None:
        self.values[(agent, sensor, tuple(args))] = value

    def read(self, agent, sensor, args=()):
        return self.values[(agent, sensor, tuple(args))]

    def act(self, agent, action, args):
        self.acts.append((agent, action, dict(args)))

    def idle(self, agent):
        self.acts.append((agent, "idle", {}))

    def busy(self, agent):
        return agent in self.busy_agents

    def tick(self):
        self.ticks += 1

    def last(self, agent):
        for a, action, args in reversed(self.acts):
            if a == agent:
                return action, args
        return None


def team_from(tmp_path: Path, text: str, name: str = "t.hitab"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    index = load_checked(path)
    env = FakeEnv()
    team = Team(Program(index), env)
    return team, env


class CheckedEnv(FakeEnv):
    """A FakeEnv that also offers checked readers and says its actions are sticky."""

    sticky_actions = True

    def __init__(self) -> None:
        super().__init__()
        self.readers_made: list[tuple[str, str, tuple]] = []

    def reader(self, agent, sensor, args=()):
        self.read(agent, sensor, args)  # an unknown sensor fails here, once
        self.readers_made.append((agent, sensor, tuple(args)))
        return lambda: self.read(agent, sensor, args)
