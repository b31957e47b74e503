"""The seam between worlds and automata.

A world supplies sensor readings per agent and executes actions by name; it knows nothing of
automata. The HFA runtime reads sensors and sends actions through this interface only, so a
fake world (tests), a pymunk world or a remote robot can stand behind it.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

from hitab_cli.worlds.catalog import WorldCatalog


@dataclass(frozen=True)
class AgentSlot:
    """One robot the world must simulate: its id (team instance name), kind, placement, and
    the squad it belongs to (worlds that lay out several squads; 1 otherwise)."""

    id: str
    kind: str
    at: str | None = None
    squad: int = 1


class World(abc.ABC):
    """A simulated world, reset per episode, advanced one control tick at a time.

    Subclasses set `catalog`; `params` holds resolved world parameters (see catalog.py).
    `control_dt` is the HFA tick period; `physics_dt` the fixed physics step
    (`control_dt` is a whole multiple of it).
    """

    catalog: WorldCatalog

    def __init__(self, params: dict[str, Any], agents: list[AgentSlot]) -> None:
        self.params = {name: info.default for name, info in self.catalog.params.items()}
        self.params.update(params)
        self.agents = list(agents)
        self.time = 0.0
        self.ticks = 0

    _control_dt = 0.1
    _physics_dt = 0.01

    @property
    def control_dt(self) -> float:
        """Seconds of simulated time per control tick."""
        return self._control_dt

    @property
    def physics_dt(self) -> float:
        """Seconds per fixed physics step."""
        return self._physics_dt

    @abc.abstractmethod
    def reset(self, seed: int) -> None:
        """Start a new episode: a fresh physics space, laid out from `seed` alone."""

    @abc.abstractmethod
    def read(self, agent: str, sensor: str, args: tuple[str, ...] = ()) -> Any:
        """Current value of `sensor` (with target-name `args`) for `agent`.

        Categorical sensors return one of the catalog's value strings; continuous and
        toroidal ones return a float in the catalog's SI unit (toroidal: radians).
        """

    @abc.abstractmethod
    def act(self, agent: str, action: str, args: dict[str, Any]) -> None:
        """Make `agent` run `action` from now on (a one-shot action runs once)."""

    def idle(self, agent: str) -> None:
        """Make `agent` idle (what the Start state does): its kind's `stop` action, if any."""
        kinds = self.__dict__.get("_kind_of")
        if kinds is None:
            kinds = self._kind_of = {a.id: a.kind for a in self.agents}
        kind = kinds.get(agent)
        info = self.catalog.kinds.get(kind) if kind else None
        if info is not None and "stop" in info.actions:
            self.act(agent, "stop", {})

    def busy(self, agent: str) -> bool:
        """Whether `agent` is still carrying out a one-shot action (a step, a kick, waiting
        for a camera frame). The HFA runtime does not tick an agent's automaton while it is busy.
        """
        return False

    @abc.abstractmethod
    def tick(self) -> None:
        """Advance one control tick (several fixed physics steps); updates `time`, `ticks`."""

    def metrics(self) -> dict[str, Any]:
        """Task metrics of the episode so far (JSON-able)."""
        return {}

    def success(self) -> bool:
        """Whether the episode so far meets the task's success criterion."""
        return False

    def finished(self) -> bool:
        """Whether the episode has ended on its own (task complete, time limit, ...)."""
        return False

    def truth(self) -> dict[str, Any]:
        """Ground-truth state for scripted demonstrators and rendering (JSON-able)."""
        return {}

    def render(self, labels: dict[str, str] | None = None, size: int = 720):
        """Draw the current state as a PIL image, with `labels` (agent id -> text) beside agents."""
        raise NotImplementedError
