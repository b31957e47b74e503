#!/usr/bin/env python3
"""A scripted demonstrator for the RoboCup experiments of "Towards Rapid Multi-robot Learning
from Demonstration at the RoboCup Competition": it trains the 17-automaton attacker of
section 3 (Figure 1, Table 3), a parameterized attacker doing the same play with three
automata, and the two-robot set plays of section 5, through the real teleoperation protocol
of `hitab train --json`, as a person at the keyboard would.

For every automaton, bottom-up, it starts `hitab train SPEC --automaton A --agent M --json`,
writes commands and reads the one-line JSON replies. It decides when to switch only from what
a watching person sees: the trained robot's features (`features`, `until CONDITION`) and the
field (`truth`: whether the robot is still busy with a step, kick or look, where the ball and
the other robot are). It gives a few samples, tests each automaton on fresh seeds, corrects
it (switches in testing mode) where it goes clearly wrong, and saves it. Where it needs a
situation the layout does not give (the ball hidden behind the robot, the ball at its feet),
it trains on the penalty layout with other `penalty.*` settings, as a person would place the
ball; to face the robot away from the goal it pivots it and takes those samples back (undo).
The counter automata are trained with the world's default dropped frames (camera.drop = 0.1;
the goal's with a camera that also misses the goal often); the end-to-end test raises the
drop rate.

    python demos/soccer/demonstrate.py --what attacker|attacker_param|setplay|all
                                       [--out DIR] [--evaluate]

Writes OUT/logs/WHAT/AUTOMATON.jsonl (one log per training session: one per automaton, two
for the parameterized ServoOn, one per binding) and the trained automata to
OUT/library/WHAT/ (OUT defaults to this folder). Measure with e.g.
`hitab run specs/soccer_attacker.hitab --library OUT/library/attacker -n 30 --seed 101`
(`--evaluate` does that here). The same command line gives the same logs, byte for byte.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from hitab_cli.demos.soccer import PAPER_TABLE3
from hitab_cli.session.jsonclient import TrainClient, TrainClientError

ROOT = Path(__file__).resolve().parents[2]     # the folder holding specs/
HERE = Path(__file__).resolve().parent
SPECS = {"attacker": "specs/soccer_attacker.hitab",
         "attacker_param": "specs/soccer_attacker_param.hitab",
         "setplay": "specs/setplay.hitab"}

# Table 3 of the paper (total, provided) lives with `hitab demo penalty`.
PAPER_TOTAL = tuple(map(sum, zip(*PAPER_TABLE3.values())))

# One-shot behaviors: the robot is busy (not ticked) until they end.
ONESHOT = {"StepForward", "SidestepLeft", "SidestepRight", "KickLeft", "KickRight",
           "WaitForCamera", "RecalibrateGyros", "KickBall",
           # renamed one-shot states of the attacker (`WaitForCamera as LookAgain`, ...)
           "AfterLeft", "AfterRight", "AfterOther", "OtherLeft", "OtherRight",
           "Look", "LookToAim"}


DEBUG = bool(os.environ.get("DEMO_DEBUG"))   # DEMO_DEBUG=1: print every testing decision


class DemoError(TrainClientError):
    """The demonstration could not go on (hitab refused a command or ended)."""


# ====================================================================== the teleop client


class Teleop(TrainClient):
    """One `hitab train --json` session, run from the folder holding specs/."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, cwd=ROOT, **kwargs)


# ====================================================================== what a person sees


def yes(f: dict, key: str) -> bool:
    return f[key] == "true"


def signed(deg: float) -> float:
    """An angle in degrees as -180..180."""
    return (float(deg) + 180.0) % 360.0 - 180.0


Policy = Callable[[str, dict], str]          # (state, features) -> the state it should be in
Judge = Callable[[str, str, dict], bool]     # (state before, state chosen, features) -> fine?


@dataclass
class Trained:
    automaton: str
    agent: str
    provided: int
    total: int
    corrections: int
    seeds: list[int] = field(default_factory=list)


