"""The team tick in waves (`hitab_cli.hfa.waves`) against the depth-first tick, step for step."""

from __future__ import annotations

import math
import random

import pytest

from hitab_cli.hfa.conditions import compile_condition, compile_condition_many
from hitab_cli.hfa.runtime import HFAInstance, Team
from hitab_cli.spec import model as m
from hitab_cli.spec.index import FeatureInfo
from tests.hfa.fakes import CheckedEnv, team_from


class WaveEnv(CheckedEnv):
    """A CheckedEnv whose actions take effect between ticks, with sensor tables."""

    deferred_actions = True

    def __init__(self) -> None:
        super().__init__()
        self.tables_made: list[tuple[str, tuple]] = []

    def sensor_table(self, sensor, args=()):
        if sensor == "bump":
            return None  # read one member at a time
        self.tables_made.append((sensor, tuple(args)))
        return lambda: {a: v for (a, s, g), v in self.values.items()
                        if s == sensor and g == tuple(args)}


SWARM = """
targets Things { Ball, Goal }
agent Bot {
  feature Bump: categorical {false, true} <- bump
  feature Dist: continuous [0, 10] m <- dist
  feature Far: continuous [0, 1000] cm <- dist
  feature Bearing(X: Things): toroidal deg <- bearing(X)
  behavior Walk: continuous <- walk(speed = 10 cm/s)
  behavior Turn: continuous <- turn
  behavior Goto(T: Things): continuous <- goto(target = T)
}

automaton Run for Bot {
  features Bump, Dist, Far
  states Walk, Turn, Done
  from Start { when Bump -> Done  else -> Walk }
  from Walk { when Dist < 1 m -> Turn  when Bump -> Done }
  from Turn { when Far > 300 cm -> Walk }
}

automaton Count for Bot {
  features counter, Dist
  states IncrementCounter, ResetCounter, Walk, Turn, Done
  from Start -> IncrementCounter
  from IncrementCounter { when counter >= 3 -> Walk  else -> Turn }
  from Turn -> IncrementCounter
  from Walk { when Dist < 0.5 m -> Done  else -> ResetCounter }
  from ResetCounter -> Turn
}

automaton Approach(X: Things) for Bot {
  features Bearing(X)
  states Goto(X), Turn, Done
  from Start { when Bearing(X) in (350 deg, 10 deg] -> Goto(X)  else -> Turn }
  from Turn { when Bearing(X) in (350 deg, 10 deg] -> Done }
}

controller Pair over a: Bot, b: Bot {
  feature AllDone = all(done)
  feature AnyBump = any(Bump)
  feature Bumped = count(Bump == true and Dist > 2 m)
  feature Near = min(Dist)
  feature ADist = a.Dist
  joint BothRun { a: Run, b: Run }
  joint Counting { a: Count, b: Walk }
  joint Fetch { a: Approach(X = Ball), b: Approach(X = Goal) }
}

automaton PairMain for Pair {
  features AllDone, Bumped, Near, ADist, done
  states BothRun, Counting, Fetch, Done
  from Start -> BothRun
  from BothRun { when AllDone -> Counting  when Bumped >= 2 -> Fetch }
  from Counting { when done -> Fetch  when Near > 8 m -> BothRun }
  from Fetch { when AllDone -> Done  when ADist < 0.2 m -> BothRun }
}

controller Platoon over pairs: many Pair {
  feature AllDone = all(done)
  feature Some = count(AnyBump)
  joint Go { pairs: PairMain }
}

automaton PlatoonMain for Platoon {
  features AllDone, Some
  states Go, Done
  from Start -> Go
  from Go { when AllDone or Some >= 3 -> Done }
}

team Swarm {
  squad {
    robot a: Bot
    robot b: Bot
    controller pair: Pair over a, b
  }
  controller platoon: Platoon over pairs = pair per 3 squads runs PlatoonMain
}
"""


def _instance_state(inst):
    if inst is None:
        return None
    if isinstance(inst, HFAInstance):
        return (inst.behavior, inst.state, inst.counter, inst.done, inst.failed,
                inst.last_features,
                tuple((k, _instance_state(c)) for k, c in sorted(inst.children.items())))
    return inst.behavior


def _drive(team: Team, env, ticks: int, seed: int):
    """Per tick: each agent's actions (in the order it got them) and every instance's state."""
    rng = random.Random(seed)
    robots = [mem.name for mem in team.robots()]
    team.start()
    trace = []
    for _ in range(ticks):
        for r in robots:
            env.set(r, "bump", rng.choice(["false", "false", "false", "true"]))
            env.set(r, "dist", round(rng.uniform(0, 10), 2))
            for t in ("Ball", "Goal"):
                env.set(r, "bearing", math.radians(rng.choice([0, 5, 30, 180, 355])), (t,))
        start = len(env.acts)
        team.tick()
        env.tick()
        acts: dict[str, list] = {}
        for agent, action, args in env.acts[start:]:
            acts.setdefault(agent, []).append((action, sorted(args.items())))
        trace.append((sorted(acts.items()),
                      [(n, _instance_state(a.current)) for n, a in team.agents.items()]))
    return trace


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_waves_take_the_same_steps_as_depth_first(tmp_path, seed):
    plain, _ = team_from(tmp_path, SWARM)
    runs = {}
    for batched in (False, True):
        env = WaveEnv()
        team = Team(plain.program, env, squads=7)
        team.batched = batched
        runs[batched] = _drive(team, env, 60, seed)
        assert team.uses_waves is batched
    assert runs[True] == runs[False]
    states = {s for _, insts in runs[True] for _, s in insts if s}
    assert len(states) > 20  # the run went through many states, not a few


