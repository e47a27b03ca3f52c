"""Board games frozen as plain data (issue 24 item 4): the ch. 6 games, solver by solver.

``mpctrack instances ch6-high --games --count 50 --out DIR`` (:func:`freeze_games`) flies
a one-pursuer board planner (thesis 6.5, Fig. 6.1) over a few seeds and keeps ``count``
of the games it poses, each as both players' payoff matrices over the board's cells:
``A[i, j]`` = P_P (eq. 6.6) and ``B[i, j]`` = P_E (eq. 6.16), pursuer cell ``i`` against
evader cell ``j``, exactly as the planner built them at that decision. Beside them, what
the planner's rules read besides the matrices: both players' current cells (the tabu
start of 6.5.3, the utility max of 6.5.1) and the evader's utility against the UAV's
actual position (the minimax row of Fig. 6.9). Provenance per game: flight seed, time;
per set: formulation, its content hash, planner, board size.

A set is a directory holding ``games.npz`` (plain arrays, read with
``allow_pickle=False``) and ``manifest.json``. :func:`load_games` checks every array's
name, dtype, shape and finiteness and every manifest field; anything else is a
:class:`~mpctrack.problem.config.FormulationError` (one line, exit 2 from the CLI).
Nothing in a set is ever executed, and a set needs no formulation to be solved.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.experiments.instances import load_manifest, load_npz
from mpctrack.games.payoffs import evader_matrix, pursuer_matrix, zero_sum_factor
from mpctrack.planners.board import BoardOptions, BoardPlanner
from mpctrack.problem import registry
from mpctrack.problem.config import FormulationError, option, to_plain
from mpctrack.problem.schema import PlannerSpec

FORMAT = "mpctrack-games/1"
MANIFEST, ARRAYS = "manifest.json", "games.npz"
RECORDER = "game-recorder"
ARGS = "<command line>"
FLIGHTS = 5  # flights (seeds) a set's games come from (a choice: five situations each)
DURATION = 120.0  # s per flight (a choice: the ch. 6 quick runs' length)

# name → (dtype kind, shape; K = games, M = pursuer strategies, N = evader strategies)
SCHEMA: dict[str, tuple[str, tuple[str | int, ...]]] = {
    "A": ("f", ("K", "M", "N")), "B": ("f", ("K", "M", "N")),
    "evader_now": ("f", ("K", "N")), "i_now": ("i", ("K",)), "j_now": ("i", ("K",)),
    "t": ("f", ("K",)), "seed": ("i", ("K",)), "play": ("i", ("K",)),
    "board_centre": ("f", ("K", 2)), "uav_state": ("f", ("K", 4)),
}
DTYPES = {"f": np.dtype("<f8"), "i": np.dtype("<i8")}
MANIFEST_TYPES: dict[str, type | tuple[type, ...]] = {
    "format": str, "name": str, "formulation": str, "formulation_path": str,
    "formulation_hash": str, "planner": str, "planner_kind": str, "planner_options": dict,
    "board": dict, "zero_sum_factor": (int, float, type(None)), "made_with": dict,
    "arrays_hash": str,
}


@dataclass(frozen=True)
class GameSet:
    """A loaded, validated set of frozen board games."""

    path: Path
    manifest: dict[str, Any]
    arrays: dict[str, np.ndarray]

    @property
    def name(self) -> str:
        return str(self.manifest["name"])

    @property
    def n(self) -> int:
        return int(self.arrays["A"].shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.arrays["A"].shape[1]), int(self.arrays["A"].shape[2])

    @property
    def key(self) -> str:
        """A hash of the manifest (which holds the arrays' hash)."""
        text = json.dumps(self.manifest, sort_keys=True).encode()
        return hashlib.sha256(text).hexdigest()[:20]

    def game(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of game ``k`` (read-only views)."""
        return self.arrays["A"][k], self.arrays["B"][k]


# ------------------------------------------------------------------- recording
@dataclass(frozen=True)
class RecorderOptions:
    """A board planner variant, flown while the games it poses are recorded."""

    kind: str = option("the board planner's kind", default="board-nash")
    inner: Any = option("its options", default=None)


_RECORDS: list[dict[str, Any]] = []


def _recorder(ctx: Any, opts: RecorderOptions) -> BoardPlanner:
    planner = registry.planners()[opts.kind].factory(ctx, opts.inner)
    if not isinstance(planner, BoardPlanner):
        raise FormulationError(ARGS, "--planner", f"{opts.kind!r} is not a one-pursuer "
                               "board planner")
    choose, decide = planner._choose, planner.decide
    clock = {"t": 0.0}

    def recording_decide(obs: Any) -> Any:
        clock["t"] = float(obs.t)
        return decide(obs)

    def recording_choose(game: Any, state: np.ndarray, i_now: int, j_now: int) -> Any:
        o = planner.opts
        _RECORDS.append({
            "A": pursuer_matrix(game, o), "B": evader_matrix(game, o),
            "evader_now": planner.model.evader_view(game, state),
            "i_now": int(i_now), "j_now": int(j_now), "t": clock["t"],
            "board_centre": np.asarray(game.board.centre, float).copy(),
            "uav_state": np.asarray(state, float).copy(),
        })
        return choose(game, state, i_now, j_now)

    planner.decide, planner._choose = recording_decide, recording_choose
    return planner


def _register_recorder() -> None:
    if RECORDER not in registry.planners(include_internal=True):
        registry.register_planner(RECORDER, RecorderOptions, internal=True,
                                  doc="(internal) a board planner flown by `mpctrack "
                                      "instances --games`")(_recorder)


def _board_spec(form: Any, planner: str | None) -> PlannerSpec:
    """The planner variant ``planner`` (``name[key=value,…]`` allowed), checked to be a
    one-pursuer board planner before anything is flown."""
    from mpctrack.experiments.compare import parse_label

    label = planner or ("nash" if "nash" in form.planners else form.planner)
    name, over = parse_label(label)
    if over:
        if name not in form.planners:
            raise FormulationError(ARGS, "--planner", f"options in brackets need a variant "
                                   f"of the formulation, {name!r} is not one")
        form = form.override({f"planners.{name}.{k}": v for k, v in over.items()})
    spec = form.planner_spec(name)
    entry = registry.planners()[spec.kind]
    if not isinstance(spec.options, BoardOptions) or entry.multi_uav:
        raise FormulationError(ARGS, "--planner", f"{label!r} is not a one-pursuer board "
                               "planner (board-nash, board-minimax, board-utility, "
                               "board-local-minimax, board-mixed)")
    return PlannerSpec(label, spec.kind, spec.options)


def freeze_games(formulation: str, count: int, out: Path, seed: int = 0,
                 planner: str | None = None, *, flights: int = FLIGHTS,
                 duration: float = DURATION) -> Path:
    """Fly ``planner`` (default the formulation's ``nash`` variant) on ``formulation``
    over ``min(flights, count)`` seeds from ``seed`` and freeze ``count`` of the games it
    poses (thesis 6.4.1: A = P_P of eq. 6.6, B = P_E of eq. 6.16), picked at random
    (seeded) plays of each flight, into the set directory ``out``; returns ``out``."""
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation
    from mpctrack.sim.loop import simulate

    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 100000:
        raise FormulationError(ARGS, "--count", f"an integer in 1…100000 expected, got "
                               f"{count!r}")
    form = load_formulation(find_formulation(formulation))
    if len(form.uavs) != 1:
        raise FormulationError(form.path, "uav", "games are frozen from one-UAV formulations")
    spec = _board_spec(form, planner)
    _register_recorder()
    n_flights = min(flights, count)
    per = [count // n_flights + (1 if s < count % n_flights else 0) for s in range(n_flights)]
    rng = np.random.default_rng(seed)
    rows: list[dict[str, Any]] = []
    for s, length in enumerate(per):
        _RECORDS.clear()
        rec = PlannerSpec(spec.name, RECORDER, RecorderOptions(spec.kind, spec.options))
        simulate(form, rec, seed=seed + s, duration=duration)
        if len(_RECORDS) < length:
            raise FormulationError(ARGS, "--count", f"a {duration:g} s flight poses "
                                   f"{len(_RECORDS)} games, fewer than {length}")
        picks = np.sort(rng.choice(len(_RECORDS), size=length, replace=False))
        rows += [dict(_RECORDS[p], seed=seed + s, play=int(p)) for p in picks]
    _RECORDS.clear()
    arrays = {name: np.asarray([r[name] for r in rows],
                               DTYPES[kind]) for name, (kind, _) in SCHEMA.items()}
    o = spec.options
    c = zero_sum_factor(o, o)
    m = int(arrays["A"].shape[1])
    manifest = {
        "name": f"{form.name}·{spec.name}·games",
        "formulation": form.name, "formulation_path": _portable(form.path),
        "formulation_hash": form.content_hash, "planner": spec.name,
        "planner_kind": spec.kind, "planner_options": to_plain(o),
        "board": {"cells": int(o.cells), "cell_size": float(o.cell_size), "strategies": m},
        "zero_sum_factor": None if c is None else float(c),
        "made_with": {"count": count, "seed": seed, "flights": n_flights,
                      "duration": float(duration)},
    }
    return write_games(out, arrays, manifest)


def write_games(out: str | Path, arrays: dict[str, np.ndarray], manifest: dict[str, Any]
                ) -> Path:
    """Write a game set: ``arrays`` by :data:`SCHEMA` (cast to its dtypes), ``manifest``
    every field of :data:`MANIFEST_TYPES` but ``format`` and ``arrays_hash``, which are
    filled in. The set is read back through :func:`load_games` (so a malformed one is
    refused here, not later); returns the set directory."""
    arrays = {k: np.ascontiguousarray(v, DTYPES[SCHEMA[k][0]]) if k in SCHEMA else v
              for k, v in arrays.items()}
    full = {**manifest, "format": FORMAT, "arrays_hash": _arrays_hash(arrays)}
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(d / ARRAYS, **arrays)
    (d / MANIFEST).write_text(json.dumps(full, indent=1, sort_keys=True) + "\n")
    load_games(d)
    return d


def _portable(path: str) -> str:
    from mpctrack.problem.load import formulation_dir

    p = Path(path)
    return p.stem if p.parent.resolve() == formulation_dir().resolve() else str(p)


def _arrays_hash(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# --------------------------------------------------------------------- loading
def is_game_set(path: str | Path) -> bool:
    """Whether ``path`` is a frozen game set (its directory or its manifest), or a
    directory whose sets below it are all game sets; never raises."""
    p = Path(path)
    try:
        if p.name == MANIFEST and p.is_file():
            p = p.parent
        if (p / MANIFEST).is_file():
            data = json.loads((p / MANIFEST).read_text(encoding="utf-8"))
            return isinstance(data, dict) and data.get("format") == FORMAT
        if p.is_dir():
            found = list(p.rglob(MANIFEST))
            return bool(found) and all(is_game_set(f.parent) for f in found)
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return False


def find_game_sets(paths: list[str | Path]) -> list[Path]:
    """Set directories named by ``paths``: a set, or any directory holding sets below."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.name == MANIFEST:
            p = p.parent
        if (p / MANIFEST).is_file():
            out.append(p)
        elif p.is_dir():
            found = sorted(m.parent for m in p.rglob(MANIFEST))
            if not found:
                raise FormulationError(str(p), "<file>", "holds no game set (manifest.json)")
            out += found
        else:
            raise FormulationError(str(p), "<file>", "no such game set")
    return list(dict.fromkeys(out))


def _read_manifest(path: Path) -> dict[str, Any]:
    file = str(path)
    data = load_manifest(path, "a game set")
    if data.get("format") != FORMAT:
        raise FormulationError(file, "format", f"expected {FORMAT!r}, got "
                                               f"{data.get('format')!r}")
    for key, typ in MANIFEST_TYPES.items():
        if key not in data:
            raise FormulationError(file, key, "missing")
        v = data[key]
        if not isinstance(v, typ) or isinstance(v, bool):  # noqa: UP038
            raise FormulationError(file, key, f"expected {getattr(typ, '__name__', 'a number')}"
                                              f", got {type(v).__name__}")
    extra = sorted(set(data) - set(MANIFEST_TYPES))
    if extra:
        raise FormulationError(file, extra[0], "unknown manifest field")
    c = data["zero_sum_factor"]
    if c is not None and not (math.isfinite(c) and c > 0):
        raise FormulationError(file, "zero_sum_factor", "a positive number or null expected")
    return data


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    file = str(path)
    arrays = load_npz(path)
    for name in arrays:
        if name not in SCHEMA:
            raise FormulationError(file, name, "unknown array")
    dims: dict[str, int] = {}
    for name, (kind, shape) in SCHEMA.items():
        if name not in arrays:
            raise FormulationError(file, name, "missing array")
        a = arrays[name]
        if a.dtype != DTYPES[kind]:
            raise FormulationError(file, name, f"dtype {a.dtype}, expected {DTYPES[kind]}")
        if a.ndim != len(shape):
            raise FormulationError(file, name, f"shape {a.shape}, expected {len(shape)} axes")
        for axis, want in enumerate(shape):
            size = want if isinstance(want, int) else dims.setdefault(want, a.shape[axis])
            if a.shape[axis] != size:
                raise FormulationError(file, name, f"shape {a.shape}: axis {axis} should be "
                                                   f"{size}")
        if kind == "f" and not np.all(np.isfinite(a)):
            raise FormulationError(file, name, "non-finite values")
    if dims["K"] == 0 or dims["M"] == 0 or dims["N"] == 0:
        raise FormulationError(file, "A", f"no games (shape {arrays['A'].shape})")
    for name, size in (("i_now", dims["M"]), ("j_now", dims["N"])):
        bad = (arrays[name] < 0) | (arrays[name] >= size)
        if bad.any():
            raise FormulationError(file, name, f"game {int(np.argmax(bad))}: strategy "
                                               f"index out of 0…{size - 1}")
    return arrays


def load_games(path: str | Path) -> GameSet:
    """Read and validate one game set (its directory or its manifest); see the module
    docstring for what is checked."""
    d = Path(path)
    if d.name == MANIFEST:
        d = d.parent
    man = _read_manifest(d / MANIFEST)
    arrays = _read_arrays(d / ARRAYS)
    if _arrays_hash(arrays) != man["arrays_hash"]:
        raise FormulationError(str(d / ARRAYS), "<file>", "arrays differ from the manifest's "
                                                          "arrays_hash")
    board = man["board"]
    m = arrays["A"].shape[1]
    if board.get("strategies") != m or arrays["A"].shape[2] != m:
        raise FormulationError(str(d / MANIFEST), "board.strategies", f"the matrices are "
                               f"{arrays['A'].shape[1:]}, the board says {board.get('strategies')}")
    for a in arrays.values():
        a.setflags(write=False)
    return GameSet(d, man, arrays)


__all__ = ["FORMAT", "GameSet", "find_game_sets", "freeze_games", "is_game_set",
           "load_games", "write_games"]