class Session(Teleop):
    """A teleop session with the demonstrator's two ways of working: showing (training mode)
    and watching (testing mode, correcting clear mistakes)."""

    def __init__(self, *args, busy_check: bool = False, oneshots: set[str] | None = None,
                 coarse: set[str] | None = None, **kw) -> None:
        super().__init__(*args, **kw)
        self.busy_check = busy_check
        self.oneshots = set(ONESHOT if oneshots is None else oneshots)
        # states running a long child automaton that ends only with its done/failed flag
        # (sticky until the state is left): the demonstrator glances at them every quarter
        # of a second instead of every tick
        self.coarse = set(coarse or ())
        self.flags: set[str] = set()    # own done/failed flags raised in this episode

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self.flags = set()

    def go(self, state: str) -> dict:
        reply = super().go(state)
        if state in ("Done", "Failed"):
            self.flags.add(state.lower())
        else:
            self.flags.clear()      # hitab lowers the flags when the demonstrator takes over
        return reply

    def free(self) -> bool:
        """Whether the robot can act now (not busy with a step, kick or look). A person
        sees that; asked of the world only while the robot may be busy: in a one-shot
        state, or anywhere in an automaton whose children take steps or kick."""
        if self.busy_check or self.state in self.oneshots:
            return not self.busy()
        return True

    # ---- training mode
    def show(self, policy: Policy, seconds: float,
             stop: Callable[[str, dict], bool] | None = None,
             react: Callable[[], None] | None = None,
             wait: Callable[[str, dict], bool] | None = None) -> bool:
        """Before each tick, while the robot is free, switch to policy(state, features).
        Stops (True) when `stop(state, features)` holds, else after `seconds`. `react()`
        runs before every look (the demonstrator drives the other robot as a dummy).
        While `wait(state, features)` holds the demonstrator lets the robot idle instead of
        showing again what it has shown already (say, failing while the head looks for the
        ball at the start of an episode)."""
        switches = 0
        end = self.ticks + int(round(seconds * 20))
        while self.ticks < end:
            if react is not None:
                react()
            if not self.free():
                self.tick()
                continue
            f = self.features()
            if stop is not None and stop(self.state, f):
                return True
            want = self.state if wait is not None and wait(self.state, f) \
                else policy(self.state, f)
            if want != self.state:
                switches += 1
                if switches > 40:
                    raise DemoError(f"{self.automaton}: the demonstration goes round in "
                                    f"circles (state {self.state}, features {f})")
                self.go(want)
            self.tick(5 if self.state in self.coarse else 1)
        return False

    # ---- testing mode
    def _step(self) -> str:
        """One tick in testing mode; returns what the automaton chose (Done/Failed when it
        finished: its own flags tell which)."""
        before = self.state
        if "done" not in self.flags:
            probe = "done"
        elif "failed" not in self.flags:
            probe = "failed"
        else:
            probe = None
        if probe is None:
            self.tick()
            reached = False
        else:
            reached = self.until(probe, 0.05)
        got = self.state
        if got == "Start" and before != "Start":
            if probe == "done":
                got = "Done" if reached else "Failed"
            elif probe == "failed":
                got = "Failed" if reached else "Done"
            else:
                got = "Done"
            self.flags.add(got.lower())
        elif got == before == "Start" and probe is not None:
            # Start -> Done -> Start within the tick looks like staying at Start (the robot
            # idles either way): only the flags tell. The other one is asked with a second
            # tick (the automaton decides the same way again from Start).
            if reached:
                got = probe.capitalize()
            else:
                other = "failed" if probe == "done" else "done"
                if other not in self.flags and self.until(other, 0.05):
                    got = other.capitalize()
            if got != "Start":
                self.flags.add(got.lower())
        return got

    def _glance(self, policy: Policy, flags: bool) -> tuple[bool, bool] | None:
        """Coarse watching of a long child state (automata that only finish with Done):
        run until the automaton moves, at most a quarter of a second; then judge. A move
        out of a flag-driven state is right if it is where the demonstrator would go once
        the child is done or has failed (the features now describe the new state's child);
        staying is wrong if the flags say the child has finished (they stay raised until
        the state is left, so the corrective sample still shows them). Returns (clean,
        finished), or None if nothing happened."""
        before = self.state
        self.until("change", 0.25)
        got = self.state
        if got == "Start" and before != "Start":
            got = "Done"
        f = self.features()
        if got != before:
            if flags:
                outcomes = [dict(f, done="true", failed="false"),
                            dict(f, done="false", failed="true")]
                if any(policy(before, o) == got for o in outcomes):
                    return True, got == "Done"
                want = before
            else:
                want = policy(before, f)
                if want == got:
                    return True, got == "Done"
        else:
            want = policy(before, f)
            if want == before:
                return None
        if got != before:
            self.correct_move(before, want)
        else:
            self.go(want)       # a wrong stay: corrected where it is, at the features now
        return False, want == "Done"

    def watch(self, policy: Policy, seconds: float, ok: Judge | None = None,
              stop: Callable[[str, dict], bool] | None = None,
              end_on_finish: bool = True, react: Callable[[], None] | None = None) -> bool:
        """Let the automaton run; after each tick compare its choice with what the
        demonstrator would have done, and correct it where it is clearly wrong (`ok` says
        which differences are fine). Ends when it finishes (Done/Failed), when `stop`
        holds, or after `seconds`. True if nothing needed correcting.

        Choices are judged on the features the automaton decided on. A correction records
        the state the automaton is in and the features of the moment of the correction. A
        wrong stay is corrected where it is, one tick later: if a fresh camera frame has
        meanwhile made staying right, there is nothing to correct. A wrong move is put back
        first (`correct_move`), then corrected in the state that moved."""
        self.test()         # (also forgets the moves of an earlier episode)
        clean = True
        flags = any(k in ("done", "failed") for k in self.banner["features"])
        f = self.features()
        end = self.ticks + int(round(seconds * 20))
        while self.ticks < end:
            if react is not None:
                react()
            if self.state in self.coarse:
                result = self._glance(policy, flags)
                if result is not None:
                    clean = clean and result[0]
                    if result[1] and end_on_finish:
                        return clean
                f = self.features()
                if stop is not None and stop(self.state, f):
                    return clean
                continue
            if not self.free():
                self.tick()
                f = self.features()
                continue
            before = self.state
            got = self._step()
            after = self.features()
            finished = got in ("Done", "Failed")
            seen = f
            want = policy(before, f)
            if got == before == "Start" and want in ("Done", "Failed") and \
                    want.lower() in self.flags:
                got = want      # it may well have finished again: the raised flag hides it
            fine = want == got or (ok is not None and ok(before, got, f))
            if not fine and got == before:
                seen = after
                want = policy(before, after)
                fine = want == got or (ok is not None and ok(before, got, after))
            if DEBUG:
                print(f"    watch {self.automaton}: {before} -> {got} (want {want}, fine {fine}), "
                      f"saw {seen}", file=sys.stderr)
            if not fine:
                clean = False
                if self.corrections > 40:
                    raise DemoError(f"{self.automaton}: too many corrections ({before} -> "
                                    f"{got}, wanted {want}, features {f})")
                if got == before:
                    self.go(want)    # a wrong stay: corrected where it is, at the features now
                else:
                    self.correct_move(before, want)
                finished = want in ("Done", "Failed")
                after = self.features()
            f = after
            if finished and end_on_finish:
                return clean
            if stop is not None and stop(self.state, f):
                return clean
        return clean


# ====================================================================== the demonstrator


