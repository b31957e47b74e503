"""Simulated worlds (pymunk) behind the interface in `base.py`; catalogs in `catalog.py`."""

from __future__ import annotations

from typing import Any

from hitab_cli.worlds.base import AgentSlot, World
from hitab_cli.worlds.catalog import catalog, resolve_params, world_module


def make_world(name: str, agents: list[AgentSlot], *layers: dict[str, Any]) -> World:
    """Build world `name` for `agents`, parameters = defaults overlaid by `layers` (checked)."""
    module = world_module(name)  # first: a catalog file's world is refused as such
    params = resolve_params(catalog(name), *layers)
    return module.make(params, agents)


__all__ = ["AgentSlot", "World", "catalog", "make_world", "resolve_params"]
