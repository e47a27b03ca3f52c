"""Registries of planners and target behaviours.

A planner module registers a factory with :func:`register_planner`; a target behaviour
with :func:`register_target`. Each entry names a frozen options dataclass, so that a
formulation's ``[planners.<name>]`` and ``[target.options]`` tables are validated when the
file loads, not half-way through a run.

Factories receive a :class:`mpctrack.sim.loop.Context` and the validated options.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import metadata
from typing import Any


@dataclass(frozen=True)
class Entry:
    """One registered planner or target behaviour."""

    name: str
    factory: Callable[..., Any]
    options: type
    doc: str
    requires_roads: bool = False
    multi_uav: bool = False  # the planner coordinates several UAVs itself


_PLANNERS: dict[str, Entry] = {}
_TARGETS: dict[str, Entry] = {}


def _register(table: dict[str, Entry], name: str, options: type, doc: str | None,
              **flags: bool) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    def deco(factory: Callable[..., Any]) -> Callable[..., Any]:
        if name in table and table[name].factory is not factory:
            raise ValueError(f"{name!r} registered twice")
        text = doc if doc is not None else (factory.__doc__ or "").strip().split("\n")[0]
        table[name] = Entry(name, factory, options, text, **flags)
        return factory

    return deco


def register_planner(name: str, options: type, doc: str | None = None,
                     multi_uav: bool = False) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorator: register ``factory(ctx, options) -> Planner`` under ``name``."""
    return _register(_PLANNERS, name, options, doc, multi_uav=multi_uav)


Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]


def register_target(name: str, options: type, doc: str | None = None,
                    requires_roads: bool = False) -> Decorator:
    """Decorator: register ``factory(ctx, options) -> TargetBehaviour`` under ``name``."""
    return _register(_TARGETS, name, options, doc, requires_roads=requires_roads)


PLANNER_GROUP = "mpctrack.planners"
TARGET_GROUP = "mpctrack.targets"
TABLE_GROUP = "mpctrack.tables"
_LOADED: set[str] = set()  # entry points already imported ("group:name=value")


def load_entry_points(group: str) -> None:
    """Import every module the installed distributions declare in ``group`` (once)."""
    for ep in metadata.entry_points(group=group):
        key = f"{group}:{ep.name}={ep.value}"
        if key not in _LOADED:
            ep.load()
            _LOADED.add(key)


def _load(group: str) -> None:
    load_entry_points(group)


def planners() -> Mapping[str, Entry]:
    """All registered planners, by name."""
    _load(PLANNER_GROUP)
    return dict(sorted(_PLANNERS.items()))


def targets() -> Mapping[str, Entry]:
    """All registered target behaviours, by name."""
    _load(TARGET_GROUP)
    return dict(sorted(_TARGETS.items()))