class Demonstrator:
    """Trains one spec's automata bottom-up, one `hitab train` session each."""

    def __init__(self, what: str, out: Path, verbose: bool = False) -> None:
        self.what = what
        self.spec = SPECS[what]
        self.out = out
        self.library = out / "library" / what
        self.logs = out / "logs" / what
        self.verbose = verbose
        self.trained: list[Trained] = []
        self.session: Session | None = None     # the session being trained, if any

    def open(self, automaton: str, seed: int, sets: dict[str, str] | None = None,
             agent: str = "attacker", busy_check: bool = False,
             binds: dict[str, str] | None = None, log_name: str | None = None,
             revise: bool = False, coarse: set[str] | None = None) -> Session:
        log = self.logs / f"{log_name or automaton}.jsonl"
        if log.exists():
            log.unlink()
        if self.verbose:
            print(f"  {self.what}: training {automaton} ...", file=sys.stderr)
        self.session = Session(self.spec, automaton, agent, self.library,
                               log.relative_to(ROOT) if log.is_relative_to(ROOT) else log,
                               seed, sets, binds, busy_check=busy_check, revise=revise,
                               coarse=coarse)
        return self.session

    @staticmethod
    def test_rounds(t: Session, seeds: list, episode: Callable[[int], bool],
                    rounds: int = 3) -> None:
        """Test on `seeds` (episode(seed) -> True if nothing needed correcting); after a
        round with corrections, test them all again (a correction may have broken what
        worked), up to `rounds` rounds."""
        for _ in range(rounds):
            clean = True
            for seed in seeds:
                t.reset(seed)
                clean = episode(seed) and clean
            if clean:
                return

    def finish(self, t: Session) -> None:
        t.save()
        end = t.close()
        samples = end["samples"]
        provided = sum(c["provided"] for c in samples.values())
        total = sum(c["total"] for c in samples.values())
        earlier = next((r for r in self.trained if r.automaton == t.automaton), None)
        if earlier is not None:         # a revision: its samples include the earlier ones
            earlier.provided, earlier.total = provided, total
            earlier.corrections += t.corrections
            earlier.seeds += t.seeds
        else:
            self.trained.append(Trained(t.automaton, t.agent, provided, total,
                                        t.corrections, list(t.seeds)))
        if self.verbose:
            print(f"  {self.what} {t.automaton}: {provided} provided / {total} samples, "
                  f"{t.corrections} corrections, seeds {t.seeds}", file=sys.stderr)

    def prepare(self) -> None:
        """Start from nothing: an empty library and no logs."""
        if self.library.exists():
            shutil.rmtree(self.library)
        self.library.mkdir(parents=True)
        self.logs.mkdir(parents=True, exist_ok=True)
        for old in self.logs.glob("*.jsonl"):
            old.unlink()

    def train_all(self, only: list[str] | None = None) -> list[Trained]:
        if not only:
            self.prepare()
        else:
            for name in only:                   # retrain: forget the old entries
                (self.library / f"{name}.json").unlink(missing_ok=True)
        steps = {"attacker": ATTACKER_STEPS, "attacker_param": PARAM_STEPS,
                 "setplay": SETPLAY_STEPS}[self.what]
        for name in steps:
            if only and name not in only:
                continue
            prefix = {"attacker": "train_", "attacker_param": "param_", "setplay": "setplay_"}
            getattr(self, prefix[self.what] + name)()
        return self.trained

    # ================================================================== the attacker
    # ---------------------------------------------------------------- finding the ball
    def train_ServoOnBall(self) -> None:
        """Turn towards the ball when it is more than 8 deg off, until it is within 3 deg;
        fail when the frame does not show it. Each episode starts with the ball unseen (the
        head looks up): the demonstrator shows failing once, then waits for the head to find
        the ball."""
        t = self.open("ServoOnBall", 3)

        def policy(state: str, f: dict) -> str:
            v, b = yes(f, "BallVisible"), signed(f["BallBearing"])
            if not v:
                return "Failed"
            if state == "Start":
                return "TurnLeft" if b > 8 else "TurnRight" if b < -8 else "Done"
            if state == "TurnLeft":
                return "Done" if b < 3 else state
            if state == "TurnRight":
                return "Done" if b > -3 else state
            return state

        # once failing on an unseen ball has been shown, wait for the head to find it
        shown = {"fail": False}
        waiting = lambda s, f: s == "Start" and not yes(f, "BallVisible") and (  # noqa
            shown["fail"] or "failed" in t.flags)

        def ok(before: str, got: str, f: dict) -> bool:
            """Close enough: done within 6 deg; turning on while more than 1.5 deg off."""
            b = signed(f["BallBearing"])
            if got == "Done":
                return abs(b) <= 6 and yes(f, "BallVisible")
            if got == before and before in ("TurnLeft", "TurnRight"):
                return abs(b) > 1.5
            return False

        for i, seed in enumerate([3, 5, 4]):
            if i:
                t.reset(seed)
            t.show(policy, 10, stop=lambda s, f: "done" in t.flags, wait=waiting)
            shown["fail"] = True
        for seed in [20, 21, 1, 27]:
            t.reset(seed)
            t.watch(policy, 8, ok, end_on_finish=False, stop=lambda s, f: "done" in t.flags)
        self.finish(t)

    # A ball placed anywhere within 50 cm of a point 25 cm ahead of the robot: sometimes
    # ahead, sometimes beside or behind it, out of view (the demonstrator "hides" it).
    HIDE = {"penalty.behind": "0.25", "penalty.spread": "0.5"}

    def _with_counter(self, automaton: str, inner: str, limit: int, show_seeds: list[int],
                      hidden_seeds: list[int], sets: dict[str, str],
                      busy_check: bool = False, begin: str | None = None,
                      begin_show: str | None = None,
                      binds: dict[str, str] | None = None) -> None:
        """A WithCounter automaton: run `inner`; when it fails (a frame without the ball or
        the goal), count the miss, wait for a fresh frame and run it again; give up after
        `limit` misses. Shown on a seed where the inner automaton misses a few frames at
        first (the head looks up at the start), then tested where the target stays out of
        view, which shows where to give up (one correction), and tested again."""
        t = self.open(automaton, show_seeds[0], sets, busy_check=busy_check, binds=binds,
                      coarse={inner})

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return inner
            if state == inner:
                return "Done" if yes(f, "done") else "IncrementCounter" if yes(f, "failed") \
                    else state
            if state == "IncrementCounter":
                return "Failed" if f["counter"] >= limit else "WaitForCamera"
            if state == "WaitForCamera":
                return inner
            return state

        def ok(before: str, got: str, f: dict) -> bool:
            if before == "IncrementCounter":
                c = f["counter"]
                return (got == "Failed" and c >= limit - 3) or \
                    (got == "WaitForCamera" and c < limit + 3)
            return False

        def begin_episode(seed: int | None, event: str | None) -> None:
            if seed is not None:
                t.reset(seed)
            if event:
                if t.mode == "test":
                    t.train()
                t.until(event, 5)

        # Show it (at most a few retries: the demonstrator has made the point), then let it
        # go on by itself in the same episode.
        for i, seed in enumerate(show_seeds):
            begin_episode(seed if i else None, begin_show or begin)
            t.show(policy, 20, stop=lambda s, f: "done" in t.flags or "failed" in t.flags
                   or f.get("counter", 0) >= 3 and s == "WaitForCamera")
            if not ("done" in t.flags or "failed" in t.flags):
                t.watch(policy, 20, ok)
        for seed in hidden_seeds:
            begin_episode(seed, begin)
            t.watch(policy, 20, ok)
        self.finish(t)

    def train_ServoOnBallWithCounter(self) -> None:
        self._with_counter("ServoOnBallWithCounter", "ServoOnBall", 10, [15], [7, 13, 14],
                           self.HIDE)

    def train_SearchForBall(self) -> None:
        """Servo on the ball (with the counter); when that fails, turn left until the ball
        comes into view and servo again. Shown with the ball hidden beside the robot."""
        t = self.open("SearchForBall", 21, self.HIDE)

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "ServoOnBallWithCounter"
            if state == "ServoOnBallWithCounter":
                return "Done" if yes(f, "done") else "TurnLeft" if yes(f, "failed") else state
            if state == "TurnLeft":
                return "ServoOnBallWithCounter" if yes(f, "BallVisible") else state
            return state

        t.show(policy, 30, stop=lambda s, f: "done" in t.flags)
        for seed in [27, 15, 2]:
            t.reset(seed)
            t.watch(policy, 30)
        self.finish(t)

    def train_MoveToBall(self) -> None:
        """Walk to the ball; turn towards it when it is more than 10 deg off, back to walking
        when it is within 3 deg; done once it is less than 19 cm ahead; fail when a frame
        misses it. Each episode starts with the ball unseen (the head looks up): the
        demonstrator waits at Start until the head has found it."""
        t = self.open("MoveToBall", 3)
        near = 0.19

        def policy(state: str, f: dict) -> str:
            v, x, b = yes(f, "BallVisible"), f["BallX"], signed(f["BallBearing"])
            if not v:
                return "Start" if state == "Start" else "Failed"
            if state in ("Start", "WalkForward"):
                if x < near:
                    return "Done"
                return "TurnLeft" if b > 10 else "TurnRight" if b < -10 else "WalkForward"
            if state == "TurnLeft" and b < 3 or state == "TurnRight" and b > -3:
                return "Done" if x < near else "WalkForward"
            return state

        def ok(before: str, got: str, f: dict) -> bool:
            """Close enough: done 12-22 cm from the ball; walking on while it is within 15
            deg; turning on while it is more than 2 deg to that side, or stopping the turn
            within 8 deg; starting to turn once it is 6 deg off."""
            v, x, b = yes(f, "BallVisible"), f["BallX"], signed(f["BallBearing"])
            if not v:
                return got == "Failed" or before == "Start"
            if got == "Done":
                return 0.12 <= x <= 0.22
            if x < 0.16:
                return False
            if got == "WalkForward":
                return abs(b) <= (8 if before in ("TurnLeft", "TurnRight") else 15)
            if got in ("TurnLeft", "TurnRight"):
                side = b if got == "TurnLeft" else -b
                return side > (2 if got == before else 6)
            return False

        for i, seed in enumerate([3, 5, 7]):
            if i:
                t.reset(seed)
            t.show(policy, 15, stop=lambda s, f: "done" in t.flags)
        def test(seed: int) -> bool:
            t.train()                               # (it idles at Start meanwhile)
            t.until("BallVisible == true", 2)
            return t.watch(policy, 15, ok, end_on_finish=False,
                           stop=lambda s, f: "done" in t.flags)

        # tested from the moment the head has found the ball (as in ApproachBall)
        self.test_rounds(t, [20, 21, 1, 10, 9, 14, 25, 29], test)
        self.finish(t)

    def train_MoveToBallWithCounter(self) -> None:
        self._with_counter("MoveToBallWithCounter", "MoveToBall", 8, [15], [25, 13, 14],
                           self.HIDE)

    def train_ApproachBall(self) -> None:
        """Search for the ball, look, then move to it; search again if it is lost on the way.
        With the ball hidden behind the robot, the demonstrator once starts with
        MoveToBallWithCounter (and takes that sample back) to show what to do when it
        fails."""
        t = self.open("ApproachBall", 21, self.HIDE,
                      coarse={"SearchForBall", "MoveToBallWithCounter"})

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "SearchForBall"
            if state == "SearchForBall":
                return "WaitForCamera" if yes(f, "done") else state
            if state == "WaitForCamera":
                return "MoveToBallWithCounter"
            if state == "MoveToBallWithCounter":
                return "Done" if yes(f, "done") else "SearchForBall" if yes(f, "failed") \
                    else state
            return state

        t.show(policy, 30, stop=lambda s, f: "done" in t.flags)
        t.reset(13)
        t.go("MoveToBallWithCounter")
        t.undo()
        t.show(policy, 30, stop=lambda s, f: "done" in t.flags)
        for seed in [27, 15, 2]:
            t.reset(seed)
            t.watch(policy, 30)
        self.finish(t)

    # ---------------------------------------------------------------- facing the goal
    @staticmethod
    def position(t: Session, state: str, seconds: float) -> None:
        """Turn the robot into a new situation without teaching anything: switch to `state`,
        take the samples back (undo), let it run, switch back to Start and undo that too.
        (The teleop protocol cannot pick a robot up and put it down elsewhere.)"""
        if t.mode == "test":
            t.train()
        t.go(state)
        t.undo()
        t.run(seconds)
        t.go("Start")
        t.undo()

    def train_ServoOnGoal(self) -> None:
        """Pivot around the ball towards the goal while it is more than 8 deg off, until a
        goal reading is within 5 deg; fail when, at the start, the goal is not in view. The
        robot starts facing the goal: the demonstrator pivots it away first (taking those
        samples back) and waits for a fresh goal reading (the head glances up for it every
        few frames). Trained with a camera that misses the goal in 30% of the frames
        (camera.miss = 0.3), so that it also sees the goal missed while facing it."""
        t = self.open("ServoOnGoal", 4, {"camera.miss": "0.3"})
        late = {"on": False}

        def policy(state: str, f: dict) -> str:
            v, g = yes(f, "GoalVisible"), signed(f["GoalBearing"])
            if state == "Start":
                if not v:
                    return "Failed"
                return "PivotLeft" if g > 8 else "PivotRight" if g < -8 else "Done"
            window = 0 if late["on"] else 5
            if state == "PivotLeft":
                return "Done" if g < window else state
            if state == "PivotRight":
                return "Done" if g > -window else state
            return state

        def ok(before: str, got: str, f: dict) -> bool:
            v, g = yes(f, "GoalVisible"), signed(f["GoalBearing"])
            if before == "Start" and not v:
                return got == "Failed"
            if got == "Done":
                return abs(g) <= 9 and v
            if got in ("PivotLeft", "PivotRight") and got == before:
                return (g if got == "PivotLeft" else -g) > 0
            if got in ("PivotLeft", "PivotRight"):
                return (g if got == "PivotLeft" else -g) > 6
            return False

        done = lambda s, f: "done" in t.flags  # noqa: E731
        failed = lambda s, f: "failed" in t.flags  # noqa: E731
        # once failing on a missed goal has been shown, wait for a frame that shows it
        shown = {"fail": False}
        waiting = lambda s, f: s == "Start" and not yes(f, "GoalVisible") and (  # noqa
            shown["fail"] or "failed" in t.flags)
        # Facing the goal: it is missed in a frame (fail), then seen (done).
        t.until("GoalVisible == false", 5)
        t.show(policy, 5, stop=done, wait=waiting)
        shown["fail"] = True
        # Pivoted away to either side, twice: the second time the demonstrator lets it pivot
        # on until the goal reading has crossed the middle (so that it also stops after an
        # overshoot); then with the goal out of view.
        for seed, away, secs, overshoot in [(5, "PivotRight", 1.6, False),
                                            (6, "PivotLeft", 1.6, False),
                                            (12, "PivotRight", 1.1, True),
                                            (13, "PivotLeft", 1.1, True)]:
            t.reset(seed)
            self.position(t, away, secs)
            t.until("GoalVisible == true", 2)
            late["on"] = overshoot
            t.show(policy, 6, stop=done, wait=waiting)
        late["on"] = False
        t.reset(7)
        self.position(t, "PivotLeft", 4.5)          # the goal out of view: fail
        t.run(0.7)
        t.show(policy, 2, stop=failed)
        for seed, away, secs in [(8, "PivotLeft", 1.2), (9, "PivotRight", 2.2), (10, None, 0),
                                 (11, "PivotRight", 0.9), (14, "PivotLeft", 0.6),
                                 (15, None, 0), (16, None, 0), (17, None, 0),
                                 (18, "PivotRight", 0.3), (19, "PivotRight", 0.5)]:
            t.reset(seed)
            if away:
                self.position(t, away, secs)
            t.run(0.7)
            t.watch(policy, 6, ok)
        self.finish(t)

    def train_ServoOnGoalWithCounter(self) -> None:
        """ServoOnGoal, tolerating frames without the goal; trained with a flaky camera that
        misses the goal in half the frames (camera.miss = 0.5), so that the demonstrator
        sees it fail and retry."""
        self._with_counter("ServoOnGoalWithCounter", "ServoOnGoal", 10, [4], [5, 6, 7, 8],
                           {"camera.miss": "0.5"}, begin="GoalVisible == false")

    def train_ServoOnGoalWithPivot(self) -> None:
        """ServoOnGoalWithCounter; when it fails (the goal out of view), pivot towards where
        the goal was last seen until it is in view again, then servo on it. The robot is
        pivoted away from the goal first (those samples taken back)."""
        t = self.open("ServoOnGoalWithPivot", 4, busy_check=True)

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "ServoOnGoalWithCounter"
            if state == "ServoOnGoalWithCounter":
                if yes(f, "done"):
                    return "Done"
                if yes(f, "failed"):
                    return "PivotLeft" if signed(f["GoalBearing"]) > 0 else "PivotRight"
                return state
            if state in ("PivotLeft", "PivotRight"):
                return "ServoOnGoalWithCounter" if yes(f, "GoalVisible") else state
            return state

        done = lambda s, f: "done" in t.flags  # noqa: E731
        t.run(0.5)
        t.show(policy, 5, stop=done)
        for seed, away in [(5, "PivotLeft"), (6, "PivotRight")]:
            t.reset(seed)
            self.position(t, away, 4.0)
            t.run(0.7)
            t.show(policy, 20, stop=done)
        for seed, away in [(7, "PivotRight"), (8, None), (9, "PivotLeft")]:
            t.reset(seed)
            if away:
                self.position(t, away, 4.0)
            t.run(0.7)
            t.watch(policy, 20)
        self.finish(t)

    # The ball 20-40 cm ahead: near the feet in some seeds, a little too far in others.
    NEAR = {"penalty.behind": "0.3", "penalty.spread": "0.1"}

    def train_AlignToGoal(self) -> None:
        """Servo on the goal with the ball near the feet (less than 30 cm ahead); fail if the
        ball is not there. The ball is unseen at first (its last reading is far away)."""
        t = self.open("AlignToGoal", 2, self.NEAR, busy_check=True)
        seen = {"episodes": 0, "far": False}

        def policy(state: str, f: dict) -> str:
            x = f["BallX"]
            if state == "Start":
                return "Failed" if x > 0.3 else "ServoOnGoalWithPivot"
            if state == "ServoOnGoalWithPivot":
                return "Done" if yes(f, "done") else "Failed" if x > 0.3 else state
            return state

        # (the ball not seen yet: its reading says 4 m; shown failing once, then it waits)
        waiting = lambda s, f: s == "Start" and f["BallX"] >= 4.0 and (  # noqa: E731
            seen["episodes"] > 0 or "failed" in t.flags)
        far = lambda s, f: s == "Start" and "failed" in t.flags and f["BallX"] < 4.0  # noqa

        for i, seed in enumerate([2, 5, 16, 13]):
            if i:
                t.reset(seed)
            t.show(policy, 5, stop=lambda s, f: "done" in t.flags or far(s, f), wait=waiting)
            seen["episodes"] += 1
        for seed in [4, 7, 14, 3]:
            t.reset(seed)
            t.until("BallX < 4 m", 2)
            t.watch(policy, 10)
        self.finish(t)

    # ---------------------------------------------------------------- lining up the kick
    # The ball 23-37 cm ahead and up to 7 cm to a side (as after walking up to it: nearer
    # and further to the side, it would leave the camera's view).
    AIM = {"penalty.behind": "0.3", "penalty.spread": "0.07"}
    # The ball 15-55 cm ahead and up to 20 cm to a side: sometimes outside the box.
    BOX = {"penalty.behind": "0.35", "penalty.spread": "0.2"}
    # The ball 15-25 cm ahead: sometimes close enough to kick, sometimes not.
    KICK = {"penalty.behind": "0.2", "penalty.spread": "0.06"}

    def train_AimForKick(self) -> None:
        """Look (a fresh frame); step forward while the ball is more than 16.5 cm ahead,
        then sidestep while it is more than 6 cm to a side; look again after each step;
        done when it is in that box (a kick reaches 6-18 cm ahead, within 4.5 cm of a foot);
        fail when a look does not show the ball. The ball starts unseen: the first look
        fails; later the demonstrator waits for the head to find it."""
        t = self.open("AimForKick", 5, self.AIM)

        def policy(state: str, f: dict) -> str:
            v, x, y = yes(f, "BallVisible"), f["BallX"], f["BallY"]
            if state == "Start":
                return "WaitForCamera"
            if state == "WaitForCamera":
                if not v:
                    return "Failed"
                if x > 0.165:
                    return "StepForward"
                return "SidestepLeft" if y > 0.06 else "SidestepRight" if y < -0.06 else "Done"
            if state in ("StepForward", "SidestepLeft", "SidestepRight"):
                return "WaitForCamera"
            return state

        def ok(before: str, got: str, f: dict) -> bool:
            v, x, y = yes(f, "BallVisible"), f["BallX"], f["BallY"]
            if before != "WaitForCamera" or not v:
                return False
            if got == "Done":
                return x <= 0.17 and abs(y) <= 0.065
            if got == "StepForward":
                return x > 0.155
            if got in ("SidestepLeft", "SidestepRight"):
                return x <= 0.17 and (y if got == "SidestepLeft" else -y) > 0.05
            return False

        finished = lambda s, f: "done" in t.flags or "failed" in t.flags  # noqa: E731
        t.show(policy, 1, stop=finished)           # the first look: no ball (fail)
        t.until("BallVisible == true", 2)
        t.flags.clear()
        t.show(policy, 15, stop=finished)
        for seed in [3, 21, 20, 13, 24, 11]:
            t.reset(seed)
            t.until("BallVisible == true", 2)
            t.watch(policy, 15, ok)
        self.finish(t)

    def train_AimForKickWithCounter(self) -> None:
        """AimForKick, tolerating a few looks without the ball (a missed frame), giving up
        after four: shown once the head has found the ball; tested also from the start of
        an episode, when the ball is not in view for the first few frames."""
        self._with_counter("AimForKickWithCounter", "AimForKick", 4, [15], [13, 14, 34],
                           self.HIDE, begin_show="BallVisible == true")

    def train_AlignForKickWithBallAhead(self) -> None:
        """AimForKickWithCounter while the ball is in a box 40 cm ahead and 15 cm to either
        side of the feet; fail when it is outside (or AimForKickWithCounter fails)."""
        t = self.open("AlignForKickWithBallAhead", 5, self.BOX, busy_check=True)
        seen = {"episodes": 0}

        def policy(state: str, f: dict) -> str:
            x, y = f["BallX"], f["BallY"]
            out = x > 0.4 or abs(y) > 0.15
            if state == "Start":
                return "Failed" if out else "AimForKickWithCounter"
            if state == "AimForKickWithCounter":
                if yes(f, "done"):
                    return "Done"
                return "Failed" if yes(f, "failed") or out else state
            return state

        # (the ball not seen yet: its reading says 4 m; shown failing once, then it waits)
        waiting = lambda s, f: s == "Start" and f["BallX"] >= 4.0 and (  # noqa: E731
            seen["episodes"] > 0 or "failed" in t.flags)
        out = lambda s, f: s == "Start" and "failed" in t.flags and f["BallX"] < 4.0  # noqa

        for i, seed in enumerate([11, 16, 22]):
            if i:
                t.reset(seed)
            t.show(policy, 15, stop=lambda s, f: "done" in t.flags or out(s, f), wait=waiting)
            seen["episodes"] += 1
        for seed in [17, 7, 2, 23, 20]:      # (in 2 the ball leaves the view when it is near)
            t.reset(seed)
            t.until("BallVisible == true", 2)
            t.watch(policy, 15)
        self.finish(t)

    def train_AlignForKick(self) -> None:
        """AlignForKickWithBallAhead: done when it is done, failed when it fails."""
        t = self.open("AlignForKick", 11, self.BOX, coarse={"AlignForKickWithBallAhead"})

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "AlignForKickWithBallAhead"
            if yes(f, "done"):
                return "Done"
            return "Failed" if yes(f, "failed") else state

        t.until("BallVisible == true", 2)
        t.show(policy, 15, stop=lambda s, f: "done" in t.flags)
        t.reset(16)
        t.until("BallVisible == true", 2)
        t.show(policy, 15, stop=lambda s, f: "failed" in t.flags)
        for seed in [17, 22]:
            t.reset(seed)
            t.until("BallVisible == true", 2)
            t.watch(policy, 15)
        self.finish(t)

    # ---------------------------------------------------------------- kicking
    @staticmethod
    def still_there(f: dict) -> bool:
        """The ball is still at the feet after a kick: seen less than 30 cm ahead, or unseen
        with its last reading right under the feet (a kicked ball is seen rolling away)."""
        v, x = yes(f, "BallVisible"), f["BallX"]
        return x < 0.3 if v else x < 0.2

    def train_TryToKick(self) -> None:
        """Kick with the foot on the ball's side and look; if the ball is still there, kick
        with the other foot and look again; if it is still there after that, fail."""
        t = self.open("TryToKick", 2, self.KICK)
        other = {"AfterLeft": "OtherRight", "AfterRight": "OtherLeft"}

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "KickLeft" if f["BallY"] >= 0 else "KickRight"
            if state in ("KickLeft", "KickRight"):
                return "After" + state[4:]
            if state in ("OtherLeft", "OtherRight"):
                return "AfterOther"
            if state in other:
                return other[state] if self.still_there(f) else "Done"
            if state == "AfterOther":
                return "Failed" if self.still_there(f) else "Done"
            return state

        finished = lambda s, f: "done" in t.flags or "failed" in t.flags  # noqa: E731
        for i, seed in enumerate([2, 13, 7]):
            if i:
                t.reset(seed)
            t.until("BallVisible == true", 2)
            t.show(policy, 8, stop=finished)
        for seed in [21, 4, 16, 14]:
            t.reset(seed)
            t.until("BallVisible == true", 2)
            t.watch(policy, 8)
        self.finish(t)

    def train_KickBall(self) -> None:
        """TryToKick; if the ball is still there (TryToKick failed) and more than 15 cm
        ahead, step forward and try again; if it is nearer, fail (Main aims again)."""
        t = self.open("KickBall", 7, self.KICK, busy_check=True)

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "TryToKick"
            if state == "TryToKick":
                if yes(f, "done"):
                    return "Done"
                if yes(f, "failed"):
                    return "StepForward" if f["BallX"] > 0.15 else "Failed"
                return state
            if state == "StepForward":
                return "TryToKick"
            return state

        t.until("BallVisible == true", 2)
        t.show(policy, 15, stop=lambda s, f: "done" in t.flags)
        for seed in [2, 9, 16]:
            t.reset(seed)
            t.until("BallVisible == true", 2)
            t.watch(policy, 15)
        self.finish(t)

    def train_Main(self) -> None:
        """Child soccer: ApproachBall, AlignToGoal, AlignForKick, KickBall, and again, each
        phase once the one before is done; back to ApproachBall when AlignToGoal or
        AlignForKick fails (the ball got away), back to AlignForKick when KickBall fails."""
        t = self.open("Main", 1, coarse={"ApproachBall", "AlignToGoal", "AlignForKick",
                                          "KickBall"})

        def policy(state: str, f: dict) -> str:
            done, failed = yes(f, "done"), yes(f, "failed")
            if state == "Start":
                return "ApproachBall"
            if state == "ApproachBall":
                return "AlignToGoal" if done else state
            if state == "AlignToGoal":
                return "LookToAim" if done else "ApproachBall" if failed else state
            if state == "LookToAim":
                return "AlignForKick"
            if state == "AlignForKick":
                return "KickBall" if done else "ApproachBall" if failed else state
            if state == "KickBall":
                return "ApproachBall" if done else "LookToAim" if failed else state
            return state

        kicked = lambda s, f: s == "ApproachBall" and t.truth()["flags"]["kicked"]  # noqa
        t.show(policy, 40, stop=kicked)
        # What to do when aligning fails (the ball is not at the feet): the demonstrator
        # starts an episode in AlignToGoal and in AlignForKick before the robot has seen the
        # ball (and takes that first switch back), and shows the way back to ApproachBall.
        for seed, phase in [(6, "AlignToGoal"), (8, "AlignForKick")]:
            t.reset(seed)
            t.go(phase)
            t.undo()
            t.show(policy, 2, stop=lambda s, f: s == "ApproachBall")
        for seed in [2, 3, 5, 9]:
            t.reset(seed)
            t.watch(policy, 40, stop=kicked)
        self.finish(t)

    # ================================================================== the parameterized attacker
    def param_ServoOn(self) -> None:
        """ServoOn(X, Me): AlignToTarget(X) until the ball is at the feet (X = Ball: 17 cm, it
        stops 14 cm away) or, for a target that can be Ready (the Goal), until the robot
        itself is Ready (aligned); fail when the ball is lost (never seen, or unseen for
        3 s). One session per binding: X = Ball, then X = Goal, revising the first."""
        for x, show, tests in [("Ball", [3, 5], [1, 9, 21]), ("Goal", [3, 5], [1, 9, 21, 22])]:
            t = self.open("ServoOn", show[0], binds={"X": x, "Me": "attacker"},
                          log_name=f"ServoOn-{x}", revise=x == "Goal")
            shown = {"fail": x == "Goal"}

            def policy(state: str, f: dict) -> str:
                lost = yes(f, "BallLost")
                if state == "Start":
                    return "Failed" if lost else "Align"
                if state == "Align":
                    if lost:
                        return "Failed"
                    if yes(f, "Ready(X)"):
                        return "Done" if yes(f, "Ready(Me)") else state
                    return "Done" if f["Distance"] < 0.17 else state
                return state

            # (shown failing once while the ball is not seen yet, then it waits)
            waiting = lambda s, f, t=t, shown=shown: s == "Start" and yes(  # noqa: E731
                f, "BallLost") and (shown["fail"] or "failed" in t.flags)

            def ok(before: str, got: str, f: dict) -> bool:
                if before == "Align" and got == "Done" and not yes(f, "Ready(X)"):
                    return f["Distance"] < 0.2
                return False

            for i, seed in enumerate(show):
                if i:
                    t.reset(seed)
                t.show(policy, 15, stop=lambda s, f, t=t: "done" in t.flags, wait=waiting)
                shown["fail"] = True
            for seed in tests:
                t.reset(seed)
                t.until("BallLost == false", 2)
                t.watch(policy, 15, ok)
            self.finish(t)

    def param_WithCounter(self) -> None:
        """WithCounter(X, Me), trained once with X = Ball: its own transitions do not depend
        on X. The ball starts unseen (ServoOn fails until the head has found it); hidden
        behind the robot it stays unseen: give up after ten tries."""
        self._with_counter("WithCounter", "Servo", 10, [15], [25, 13, 14], self.HIDE,
                           binds={"X": "Ball", "Me": "attacker"})

    def param_Main(self) -> None:
        """Approach (WithCounter over the Ball), align (WithCounter over the Goal) once it
        is done, kick, look, and again; approach again when aligning fails, and after a
        failed approach look and try again."""
        t = self.open("Main", 1, coarse={"Approach", "AlignToGoal"})
        after = {"KickBall": "Look", "Look": "Approach"}

        def policy(state: str, f: dict) -> str:
            done, failed = yes(f, "done"), yes(f, "failed")
            if state == "Start":
                return "Approach"
            if state in after:
                return after[state]
            if state == "Approach":
                return "AlignToGoal" if done else "Look" if failed else state
            if state == "AlignToGoal":
                return "KickBall" if done else "Approach" if failed else state
            return state

        kicked = lambda s, f: s == "Approach" and t.truth()["flags"]["kicked"]  # noqa: E731
        t.show(policy, 40, stop=kicked)
        for seed in [2, 3, 5, 9]:
            t.reset(seed)
            t.watch(policy, 40, stop=kicked)
        self.finish(t)

    # ================================================================== the set plays
    class Dummy:
        """The other robot, driven by the demonstrator from what it sees on the field
        (`truth`): `plan` is a list of (behavior, condition to move on) it walks through."""

        def __init__(self, t: Session, name: str, plan: list[tuple[str, Callable]]) -> None:
            self.t, self.name, self.plan, self.step = t, name, plan, -1
            self.looked = -10

        def start(self) -> None:
            self.step = -1
            self.looked = -10
            self.advance()

        def advance(self) -> None:
            self.step += 1
            if self.step < len(self.plan):
                self.t.dummy(self.name, self.plan[self.step][0])

        def __call__(self) -> None:
            """Called before every look; looks at the field every quarter of a second."""
            if self.t.ticks - self.looked < 5 and self.t.ticks >= self.looked:
                return
            self.looked = self.t.ticks
            if 0 <= self.step < len(self.plan) - 1:
                if self.plan[self.step][1](self.t.truth()):
                    self.advance()

    @staticmethod
    def at_ball(robot: dict) -> bool:
        """The ball is at this robot's feet (in front of the left foot)."""
        x, y = robot["ball_rel"]
        return 0.08 <= x <= 0.22 and abs(y - 0.037) <= 0.05

    def dummy_passer(self, t: Session, who: str, to: str, then: str) -> "Demonstrator.Dummy":
        """`who` aligns to `to` with the ball and kicks once both are Ready, then `then`."""
        r = lambda tr, n: tr["robots"][n]  # noqa: E731
        return self.Dummy(t, who, [
            (f"AlignTo{to}", lambda tr: r(tr, who)["ready"] and r(tr, to)["ready"]),
            ("KickBall", lambda tr: r(tr, who)["kicking"]),
            (then, lambda tr: False)])

    def dummy_receiver(self, t: Session, who: str, back_to: str) -> "Demonstrator.Dummy":
        """`who` goes to its spot; once the other has kicked it stops, and when the Kick
        signal is over it fetches the ball (GotoBall), aligns to `back_to` and kicks once
        both are Ready, then stops."""
        r = lambda tr, n: tr["robots"][n]  # noqa: E731
        return self.Dummy(t, who, [
            ("GotoPassSpot", lambda tr: r(tr, back_to)["kicking"]),
            ("Stop", lambda tr: not r(tr, back_to)["kicking"]),
            ("GotoBall", lambda tr: self.at_ball(r(tr, who))),
            (f"AlignTo{back_to}", lambda tr: r(tr, who)["ready"] and r(tr, back_to)["ready"]),
            ("KickBall", lambda tr: r(tr, who)["kicking"]),
            ("Stop", lambda tr: False)])

    def setplay_Pass(self) -> None:
        """Pass(R, M) on robot A passing to B (B a dummy going to the pass spot): align to
        R with the ball, kick once both M and R are Ready. Tested with B in place long
        before A is aligned (A must not kick before it is), with B setting off late (A must
        wait for it), and as it comes."""
        t = self.open("Pass", 1, agent="A", binds={"R": "B", "M": "A"})

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "Align"
            if state == "Align":
                return "KickBall" if yes(f, "Ready(R)") and yes(f, "Ready(M)") else state
            if state == "KickBall":
                return "Done"
            return state

        done = lambda s, f: "done" in t.flags  # noqa: E731
        t.dummy("B", "GotoPassSpot")
        t.show(policy, 40, stop=done)
        # Tests: B at its spot long before A is aligned (A waits at Start for 12 s first),
        # B setting off 15 s late (A must wait for it), and as it comes.
        told = [False]

        def not_yet(b) -> None:
            """B moves; the first time A stands aligned while B is not ready, the
            demonstrator says "wait" (a correction to stay in Align) before A kicks: once
            the kick has started A is no longer Ready, so a correction after it could not
            show what A should have waited for."""
            b()
            if t.mode == "test" and t.state == "Align" and not told[0]:
                f = t.features()
                if yes(f, "Ready(M)") and not yes(f, "Ready(R)"):
                    told[0] = True
                    t.go("Align")

        for seed, a_late, b_late in [(2, 12, 0), (3, 0, 15), (4, 0, 0), (5, 12, 0)]:
            t.reset(seed)
            b = self.Dummy(t, "B", [("Stop", lambda tr, late=b_late: tr["time"] >= late),
                                    ("GotoPassSpot", lambda tr: False)])
            b.start()
            if a_late:
                t.train()
                t.run(a_late)
            t.watch(policy, 50, react=lambda b=b: not_yet(b))
        self.finish(t)

    def setplay_Receive(self) -> None:
        """Receive(P, L) on robot B at the pass spot (A a dummy that aligns and passes):
        stand at L facing P; once P has kicked, stop until its Kick signal is over (the ball
        has stopped); then turn while the ball is lost, walk to it, done at the ball (less
        than 20 cm away: GotoBall stops with it 14 cm ahead)."""
        t = self.open("Receive", 1, agent="B", binds={"P": "A", "L": "PassSpot"},
                      coarse={"Position", "Stop"})

        def policy(state: str, f: dict) -> str:
            kicked, lost = yes(f, "Kicked(P)"), yes(f, "BallLost")
            if state == "Start":
                return "Position"
            if state == "Position":
                return "Stop" if kicked else state
            near = f["Distance"] < 0.2
            if state == "Stop":
                return state if kicked else "TurnLeft" if lost else "Done" if near else "GotoBall"
            if state == "TurnLeft":
                return state if lost else "Done" if near else "GotoBall"
            if state == "GotoBall":
                return "TurnLeft" if lost else "Done" if near else state
            return state

        done = lambda s, f: "done" in t.flags  # noqa: E731
        a = self.dummy_passer(t, "A", "B", "Stop")
        for i, seed in enumerate([1, 4]):          # A's pass reaches B; misses it (4)
            if i:
                t.reset(seed)
            a.start()
            t.show(policy, 60, stop=done, react=a)
        for seed in [8, 18, 2]:                    # (it misses B in 8 and 18 too)
            t.reset(seed)
            a.start()
            t.watch(policy, 60, react=a)
        self.finish(t)

    def setplay_SetPlayB(self) -> None:
        """SetPlayB on B (A a dummy that passes, then walks to the shot spot): receive A's
        pass, pass back to A, done."""
        t = self.open("SetPlayB", 1, agent="B", coarse={"ReceiveFromA", "PassToA"})

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "ReceiveFromA"
            if state == "ReceiveFromA":
                return "PassToA" if yes(f, "done") else state
            if state == "PassToA":
                return "Done" if yes(f, "done") else state
            return state

        done = lambda s, f: "done" in t.flags  # noqa: E731
        a = self.dummy_passer(t, "A", "B", "GotoShotSpot")
        a.start()
        t.show(policy, 120, stop=done, react=a)
        for seed in [4]:
            t.reset(seed)
            a.start()
            t.watch(policy, 120, react=a)
        self.finish(t)

    def setplay_SetPlayA(self) -> None:
        """SetPlayA on A (B a dummy that goes to the pass spot, receives, passes back):
        pass to B, receive B's pass at the shot spot, shoot, done."""
        t = self.open("SetPlayA", 1, agent="A",
                      coarse={"PassToB", "ReceiveFromB", "Shoot"})

        def policy(state: str, f: dict) -> str:
            if state == "Start":
                return "PassToB"
            if state in ("PassToB", "ReceiveFromB", "Shoot") and yes(f, "done"):
                return {"PassToB": "ReceiveFromB", "ReceiveFromB": "Shoot",
                        "Shoot": "Done"}[state]
            return state

        done = lambda s, f: "done" in t.flags  # noqa: E731
        b = self.dummy_receiver(t, "B", "A")
        b.start()
        t.show(policy, 150, stop=done, react=b)
        for seed in [5]:
            t.reset(seed)
            b.start()
            t.watch(policy, 150, react=b)
        self.finish(t)


