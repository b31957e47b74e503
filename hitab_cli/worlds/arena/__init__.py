"""The arena: a world declared in the spec (`world arena { ... }`), robots built from parts.

Importing this package imports only plain data; the pymunk simulation loads in `make`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from hitab_cli.worlds.arena.layout import Arena, catalog_of
from hitab_cli.worlds.base import AgentSlot, World
from hitab_cli.worlds.catalog import WorldCatalog, declare_world

#: The module with the pymunk simulation (`ArenaWorld`), imported when an arena is made.
SIMULATION = "hitab_cli.worlds.arena.sim"


@dataclass(frozen=True)
class DeclaredArena:
    """A declared arena standing where a world module would: its catalog and `make`."""

    arena: Arena
    CATALOG: WorldCatalog

    def make(self, params: dict[str, Any], agents: list[AgentSlot]) -> World:
        """Build the arena world for `agents` with resolved `params` (call `reset` next)."""
        # loaded by name, as every world's simulation is (worlds.catalog.world_module): the
        # spec checker declares arenas without pulling pymunk in
        sim = importlib.import_module(SIMULATION)
        return sim.ArenaWorld(params, agents, self.arena, self.CATALOG)


def declare(arena: Arena) -> str:
    """Register `arena` as a world; returns its name (`arena@DIGEST`, one per declaration)."""
    name = f"arena@{arena.digest()}"
    declare_world(name, DeclaredArena(arena, catalog_of(arena)))
    return name


__all__ = ["Arena", "DeclaredArena", "declare"]
