"""Problem instances: decision points of a closed loop, frozen as plain data (issue 14).

``mpctrack instances FORMULATION --planner REF --count K --out DIR`` flies the reference
planner ``REF`` (a greedy/A*/MPC variant of the formulation) over ``sequences`` seeds and
keeps, from each flight, a run of consecutive decisions (so that warm starts along a
sequence mean what they mean in closed loop). Each decision point is frozen with what
every planner needs to pose the same chapter-5 problem (eq. 5.7, 5.11): the observation,
the UAV state, the predicted target positions over the horizon (the prediction is part
of the instance, not of the solver), and the scene (NFZ and occluder discs).

A set is a directory holding ``instances.npz`` (plain arrays, written and read with
``allow_pickle=False``) and ``manifest.json`` (formulation name and content hash, horizon,
δT, the cost options, how the set was made). Sets come in two costs: ``thesis`` — the
formulation's J_p — and ``nonflat`` — the same J_p plus the off-by-default tracking term
w_track·|d − d*| of :func:`mpctrack.costs.thesis.tracking_cost`.

An instance file is data only: :func:`load_set` checks every array's name, shape, dtype
and finiteness and every manifest field's type; anything else is a
:class:`~mpctrack.problem.config.FormulationError` (one line, exit 2 from the CLI), and
nothing in it is ever executed.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.costs.thesis import CostOptions, Scene
from mpctrack.interfaces import Observation
from mpctrack.planners.search import SearchOptions
from mpctrack.problem import registry
from mpctrack.problem.config import FormulationError, option, to_plain
from mpctrack.problem.schema import Formulation, PlannerSpec

FORMAT = "mpctrack-instances/1"
MANIFEST, ARRAYS = "manifest.json", "instances.npz"
COSTS = ("thesis", "nonflat")
RECORDER = "instance-recorder"


@dataclass(frozen=True)
class InstanceOptions:
    """How a set is made; every value is recorded in its manifest (all our choices)."""

    count: int = option("K, decision points in the set", ge=1, le=100000, default=50)
    sequences: int = option("flights (seeds) the points come from, consecutive within each",
                            ge=1, default=5)
    seed: int = option("first seed of the flights", ge=0, default=0)
    duration: float = option("length of each flight, s", gt=0, default=120.0)
    w_track: float = option("w_track of the non-flat variant (CostOptions.w_track)", gt=0,
                            default=0.1)


@dataclass(frozen=True)
class InstanceSet:
    """A loaded, validated set: manifest, arrays and the built formulation."""

    path: Path
    manifest: dict[str, Any]
    arrays: dict[str, np.ndarray]
    formulation: Formulation
    cost: CostOptions

    @property
    def name(self) -> str:
        return str(self.manifest["name"])

    @property
    def n(self) -> int:
        return int(self.arrays["t"].shape[0])

    @property
    def horizon(self) -> int:
        return int(self.manifest["horizon"])

    @property
    def step_s(self) -> float:
        return float(self.manifest["step_s"])

    @property
    def key(self) -> str:
        """What identifies the set's content: a hash of its manifest (which holds the cost
        options and the arrays' hash)."""
        import hashlib

        text = json.dumps(self.manifest, sort_keys=True).encode()
        return hashlib.sha256(text).hexdigest()[:20]

    def scene(self) -> Scene:
        a = self.arrays
        return Scene(a["nfz_centers"], a["nfz_radii"], a["occ_centers"], a["occ_radii"],
                     np.asarray(self.formulation.world.bounds, float),
                     float(self.formulation.world.nfz_margin))

    def observation(self, i: int) -> Observation:
        """The observation of instance ``i`` (UAV 0; the frozen sighting)."""
        a = self.arrays
        vis = bool(a["target_visible"][i])
        return Observation(float(a["t"][i]), a["state"][i][None].copy(), np.array([vis]), vis,
                           a["seen_xy"][i].copy(), float(a["seen_heading"][i]),
                           float(a["seen_speed"][i]), float(a["seen_t"][i]))


# --------------------------------------------------------------------- recording
@dataclass(frozen=True)
class RecorderOptions:
    """A reference planner variant, flown while its decisions are recorded."""

    kind: str = option("the reference planner's kind", default="astar")
    inner: Any = option("its options", default=None)


_RECORDS: list[tuple[Observation, np.ndarray]] = []


