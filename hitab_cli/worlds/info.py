"""The record types of a world catalog: what a world offers, as plain frozen data (agent kinds
with their sensors and actions, parameters, metrics). `hitab_cli.worlds.catalog` finds a
world's catalog; `hitab_cli.worlds.describe` reads and writes catalog files. Imports nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class SensorInfo:
    """A sensor an agent kind has; a spec feature reads it with `<- name(args)`.

    `kind` is "categorical", "continuous" or "toroidal"; `values` lists categorical labels
    (the world returns them as these strings); `unit` is the SI unit the world returns
    ("m", "rad", "s", "" for counts); `params` names the parameters the sensor takes (their
    ground values are target names, e.g. `bearing(Ball)`).
    """

    kind: str
    unit: str = ""
    values: tuple[str, ...] = ()
    params: tuple[str, ...] = ()
    doc: str = ""
    range: tuple[float, float] | None = None  # the values it can report, in `unit`


@dataclass(frozen=True)
class ActionInfo:
    """An actuator primitive; a spec behavior runs it with `<- name(arg = value, ...)`.

    `args` maps each argument to its SI unit ("m/s", "rad/s", "m", "" for a name or count);
    `oneshot` says the world performs it once per pulse rather than continuously.
    `params` names arguments whose values are target names (bound behavior parameters).
    """

    args: dict[str, str] = field(default_factory=dict)
    oneshot: bool = False
    params: tuple[str, ...] = ()
    doc: str = ""


@dataclass(frozen=True)
class KindInfo:
    """A robot kind a world can simulate."""

    sensors: dict[str, SensorInfo]
    actions: dict[str, ActionInfo]
    placements: tuple[str, ...] = ()
    doc: str = ""


@dataclass(frozen=True)
class ParamInfo:
    """A world parameter settable from a spec's world block or `--set NAME=VALUE`."""

    default: Any
    type: type
    unit: str = ""
    doc: str = ""
    low: float | None = None
    high: float | None = None


def param(default, type_, unit="", doc="", low=None, high=None) -> ParamInfo:
    """Shorthand for a ParamInfo in a world's catalog."""
    return ParamInfo(default=default, type=type_, unit=unit, doc=doc, low=low, high=high)


@dataclass(frozen=True)
class MetricInfo:
    """A task metric the world measures over an episode (`World.metrics()`), which a spec's
    task may name in its conditions: "continuous" in `unit` (SI, "" for a share or a count)
    or "categorical" with `values` (the world reports a bool as false/true)."""

    kind: str
    unit: str = ""
    values: tuple[str, ...] = ()
    doc: str = ""


def measure(unit: str, doc: str) -> MetricInfo:
    """A continuous metric in `unit`."""
    return MetricInfo("continuous", unit, doc=doc)


def yes_no(doc: str) -> MetricInfo:
    """A metric that is false or true."""
    return MetricInfo("categorical", values=("false", "true"), doc=doc)


@dataclass(frozen=True)
class WorldCatalog:
    """Everything a spec may name in one world."""

    name: str
    kinds: dict[str, KindInfo]
    params: dict[str, ParamInfo]
    targets: dict[str, tuple[str, ...]] = field(default_factory=dict)
    doc: str = ""
    metrics: dict[str, MetricInfo] = field(default_factory=dict)