def test_waves_read_features_from_sensor_tables_once_per_sensor(tmp_path):
    plain, _ = team_from(tmp_path, SWARM)
    env = WaveEnv()
    team = Team(plain.program, env, squads=4)
    _drive(team, env, 10, 4)
    assert sorted(set(env.tables_made)) == [("dist", ())]
    # Dist and Far (another unit) share the sensor: one table each, made once
    assert len(env.tables_made) == 2
    # each member's reading of each feature was still checked once, through its reader
    assert env.readers_made.count(("a[1]", "dist", ())) == 2


def test_a_team_with_behavior_signals_or_a_world_without_deferred_actions_ticks_depth_first(
        tmp_path):
    signals = SWARM.replace("  feature ADist = a.Dist\n",
                            "  feature ADist = a.Dist\n  feature Other = behavior(b)\n")
    plain, _ = team_from(tmp_path, signals, "signals.hitab")
    env = WaveEnv()
    assert Team(plain.program, env, squads=2).uses_waves is False
    plain, _ = team_from(tmp_path, SWARM)
    assert Team(plain.program, CheckedEnv(), squads=2).uses_waves is False
    team = Team(plain.program, WaveEnv(), squads=2)
    assert team.uses_waves is True
    team.batched = False
    assert team.uses_waves is False


def test_a_bad_reading_fails_in_waves_as_depth_first(tmp_path):
    plain, _ = team_from(tmp_path, SWARM)
    env = WaveEnv()
    team = Team(plain.program, env, squads=2)
    team.start()
    with pytest.raises(KeyError):
        team.tick()  # no sensor values set: the member's own reader fails first


INFOS = {
    "C": FeatureInfo("continuous", unit="m"),
    "T": FeatureInfo("toroidal", unit="deg", period=360.0),
    "K": FeatureInfo("categorical", values=("false", "true")),
    "L": FeatureInfo("categorical", values=("a", "b", "c")),
}


def _q(x, unit):
    return m.Quantity(x, unit, None)


def _conditions():
    span = None
    ref = {k: m.Ref(k, (), span) for k in INFOS}
    leaves = []
    for op in ("<", "<=", "==", "!=", ">", ">="):
        leaves.append(m.Compare(ref["C"], op, _q(150.0, "cm"), span))
        leaves.append(m.Compare(ref["T"], op, _q(-10.0, "deg"), span))
        leaves.append(m.Compare(ref["L"], op, m.Ident("b", span), span))
    leaves += [m.Truthy(ref["K"], span), m.Truthy(ref["C"], span),
               m.InSet(ref["L"], (m.Ident("a", span), m.Ident("c", span)), span),
               m.InSet(ref["C"], (_q(0.0, "m"), _q(2.0, "m")), span),
               m.InInterval(ref["C"], _q(0.5, "m"), True, _q(2.0, "m"), False, span),
               m.InInterval(ref["T"], _q(350.0, "deg"), False, _q(10.0, "deg"), True, span),
               m.InInterval(ref["T"], _q(10.0, "deg"), True, _q(90.0, "deg"), True, span)]
    out = list(leaves) + [None, m.Always(span)]
    rng = random.Random(7)
    for _ in range(40):
        a, b = rng.sample(leaves, 2)
        out.append(rng.choice([m.And((a, b), span), m.Or((a, b), span), m.Not(a, span)]))
    return out


def test_conditions_over_columns_equal_conditions_row_by_row():
    rng = random.Random(3)
    rows = [{"C": rng.choice([0.0, 0.5, 1.5, 2.0, rng.uniform(-1, 3)]),
             "T": rng.choice([0.0, 350.0, 10.0, 355.0, -10.0, rng.uniform(0, 360)]),
             "K": rng.choice(["false", "true"]), "L": rng.choice(["a", "b", "c"])}
            for _ in range(200)]
    cols = {k: [r[k] for r in rows] for k in INFOS}
    for cond in _conditions():
        one = compile_condition(cond, INFOS.__getitem__, lambda r: r.name)
        keys, many = compile_condition_many(cond, INFOS.__getitem__, lambda r: r.name)
        assert many({k: cols[k] for k in keys}, len(rows)) == [one(r.__getitem__)
                                                                for r in rows], cond
