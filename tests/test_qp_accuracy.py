"""benchmarks/qp_accuracy.py: the agreement check, the reference and the plugin path, on tiny
QPs with closed-form answers (issue 23 item 2)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scenarios import load_benchmark

qa = load_benchmark("qp_accuracy")
qd = load_benchmark("qp_data")


def box_qp() -> dict:
    """min ½x² − 2x s.t. 0 ≤ x ≤ 1: x* = 1 (the unconstrained 2 clipped), f* = −1.5."""
    return {"h": sp.csc_matrix([[1.0]]), "g": np.array([-2.0]), "a": sp.csc_matrix((0, 1)),
            "lbx": np.array([0.0]), "ubx": np.array([1.0]), "lba": np.zeros(0),
            "uba": np.zeros(0)}


def row_qp() -> dict:
    """min ½‖x‖² s.t. x₁ + x₂ ≥ 2: x* = (1, 1), f* = 1 (projection onto the half-plane)."""
    return {"h": sp.csc_matrix(np.eye(2)), "g": np.zeros(2), "a": sp.csc_matrix([[1.0, 1.0]]),
            "lbx": np.full(2, -np.inf), "ubx": np.full(2, np.inf), "lba": np.array([2.0]),
            "uba": np.array([np.inf])}


@pytest.mark.parametrize("x, kind", [
    (1.0, "agree"), (1.0 + 0.5e-6, "agree"), (1.0 + 2e-6, "unreported"), (-2e-6, "unreported"),
    (0.5, "unreported")])  # 0.5: feasible, f = −0.875, not the optimum
def test_bound_verdicts_both_ways(x: float, kind: str) -> None:
    v = qa.verdict(box_qp(), True, np.array([x]), -1.5)
    assert v["kind"] == kind
    if x > 1 + 1e-6:  # just outside 1e-6: a failure although the objective agrees
        assert v["objective_agrees"] and not v["feasible"]


@pytest.mark.parametrize("d, kind", [(0.25e-6, "agree"), (1e-6, "unreported")])
def test_row_verdicts_both_ways(d: float, kind: str) -> None:
    """x = (1 − d, 1 − d) leaves x₁ + x₂ ≥ 2 by 2d: inside 1e-6 for d = 0.25e-6, not for 1e-6."""
    v = qa.verdict(row_qp(), True, np.array([1 - d, 1 - d]), 1.0)
    assert v["kind"] == kind
    assert v["row_violation"] == pytest.approx(2 * d, rel=1e-6)


def test_failures_and_non_finite_answers() -> None:
    assert qa.verdict(box_qp(), False, np.array([1.0]), -1.5)["kind"] == "reported"
    v = qa.verdict(box_qp(), True, np.array([np.nan]), -1.5)
    assert v["kind"] == "unreported" and v["bound_violation"] == np.inf
    v = qa.verdict(row_qp(), True, np.array([2.0, 0.0]), 1.0)  # feasible, f = 2: wrong
    assert v["kind"] == "unreported" and v["feasible"] and not v["objective_agrees"]


def test_reference_matches_closed_forms() -> None:
    for qp, x_star, f_star in ((box_qp(), [1.0], -1.5), (row_qp(), [1.0, 1.0], 1.0)):
        usable, x, f = qa.reference(qp)
        assert usable
        np.testing.assert_allclose(x, x_star, atol=1e-7)
        assert f == pytest.approx(f_star, abs=1e-8)


def test_a_lying_plugin_counts_as_unreported_failure() -> None:
    qps, refs = [box_qp(), row_qp()], [(True, -1.5), (True, 1.0)]
    answers = [np.array([1.0]), np.array([1.0, 1.0])]
    honest = qa.summarise(qa.evaluate(lambda qp: (True, answers[len(qp["g"]) - 1], 0.1, "ok"),
                                      qps, refs))
    liar = qa.summarise(qa.evaluate(lambda qp: (True, 2 * answers[len(qp["g"]) - 1], 0.05,
                                                "Solve_Succeeded"), qps, refs))
    quitter = qa.summarise(qa.evaluate(lambda qp: (False, answers[0], 0.01, "failed"),
                                       qps, refs))
    assert (honest["agree_share"], honest["unreported_failures"]) == (1.0, 0)
    assert (liar["agree_share"], liar["unreported_failures"], liar["reported_failures"]) == \
        (0.0, 2, 0)
    assert liar["unreported_bound_violations"] == 1  # x = 2 leaves 0 ≤ x ≤ 1
    assert (quitter["reported_failures"], quitter["unreported_failures"]) == (2, 0)
    # the liar is fast, the quitter faster still (it never lies): neither is the default
    pick = qa.choose_default({"honest": honest, "liar": liar, "quitter": quitter},
                             {"honest", "liar", "quitter"})
    assert pick["default"] == "honest"
    # an unusable reference leaves the QP out of every share
    assert qa.summarise(qa.evaluate(lambda qp: (True, answers[0], 0.1, ""), [box_qp()],
                                    [(False, np.nan)]))["n"] == 0


def _as_dump(qp: dict) -> dict:
    """``qp`` as qp_record.load_dumps returns a dump (shape, rows, cols, values per matrix)."""
    out = {}
    for f in ("h", "a"):
        m = sp.coo_matrix(qp[f])
        out[f] = (m.shape, m.row, m.col, m.data)
    for f in ("g", "lbx", "ubx", "lba", "uba"):
        out[f] = qp[f]
    out["x0"], out["lam_x0"], out["lam_a0"] = (np.zeros(len(qp["g"])), np.zeros(len(qp["g"])),
                                               np.zeros(len(qp["lba"])))
    return out


@settings(max_examples=15, deadline=None)
@given(st.lists(st.tuples(st.floats(0.1, 10), st.floats(-5, 5), st.floats(-2, 0),
                          st.floats(0, 2)), min_size=1, max_size=5))
def test_plugins_and_reference_on_box_qps(rows: list) -> None:
    """Diagonal H, box bounds: x* = clip(−g/h, lb, ub) in closed form; the reference and a
    CasADi plugin through the recorded-QP path (qp_data.pack → qp_list → conic_solver)
    both agree with it."""
    h, g, lb, ub = (np.array(c) for c in zip(*rows, strict=True))
    qp = {"h": sp.csc_matrix(np.diag(h)), "g": g, "a": sp.csc_matrix(np.ones((1, len(h)))),
          "lbx": lb, "ubx": ub, "lba": np.array([-np.inf]), "uba": np.array([np.inf])}
    x_star = np.clip(-g / h, lb, ub)
    f_star = qa.objective(qp, x_star)
    data = qd.pack([_as_dump(qp)] * 2)
    rec = qd.qp_list(data)[1]
    assert qa.objective(rec, x_star) == f_star
    usable, _, f_ref = qa.reference(rec)
    assert usable and f_ref == pytest.approx(f_star, abs=1e-7 * max(1, abs(f_star)))
    ok, x, _, _ = qa.conic_solver("qpoases", data)(rec)
    assert qa.verdict(rec, ok, x, f_star)["kind"] == "agree"
