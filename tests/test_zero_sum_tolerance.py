"""The zero-sum solver's verification tolerance tested from both sides by fault injection
(issue 27): cvxpy's solve result is perturbed after the real solve (the row strategy, the
duals that give the column strategy, or the LP's value) by an amount that puts the
checked quantity 10 % inside or 10 % outside the tolerance 1e-6·max(1, max|A|), computed by
hand for the game A = [[2, −1], [−1, 1]] (x* = y* = (0.4, 0.6), v = 0.2):

* x = x* + ε(1, −1): xᵀA = (0.2 + 3ε, 0.2 − 2ε), Ay* = (0.2, 0.2), gap 2ε;
* y = y* + ε(1, −1): Ay = (0.2 + 3ε, 0.2 − 2ε), gap 3ε;
* the column LP's value off by δ: |v_row + v_col| = δ.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from mpctrack.games.solvers import GameSolverError, solve_zero_sum

A = np.array([[2.0, -1.0], [-1.0, 1.0]])
TOL = 2e-6  # 1e-6 · max(1, max|A|)
INSIDE, OUTSIDE = 0.9, 1.1


@pytest.fixture
def perturb(monkeypatch):
    """``perturb({call: (eps_x, eps_y, dv)})``: the k-th LP solved gets its variable x moved
    by eps_x·(1, −1), the duals of its first constraint by eps_y·(1, −1), its value by dv;
    returns the list of solved problems (one per LP)."""
    real = cp.Problem.solve

    def install(moves: dict[int, tuple[float, float, float]]) -> list:
        calls: list = []

        def solve(self, *args, **kwargs):
            out = real(self, *args, **kwargs)
            ex, ey, dv = moves.get(len(calls), (0.0, 0.0, 0.0))
            calls.append(self)
            x = next(v for v in self.variables() if v.shape != ())
            v = next(v for v in self.variables() if v.shape == ())
            g = self.constraints[0]
            x.value = x.value + ex * np.array([1.0, -1.0])
            g.dual_variables[0].value = g.dual_value + ey * np.array([1.0, -1.0])
            v.value = v.value + dv
            return out
        monkeypatch.setattr(cp.Problem, "solve", solve)
        return calls
    return install


def test_the_unperturbed_answer_is_exact_to_far_below_the_tolerance(perturb) -> None:
    calls = perturb({})
    x, y, v = solve_zero_sum(A)
    assert len(calls) == 1
    gap = float((A @ y).max() - (x @ A).min())
    assert 0.0 <= gap < 1e-3 * TOL  # so the perturbations below decide the side
    np.testing.assert_allclose(x, [0.4, 0.6], atol=1e-9)
    assert v == pytest.approx(0.2, abs=1e-9)


def test_row_strategy_just_inside_is_accepted_just_outside_rejected(perturb) -> None:
    eps = INSIDE * TOL / 2
    calls = perturb({0: (eps, 0.0, 0.0)})
    x, _, _ = solve_zero_sum(A)
    assert len(calls) == 1  # accepted as it came
    np.testing.assert_allclose(x, [0.4 + eps, 0.6 - eps], atol=1e-12)
    eps = OUTSIDE * TOL / 2
    calls = perturb({0: (eps, 0.0, 0.0)})
    with pytest.raises(GameSolverError, match=r"not an equilibrium \(gap 2\.2e-06\)"):
        solve_zero_sum(A)
    assert len(calls) == 2  # the column LP was tried, and x is still off


def test_duals_just_inside_are_kept_just_outside_replaced_by_the_column_lp(perturb) -> None:
    eps = INSIDE * TOL / 3
    calls = perturb({0: (0.0, eps, 0.0)})
    _, y, _ = solve_zero_sum(A)
    assert len(calls) == 1
    np.testing.assert_allclose(y, [0.4 + eps, 0.6 - eps], atol=1e-12)
    eps = OUTSIDE * TOL / 3
    calls = perturb({0: (0.0, eps, 0.0)})
    _, y, _ = solve_zero_sum(A)
    assert len(calls) == 2
    np.testing.assert_allclose(y, [0.4, 0.6], atol=1e-9)  # the column LP's own strategy


@pytest.mark.parametrize("side,raises", [(INSIDE, False), (OUTSIDE, True)])
def test_the_column_lps_value_must_match_the_row_lps(perturb, side, raises) -> None:
    calls = perturb({0: (0.0, 1e-3, 0.0), 1: (0.0, 0.0, side * TOL)})
    if raises:
        with pytest.raises(GameSolverError, match="not an equilibrium"):
            solve_zero_sum(A)
    else:
        x, y, v = solve_zero_sum(A)
        np.testing.assert_allclose(y, [0.4, 0.6], atol=1e-9)
        assert v == pytest.approx(0.2, abs=1e-9)
    assert len(calls) == 2


@pytest.mark.parametrize("scale,eps_in", [(10.0, INSIDE * 2e-5 / 20), (0.1, INSIDE * 1e-6 / 0.2)])
def test_the_tolerance_scales_with_the_payoffs_but_not_below_one(perturb, scale, eps_in
                                                                 ) -> None:
    """10·A: tolerance 2e-5, gap 20ε; A/10: tolerance 1e-6 (max(1, 0.2)), gap 0.2ε."""
    calls = perturb({0: (eps_in, 0.0, 0.0)})
    solve_zero_sum(scale * A)
    assert len(calls) == 1
    perturb({0: (eps_in * OUTSIDE / INSIDE, 0.0, 0.0)})
    with pytest.raises(GameSolverError, match="not an equilibrium"):
        solve_zero_sum(scale * A)
