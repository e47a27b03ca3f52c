"""One QP from our own closed loop on which CasADi 3.8.2's qrqp reports success and leaves the
bounds (issue 23): tests/data/qrqp_lie.npz, found by benchmarks/qp_accuracy.py --save-lie.

The QP is min ½xᵀHx + gᵀx s.t. lbx ≤ x ≤ ubx, lba ≤ Ax ≤ uba, exactly as the RTI step of the
``nmpc`` planner handed it to its QP solver (the same warm start x0, lam_x0, lam_a0); its
reference objective is cvxpy + Clarabel's at tolerance 1e-10."""

from __future__ import annotations

from pathlib import Path

import casadi
import numpy as np
import pytest

LIE = Path(__file__).resolve().parent / "data" / "qrqp_lie.npz"
DEFAULT = "piqp"  # the default recommended by benchmarks/qp_accuracy.py
TOL = 1e-6  # bounds and constraint rows, absolute (issue 23)


def _solve(plugin: str, opts: dict) -> tuple[bool, np.ndarray, dict]:
    d = np.load(LIE)
    sp = {m: casadi.Sparsity.triplet(*(int(v) for v in d[f"{m}_shape"]),
                                     d[f"{m}_rows"].tolist(), d[f"{m}_cols"].tolist())
          for m in ("h", "a")}
    solver = casadi.conic("lie", plugin, sp, {"error_on_fail": False, **opts})
    sol = solver(h=casadi.DM(sp["h"], d["h_vals"]), a=casadi.DM(sp["a"], d["a_vals"]),
                 **{k: d[k] for k in ("g", "lbx", "ubx", "lba", "uba", "x0", "lam_x0",
                                      "lam_a0")})
    return bool(solver.stats()["success"]), np.asarray(sol["x"], float).ravel(), dict(d)


def _check(x: np.ndarray, d: dict) -> tuple[float, float, float]:
    """(bound violation, row violation, objective) of x."""
    h = np.asarray(casadi.DM(casadi.Sparsity.triplet(*(int(v) for v in d["h_shape"]),
                                                     d["h_rows"].tolist(),
                                                     d["h_cols"].tolist()), d["h_vals"]))
    a = np.asarray(casadi.DM(casadi.Sparsity.triplet(*(int(v) for v in d["a_shape"]),
                                                     d["a_rows"].tolist(),
                                                     d["a_cols"].tolist()), d["a_vals"]))
    vb = max(np.max(d["lbx"] - x), np.max(x - d["ubx"]), 0.0)
    va = max(np.max(d["lba"] - a @ x, initial=0.0), np.max(a @ x - d["uba"], initial=0.0))
    return float(vb), float(va), float(0.5 * x @ h @ x + d["g"] @ x)


@pytest.mark.skipif(casadi.__version__ != "3.8.2", reason="recorded with CasADi 3.8.2's qrqp")
def test_qrqp_reports_success_outside_the_bounds() -> None:
    ok, x, d = _solve("qrqp", {"print_iter": False, "print_header": False, "print_info": False})
    vb, _, f = _check(x, d)
    assert ok  # it says success …
    assert vb > 1e3 * TOL  # … and leaves the bounds
    assert vb == pytest.approx(float(d["qrqp_bound_violation"]), rel=1e-6)
    assert f < float(d["reference_objective"]) - 1.0  # "better" than optimal: infeasible


def test_the_recommended_default_solves_it() -> None:
    ok, x, d = _solve(DEFAULT, {})
    vb, va, f = _check(x, d)
    assert ok and vb <= TOL and va <= TOL
    f_ref = float(d["reference_objective"])
    assert abs(f - f_ref) <= 1e-4 * max(1.0, abs(f_ref))