class _Proxy:
    """Wraps a planner's predictor and keeps every (observation, prediction) it makes."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def predict(self, obs: Observation, times: np.ndarray) -> np.ndarray:
        out = np.asarray(self.inner.predict(obs, times), float)
        _RECORDS.append((obs, out.copy()))
        return out


def _recorder(ctx: Any, opts: RecorderOptions) -> Any:
    planner = registry.planners()[opts.kind].factory(ctx, opts.inner)
    planner.predictor = _Proxy(planner.predictor)
    return planner


def _register_recorder() -> None:
    if RECORDER not in registry.planners(include_internal=True):
        registry.register_planner(RECORDER, RecorderOptions, internal=True,
                                  doc="(internal) a planner flown by `mpctrack instances`")(
            _recorder)


# ---------------------------------------------------------------------- building
def build_set(form: Formulation, reference: str, out: str | Path,
              opts: InstanceOptions = InstanceOptions()) -> list[Path]:
    """Fly ``reference`` and write the ``thesis`` and ``nonflat`` sets under ``out``."""
    from mpctrack.sim.loop import simulate

    spec = form.planner_spec(reference)
    if not isinstance(spec.options, SearchOptions):
        raise FormulationError("<command line>", "--planner", f"{reference!r} is not a "
                               "predictive planner (greedy, astar, nmpc, ltv-mpc)")
    if len(form.uavs) != 1:
        raise FormulationError(form.path, "uav", "instances are made for one-UAV formulations")
    _register_recorder()
    n_seq = min(opts.sequences, opts.count)
    per = [opts.count // n_seq + (1 if s < opts.count % n_seq else 0) for s in range(n_seq)]
    rows: list[tuple[int, int, Observation, np.ndarray]] = []
    rng = np.random.default_rng(opts.seed)
    for s, length in enumerate(per):
        _RECORDS.clear()
        rec = PlannerSpec(spec.name, RECORDER, RecorderOptions(spec.kind, spec.options))
        simulate(form, rec, seed=opts.seed + s, duration=opts.duration)
        if len(_RECORDS) < length:
            raise FormulationError("<command line>", "--duration", f"a {opts.duration:g} s "
                                   f"flight has {len(_RECORDS)} decisions, fewer than {length}")
        start = int(rng.integers(0, len(_RECORDS) - length + 1))
        rows += [(s, j, *_RECORDS[start + j]) for j in range(length)]
    _RECORDS.clear()
    scene = Scene.from_world(form.world)
    obs = [r[2] for r in rows]
    arrays = {
        "t": np.array([o.t for o in obs], float),
        "state": np.array([o.uavs[0] for o in obs], float),
        "targets": np.array([r[3] for r in rows], float),
        "target_visible": np.array([o.target_visible for o in obs], bool),
        "seen_xy": np.array([o.target_xy for o in obs], float),
        "seen_heading": np.array([o.target_heading for o in obs], float),
        "seen_speed": np.array([o.target_speed for o in obs], float),
        "seen_t": np.array([o.target_seen_t for o in obs], float),
        "sequence": np.array([r[0] for r in rows], np.int64),
        "step": np.array([r[1] for r in rows], np.int64),
        "nfz_centers": np.asarray(scene.nfz_centers, float).reshape(-1, 2),
        "nfz_radii": np.asarray(scene.nfz_radii, float).reshape(-1),
        "occ_centers": np.asarray(scene.occ_centers, float).reshape(-1, 2),
        "occ_radii": np.asarray(scene.occ_radii, float).reshape(-1),
    }
    written = []
    for variant in COSTS:
        cost = spec.options.cost
        if variant == "nonflat":
            cost = dataclasses.replace(cost, w_track=opts.w_track)
        manifest = {
            "format": FORMAT, "name": f"{form.name}·{spec.name}·{variant}",
            "formulation": form.name, "formulation_path": _portable(form.path),
            "formulation_hash": form.content_hash, "reference_planner": spec.name,
            "cost_variant": variant, "cost": _cost_plain(cost),
            "horizon": int(spec.options.horizon), "step_s": float(spec.options.step_s),
            "made_with": to_plain(opts), "arrays_hash": _arrays_hash(arrays),
        }
        d = Path(out) / variant
        d.mkdir(parents=True, exist_ok=True)
        np.savez(d / ARRAYS, **arrays)
        (d / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
        written.append(d)
    return written


def _portable(path: str) -> str:
    """A shipped formulation by name; any other by its path."""
    from mpctrack.problem.load import formulation_dir

    p = Path(path)
    return p.stem if p.parent.resolve() == formulation_dir().resolve() else str(p)


def _cost_plain(cost: CostOptions) -> dict[str, Any]:
    plain = to_plain(cost)
    if plain.get("terms") in ({}, [], None):  # user terms: not frozen into instances
        plain.pop("terms", None)
    return plain


def _arrays_hash(arrays: dict[str, np.ndarray]) -> str:
    import hashlib

    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------------- loading
# name → (dtype kind, shape with K = instances, N = horizon, Kn/Ko = discs)
SCHEMA: dict[str, tuple[str, tuple[str | int, ...]]] = {
    "t": ("f", ("K",)), "state": ("f", ("K", 4)), "targets": ("f", ("K", "N", 2)),
    "target_visible": ("b", ("K",)), "seen_xy": ("f", ("K", 2)),
    "seen_heading": ("f", ("K",)), "seen_speed": ("f", ("K",)), "seen_t": ("f", ("K",)),
    "sequence": ("i", ("K",)), "step": ("i", ("K",)),
    "nfz_centers": ("f", ("Kn", 2)), "nfz_radii": ("f", ("Kn",)),
    "occ_centers": ("f", ("Ko", 2)), "occ_radii": ("f", ("Ko",)),
}
DTYPES = {"f": np.dtype("<f8"), "b": np.dtype("bool"), "i": np.dtype("<i8")}
MANIFEST_TYPES: dict[str, type | tuple[type, ...]] = {
    "format": str, "name": str, "formulation": str, "formulation_path": str,
    "formulation_hash": str, "reference_planner": str, "cost_variant": str, "cost": dict,
    "horizon": int, "step_s": (int, float), "made_with": dict, "arrays_hash": str,
}


def load_manifest(path: Path, what: str = "an instance set") -> dict[str, Any]:
    """A set's JSON manifest as a dict; a missing, unreadable or non-object file is one
    :class:`FormulationError` line (``what`` the set is not, when the file is missing)."""
    file = str(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FormulationError(file, "<file>", f"no such file (not {what})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FormulationError(file, "<file>", f"not a JSON manifest ({err})") from None
    if not isinstance(data, dict):
        raise FormulationError(file, "<top level>", "expected a JSON object")
    return data


def _read_manifest(path: Path) -> dict[str, Any]:
    file = str(path)
    data = load_manifest(path)
    for key, typ in MANIFEST_TYPES.items():
        if key not in data:
            raise FormulationError(file, key, "missing")
        v = data[key]
        if not isinstance(v, typ) or isinstance(v, bool):  # noqa: UP038
            raise FormulationError(file, key, f"expected {getattr(typ, '__name__', 'a number')}"
                                              f", got {type(v).__name__}")
    extra = sorted(set(data) - set(MANIFEST_TYPES) - {"zero_cost_share"})
    if extra:
        raise FormulationError(file, extra[0], "unknown manifest field")
    z = data.get("zero_cost_share", 0.0)
    if not isinstance(z, int | float) or isinstance(z, bool) or not 0 <= z <= 1:
        raise FormulationError(file, "zero_cost_share", "a share in [0, 1] expected")
    if data["format"] != FORMAT:
        raise FormulationError(file, "format", f"expected {FORMAT!r}, got {data['format']!r}")
    if data["cost_variant"] not in COSTS:
        raise FormulationError(file, "cost_variant", f"one of {', '.join(COSTS)}")
    if not 1 <= data["horizon"] <= 50 or not (math.isfinite(data["step_s"])
                                               and data["step_s"] > 0):
        raise FormulationError(file, "horizon", "horizon in 1…50 and step_s > 0 expected")
    return data


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` file ``path``, as data only: object arrays are refused,
    never unpickled; a missing or unreadable file is one :class:`FormulationError` line."""
    file = str(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {}
            for name in z.files:
                try:
                    arrays[name] = z[name]
                except ValueError:  # an object array: refused, never unpickled
                    raise FormulationError(file, name, "object arrays are not allowed "
                                                       "(data only)") from None
                if not isinstance(arrays[name], np.ndarray):  # a member with no .npy header
                    raise FormulationError(file, name, "not an .npy array (data only)")
    except FormulationError:
        raise
    except FileNotFoundError:
        raise FormulationError(file, "<file>", "no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise FormulationError(file, "<file>", f"not an .npz archive of arrays ({err})") from None
    return arrays


def _read_arrays(path: Path, horizon: int) -> dict[str, np.ndarray]:
    file = str(path)
    arrays = load_npz(path)
    names = list(arrays)
    for name in names:
        if name not in SCHEMA:
            raise FormulationError(file, name, "unknown array")
    dims: dict[str, int] = {"N": horizon}
    for name, (kind, shape) in SCHEMA.items():
        if name not in arrays:
            raise FormulationError(file, name, "missing array")
        a = arrays[name]
        if a.dtype != DTYPES[kind]:
            raise FormulationError(file, name, f"dtype {a.dtype}, expected {DTYPES[kind]}")
        if a.ndim != len(shape):
            raise FormulationError(file, name, f"shape {a.shape}, expected {len(shape)} axes")
        for axis, want in enumerate(shape):
            if isinstance(want, int) or want in dims:
                size = want if isinstance(want, int) else dims[want]
                if a.shape[axis] != size:
                    raise FormulationError(file, name, f"shape {a.shape}: axis {axis} should "
                                                       f"be {size}")
            else:
                dims[want] = a.shape[axis]
        if kind == "f" and not np.all(np.isfinite(a)):
            raise FormulationError(file, name, "non-finite values")
    if dims["K"] == 0:
        raise FormulationError(file, "t", "no instances")
    if np.any(arrays["nfz_radii"] < 0) or np.any(arrays["occ_radii"] < 0):
        raise FormulationError(file, "nfz_radii", "radii must be ≥ 0")
    return arrays


def load_set(path: str | Path) -> InstanceSet:
    """Read and validate one set directory (or its manifest); see the module docstring.
    Loaded once per process while its files are unchanged (do not modify the arrays)."""
    d = Path(path)
    if d.name == MANIFEST:
        d = d.parent
    stamp = tuple((p.stat().st_mtime_ns, p.stat().st_size) if p.exists() else None
                  for p in (d / MANIFEST, d / ARRAYS))
    return _load_set(d.resolve(), stamp)


@functools.lru_cache(maxsize=32)
def _load_set(d: Path, stamp: Any) -> InstanceSet:
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation

    man_path = d / MANIFEST
    man = _read_manifest(man_path)
    arrays = _read_arrays(d / ARRAYS, man["horizon"])
    mfile = str(man_path)
    if _arrays_hash(arrays) != man["arrays_hash"]:
        raise FormulationError(str(d / ARRAYS), "<file>", "arrays differ from the manifest's "
                                                          "arrays_hash")
    src = man["formulation_path"]
    fpath = find_formulation(src) if "/" not in src else (d / src if not Path(src).is_absolute()
                                                          else Path(src))
    form = load_formulation(fpath)
    if form.content_hash != man["formulation_hash"]:
        raise FormulationError(mfile, "formulation_hash", f"{form.path} has changed since the "
                                                          "set was made")
    scene = Scene.from_world(form.world)
    for name in ("nfz_centers", "nfz_radii", "occ_centers", "occ_radii"):
        mine = np.asarray(getattr(scene, name), float).reshape(-1, *arrays[name].shape[1:])
        if mine.shape != arrays[name].shape or not np.array_equal(mine, arrays[name]):
            raise FormulationError(str(d / ARRAYS), name, "differs from the formulation's world")
    from mpctrack.problem.config import build

    if "terms" in man["cost"]:
        raise FormulationError(mfile, "cost.terms", "user cost terms are not frozen into sets")
    # validated like a formulation's cost table (types and bounds); null = the default
    cost = build(CostOptions, {k: v for k, v in man["cost"].items() if v is not None}, mfile,
                 "cost")
    return InstanceSet(d, man, arrays, form, cost)


def find_sets(paths: list[str]) -> list[Path]:
    """Set directories named by ``paths``: a set, or any directory holding sets below it."""
    out: list[Path] = []
    for p in map(Path, paths):
        if (p / MANIFEST).is_file() or p.name == MANIFEST:
            out.append(p if p.name != MANIFEST else p.parent)
        elif p.is_dir():
            found = sorted(m.parent for m in p.rglob(MANIFEST))
            if not found:
                raise FormulationError(str(p), "<file>", "holds no instance set (manifest.json)")
            out += found
        else:
            raise FormulationError(str(p), "<file>", "no such instance set")
    return list(dict.fromkeys(out))


__all__ = ["COSTS", "InstanceOptions", "InstanceSet", "build_set", "find_sets", "load_set"]
