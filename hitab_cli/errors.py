"""Exceptions raised by the hitab library; only the CLI turns them into messages and exit codes."""

from __future__ import annotations


class HitabError(Exception):
    """Base of every error the library raises on bad input or state."""


class SpecError(HitabError):
    """A spec could not be read or is invalid; carries its diagnostics."""

    def __init__(self, message: str, diagnostics: list | None = None) -> None:
        super().__init__(message)
        self.diagnostics = list(diagnostics or [])


class WorldError(HitabError):
    """A world was asked for something it does not have (unknown parameter, agent, behavior)."""


class DependencyError(HitabError):
    """An optional dependency is missing; the message says exactly how to install it."""


class LearnError(HitabError):
    """Learning or the behavior library failed (no samples, unknown classifier, bad file)."""


class LogError(HitabError):
    """A demonstration log is unreadable or does not fit the spec."""


class SessionError(HitabError):
    """A teleoperation command was refused; the session state is unchanged."""


class ClusterError(HitabError):
    """Episodes could not run on worker processes or a Dask cluster (unreachable, worker died)."""
