"""A team tick in waves: the same steps as the depth-first tick, taken many members at a time.

The depth-first tick (`Team.tick_agent`) walks the controller tree one member at a time: an
automaton reads its features, decides, enters, and pulses its state's behavior, which ticks
the next automaton down before the member's sibling is looked at. Each member is a chain of
Python calls. Here a wave is every automaton instance whose turn has come: the roots' first,
then those their states run (through joint behaviors too), and so on down. A wave's
instances are grouped by (automaton, state); each group reads its feature columns in one
pass (`Team.getter_many`, the world's `sensor_table`) and decides in one call
(`TransitionFunction.decide_many`); then every instance pulses its state's behavior: atomic
behaviors act, and the automata it reaches make the next wave.

Within a member's subtree every step comes in the same order as depth first: an automaton
reads its features (its children's flags included) before it pulses them. Only the order
between subtrees changes, and that is unobservable when nothing a member reads can change
within a tick: the world's actions must take effect when it ticks (`deferred_actions`), and
no member may read another's behavior (a behavior signal). `Team.tick` uses waves only
then; the test suite compares both ticks state for state.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hitab_cli.hfa.runtime import AtomicInstance, HFAInstance, JointInstance

if TYPE_CHECKING:
    from hitab_cli.hfa.runtime import Team


def tick(team: "Team") -> None:
    """One control tick of the whole team, wave by wave (see the module docstring)."""
    insts: list[HFAInstance] = []
    _reach(team, team.roots, insts)
    while insts:
        insts = _hfa_wave(team, insts)


def _reach(team: "Team", agents, insts: list[HFAInstance], joint: bool = False) -> None:
    """`Team.tick_agent` of each of `agents`: their automata are put in `insts` (the next
    wave), their joint behaviors reach their subordinates at once, and their atomic
    behaviors act. With `joint` (the subordinates of a joint behavior) teleoperated
    dummies are left out, as `JointInstance.pulse` leaves them."""
    busy = team._env.busy
    for agent in agents:
        cur = agent.current
        if cur is None or (joint and agent.dummy is not None) \
                or (not agent.is_controller and busy(agent.name)):
            continue
        cls = cur.__class__
        if cls is HFAInstance:
            insts.append(cur)
        elif cls is JointInstance:
            _joint(team, cur, insts)
        elif cls is AtomicInstance:
            _act(team, cur)
        else:
            cur.pulse()


def _joint(team: "Team", joint: JointInstance, insts: list[HFAInstance]) -> None:
    """`JointInstance.pulse`."""
    groups = joint.agent.groups
    for a in joint.decl.assignments:
        _reach(team, groups[a.slot], insts, True)


def _act(team: "Team", atomic: AtomicInstance) -> None:
    """`AtomicInstance.pulse`, skipping at once what `Team.act` would not resend."""
    if team._sticky:
        last = team.actions.get(atomic.agent.name)
        if last is not None and last[1] is atomic.args and last[0] == atomic.action:
            return
    atomic.pulse()


def _hfa_wave(team: "Team", insts: list[HFAInstance]) -> list[HFAInstance]:
    """`HFAInstance.tick` of every instance in `insts`; returns the automata to tick next:
    those their states run, and those their joint behaviors reach."""
    groups: dict[tuple[int, str], list[HFAInstance]] = {}
    for inst in insts:
        key = (id(inst.adef), inst.state)
        group = groups.get(key)
        if group is None:
            groups[key] = [inst]
        else:
            group.append(inst)
    for group in groups.values():
        first = group[0]
        rows = _features(team, first.adef, group)
        state = first.state
        nexts = _decide(team, first, rows)
        for inst, row, nxt in zip(group, rows, nexts):
            inst.last_features = row
            if nxt != state and not inst.forced:
                inst.enter(nxt)
    children: list[HFAInstance] = []
    for inst in insts:
        child = inst.children.get(inst.state)
        if child is None:
            child = _pulse_new(inst)
            if child is None:
                continue
        cls = child.__class__
        if cls is HFAInstance:
            children.append(child)
        elif cls is JointInstance:
            _joint(team, child, children)
        elif cls is AtomicInstance:
            _act(team, child)
        else:
            child.pulse()
    return children


def _pulse_new(inst: HFAInstance) -> Any:
    """`HFAInstance.pulse` for a state whose behavior is not running yet: the counter
    behaviors and Start act at once (None is returned); otherwise the state's new child."""
    sdef = inst.adef.states[inst.state]
    if sdef.behavior == "IncrementCounter":
        inst.counter += 1
        return None
    if sdef.behavior == "ResetCounter":
        inst.counter = 0
        return None
    if inst.state == "Start":
        inst.agent.team.idle(inst.agent)
        return None
    return inst._child(inst.state)


def _features(team: "Team", adef, group: list[HFAInstance]) -> list[tuple]:
    """`inst.features()` of every instance in `group` (one automaton, one state)."""
    plans = team.feature_columns(adef)
    if plans is None:
        return [inst.features() for inst in group]
    agents = [inst.agent for inst in group]
    cols = []
    for own, get in plans:
        if own == "counter":
            cols.append([float(inst.counter) for inst in group])
        elif own is not None:
            cols.append(["true" if getattr(inst.children.get(inst.state), own, False)
                         else "false" for inst in group])
        else:
            cols.append(get(agents))
    if len(cols) == 1:
        return [(v,) for v in cols[0]]
    return list(zip(*cols)) if cols else [() for _ in group]


def _decide(team: "Team", first: HFAInstance, rows: list[tuple]) -> list[str]:
    """`inst.decide(row)` for each row, of instances of one automaton in one state."""
    adef, state = first.adef, first.state
    tf = adef.learned.get(state)
    if tf is None:
        if not adef.rules.get(state):
            return [state] * len(rows)
        return [first.decide(row) for row in rows]
    if team.reference:
        nexts = [tf.decide_reference(row) for row in rows]
    else:
        nexts = tf.decide_many(rows)
    states = adef.states
    return [nxt if nxt in states else state for nxt in nexts]

