"""Tests written against the survivors of mutation testing (issue 18,
``benchmarks/mutation.py``): each states a property the suite did not pin down before.
References are written here, independently of the code under test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpctrack.games.solvers import GameSolverError, solve_zero_sum
from mpctrack.games.solvers import zero_sum as zs
from mpctrack.sim.metrics import compute_metrics, deterministic, rising_edges


# ------------------------------------------------------------------------ metrics
def entries_by_loop(clearance: np.ndarray) -> int:
    """Times any UAV goes from outside (≥ 0) to inside (< 0) a zone, a run that starts
    inside counting once: a plain loop over steps and UAVs."""
    count = 0
    for u in range(clearance.shape[1]):
        inside = False
        for c in clearance[:, u]:
            if c < 0 and not inside:
                count += 1
            inside = c < 0
    return count


@pytest.mark.parametrize("seed", range(30))
def test_incursions_and_flags_are_counted_once_per_entry(seed: int) -> None:
    """Each entry counts, a long stay inside counts once (not once per step, not once per
    run); flags likewise for the flag margin (5.5.1)."""
    rng = np.random.default_rng(seed)
    k, n = int(rng.integers(1, 40)), int(rng.integers(1, 4))
    clr = rng.choice([-5.0, -0.0 - 1e-9, 0.0, 3.0, 19.999, 20.0, 50.0], size=(k, n))
    vis = rng.random(k) < 0.6
    m = compute_metrics(vis, clr, np.ones(3), dt=0.5, flag_margin=20.0, wall_s=1.0)
    assert m["nfz_incursions"] == entries_by_loop(clr)
    assert m["flags"] == entries_by_loop(clr - 20.0)
    assert rising_edges(clr < 0) == entries_by_loop(clr)
    lost = 0.5 * float(np.sum(~vis))
    assert m["vis_loss_s"] == pytest.approx(lost)
    assert m["visibility_ratio"] == pytest.approx(float(np.mean(vis)))
    assert m["score"] == pytest.approx(100 * lost / (0.5 * k) + m["flags"])
    assert m["min_nfz_clearance_m"] == pytest.approx(float(clr.min()))
    assert m["duration_s"] == pytest.approx(0.5 * k)


def test_rising_edges_edge_cases() -> None:
    assert rising_edges(np.zeros(0, bool)) == 0
    assert rising_edges(np.array([True])) == 1
    assert rising_edges(np.array([False, True, True, False, True])) == 2
    assert rising_edges(np.array([[True, False, True]])) == 2  # one step, three UAVs
    assert rising_edges([0, 1, 0, 1]) == 2  # any truthy array
    assert rising_edges(np.array([0, 2, 0, 3])) == 2  # truthiness, not bits


def test_small_margins_and_short_runs() -> None:
    """Flag margins and run lengths between 0 and 1 (m, s) are not special."""
    vis = [1, 0]  # ints: visibility is truthiness
    nfz = np.array([[0.2], [5.0]])
    occ = np.array([[0.5], [0.2]])  # exactly at the margin is not a flag
    m = compute_metrics(vis, nfz, np.ones(1), dt=0.25, flag_margin=0.5, wall_s=1.0,
                        obstacle_clearance=occ)
    assert m["vis_loss_s"] == pytest.approx(0.25) and m["visibility_ratio"] == 0.5
    assert m["flags"] == 1 and m["thesis_flags"] == 2
    assert m["lost_pct"] == pytest.approx(50.0)
    assert m["score"] == pytest.approx(51.0) and m["score_thesis_flags"] == pytest.approx(52.0)
    zero = compute_metrics(np.ones(2, bool), nfz, np.ones(1), 0.25, 0.0, 1.0,
                           obstacle_clearance=-occ)
    assert zero["flags"] == 0 and zero["thesis_flags"] == 0  # no margin, no flags
    at = compute_metrics(np.ones(3, bool), np.full((3, 1), 9.0), np.ones(1), 1.0, 0.5, 1.0,
                         obstacle_clearance=np.array([[1.0], [0.5], [1.0]]))
    assert at["thesis_flags"] == 0  # touching the margin is not coming closer than it
    empty = compute_metrics(np.zeros(0, bool), np.zeros((0, 1)), np.zeros(0), 1.0, 5.0, 1.0,
                            obstacle_clearance=np.zeros((0, 1)))
    assert empty["lost_pct"] == 0.0 and empty["score_thesis_flags"] == 0.0


def test_flags_off_without_a_margin_and_empty_runs() -> None:
    clr = np.array([[5.0], [-1.0], [5.0]])
    m = compute_metrics(np.ones(3, bool), clr, np.zeros(0), 1.0, 0.0, 2.0)
    assert m["flags"] == 0 and m["nfz_incursions"] == 1
    assert m["score"] == 0.0
    assert m["decision_ms_median"] == 0.0 and m["decision_ms_p95"] == 0.0
    assert m["n_decisions"] == 0
    assert m["realtime_factor"] == pytest.approx(3.0 / 2.0)
    empty = compute_metrics(np.zeros(0, bool), np.zeros((0, 1)), np.zeros(0), 1.0, 5.0, 1.0)
    assert empty["visibility_ratio"] == 0.0 and empty["score"] == 0.0
    assert empty["min_nfz_clearance_m"] is None
    m = compute_metrics(np.ones(2, bool), clr[:2], np.ones(2), 1.0, 0.0, 0.0,
                        counters={"fallbacks": 3})
    assert m["fallbacks"] == 3 and m["realtime_factor"] == pytest.approx(2.0 / 1e-9)


def test_deterministic_drops_exactly_the_timing_keys() -> None:
    m = compute_metrics(np.ones(4, bool), np.full((4, 1), 9.0), np.array([1.0, 2.0]), 0.5,
                        5.0, 0.1)
    d = deterministic(dict(m, wall_s=1.0))
    assert set(m) - set(d) == {"decision_ms_median", "decision_ms_p95", "realtime_factor"}
    assert "wall_s" not in d and d["flags"] == m["flags"]


# ---------------------------------------------------------------- zero-sum solver
def test_equilibrium_gap_is_the_best_response_gap() -> None:
    A = np.array([[3.0, -1.0, 0.5], [-2.0, 4.0, 1.0]])
    x, y = np.array([0.25, 0.75]), np.array([0.2, 0.3, 0.5])
    best_row = max(float(A[i] @ y) for i in range(2))
    best_col = min(float(x @ A[:, j]) for j in range(3))
    assert zs._equilibrium_gap(A, x, y) == pytest.approx(best_row - best_col, abs=1e-15)
    assert zs._gap_tolerance(A) == pytest.approx(4e-6)
    assert zs._gap_tolerance(A / 100) == pytest.approx(1e-6)


@pytest.mark.parametrize("eps", [2e-5, 1e-3])
def test_a_slightly_wrong_equilibrium_is_not_accepted(monkeypatch, eps: float) -> None:
    """Strategies a little off the equilibrium (gap ≥ 2e-5 > the 1e-6 tolerance) from
    both LPs raise: a loosened tolerance would let them through."""
    A = np.array([[2.0, -1.0], [-1.0, 1.0]])  # x* = (0.4, 0.6), y* = (0.4, 0.6), v = 0.2
    off = np.array([0.4 + eps, 0.6 - eps])
    monkeypatch.setattr(zs, "_cvxpy_row_lp", lambda M, solver: (off, off, 0.2))
    assert zs._equilibrium_gap(A, off, off) > zs._gap_tolerance(A)
    with pytest.raises(GameSolverError):
        solve_zero_sum(A)


def test_column_lp_whose_value_disagrees_is_rejected(monkeypatch) -> None:
    """The fallback's value must match the row LP's: equal strategies, values apart."""
    A = np.array([[2.0, -1.0], [-1.0, 1.0]])
    real, calls = zs._cvxpy_row_lp, []

    def wrong(M, solver):
        x, y, v = real(M, solver)
        calls.append(1)
        if len(calls) == 1:
            return x, np.array([1.0, 0.0]), v  # bad duals: forces the column LP
        return x, y, v + 1e-3  # column LP's value off

    monkeypatch.setattr(zs, "_cvxpy_row_lp", wrong)
    with pytest.raises(GameSolverError):
        solve_zero_sum(A)


def test_normalise_clips_and_rejects() -> None:
    np.testing.assert_allclose(zs._normalise(np.array([-0.1, 1.0, 3.0]), "x"),
                               [0.0, 0.25, 0.75])
    for bad in (np.zeros(3), np.array([-1.0, -2.0]), np.array([np.inf, 1.0])):
        with pytest.raises(GameSolverError):
            zs._normalise(bad, "x")


def test_linprog_zero_sum_matches_the_closed_form() -> None:
    """2×2 without a saddle: v = (ad − bc)/(a − b − c + d), x₁ = (d − c)/(a − b − c + d),
    y₁ = (d − b)/(a − b − c + d)."""
    a, b, c, d = 3.0, -2.0, -1.0, 2.0
    x, y, v = zs._linprog_zero_sum(np.array([[a, b], [c, d]]))
    den = a - b - c + d
    assert v == pytest.approx((a * d - b * c) / den, abs=1e-9)
    assert x[0] == pytest.approx((d - c) / den, abs=1e-9)
    assert y[0] == pytest.approx((d - b) / den, abs=1e-9)
    assert math.isclose(x.sum(), 1.0) and math.isclose(y.sum(), 1.0)


def test_linprog_failure_status_raises_even_with_a_point(monkeypatch) -> None:
    """A non-zero linprog status is a failure even when it returns a point."""
    real = zs.linprog

    def limited(*args, **kwargs):
        res = real(*args, **kwargs)
        res.status, res.message = 1, "iteration limit"
        return res

    monkeypatch.setattr(zs, "linprog", limited)
    with pytest.raises(GameSolverError, match="linprog"):
        zs._linprog_zero_sum(np.array([[3.0, -2.0], [-1.0, 2.0]]))


def test_solver_errors_say_what_is_wrong(monkeypatch) -> None:
    """Bad input and solver faults are reported with what failed: the matrix's name, the
    solver asked for, the player whose strategy is invalid, the equilibrium gap."""
    with pytest.raises(ValueError, match=r"^A must be a 2-D array"):
        solve_zero_sum([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"^solver 'NO-SUCH-LP' is not installed; have \["):
        solve_zero_sum(np.eye(2), "NO-SUCH-LP")
    for name in ("x", "y"):
        with pytest.raises(GameSolverError, match=f"invalid mixed strategy for {name}$"):
            zs._normalise(np.zeros(3), name)
    A = np.array([[2.0, -1.0], [-1.0, 1.0]])
    off = np.array([0.5, 0.5])  # not the equilibrium (0.4, 0.6)
    monkeypatch.setattr(zs, "_cvxpy_row_lp", lambda M, solver: (off, off, 0.2))
    with pytest.raises(GameSolverError, match=r"^CLARABEL solution is not an equilibrium "
                                              r"\(gap 0\.5\)$"):
        solve_zero_sum(A, "CLARABEL")


@pytest.mark.parametrize("player", ["x", "y"])
def test_linprog_invalid_strategy_names_the_player(monkeypatch, player: str) -> None:
    """HiGHS returning a zero strategy for one player is reported for that player."""
    real = zs.linprog

    def broken(*args, **kwargs):
        res = real(*args, **kwargs)
        if player == "x":
            res.x[:-1] = 0.0
        else:
            res.ineqlin.marginals[:] = 0.0
        return res

    monkeypatch.setattr(zs, "linprog", broken)
    with pytest.raises(GameSolverError, match=f"invalid mixed strategy for {player}$"):
        zs._linprog_zero_sum(np.array([[3.0, -2.0], [-1.0, 2.0]]))
    real_status = zs.linprog

    def failed(*args, **kwargs):
        res = real_status(*args, **kwargs)
        res.status, res.message = 2, "infeasible (test)"
        return res

    monkeypatch.setattr(zs, "linprog", failed)
    with pytest.raises(GameSolverError, match=r"^scipy linprog\(highs\) failed: infeasible"):
        zs._linprog_zero_sum(np.array([[3.0, -2.0], [-1.0, 2.0]]))


def test_the_solver_asked_for_solves_both_lps(monkeypatch) -> None:
    """solve_zero_sum(A, solver) hands that solver to the row LP and to the column LP of
    the fallback (forced here by wrong duals from the first)."""
    real, used = zs._cvxpy_row_lp, []

    def spy(M, solver):
        used.append(solver)
        x, y, v = real(M, solver)
        return (x, np.array([1.0, 0.0]), v) if len(used) == 1 else (x, y, v)

    monkeypatch.setattr(zs, "_cvxpy_row_lp", spy)
    x, y, v = solve_zero_sum(np.array([[2.0, -1.0], [-1.0, 1.0]]), "CLARABEL")
    assert used == ["CLARABEL", "CLARABEL"]
    assert v == pytest.approx(0.2, abs=1e-6) and y == pytest.approx([0.4, 0.6], abs=1e-6)
