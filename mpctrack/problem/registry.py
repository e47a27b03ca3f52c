"""Registries of planners and target behaviours.

A planner module registers a factory with :func:`register_planner`; a target behaviour
with :func:`register_target`. Each entry names a frozen options dataclass, so that a
formulation's ``[planners.<name>]`` and ``[target.options]`` tables are validated when the
file loads, not half-way through a run.

Factories receive a :class:`mpctrack.sim.loop.Context` and the validated options.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import os
import re
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any

from mpctrack.problem.config import FormulationError


@dataclass(frozen=True)
class Entry:
    """One registered planner or target behaviour."""

    name: str
    factory: Callable[..., Any]
    options: type
    doc: str
    requires_roads: bool = False
    multi_uav: bool = False  # the planner coordinates several UAVs itself
    internal: bool = False  # a tool's own planner: never listed, never named by a formulation


Decorator = Callable[[Callable[..., Any]], Callable[..., Any]]
_PLANNERS: dict[str, Entry] = {}
_TARGETS: dict[str, Entry] = {}
_PREDICTORS: dict[str, Entry] = {}
_COST_TERMS: dict[str, Entry] = {}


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
                     multi_uav: bool = False, internal: bool = False
                     ) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorator: register ``factory(ctx, options) -> Planner`` under ``name``
    (``internal``: a tool's own planner, flown only from a PlannerSpec it builds itself)."""
    return _register(_PLANNERS, name, options, doc, multi_uav=multi_uav, internal=internal)


def register_target(name: str, options: type, doc: str | None = None,
                    requires_roads: bool = False) -> Decorator:
    """Decorator: register ``factory(ctx, options) -> TargetBehaviour`` under ``name``."""
    return _register(_TARGETS, name, options, doc, requires_roads=requires_roads)


def register_predictor(name: str, options: type | None = None, doc: str | None = None
                       ) -> Decorator:
    """Decorator: register ``factory(ctx, prediction_options) -> predictor`` (an object with
    ``predict(observation, times) -> (len(times), 2)`` target positions) under ``name``; a
    search or MPC planner then accepts ``predictor = "<name>"``."""
    return _register(_PREDICTORS, name, options or type(None), doc)


def register_cost_term(name: str, params: type, doc: str | None = None) -> Decorator:
    """Decorator: register a UAV cost term ``f(xp, uav_xy, target_xy, scene, params)``.

    ``xp`` is the array namespace (numpy or CasADi: :mod:`mpctrack.dynamics.xp`), ``uav_xy``
    and ``target_xy`` are ``(x, y)`` pairs of arrays or symbols, ``scene`` the
    :class:`~mpctrack.costs.thesis.Scene` and ``params`` the validated ``params`` dataclass.
    The term must be ≥ 0 everywhere (A*'s heuristic stays admissible); it is added, times
    its weight, to J_i^d (eq. 5.7) by every planner that optimises that cost, from the
    table ``[planners.<variant>.cost.terms.<name>]`` (``weight`` plus the params).
    """
    return _register(_COST_TERMS, name, params, doc)


PLANNER_GROUP = "mpctrack.planners"
TARGET_GROUP = "mpctrack.targets"
TABLE_GROUP = "mpctrack.tables"
PLUGIN_GROUPS = (PLANNER_GROUP, TARGET_GROUP, "mpctrack.predictors", "mpctrack.costs")
PLUGINS_ENV = "MPCTRACK_PLUGINS"  # os.pathsep-separated modules or .py files, loaded first
_LOADED: set[str] = set()  # entry points already imported ("group:name=value")
_PLUGINS: dict[str, str] = {}  # plugin reference → module name


@functools.cache
def _declared(group: str) -> tuple[metadata.EntryPoint, ...]:
    """The entry points the installed distributions declare in ``group``, read once per
    process (a scan of every distribution's metadata, ~16 ms, was paid on every registry
    lookup); a distribution installed while the process runs is seen by the next one."""
    return tuple(metadata.entry_points(group=group))


def load_entry_points(group: str) -> None:
    """Import every module the installed distributions declare in ``group`` (once), after
    the plugins named in ``$MPCTRACK_PLUGINS``. A plugin that fails to import is bad input:
    one :class:`FormulationError` naming the entry point."""
    load_plugins(p for p in os.environ.get(PLUGINS_ENV, "").split(os.pathsep) if p)
    for ep in _declared(group):
        key = f"{group}:{ep.name}={ep.value}"
        if key not in _LOADED:
            where = f"entry point {ep.name} = {ep.value!r} (group {group})"
            _guarded_import(where, ep.load)
            _LOADED.add(key)


def load_plugins(refs: Iterable[str]) -> list[str]:
    """Import plugins for this process: each a module name (``pkg.mod``) or the path of a
    ``.py`` file; importing registers what it declares. Already loaded ones are skipped, so
    workers of any executor can call this with the same list. Returns the module names."""
    out = []
    for ref in refs:
        ref = ref.strip()
        if not ref:
            continue
        key = str(Path(ref).resolve()) if ref.endswith(".py") else ref
        if key not in _PLUGINS:
            _PLUGINS[key] = _guarded_import(f"plugin {ref}", lambda r=ref: _import(r)).__name__
        out.append(_PLUGINS[key])
    return out


def plugins() -> list[str]:
    """The plugin references loaded in this process (absolute paths for files)."""
    return list(_PLUGINS)


def _import(ref: str) -> ModuleType:
    if not ref.endswith(".py"):
        return importlib.import_module(ref)
    path = Path(ref).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"no such file {path}")
    name = f"mpctrack_plugin_{re.sub(r'[^0-9A-Za-z_]', '_', path.stem)}_" \
           f"{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path} as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _guarded_import(where: str, load: Callable[[], Any]) -> Any:
    try:
        return load()
    except FormulationError:
        raise
    except Exception as err:  # noqa: BLE001 - a broken plugin is bad input, reported in one line
        reason = " ".join(f"{type(err).__name__}: {err}".split())[:300]
        raise FormulationError(where, "<plugin>", reason) from None


def _load(group: str) -> None:
    load_entry_points(group)


def planners(include_internal: bool = False) -> Mapping[str, Entry]:
    """All registered planners, by name (internal ones only when asked)."""
    _load(PLANNER_GROUP)
    return dict(sorted((k, e) for k, e in _PLANNERS.items() if include_internal or not e.internal))


def targets() -> Mapping[str, Entry]:
    """All registered target behaviours, by name."""
    _load(TARGET_GROUP)
    return dict(sorted(_TARGETS.items()))


def predictors() -> Mapping[str, Entry]:
    """Registered predictors beyond the built-in ones, by name."""
    _load("mpctrack.predictors")
    return dict(sorted(_PREDICTORS.items()))


def cost_terms() -> Mapping[str, Entry]:
    """Registered user cost terms, by name."""
    _load("mpctrack.costs")
    return dict(sorted(_COST_TERMS.items()))
