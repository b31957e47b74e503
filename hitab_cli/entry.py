"""The `hitab` console entry point. A plain `hitab check` call runs at once, without typer
(start-up matters there: editors and CI run it on every change); every other call goes to
the typer app in `cli.py`. Library errors become one clear line, never a traceback
(`console.guarded`)."""

from __future__ import annotations

import os
import sys

from hitab_cli.console import guarded


def main() -> None:
    """Run `hitab` with the process's arguments."""
    from hitab_cli.cli_check import check_arguments

    fast = check_arguments(sys.argv[1:])
    if fast is not None:
        guarded(lambda: _run_check(fast))
        return
    from hitab_cli.cli import app

    guarded(app)


def _run_check(args) -> None:
    """`run_check` as typer's standalone mode would run the command: its status is the exit
    status, an interrupt exits 130, a closed pipe 1."""
    from hitab_cli.cli_check import run_check

    try:
        status = run_check(*args)
    except KeyboardInterrupt:
        sys.exit(130)
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(1)
    sys.exit(status)