ATTACKER_STEPS = ["ServoOnBall", "ServoOnBallWithCounter", "SearchForBall", "MoveToBall",
                  "MoveToBallWithCounter", "ApproachBall", "ServoOnGoal",
                  "ServoOnGoalWithCounter", "ServoOnGoalWithPivot", "AlignToGoal",
                  "AimForKick", "AimForKickWithCounter", "AlignForKickWithBallAhead",
                  "AlignForKick", "TryToKick", "KickBall", "Main"]


PARAM_STEPS = ["ServoOn", "WithCounter", "Main"]
SETPLAY_STEPS = ["Pass", "Receive", "SetPlayB", "SetPlayA"]


# ====================================================================== command line


def print_table(what: str, trained: list[Trained], out=sys.stdout) -> None:
    print(f"{what}: samples per automaton (user-provided / total; paper Table 3: provided / "
          f"total)", file=out)
    print(f"  {'automaton':<26} {'provided':>8} {'total':>6} {'corr.':>5}  paper", file=out)
    for r in trained:
        p = PAPER_TABLE3.get(r.automaton) if what == "attacker" else None
        ptxt = f"{p[1]} / {p[0]}" if p else "-"
        print(f"  {r.automaton:<26} {r.provided:>8} {r.total:>6} {r.corrections:>5}  {ptxt}",
              file=out)
    ptot = f"{PAPER_TOTAL[1]} / {PAPER_TOTAL[0]}" if what == "attacker" else "-"
    print(f"  {'total':<26} {sum(r.provided for r in trained):>8} "
          f"{sum(r.total for r in trained):>6} {sum(r.corrections for r in trained):>5}  "
          f"{ptot}", file=out)


