"""Issue 27: what every answer of the game-solver comparison goes through
(mpctrack.experiments.game_checks): its regret, the ε-Nash gap of eq. (6.17)-(6.18), and
the tolerance it is held to, by hand on 2 × 2 games."""

from __future__ import annotations

import numpy as np
import pytest

from mpctrack.experiments.game_checks import regret, regret_tol

A = np.array([[3.0, 0.0], [5.0, 1.0]])  # a prisoner's dilemma, the column player's gain
B = np.array([[3.0, 6.0], [0.0, 1.0]])  # for defecting larger than the row player's
E0, E1 = np.array([1.0, 0.0]), np.array([0.0, 1.0])


def test_regret_of_pure_profiles_is_the_larger_deviation_gain() -> None:
    assert regret(A, B, E1, E1) == 0.0  # (1, 1): the equilibrium
    assert regret(A, B, E0, E0) == 3.0  # row gains 5 − 3 = 2, column 6 − 3 = 3
    assert regret(A, B, E0, E1) == 1.0  # row gains 1 − 0 = 1, column none
    assert regret(A, B, E1, E0) == 1.0  # row none, column 1 − 0 = 1


def test_regret_of_a_mixed_profile() -> None:
    h = np.array([0.5, 0.5])
    # row: A·y = (1.5, 3), x·A·y = 2.25, gain 0.75; column: x·B = (1.5, 3.5), 2.5, gain 1
    assert regret(A, B, h, h) == pytest.approx(1.0, abs=1e-15)
    # the players swapped (row plays Bᵀ, column Aᵀ): the same two gains, the same regret
    assert regret(B.T, A.T, h, h) == pytest.approx(1.0, abs=1e-15)
    # Aᵀ for the row: Aᵀ·y = (4, 0.5), gain 1.75; Bᵀ for the column: (4.5, 0.5), gain 2
    assert regret(A.T, B.T, h, h) == pytest.approx(2.0, abs=1e-15)


def test_regret_tolerance_scales_with_the_largest_payoff() -> None:
    assert regret_tol(A, B) == pytest.approx(6e-6, rel=1e-15)
    assert regret_tol(-7.0 * A / 5.0, B / 6.0) == pytest.approx(7e-6, rel=1e-15)
    assert regret_tol(A / 10.0, -9.0 * B / 6.0) == pytest.approx(9e-6, rel=1e-15)
    assert regret_tol(A / 100.0, B / 100.0) == 1e-6  # never below 1e-6
