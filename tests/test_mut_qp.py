"""Issue 27: the QP-accuracy benchmark's agreement decision (benchmarks/qp_accuracy.py:
objective, violation, verdict, summarise, choose_default), every number by hand, every
threshold from both sides.

The script is loaded by path as the module ``benchmarks.qp_accuracy`` (the name mutmut
gives the mutants of ``benchmarks/qp_accuracy.py``, so ``benchmarks/mutation.py`` can score
these tests; ``tests/test_qp_accuracy.py`` loads the same file as ``qp_accuracy``)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

NAME = "benchmarks.qp_accuracy"


def _load():  # noqa: ANN202
    if NAME not in sys.modules:
        path = Path(__file__).resolve().parents[1] / "benchmarks" / "qp_accuracy.py"
        spec = importlib.util.spec_from_file_location(NAME, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[NAME] = mod
        spec.loader.exec_module(mod)
    return sys.modules[NAME]


qa = _load()


def qp() -> dict:
    """min ½(2x₁² + 4x₂²) + x₁ − x₂ s.t. 0 ≤ x ≤ 1, 2 ≤ x₁ + x₂ ≤ 3 (bounds and a row)."""
    return {"h": sp.csc_matrix(np.diag([2.0, 4.0])), "g": np.array([1.0, -1.0]),
            "a": sp.csc_matrix([[1.0, 1.0]]), "lbx": np.zeros(2), "ubx": np.ones(2),
            "lba": np.array([2.0]), "uba": np.array([3.0])}


def test_objective_by_hand() -> None:
    assert qa.objective(qp(), np.array([1.0, 2.0])) == 8.0  # ½(2 + 16) + 1 − 2
    assert qa.objective(qp(), np.array([0.5, 0.0])) == 0.75  # ½·0.5 + 0.5


@pytest.mark.parametrize("x, vb, va", [
    ([1.0, 1.0], 0.0, 0.0),
    ([1.5, -0.25], 0.5, 0.75),  # x₁ 0.5 above 1; x₁ + x₂ = 1.25, 0.75 below 2
    ([-0.5, 0.75], 0.5, 1.75),  # x₁ 0.5 below 0
    ([3.0, 1.0], 2.0, 1.0),  # the row 1 above 3
    ([1.0, 1.25], 0.25, 0.0),
])
def test_violation_of_bounds_and_rows(x: list, vb: float, va: float) -> None:
    assert qa.violation(qp(), np.array(x)) == (vb, va)


def test_violation_of_malformed_answers_is_infinite_and_rows_may_be_absent() -> None:
    inf = (math.inf, math.inf)
    assert qa.violation(qp(), np.array([1.0])) == inf
    assert qa.violation(qp(), np.array([1.0, 1.0, 1.0])) == inf
    assert qa.violation(qp(), np.array([np.nan, 1.0])) == inf
    assert qa.violation(qp(), np.array([1.0, -np.inf])) == inf
    assert qa.violation(qp(), [[1.0], [1.0]]) == (0.0, 0.0)  # raveled
    assert qa.violation(qp(), [None, 1.0]) == inf  # a missing entry: read as NaN
    box = dict(qp(), a=sp.csc_matrix((0, 2)), lba=np.zeros(0), uba=np.zeros(0))
    assert qa.violation(box, np.array([0.5, 0.5])) == (0.0, 0.0)
    assert qa.violation(box, np.array([1.125, 0.5])) == (0.125, 0.0)


def test_verdict_feasibility_threshold_both_ways() -> None:
    x = np.array([1.0, 1.25])  # bound violation exactly 0.25, f = ½(2 + 6.25) + 1 − 1.25
    f = 3.875
    v = qa.verdict(qp(), True, x, f, feas_tol=0.25, obj_rtol=1e-9)
    assert v == {"kind": "agree", "bound_violation": 0.25, "row_violation": 0.0,
                 "objective": f, "feasible": True, "objective_agrees": True,
                 "below_reference": False}
    v = qa.verdict(qp(), True, x, f, feas_tol=0.125, obj_rtol=1e-9)
    assert v["kind"] == "unreported" and not v["feasible"] and v["objective_agrees"]
    row = np.array([0.5, 0.5])  # a row violation of 1: the larger of the two counts
    assert qa.verdict(qp(), True, row, 1.0, feas_tol=0.75)["feasible"] is False
    assert qa.verdict(qp(), True, row, 1.0, feas_tol=1.0)["feasible"] is True


def test_verdict_objective_threshold_both_ways_by_hand() -> None:
    x = np.array([1.0, 1.0])  # f = 3; |f_ref| > 1 so the tolerance is |f_ref|/8
    v = qa.verdict(qp(), True, x, 4.0, obj_rtol=0.125)  # |3 − 4| = 1 > 0.5
    assert not v["objective_agrees"] and v["kind"] == "unreported" and v["below_reference"]
    v = qa.verdict(qp(), True, x, 3.5, obj_rtol=0.125)  # 0.5 ≤ 3.5/8 = 0.4375? no
    assert not v["objective_agrees"] and v["below_reference"]
    v = qa.verdict(qp(), True, x, 3.375, obj_rtol=0.125)  # 0.375 ≤ 0.421875
    assert v["objective_agrees"] and v["kind"] == "agree" and not v["below_reference"]
    v = qa.verdict(qp(), True, x, 2.625, obj_rtol=0.125)  # 0.375 ≤ 0.328125? no: above
    assert not v["objective_agrees"] and not v["below_reference"]
    v = qa.verdict(qp(), True, x, 2.75, obj_rtol=0.125)  # 0.25 ≤ 0.34375
    assert v["objective_agrees"]
    # |f_ref| < 1: the tolerance is obj_rtol itself
    y = np.array([1.0, 0.0])  # infeasible (row 1 below 2), f = 2
    v = qa.verdict(qp(), True, y, 2.0, obj_rtol=0.125)
    assert v["objective"] == 2.0 and v["objective_agrees"] and not v["feasible"]
    assert v["kind"] == "unreported" and not v["below_reference"]  # infeasible: never below
    z = np.array([0.0, 0.25])  # f = ½·4·(1/16) − 0.25 = −0.125, bounds fine, row 1.75 off
    assert qa.verdict(qp(), True, z, 0.0, obj_rtol=0.125)["objective_agrees"]
    assert not qa.verdict(qp(), True, z, 0.0078125, obj_rtol=0.125)["objective_agrees"]
    assert qa.verdict(qp(), True, z, 0.0, feas_tol=2.0, obj_rtol=0.0625)["below_reference"]
    assert not qa.verdict(qp(), True, z, 0.0, feas_tol=2.0,
                          obj_rtol=0.125)["below_reference"]


def test_verdict_reported_failures_and_non_finite_answers() -> None:
    x = np.array([1.0, 1.0])
    v = qa.verdict(qp(), False, x, 3.0)
    assert v["kind"] == "reported" and v["feasible"] and v["objective_agrees"]
    v = qa.verdict(qp(), True, np.array([np.nan, 1.0]), 3.0)
    assert v["kind"] == "unreported" and math.isnan(v["objective"])
    assert not v["feasible"] and not v["objective_agrees"] and not v["below_reference"]
    assert v["bound_violation"] == math.inf and v["row_violation"] == math.inf
    v = qa.verdict(qp(), True, [[1.0], [1.0]], 3.0)  # any shape of the right size
    assert v["kind"] == "agree" and v["objective"] == 3.0
    # the defaults: 1e-6 absolute feasibility, 1e-4 relative objective
    assert qa.FEAS_TOL == 1e-6 and qa.OBJ_RTOL == 1e-4
    assert qa.verdict(qp(), True, np.array([1.0, 1.0 + 0.9e-6]), 3.0)["feasible"]
    assert not qa.verdict(qp(), True, np.array([1.0, 1.0 + 1.1e-6]), 3.0)["feasible"]
    assert qa.verdict(qp(), True, x, 3.0 + 2.9e-4)["objective_agrees"]
    assert not qa.verdict(qp(), True, x, 3.0 + 3.1e-4)["objective_agrees"]


def v(kind: str, vb: float = 0.0, va: float = 0.0, feasible: bool = True,
      agrees: bool = True, below: bool = False, t: float | None = None) -> dict:
    out = {"kind": kind, "bound_violation": vb, "row_violation": va, "feasible": feasible,
           "objective_agrees": agrees, "below_reference": below}
    if t is not None:
        out["time_ms"] = t
    return out


def test_summarise_counts_by_hand() -> None:
    tol = qa.FEAS_TOL
    vs = [v("agree", t=1.0), v("agree", t=3.0), None,
          v("unreported", vb=2 * tol, feasible=False, t=2.0),
          v("unreported", va=0.5, vb=tol, feasible=False, agrees=False, t=10.0),
          v("unreported", agrees=False, below=True, t=4.0),
          v("reported", vb=7.0, va=7.0, feasible=False, below=True)]
    s = qa.summarise(vs)
    assert s == {"n": 6, "agree": 2, "agree_share": 2 / 6, "unreported_failures": 3,
                 "reported_failures": 1, "unreported_bound_violations": 1,
                 "unreported_row_violations": 1, "unreported_objective_only": 1,
                 "below_reference": 2, "max_bound_violation_success": 2 * tol,
                 "time_ms_median": 3.0, "time_ms_p95": pytest.approx(8.8)}


def test_summarise_of_nothing() -> None:
    s = qa.summarise([None])
    assert s["n"] == 0 and s["agree"] == 0 and math.isnan(s["agree_share"])
    assert math.isnan(s["time_ms_median"]) and math.isnan(s["time_ms_p95"])
    assert s["max_bound_violation_success"] == 0.0
    # exactly at FEAS_TOL is feasible: not counted as a violation
    s = qa.summarise([v("agree", vb=qa.FEAS_TOL, va=qa.FEAS_TOL)])
    assert s["unreported_bound_violations"] == 0 and s["unreported_row_violations"] == 0
    s = qa.summarise([v("reported", vb=5.0)])
    assert s["max_bound_violation_success"] == 0.0 and s["agree_share"] == 0.0
    assert s["unreported_bound_violations"] == 0


def row(share: float, t: float, unreported: int = 0, n: int = 100) -> dict:
    return {"agree_share": share, "time_ms_median": t, "unreported_failures": unreported,
            "n": n}


def test_choose_default_by_the_stated_rule() -> None:
    summary = {"slow": row(1.0, 10.0), "fast": row(0.99, 4.0), "edge": row(0.995, 8.0),
               "liar": row(1.0, 1.0, unreported=1), "rare": row(0.985, 1.0),
               "local": row(1.0, 1.0), "empty": row(1.0, 0.5, n=0)}
    built = {"slow", "fast", "edge", "liar", "rare", "empty"}
    got = qa.choose_default(summary, built)
    # trusted: no unreported failure, built everywhere, n > 0, share ≥ 0.99 (0.99 itself in)
    assert got["trusted"] == ["edge", "fast", "slow"]
    # fast: median ≤ 2 × the fastest trusted's 4 ms (8 ms itself in, 10 ms out)
    assert got["fast"] == ["edge", "fast"] and got["fastest_trusted_ms"] == 4.0
    assert got["default"] == "edge" and got["rule"] == qa.RULE
    assert qa.MIN_AGREE == 0.99 and qa.FAST_FACTOR == 2.0


def test_choose_default_ties_go_to_the_faster_and_nothing_trusted_is_none() -> None:
    got = qa.choose_default({"a": row(1.0, 3.0), "b": row(1.0, 2.0), "c": row(1.0, 2.5)},
                            {"a", "b", "c"})
    assert got["default"] == "b" and got["fast"] == ["a", "b", "c"]
    got = qa.choose_default({"a": row(0.98, 1.0), "b": row(1.0, 1.0, unreported=2)},
                            {"a", "b"})
    assert got == {"default": None, "rule": qa.RULE, "reason": "no candidate"}
    assert qa.choose_default({}, set())["default"] is None
    # one QP answered (n = 1) is enough to be a candidate; none (n = 0) is not
    assert qa.choose_default({"a": row(1.0, 1.0, n=1)}, {"a"})["default"] == "a"
    assert qa.choose_default({"a": row(1.0, 1.0, n=0)}, {"a"})["default"] is None
