"""General-sum bimatrix equilibria (nashpy) against closed forms, our zero-sum LP and the
exhaustive pure-equilibrium search."""

from __future__ import annotations

import warnings

import nashpy
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack.games import (
    GameSolution,
    equilibrium_gaps,
    lemke_howson,
    pure_nash_equilibria,
    solve_zero_sum,
    support_enumeration,
)

BOS_A = np.array([[3.0, 0.0], [0.0, 2.0]])  # Battle of the Sexes, row player prefers 0
BOS_B = np.array([[2.0, 0.0], [0.0, 3.0]])
PENNIES = np.array([[1.0, -1.0], [-1.0, 1.0]])


def _profiles(solutions: list[GameSolution]) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(s.strategies[0], s.strategies[1]) for s in solutions]


def _contains(solutions: list[GameSolution], x: np.ndarray, y: np.ndarray) -> bool:
    return any(np.allclose(a, x, atol=1e-9) and np.allclose(b, y, atol=1e-9)
               for a, b in _profiles(solutions))


def test_battle_of_the_sexes_has_its_three_equilibria() -> None:
    sols = support_enumeration(BOS_A, BOS_B)
    assert len(sols) == 3
    assert all(isinstance(s, GameSolution) and s.status == "nash" for s in sols)
    # closed form of the mixed one: each player makes the other indifferent,
    # row: 2p = 3(1 - p) -> p = 3/5; column: 3q = 2(1 - q) -> q = 2/5
    assert _contains(sols, np.array([1.0, 0.0]), np.array([1.0, 0.0]))
    assert _contains(sols, np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    assert _contains(sols, np.array([3 / 5, 2 / 5]), np.array([2 / 5, 3 / 5]))
    mixed = next(s for s in sols if s.support == ((0, 1), (0, 1)))
    assert mixed.values == pytest.approx((6 / 5, 6 / 5))  # 3·(3/5)(2/5) + 2·(2/5)(3/5)
    assert mixed.iterations == 9  # (2^2 - 1)^2 support pairs examined
    # every Lemke-Howson path ends at one of the three
    for label in range(4):
        lh = lemke_howson(BOS_A, BOS_B, label)
        assert _contains(sols, *lh.strategies) and lh.iterations == 1


def test_matching_pennies_is_half_half_by_both_methods() -> None:
    sols = support_enumeration(PENNIES, -PENNIES)
    assert len(sols) == 1
    half = np.array([0.5, 0.5])
    for s in (sols[0], lemke_howson(PENNIES, -PENNIES)):
        np.testing.assert_allclose(s.strategies[0], half)
        np.testing.assert_allclose(s.strategies[1], half)
        assert s.values == pytest.approx((0.0, 0.0))


def test_rock_paper_scissors_uniform() -> None:
    A = np.array([[0, -1, 1], [1, 0, -1], [-1, 1, 0]], dtype=float)
    third = np.full(3, 1 / 3)
    (only,) = support_enumeration(A, -A)
    lh = lemke_howson(A, -A, 4)
    for s in (only, lh):
        np.testing.assert_allclose(s.strategies[0], third)
        np.testing.assert_allclose(s.strategies[1], third)


def _generic(ints: np.ndarray, seed: int) -> np.ndarray:
    """Small integer payoffs plus a seeded generic perturbation: non-degenerate with
    probability one, so support enumeration finds every equilibrium."""
    return ints + 0.1 * np.random.default_rng(seed).random(ints.shape)


matrices = st.tuples(st.integers(1, 4), st.integers(1, 4)).flatmap(
    lambda mn: st.lists(st.integers(-5, 5), min_size=mn[0] * mn[1], max_size=mn[0] * mn[1])
    .map(lambda v, mn=mn: np.array(v, dtype=float).reshape(mn)))


@settings(max_examples=30, deadline=None)
@given(matrices, st.integers(0, 2**31))
def test_zero_sum_nashpy_agrees_with_our_lp(ints: np.ndarray, seed: int) -> None:
    A = _generic(ints, seed)
    x_lp, y_lp, v = solve_zero_sum(A)
    tol = 1e-6
    lh = lemke_howson(A, -A)
    sols = support_enumeration(A, -A)
    assert sols, "a finite game has an equilibrium"
    for s in [lh, *sols]:
        x, y = s.strategies
        assert s.values[0] == pytest.approx(v, abs=tol)  # the value is unique
        assert s.values[1] == pytest.approx(-v, abs=tol)
        assert (x @ A).min() >= v - tol  # x guarantees the LP value
        assert (A @ y).max() <= v + tol  # y holds the row player to it
    # and the LP's own profile is an equilibrium of the bimatrix game (A, -A)
    assert max(equilibrium_gaps(A, -A, x_lp, y_lp)) <= tol


@settings(max_examples=40, deadline=None)
@given(matrices, matrices, st.integers(0, 2**31))
def test_general_sum_equilibria_are_verified_and_complete(a: np.ndarray, b: np.ndarray,
                                                          seed: int) -> None:
    if a.shape != b.shape:
        b = np.resize(b, a.shape)
    A, B = _generic(a, seed), _generic(b, seed + 1)
    sols = support_enumeration(A, B)
    assert len(sols) % 2 == 1  # a non-degenerate game has an odd number of equilibria
    for s in sols:
        assert max(equilibrium_gaps(A, B, *s.strategies)) <= 1e-9
        x, y = s.strategies
        assert s.values == pytest.approx((x @ A @ y, x @ B @ y))
    # the pure ones are exactly what the exhaustive eq. (6.17)-(6.18) search finds
    pure = sorted((s.support[0][0], s.support[1][0]) for s in sols
                  if len(s.support[0]) == len(s.support[1]) == 1)
    assert pure == pure_nash_equilibria(A, B)
    lh = lemke_howson(A, B, seed % (A.shape[0] + A.shape[1]))
    assert lh.status in ("nash", "support_fallback") and _contains(sols, *lh.strategies)
    if min(A.shape) > 1:  # an independent method: nashpy's vertex enumeration (qhull)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            vertices = list(nashpy.Game(A, B).vertex_enumeration())
        exact = [(x, y) for x, y in vertices if max(equilibrium_gaps(A, B, x, y)) <= 1e-9]
        for x, y in exact:
            assert _contains(sols, np.clip(x, 0, None), np.clip(y, 0, None))
        distinct = {tuple(np.round(np.concatenate(p), 6)) for p in exact}
        assert len(distinct) == len(sols)


def test_lemke_howson_falls_back_where_nashpy_pivots_astray() -> None:
    # a 5x4 float game on which nashpy's Lemke-Howson returns the same non-equilibrium
    # from every initial label; the enumeration stands in and the status says so
    rng = np.random.default_rng(0)
    m, n = rng.integers(1, 6, 2)
    A = rng.integers(-5, 6, (m, n)) + 1e-3 * rng.random((m, n))
    B = rng.integers(-5, 6, (m, n)) + 1e-3 * rng.random((m, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        x, y = nashpy.Game(A, B).lemke_howson(0)
    assert max(equilibrium_gaps(A, B, x, y)) > 0.1  # nashpy's answer is no equilibrium
    lh = lemke_howson(A, B)
    assert lh.status == "support_fallback" and lh.iterations == m + n
    assert max(equilibrium_gaps(A, B, *lh.strategies)) <= 1e-9


def test_degenerate_game_returns_only_verified_equilibria() -> None:
    # every profile of the all-zero game is an equilibrium; whatever nashpy enumerates
    # must pass the check, and Lemke-Howson (lexicographic pivoting) still terminates
    Z = np.zeros((3, 2))
    sols = support_enumeration(Z, Z)
    assert sols and all(max(equilibrium_gaps(Z, Z, *s.strategies)) == 0.0 for s in sols)
    assert max(equilibrium_gaps(Z, Z, *lemke_howson(Z, Z).strategies)) == 0.0
    # a degenerate game with a pure equilibrium reached along a tie
    A = np.array([[1.0, 1.0], [0.0, 0.0]])
    B = np.array([[1.0, 1.0], [0.0, 1.0]])
    lh = lemke_howson(A, B)
    assert max(equilibrium_gaps(A, B, *lh.strategies)) <= 1e-12


def test_bad_input_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="same shape"):
        support_enumeration(np.eye(2), np.eye(3))
    with pytest.raises(ValueError, match="out of range"):
        lemke_howson(BOS_A, BOS_B, 4)
    with pytest.raises(ValueError, match="finite"):
        lemke_howson([[np.nan]], [[0.0]])
    with pytest.raises(ValueError, match="max_pairs"):
        support_enumeration(np.zeros((12, 12)), np.zeros((12, 12)), max_pairs=1000)
