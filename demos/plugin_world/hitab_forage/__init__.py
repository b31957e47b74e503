"""An example hitab plugin world: foraging. Importing this package imports only the catalog
(pure data), so `hitab check` stays fast; the simulation loads in `make`."""

from __future__ import annotations

from typing import Any

from hitab_forage.catalog import CATALOG


def make(params: dict[str, Any], agents):
    """Build the foraging world for `agents` with resolved `params` (hitab calls `reset` next)."""
    from hitab_forage.sim import ForageWorld

    return ForageWorld(params, agents)


__all__ = ["CATALOG", "make"]