def run_team(spec: str, library: Path, n: int, seed: int = 101,
             sets: dict[str, str] | None = None) -> list[dict]:
    """`hitab run SPEC --library LIB -n N --seed S --json`: the episodes' metrics."""
    cmd = [sys.executable, "-m", "hitab_cli", "run", spec, "-n", str(n), "--seed", str(seed),
           "--json", "--library", str(library)]
    for k, v in (sets or {}).items():
        cmd += ["--set", f"{k}={v}"]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=str(ROOT), timeout=600)
    if out.returncode:
        raise DemoError(f"hitab run {spec}: {out.stderr.strip()[-2000:]}")
    return [e["metrics"] for e in json.loads(out.stdout)["episodes"]]


def penalty_line(name: str, runs: list[dict]) -> tuple[str, list[float]]:
    """Kicks within 60 s, mean time to kick with its 95% interval (t), goals."""
    from scipy import stats

    times = [m["time_to_kick"] for m in runs if m["kicked"] and m["time_to_kick"] <= 60.0]
    goals = sum(bool(m["goal"]) for m in runs)
    text = f"  {name:<28} kicked {len(times)}/{len(runs)}"
    if len(times) > 1:
        mean = sum(times) / len(times)
        sd = math.sqrt(sum((t - mean) ** 2 for t in times) / (len(times) - 1))
        half = float(stats.t.ppf(0.975, len(times) - 1)) * sd / math.sqrt(len(times))
        text += f", time to kick {mean:.2f} +/- {half:.2f} s (95% CI)"
    return text + f", goals {goals}/{len(runs)}", times


