#!/usr/bin/env python3
"""A scripted demonstrator for the arena's foraging task (demos/arena/forage.hitab): it trains
Forage through `hitab train --json`, as a person at the keyboard would, on a world declared in
the spec (no Python world).

One trip is demonstrated (Seek until AtPuck, Grab, GoHome until AtHome, Drop, Seek again), the
automaton is tested in a fresh episode until a puck is delivered, and saved.

    python demos/arena/demonstrate.py [--out DIR] [--seed N]

OUT defaults to this folder: the log in OUT/logs/, the library in OUT/library/. The same
command line writes the same log, byte for byte; evaluate with
`hitab run demos/arena/forage.hitab -l OUT/library -n 20 --seed 1000`.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from hitab_cli.session.jsonclient import TrainClient, TrainClientError

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SPEC = "demos/arena/forage.hitab"


class DemoError(Exception):
    """The demonstration did not go as a person would accept."""


def _until(t: TrainClient, event: str, seconds: float) -> None:
    if not t.until(event, seconds):
        raise DemoError(f"{t.automaton}: {event} never came within {seconds:g} s")


def demonstrate(t: TrainClient, next_seed: int) -> None:
    """One trip, then a test in a fresh episode until the first delivery."""
    t.go("Seek")
    _until(t, "AtPuck == true", 30.0)
    t.go("Grab")
    t.tick()
    t.go("GoHome")
    _until(t, "AtHome == true", 30.0)
    t.go("Drop")
    t.tick()
    t.go("Seek")
    _until(t, "AtPuck == true", 30.0)
    t.test()
    t.reset(next_seed)
    t.run(40.0)
    delivered = sum(1 for o in t.truth()["objects"] if o["held_by"] is None
                    and -1.9 <= o["x"] <= -1.1 and abs(o["y"]) <= 0.6)
    if delivered < 1:
        raise DemoError(f"{t.automaton}: testing, nothing was delivered in 40 s")
    t.save()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Train the arena's foraging automaton by scripted "
                                             "demonstration through `hitab train --json`.")
    ap.add_argument("--out", type=Path, default=HERE,
                    help="writes OUT/logs/Forage.jsonl and OUT/library/ (default: this folder)")
    ap.add_argument("--seed", type=int, default=1, help="world seed (the test uses seed + 1)")
    args = ap.parse_args(argv)
    out = args.out.resolve()
    library, logs = out / "library", out / "logs"
    if library.exists():
        shutil.rmtree(library)
    library.mkdir(parents=True)
    logs.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    t = TrainClient(SPEC, "Forage", "forager", library, logs / "Forage.jsonl", args.seed,
                    cwd=ROOT)
    try:
        demonstrate(t, args.seed + 1)
        samples = t.close()["samples"]
    except (TrainClientError, DemoError) as exc:
        t.kill()
        print(f"demonstrate.py: {exc}", file=sys.stderr)
        return 1
    print(f"Forage: {sum(c['provided'] for c in samples.values())} samples provided, "
          f"{sum(c['total'] for c in samples.values())} in all "
          f"({time.monotonic() - started:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
