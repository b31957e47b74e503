"""The bounds of a training session, in one place: what one teleop line, one advance and one
log record may be. Each is documented in README.md ("Limits")."""

from __future__ import annotations

MAX_LINE = 4096
"""Characters in one teleop command line (longer lines are refused before they are read)."""

MAX_ADVANCE_SECONDS = 3600.0
"""Simulated seconds one `tick N`, `run S` or `until ... max S` may advance."""

UNTIL_DEFAULT_SECONDS = 60.0
"""How long `until EVENT` waits without a `max`."""

MAX_TICK = 10_000_000
"""The largest tick a log record may carry (about 11 days of simulated time at 10 Hz), so
re-simulating a log never runs past it."""

MAX_RECORD_BYTES = 16 * 1024 * 1024
"""Bytes in one log line."""

MAX_LOG_BYTES = 1024 * 1024 * 1024
"""Bytes in one log file."""