def evaluate(what: str, library: Path) -> None:
    """The experiments on unseen seeds (101, ...): 30 penalties against the hand-coded
    attacker (Welch's t-test), also with three times the dropped frames; 20 set plays."""
    from scipy import stats

    if what == "setplay":
        runs = run_team(SPECS[what], library, 20)
        ok = sum(m["passes"] >= 2 and m["shot"] for m in runs)
        print(f"  set plays (seeds 101-120): both passes and a shot in {ok}/20, goals "
              f"{sum(bool(m['goal']) for m in runs)}/20")
        return
    hand = "specs/penalty_handcoded.hitab"
    for sets, label in [({}, ""), ({"camera.drop": "0.3"}, ", camera.drop = 0.3")]:
        print(f"  penalties (seeds 101-130{label}):")
        line, trained = penalty_line(what, run_team(SPECS[what], library, 30, sets=sets))
        print(line)
        line, base = penalty_line("hand-coded", run_team(hand, library, 30, sets=sets))
        print(line)
        if len(trained) > 1 and len(base) > 1:
            res = stats.ttest_ind(trained, base, equal_var=False)
            print(f"  Welch's t-test, {what} vs hand-coded: t = {res.statistic:.2f}, "
                  f"p = {res.pvalue:.3g}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--what", choices=["attacker", "attacker_param", "setplay", "all"],
                    default="all")
    ap.add_argument("--out", type=Path, default=HERE,
                    help="output folder: OUT/logs/WHAT/*.jsonl and OUT/library/WHAT/")
    ap.add_argument("--evaluate", action="store_true",
                    help="then run the penalties / set plays on unseen seeds")
    ap.add_argument("--only", nargs="*", help="(development) retrain only these automata")
    ap.add_argument("-v", "--verbose", action="store_true", help="progress on stderr")
    args = ap.parse_args(argv)
    whats = ["attacker", "attacker_param", "setplay"] if args.what == "all" else [args.what]
    out = args.out.resolve()
    for what in whats:
        started = time.monotonic()
        demo = Demonstrator(what, out, args.verbose)
        try:
            trained = demo.train_all(args.only)
            print_table(what, trained)
            print(f"  ({time.monotonic() - started:.1f} s; logs in {demo.logs}, library in "
                  f"{demo.library})")
            if args.evaluate:
                evaluate(what, demo.library)
        except TrainClientError as exc:
            if demo.session is not None:
                demo.session.kill()
            print(f"demonstrate: {what}: {exc}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
