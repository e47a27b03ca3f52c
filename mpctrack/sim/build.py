"""Building a run from pure data: the one place above the loader (``docs/architecture.md``).

:func:`load_formulation` (the public entry point) reads a formulation with
:func:`mpctrack.problem.load.read_formulation`, builds its :class:`~mpctrack.world.World`
once, checks what only the built world can tell (UAVs starting inside a no-fly zone or
outside the bounds) and test-builds the target behaviour, so that a bad formulation fails
at load time and never half-way through a run. :func:`make_target` and
:func:`make_planners` instantiate the registered factories for one run.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.dynamics.camera import Camera
from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.interfaces import Context
from mpctrack.problem import load, registry
from mpctrack.problem.config import ConfigValueError, FormulationError, error_field
from mpctrack.problem.schema import Formulation, PlannerSpec
from mpctrack.world.worldgen import build_world

__all__ = ["load_formulation", "loads_formulation", "formulation_from_dict", "with_world",
           "built", "aircraft_of", "cameras_of", "make_target", "make_planners"]


def load_formulation(path: str | Path) -> Formulation:
    """Read, validate and build a formulation file; raises :class:`FormulationError`."""
    return with_world(load.read_formulation(path))


def loads_formulation(text: str, name: str = "formulation") -> Formulation:
    """A formulation from TOML text, validated and built (errors name ``<string>``)."""
    return with_world(load.loads_formulation(text, name))


def formulation_from_dict(data: Any, name: str = "formulation") -> Formulation:
    """A formulation from a TOML-shaped dict, validated and built (errors name ``<dict>``);
    ``formulation_from_dict(f.to_dict()) == f``."""
    return with_world(load.formulation_from_dict(data, name))


def built(form: Formulation) -> Formulation:
    """``form`` itself when its world is built, else :func:`with_world` of it (pure data,
    e.g. from :meth:`Formulation.override`, is built when a run starts)."""
    return form if form.world is not None else with_world(form)


def with_world(form: Formulation) -> Formulation:
    """``form`` with its world built and checked (a new object; ``form`` is unchanged)."""
    file = form.path
    world = build_world(form)
    for k, uav in enumerate(form.uavs):
        clearance = float(world.nfz_clearance(np.array(uav.position)))
        if clearance < 0:
            raise FormulationError(file, f"uav[{k}].position", "starts inside a no-fly zone")
        if not bool(world.inside_bounds(np.array(uav.position))):
            raise FormulationError(file, f"uav[{k}].position", "starts outside world.bounds")
    if form.target.position is not None and not bool(
            world.inside_bounds(np.array(form.target.position))):
        raise FormulationError(file, "target.position", "starts outside world.bounds")
    built = dataclasses.replace(form, world=world)
    make_target(built, np.random.default_rng(0))  # a bad behaviour option fails here, not mid-run
    return built


def aircraft_of(form: Formulation) -> tuple[DubinsAircraft, ...]:
    """One aircraft model per UAV of the formulation (thesis 3.1.1)."""
    return tuple(DubinsAircraft(u.speed, u.altitude, u.bank_max, u.bank_rate_max, form.sim.g)
                 for u in form.uavs)


def cameras_of(form: Formulation) -> tuple[Camera, ...]:
    """One camera per UAV of the formulation (thesis 3.1.2)."""
    return tuple(Camera(u.camera) for u in form.uavs)


def make_planners(form: Formulation, spec: PlannerSpec, rngs: list[np.random.Generator]
                  ) -> list[tuple[Any, tuple[int, ...]]]:
    """Instantiate the planner(s) of ``spec``: one per UAV unless it coordinates a team."""
    entry = registry.planners(include_internal=True)[spec.kind]
    aircraft = aircraft_of(form)
    cameras = cameras_of(form)
    n = len(form.uavs)
    groups = [tuple(range(n))] if entry.multi_uav else [(k,) for k in range(n)]
    out = []
    for idx in groups:
        ctx = Context(form, form.world, aircraft, cameras, rngs[2 + idx[0]], idx)
        try:
            out.append((entry.factory(ctx, spec.options), idx))
        except ConfigValueError as err:
            raise FormulationError(form.path, error_field(f"planners.{spec.name}", err),
                                   err.reason) from None
    return out


def make_target(form: Formulation, rng: np.random.Generator) -> Any:
    """Instantiate the formulation's target behaviour."""
    entry = registry.targets()[form.target.behaviour]
    ctx = Context(form, form.world, aircraft_of(form), cameras_of(form), rng,
                  tuple(range(len(form.uavs))))
    try:
        return entry.factory(ctx, form.target_options)
    except ConfigValueError as err:
        raise FormulationError(form.path, error_field("target.options", err), err.reason) from None
