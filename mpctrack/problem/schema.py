"""Formulations: one TOML file per experiment → validated, frozen dataclasses.

A formulation holds every number an experiment depends on (docs/architecture.md): the time step and
duration, the world (or the seed and counts that generate it), the UAVs with their
cameras, the target and its behaviour, and named planner variants with their options.
:func:`load_formulation` checks it all and raises :class:`FormulationError` (file, field,
reason) on the first problem; nothing is half-loaded.

Layout (see ``formulations/*.toml`` for complete, commented examples)::

    name = "ch4-open-field"           # optional, defaults to the file stem
    thesis = "4.4.1, Table 4.1"       # the section this reproduces
    planner = "spiral"                # default planner (a variant below or a registered kind)
    [sim]       dt, duration, decide_every
    [world]     bounds, nfz_margin, [[world.nfz]], [[world.occluders]], [world.roads],
                [world.generate]
    [[uav]]     position, heading_deg, speed, altitude, bank_max_deg, … ; [uav.camera]
    [target]    behaviour, position, heading_deg, speed, … ; [target.options]
    [planners.<variant>]  kind = "<registered planner>", then that planner's options
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import shapely

from mpctrack.problem import registry
from mpctrack.problem.config import ConfigValueError, FormulationError, build, join, option
from mpctrack.problem.disturbances import DetectionConfig, WindConfig

__all__ = ["Formulation", "FormulationError", "PlannerSpec", "check_steps", "validate",
           "content_hash", "set_path", "WindConfig", "DetectionConfig"]

MAX_STEPS = 20_000_000  # a guard against absurd durations; 4 h at dt = 1 ms fits


@dataclass(frozen=True)
class SimConfig:
    """Fixed-step closed loop (docs/architecture.md, "One run")."""

    dt: float = option("simulation step, s", gt=0, le=10)
    duration: float = option("simulated time, s", gt=0)
    decide_every: int = option("planner decides every k steps", ge=1, default=1)
    g: float = option("gravity, m/s²", gt=0, default=9.81)
    guard: bool = option(
        "the simulator passes every UAV's command through the NFZ guard (planners/safety.py), "
        "shipped, plugin and team planners alike; false marks every result of the run "
        "as unsafe", default=True)
    guard_buffer: float = option("clearance the simulator's NFZ guard keeps, m", ge=0,
                                 default=2.0)


@dataclass(frozen=True)
class CameraConfig:
    """Camera of thesis 3.1.2: disk (full FOV up to ``range``) or limited FOV.

    ``fov``: visible iff the target's bearing from the nose η is within ``aperture/2`` of
    the pan angle α, its depression angle δ = atan(h/L1) within ``aperture_v/2`` of the
    tilt β, and its ground range L1 ≤ ``range``. The camera is assumed roll-compensated
    (thesis 5.3.1: "at least the capability to pivot in the aircraft roll axis").
    ``poor-sideways`` is the preset of thesis Fig. 4.11 / Table 4.1: α_max + ‖FOV‖/2 = π/2,
    i.e. the target is visible only in the front 180°.
    """

    kind: Literal["disk", "fov", "poor-sideways"] = option(
        "disk | fov | poor-sideways", default="disk")
    range: float = option("D_max, maximal ground range, m", gt=0, default=200.0)
    pan: float = option(
        "α, optical axis azimuth from the nose, "
        "counter-clockwise",
        angle=True, ge=-180, le=180, default=0.0)
    tilt: float = option(
        "β, optical axis depression below the horizon", angle=True, ge=0, le=90,
        default=math.radians(45.0))
    aperture: float = option(
        "‖FOV‖, lateral aperture", angle=True, gt=0, le=360, default=math.radians(60.0))
    aperture_v: float = option(
        "vertical aperture", angle=True, gt=0, le=180, default=math.radians(180.0))
    focal_length: float | None = option(
        "f, pixels (image coordinates of eq. 4.2–4.4)", gt=0, default=None)


@dataclass(frozen=True)
class UAVConfig:
    """A fixed-wing UAV at steady speed and altitude (thesis 3.1.1)."""

    position: tuple[float, float] = option("start x, y, m")
    speed: float = option("v_d, m/s", gt=0, le=300)
    altitude: float = option("h_d, m", gt=0, le=20000)
    bank_max: float = option("φmax", angle=True, gt=0, lt=90)
    heading: float = option("start ψ, counter-clockwise from +x", angle=True, default=0.0)
    bank: float = option("start φ", angle=True, gt=-90, lt=90, default=0.0)
    bank_rate_max: float | None = option(
        "bank-rate limit, per second", angle=True, gt=0, default=None)
    camera: CameraConfig = option("camera", default_factory=CameraConfig)

    def __post_init__(self) -> None:
        if abs(self.bank) > self.bank_max:
            raise ConfigValueError("bank_deg", "start bank exceeds bank_max_deg")


@dataclass(frozen=True)
class TargetConfig:
    """The ground target (thesis 3.2) and its behaviour (``mpctrack list`` shows them)."""

    behaviour: str = option("registered target behaviour")
    position: tuple[float, float] | None = option(
        "start x, y, m (road behaviours start on the nearest road node if omitted)", default=None)
    heading: float = option("start θ", angle=True, default=0.0)
    speed: float = option("cruise speed V_t, m/s", ge=0, le=100, default=0.0)
    speed_min: float = option("v_t min, m/s", ge=0, le=100, default=0.0)
    speed_max: float | None = option("v_t max, m/s (default: speed)", ge=0, le=100, default=None)
    turn_rate_max: float = option(
        "turn-rate bound, per second", angle=True, gt=0, le=3600, default=math.radians(30.0))
    options: Mapping[str, Any] = option(
        "behaviour options", default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        vmax = self.speed if self.speed_max is None else self.speed_max
        if self.speed_min > vmax:
            raise ConfigValueError("speed_min", "exceeds speed_max")
        if not (self.speed_min <= self.speed <= vmax):
            raise ConfigValueError("speed", "outside [speed_min, speed_max]")

    @property
    def v_max(self) -> float:
        return self.speed if self.speed_max is None else self.speed_max


@dataclass(frozen=True)
class NFZConfig:
    """A no-fly zone in the flight plane (thesis 3.3.1): circle or polygon."""

    kind: Literal["circle", "polygon"] = option("circle | polygon")
    center: tuple[float, float] | None = option("circle centre, m", default=None)
    radius: float | None = option("circle radius, m", gt=0, default=None)
    vertices: tuple[tuple[float, float], ...] | None = option(
        "polygon vertices, m", min_len=3, default=None)

    def __post_init__(self) -> None:
        _check_shape(self.kind, self.center, self.radius, self.vertices, "circle")


@dataclass(frozen=True)
class OccluderConfig:
    """A visibility obstacle with a height (thesis 3.3.2): cylinder, dome or prism."""

    kind: Literal["cylinder", "dome", "prism"] = option("cylinder | dome | prism")
    height: float = option("height, m", gt=0)
    center: tuple[float, float] | None = option("centre, m", default=None)
    radius: float | None = option("footprint radius, m", gt=0, default=None)
    vertices: tuple[tuple[float, float], ...] | None = option(
        "prism footprint, m", min_len=3, default=None)

    def __post_init__(self) -> None:
        _check_shape(self.kind, self.center, self.radius, self.vertices, "cylinder", "dome")


def _check_shape(kind: str, center: Any, radius: Any, vertices: Any, *discs: str) -> None:
    if kind in discs:
        if center is None:
            raise ConfigValueError("center", f"a {kind} needs a center")
        if radius is None:
            raise ConfigValueError("radius", f"a {kind} needs a radius")
        if vertices is not None:
            raise ConfigValueError("vertices", f"a {kind} takes center and radius, not vertices")
    else:
        if vertices is None:
            raise ConfigValueError("vertices", f"a {kind} needs vertices")
        if center is not None or radius is not None:
            raise ConfigValueError("center", f"a {kind} takes vertices, not center/radius")
        poly = shapely.Polygon(vertices)
        if not poly.is_valid or poly.area <= 0:
            raise ConfigValueError("vertices", "not a simple polygon of positive area")


@dataclass(frozen=True)
class RoadsConfig:
    """An explicit road network (thesis 3.3.3): node positions and undirected edges."""

    nodes: tuple[tuple[float, float], ...] = option("node x, y, m", min_len=2)
    edges: tuple[tuple[int, int], ...] = option("node index pairs", min_len=1)

    def __post_init__(self) -> None:
        n = len(self.nodes)
        for k, (a, b) in enumerate(self.edges):
            if not (0 <= a < n and 0 <= b < n):
                raise ConfigValueError(f"edges[{k}]", f"node index out of range 0..{n - 1}")
            if a == b:
                raise ConfigValueError(f"edges[{k}]", "an edge must join two different nodes")
            if np.allclose(self.nodes[a], self.nodes[b]):
                raise ConfigValueError(f"edges[{k}]", "zero-length edge")


@dataclass(frozen=True)
class GenerateConfig:
    """Seeded generator of road networks and obstacle fields (chapter 5 and 6 worlds).

    Roads: a jittered grid of blocks of side ``road_spacing`` thinned at random until it
    has ``crossroads`` nodes of degree ≥ 3, kept connected with no dead ends. Occluders:
    ``occluders`` obstacles beside the roads (their edge ``occluder_offset`` m from the
    centre line) or anywhere when there are no roads. NFZs: ``nfz`` circles kept
    ``nfz_gap`` m from each other, from the roads and from the UAV starts.
    """

    seed: int = option("generator seed", ge=0, default=0)
    crossroads: int = option("road nodes of degree ≥ 3", ge=0, le=5000, default=0)
    road_spacing: float = option("block side, m", gt=0, default=300.0)
    road_jitter: float = option("node jitter, fraction of spacing", ge=0, lt=0.45, default=0.2)
    occluders: int = option("number of occluders", ge=0, le=20000, default=0)
    occluder_kind: Literal["dome", "cylinder"] = option("dome | cylinder", default="dome")
    occluder_radius: tuple[float, float] = option(
        "footprint radius range, m", gt=0, default=(10.0, 10.0))
    occluder_height: tuple[float, float] = option("height range, m", gt=0, default=(15.0, 15.0))
    occluder_offset: tuple[float, float] = option(
        "gap from road centre line to obstacle edge, m", ge=0, default=(4.0, 30.0))
    nfz: int = option("number of circular NFZs", ge=0, le=1000, default=0)
    nfz_radius: tuple[float, float] = option("NFZ radius range, m", gt=0, default=(30.0, 60.0))
    nfz_gap: float = option("least gap between NFZs, roads and UAV starts, m", ge=0, default=150.0)

    def __post_init__(self) -> None:
        for name in ("occluder_radius", "occluder_height", "occluder_offset", "nfz_radius"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ConfigValueError(name, "range must be [low, high] with low <= high")


@dataclass(frozen=True)
class WorldConfig:
    """The world of thesis 3.3 (explicit shapes plus, optionally, generated ones)."""

    bounds: tuple[float, float, float, float] = option("xmin, ymin, xmax, ymax, m")
    nfz_margin: float = option("R_cr safety blanket, m (5.3.1)", ge=0, default=0.0)
    nfz: tuple[NFZConfig, ...] = option("no-fly zones", default=())
    occluders: tuple[OccluderConfig, ...] = option("occluders", default=())
    roads: RoadsConfig | None = option("explicit road network", default=None)
    generate: GenerateConfig | None = option("generated content", default=None)

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = self.bounds
        if not (x0 < x1 and y0 < y1):
            raise ConfigValueError("bounds", "must be [xmin, ymin, xmax, ymax] with min < max")
        if self.roads is not None and self.generate is not None and self.generate.crossroads:
            raise ConfigValueError("generate.crossroads",
                                   "give either [world.roads] or generated crossroads, not both")


@dataclass(frozen=True)
class MetricsConfig:
    """Scoring settings (thesis 3.4.1, 5.5.1)."""

    flag_margin: float | None = option(
        "a thesis flag each time a UAV comes closer than this to a NFZ, m "
        "(default: world.nfz_margin)",
        ge=0, default=None)


@dataclass(frozen=True)
class PlannerSpec:
    """A named planner variant: a registered ``kind`` and its validated ``options``."""

    name: str
    kind: str
    options: Any  # the kind's frozen options dataclass


@dataclass(frozen=True)
class Formulation:
    """A validated experiment (see the module docstring for the TOML layout)."""

    sim: SimConfig = option("time")
    world_cfg: WorldConfig = option("world", key="world")
    uavs: tuple[UAVConfig, ...] = option("UAVs", key="uav", min_len=1)
    target: TargetConfig = option("target")
    planner: str = option("default planner", default="target-aim")
    name: str = option("name (default: file stem)", default="")
    description: str = option("what this experiment is", default="")
    thesis: str = option("thesis section / table reproduced", default="")
    metrics: MetricsConfig = option("scoring", default_factory=MetricsConfig)
    wind: WindConfig = option("mean wind and turbulence", default_factory=WindConfig)
    detection: DetectionConfig = option("detections and estimator",
                                        default_factory=DetectionConfig)
    planners_raw: Mapping[str, Any] = option(
        "planner variants", key="planners", default_factory=lambda: MappingProxyType({}))
    # set by the loader (problem/load.py) and the builder (sim/build.py), never from TOML:
    # dataclasses.replace() makes each new value a new Formulation, nothing is mutated
    path: str = option("the file it was read from", default="<memory>", compare=False,
                       internal=True)
    content_hash: str = option("SHA-256 of the merged content", default="", compare=False,
                               internal=True)
    planners: Mapping[str, PlannerSpec] = option(
        "validated planner variants", default_factory=lambda: MappingProxyType({}),
        compare=False, internal=True)
    target_options: Any = option("validated target behaviour options", default=None,
                                 compare=False, internal=True)
    world: Any = option("the built World (sim/build.py); None for pure data", default=None,
                        compare=False, repr=False, internal=True)
    source: Mapping[str, Any] = option(
        "the merged TOML-shaped data it was validated from (to_dict)",
        default_factory=lambda: MappingProxyType({}), compare=False, repr=False, internal=True)

    @property
    def n_steps(self) -> int:
        return int(round(self.sim.duration / self.sim.dt))

    @property
    def flag_margin(self) -> float:
        m = self.metrics.flag_margin
        return self.world_cfg.nfz_margin if m is None else m

    def planner_spec(self, name: str | None = None) -> PlannerSpec:
        """The variant ``name`` (default: the formulation's planner); a registered kind with
        one variant here resolves to it, with several it is an error naming them, with none
        it has its default options."""
        name = name or self.planner
        if name in self.planners:
            return self.planners[name]
        tuned = sorted(v for v, s in self.planners.items() if s.kind == name)
        if len(tuned) == 1:  # a kind with one tuned variant here: that variant, not defaults
            return self.planners[tuned[0]]
        if tuned:
            raise FormulationError(self.path, "planner", f"{name!r} is a planner kind with "
                                   f"{len(tuned)} variants in this formulation: "
                                   f"{', '.join(tuned)} (name one)")
        return self.default_spec(name)

    def default_spec(self, kind: str) -> PlannerSpec:
        """The registered planner ``kind`` with its default options, none of the variants."""
        entries = registry.planners()
        if kind not in entries:
            known = ", ".join(sorted(set(self.planners) | set(entries)))
            raise FormulationError(self.path, "planner", f"unknown planner {kind!r} "
                                                         f"(known: {known})")
        return PlannerSpec(kind, kind, build(entries[kind].options, {}, self.path,
                                             f"planners.{kind}"))

    def to_dict(self) -> dict[str, Any]:
        """The formulation as TOML-shaped data (``extends`` already merged):
        ``formulation_from_dict(f.to_dict()) == f``."""
        return copy.deepcopy(_thawed(self.source))

    def override(self, changes: Mapping[str, Any]) -> Formulation:
        """A new formulation with dotted keys set, validated like a file:
        ``f.override({"uav.0.speed": 18.0, "planners.astar.horizon": 8})``. Keys are
        TOML keys (``heading_deg``, not ``heading``); list items are numbered from 0. The
        built world is kept when neither the world nor a UAV start changed (else it is
        rebuilt when the run starts). Errors name ``<override>`` (not this formulation's
        file, which is not at fault) and the key."""
        data = self.to_dict()
        try:
            for key, value in changes.items():
                set_path(data, key, value, OVERRIDE)
            new = validate(data, self.path, default_name=self.name)
        except FormulationError as err:
            raise FormulationError(OVERRIDE, err.field, err.reason) from None
        keep = (new.world_cfg == self.world_cfg and
                [u.position for u in new.uavs] == [u.position for u in self.uavs])
        return dataclasses.replace(new, world=self.world if keep else None)

    def with_duration(self, duration: float) -> Formulation:
        """A copy with another simulated duration (``--duration``)."""
        if not (math.isfinite(duration) and duration > 0):
            raise FormulationError(self.path, "sim.duration", "must be a positive number")
        new = dataclasses.replace(self, sim=dataclasses.replace(self.sim, duration=duration))
        check_steps(new.sim, self.path)
        return new



def check_steps(sim: SimConfig, file: str) -> None:
    """Refuse a duration of less than one step or more than :data:`MAX_STEPS` steps."""
    steps = sim.duration / sim.dt  # may overflow to inf for a subnormal dt
    if not steps < MAX_STEPS + 0.5:
        raise FormulationError(file, "sim.duration", f"{sim.duration:g} s at dt = {sim.dt:g} s "
                                                     f"exceeds the limit of {MAX_STEPS} steps")
    if round(steps) < 1:
        raise FormulationError(file, "sim.duration", "shorter than one time step")


NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")


def _check_name(name: str, file: str, where: str) -> None:
    """Names become parts of output file names and reports: plain characters only."""
    if not NAME.fullmatch(name):
        shown = name if len(name) <= 40 else name[:40] + "…"
        raise FormulationError(file, where, f"a name is 1 to 64 of A-Z a-z 0-9 . _ -, not "
                                            f"starting with . _ or - (it names output files), "
                                            f"got {shown!r}")


def content_hash(data: Mapping[str, Any]) -> str:
    """SHA-256 of the formulation's parsed content (stable under reformatting)."""
    blob = json.dumps(data, sort_keys=True, default=str, allow_nan=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def validate(data: dict[str, Any], file: str, default_name: str) -> Formulation:
    """Check parsed TOML data and return the pure-data :class:`Formulation`."""
    form = build(Formulation, data, file)
    if form.name:
        _check_name(form.name, file, "name")
    check_steps(form.sim, file)

    # planner variants
    entries = registry.planners()
    specs: dict[str, PlannerSpec] = {}
    for name, table in form.planners_raw.items():
        where = join("planners", name)
        _check_name(name, file, where)
        if not isinstance(table, dict):
            raise FormulationError(file, where, "expected a table")
        table = dict(table)
        kind = table.pop("kind", name)
        if not isinstance(kind, str) or kind not in entries:
            raise FormulationError(file, join(where, "kind"),
                                   f"unknown planner {kind!r} (known: {', '.join(entries)})")
        specs[name] = PlannerSpec(name, kind, build(entries[kind].options, table, file, where))
    if form.planner not in specs and form.planner not in entries:
        raise FormulationError(file, "planner", f"unknown planner {form.planner!r} "
                                                f"(known: {', '.join(sorted({*specs, *entries}))})")
    # target behaviour
    tentries = registry.targets()
    behaviour = form.target.behaviour
    if behaviour not in tentries:
        raise FormulationError(file, "target.behaviour", f"unknown behaviour {behaviour!r} "
                                                         f"(known: {', '.join(tentries)})")
    tentry = tentries[behaviour]
    target_options = build(tentry.options, dict(form.target.options), file, "target.options")
    wcfg = form.world_cfg
    has_roads = wcfg.roads is not None or (wcfg.generate is not None and
                                           wcfg.generate.crossroads > 0)
    if tentry.requires_roads and not has_roads:
        raise FormulationError(file, "world.roads", f"target behaviour {behaviour!r} needs a road "
                                                    "network, and the world has none")
    if form.detection.estimator == "road-pf" and not has_roads:
        raise FormulationError(file, "detection.estimator", "road-pf needs a road network, "
                                                            "and the world has none")
    if tentry.requires_roads is False and form.target.position is None:
        raise FormulationError(file, "target.position", f"behaviour {behaviour!r} needs a start "
                                                        "position")

    return dataclasses.replace(form, name=form.name or default_name, path=file,
                               content_hash=content_hash(data),
                               source=_frozen({**data, "name": form.name or default_name}),
                               planners=MappingProxyType(specs),
                               target_options=target_options)


OVERRIDE = "<override>"  # the "file" that errors of Formulation.override name


def set_path(data: dict[str, Any], key: str, value: Any, file: str) -> None:
    """Set the dotted ``key`` (``uav.0.speed``) in TOML-shaped ``data`` in place; missing
    tables on the way are created, list items must exist."""
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise FormulationError(file, key or "<key>", "expected a dotted key such as uav.0.speed")
    node: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise FormulationError(file, where, f"no item {part} (the list has "
                                                    f"{len(node)}, numbered from 0)")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise FormulationError(file, ".".join(parts[:i]), "is a value, not a table or list")


def _frozen(data: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(copy.deepcopy(dict(data)))


def _thawed(data: Any) -> Any:
    if isinstance(data, Mapping):
        return {k: _thawed(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [_thawed(v) for v in data]
    return data
