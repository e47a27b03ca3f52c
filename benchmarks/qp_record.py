"""Record the QPs that the ``nmpc`` planner's real-time iteration solves, in closed loop.

The RTI step (``solver = "rti"``) is CasADi's ``sqpmethod`` with ``max_iter = 1``: one QP
per decision, built by sqpmethod from the NLP at the shifted iterate (the convexified
Lagrangian Hessian H, the objective gradient g, the constraint Jacobian A and the step
bounds lbx/ubx, lba/uba). We record *that* QP, as the QP solver received it, from outside
the planner: a subclass of :class:`~mpctrack.planners.mpc.nmpc.NMPC` (registered here as
the planner kind ``qp-record``) adds CasADi's ``dump_in`` option to the QP solver's options,
so every call of the inner ``qpsol`` Function writes its inputs as Matrix Market files;
nothing in ``mpctrack/planners/mpc`` is changed, and the closed loop flies the planner's
own answers (its default QP solver). The recorded QPs of one configuration share one
sparsity (the conic Function's), so they are stored as value arrays over one pattern.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from qp_data import QP_FIELDS, pack

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.planners.mpc.nmpc import NMPC, NMPCOptions
from mpctrack.problem import registry
from mpctrack.problem.schema import PlannerSpec

_DUMP_DIR: list[str] = []  # where the next qp-record planner dumps its QPs


@dataclass(frozen=True)
class Source:
    """One closed loop to record from: formulation, its NMPC variant, overrides, length."""

    name: str
    formulation: str
    variant: str
    overrides: tuple[tuple[str, Any], ...]
    duration: float
    keep: int  # QPs kept, evenly spread over the loop
    wind: bool


SOURCES = (
    Source("ch4-static-ms", "ch4-static", "nmpc", (("solver", "rti"),), 60.0, 100, False),
    Source("ch4-line-90-ss", "ch4-line-90", "nmpc",
           (("solver", "rti"), ("transcription", "single-shooting")), 60.0, 100, False),
    Source("ch4-flight-w7-ms", "ch4-flight-test-w7", "nmpc-wind", (), 60.0, 100, True),
    Source("ch5-road-simple-ms", "ch5-road-simple", "nmpc-pred", (("solver", "rti"),),
           150.0, 100, False),
    Source("ch5-road-simple-ss", "ch5-road-simple", "nmpc-pred",
           (("solver", "rti"), ("transcription", "single-shooting")), 150.0, 100, False),
    Source("ch5-wind-w7-ms", "ch5-wind-w7", "nmpc-pred",
           (("solver", "rti"), ("wind", "known")), 150.0, 100, True),
)


class RecordingNMPC(NMPC):
    """The ``nmpc`` planner unchanged, except that its QP solver dumps every input."""

    def _solver_opts(self, opts: NMPCOptions) -> dict[str, Any]:
        so = super()._solver_opts(opts)
        if "qpsol_options" in so:
            so["qpsol_options"] = {**so["qpsol_options"], "dump_in": True,
                                   "dump_dir": _DUMP_DIR[-1] + "/", "dump_format": "mtx"}
        return so


def _factory(ctx: Any, opts: NMPCOptions) -> RecordingNMPC:
    return RecordingNMPC(ctx, opts)


registry.planners()  # the shipped planners first
registry.register_planner("qp-record", NMPCOptions)(_factory)


def read_mtx(path: Path) -> tuple[tuple[int, int], np.ndarray, np.ndarray, np.ndarray]:
    """``(shape, rows, cols, values)`` of a coordinate Matrix Market file (0-based)."""
    lines = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("%")]
    nr, nc, nnz = (int(v) for v in lines[0].split())
    if nnz == 0:
        return (nr, nc), np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    data = np.array([ln.split() for ln in lines[1:1 + nnz]], dtype=object)
    rows = data[:, 0].astype(int) - 1
    cols = data[:, 1].astype(int) - 1
    vals = np.array([float(v) for v in data[:, 2]])
    return (nr, nc), rows, cols, vals


def _dense_vector(path: Path) -> np.ndarray:
    (n, _), rows, _, vals = read_mtx(path)
    out = np.zeros(n)
    out[rows] = vals
    return out


def load_dumps(folder: Path) -> list[dict[str, Any]]:
    """The QPs dumped in ``folder`` (``qpsol.NNNNNN.in.*.mtx``), in call order."""
    stems = sorted({p.name.split(".in.")[0] for p in folder.glob("*.in.h.mtx")})
    qps = []
    for stem in stems:
        qp: dict[str, Any] = {}
        for f in QP_FIELDS:
            path = folder / f"{stem}.in.{f}.mtx"
            if f in ("h", "a"):
                qp[f] = read_mtx(path)
            else:
                qp[f] = _dense_vector(path)
        qps.append(qp)
    return qps


def record(src: Source, seed: int = 0, quick: bool = False) -> dict[str, np.ndarray]:
    """Run ``src``'s closed loop with the QP dump on; ``src.keep`` QPs evenly spread."""
    form = load_formulation(find_formulation(src.formulation))
    base = form.planner_spec(src.variant)
    opts = dataclasses.replace(base.options, **dict(src.overrides))
    spec = PlannerSpec(f"{src.variant}-qp-record", "qp-record", opts)
    duration = src.duration / 4 if quick else src.duration
    with tempfile.TemporaryDirectory() as tmp:
        _DUMP_DIR.append(tmp)
        try:
            simulate(form, spec, seed=seed, duration=duration)
        finally:
            _DUMP_DIR.pop()
        qps = load_dumps(Path(tmp))
    if not qps:
        raise RuntimeError(f"{src.name}: no QP recorded")
    keep = max(1, src.keep // 4) if quick else src.keep
    idx = np.unique(np.linspace(0, len(qps) - 1, min(keep, len(qps))).round().astype(int))
    out = pack([qps[i] for i in idx])
    out["step"] = idx  # the decision each QP comes from
    out["n_recorded"] = np.array(len(qps))
    return out


def save(path: Path, arrays: dict[str, np.ndarray], src: Source) -> None:
    """One configuration's QPs, compressed, with where they come from."""
    meta = {"source": src.name, "formulation": src.formulation, "variant": src.variant,
            "overrides": repr(src.overrides), "wind": str(src.wind)}
    np.savez_compressed(path, **arrays, **{f"meta_{k}": np.array(v) for k, v in meta.items()})


__all__ = ["SOURCES", "Source", "load_dumps", "read_mtx", "record", "save"]
