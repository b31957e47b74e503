"""The code passes the linter: ruff's pyflakes rules (unused imports and variables, undefined
names, f-strings without placeholders), configured in pyproject.toml."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "hitab_cli",
                        "tests", "benchmarks", "demos"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "All checks passed" in r.stdout
