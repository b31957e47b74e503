"""Name resolution over a spec and the files it uses: one table of kinds, behaviors, features,
automata, targets and the team, shared by the checker and the runtime compiler."""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

from hitab_cli.spec import model as m
from hitab_cli.spec.units import default_period


def suggest(name: str, choices) -> str:
    """' (did you mean X?)' for the closest of `choices`, or ''."""
    close = difflib.get_close_matches(name, sorted(set(choices) - {name}), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


@dataclass
class Kind:
    """An agent kind or a controller, with its features and behaviors by name."""

    name: str
    decl: m.AgentDecl | m.ControllerDecl
    features: dict[str, m.SensorFeature | m.DerivedFeature] = field(default_factory=dict)
    behaviors: dict[str, m.BehaviorDecl | m.JointDecl] = field(default_factory=dict)

    @property
    def is_controller(self) -> bool:
        return isinstance(self.decl, m.ControllerDecl)

    @property
    def slots(self) -> dict[str, m.Slot]:
        return {s.name: s for s in self.decl.slots} if self.is_controller else {}


@dataclass(frozen=True)
class FeatureInfo:
    """What a feature is once resolved: its kind, labels, unit and period (toroidal)."""

    kind: str  # categorical | continuous | toroidal
    values: tuple[str, ...] = ()
    unit: str | None = None
    period: float | None = None
    low: float | None = None
    high: float | None = None


BOOL = FeatureInfo("categorical", ("false", "true"))
BUILTIN_FEATURE_INFO = {"done": BOOL, "failed": BOOL, "counter": FeatureInfo("continuous")}


@dataclass
class Index:
    """Every name a spec can see, after `use` files are merged (first definition wins)."""

    path: str
    files: list[m.SpecFile] = field(default_factory=list)
    world: m.WorldDecl | None = None
    team: m.TeamDecl | None = None
    task: m.TaskDecl | None = None  # the main file's task (when an episode ends, success)
    targets: dict[str, m.TargetSet] = field(default_factory=dict)
    kinds: dict[str, Kind] = field(default_factory=dict)
    automata: dict[str, m.AutomatonDecl] = field(default_factory=dict)
    # filled by the checker: each automaton's parameters (declared and implied), by name
    params: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def main(self) -> m.SpecFile:
        return self.files[0]

    def base_dir(self) -> Path:
        return Path(self.path).parent

    # ------------------------------------------------------------ behaviors
    def behavior(self, kind: str, name: str):
        """Resolve a behavior name for `kind`: ("builtin"|"atomic"|"joint"|"automaton", decl)."""
        if name in m.BUILTIN_STATES:
            return "builtin", None
        k = self.kinds.get(kind)
        if k is not None and name in k.behaviors:
            decl = k.behaviors[name]
            return ("joint" if isinstance(decl, m.JointDecl) else "atomic"), decl
        auto = self.automata.get(name)
        if auto is not None and auto.agent == kind:
            return "automaton", auto
        return None

    def behavior_names(self, kind: str) -> list[str]:
        k = self.kinds.get(kind)
        names = list(k.behaviors) if k else []
        names += [a.name for a in self.automata.values() if a.agent == kind]
        return names + list(m.BUILTIN_STATES)

    def behavior_params(self, kind: str, name: str) -> dict[str, str]:
        """Parameters (name -> target set) of a behavior of `kind`."""
        found = self.behavior(kind, name)
        if found is None:
            return {}
        what, decl = found
        if what == "atomic":
            return {p.name: p.type for p in decl.params}
        if what == "automaton":
            return self.params.get(name, {p.name: p.type for p in decl.params})
        return {}

    def is_continuous(self, kind: str, name: str) -> bool:
        """Whether a state running this behavior is continuous (gets default samples)."""
        found = self.behavior(kind, name)
        if found is None:
            return False
        what, decl = found
        if what == "builtin":
            return False
        if what == "atomic":
            return decl.kind == "continuous"
        return True  # automata and joint behaviors run until left

    # ------------------------------------------------------------ features
    def feature(self, kind: str, name: str):
        """The declaration of feature `name` of `kind` ("builtin" for done/failed/counter)."""
        if name in m.BUILTIN_FEATURES:
            return "builtin"
        k = self.kinds.get(kind)
        return k.features.get(name) if k else None

    def feature_names(self, kind: str) -> list[str]:
        k = self.kinds.get(kind)
        return (list(k.features) if k else []) + list(m.BUILTIN_FEATURES)

    def feature_info(self, kind: str, name: str, _seen=None) -> FeatureInfo | None:
        """Resolve the type of a feature of `kind` (follows passed-up and aggregate features)."""
        decl = self.feature(kind, name)
        if decl is None:
            return None
        if decl == "builtin":
            return BUILTIN_FEATURE_INFO[name]
        if isinstance(decl, m.SensorFeature):
            t = decl.type
            if t.kind == "categorical":
                return FeatureInfo("categorical", t.values)
            if t.kind == "toroidal":
                return FeatureInfo("toroidal", unit=t.unit,
                                   period=t.period if t.period else default_period(t.unit))
            return FeatureInfo("continuous", unit=t.unit,
                               low=t.low.value if t.low else None,
                               high=t.high.value if t.high else None)
        seen = set(_seen or ())
        if (kind, name) in seen:
            return None
        seen.add((kind, name))
        src = decl.source
        if isinstance(src, m.Signal):
            return FeatureInfo("categorical", self.signal_values(src.agent))
        if isinstance(src, m.PassedUp):
            k = self.kinds.get(kind)
            slot = k.slots.get(src.slot) if k else None
            if slot is None:
                return None
            return self.feature_info(slot.kind, src.feature, seen)
        if src.op in ("all", "any"):
            return BOOL
        if src.op == "count":
            return FeatureInfo("continuous")
        # mean/min/max of a feature: same unit as the subordinates' feature
        cond = src.condition
        if isinstance(cond, m.Truthy):
            k = self.kinds.get(kind)
            for slot in (k.slots.values() if k else ()):
                info = self.feature_info(slot.kind, cond.feature.name, seen)
                if info is not None:
                    return FeatureInfo("continuous", unit=info.unit)
        return FeatureInfo("continuous")

    def signal_values(self, member: str) -> tuple[str, ...]:
        """Labels of a behavior-signaling feature: every behavior the member's kind can run."""
        kind = self.member_kind(member)
        if kind is None:
            return ("Start",)
        names = ["Start"]
        for auto in self.automata.values():
            if auto.agent == kind:
                names.append(auto.name)
                names.extend(s.name for s in auto.states)
        names.extend(self.behavior_names(kind))
        out: list[str] = []
        for n in names:
            if n not in out:
                out.append(n)
        return tuple(out)

    # ------------------------------------------------------------ team
    def members(self) -> dict[str, m.RobotInst | m.ControllerInst]:
        return {mem.name: mem for mem in self.team.members} if self.team else {}

    def member_kind(self, member: str) -> str | None:
        mem = self.members().get(member)
        return mem.kind if mem else None

    def target_set_of(self, item: str) -> str | None:
        for ts in self.targets.values():
            if any(i.name == item for i in ts.items):
                return ts.name
        return None


def state_name(ref: m.Ref) -> str:
    """The name a state gets from its behavior reference when it has no alias."""
    return str(ref)


def is_finite(x: float) -> bool:
    return not (math.isnan(x) or math.isinf(x))
