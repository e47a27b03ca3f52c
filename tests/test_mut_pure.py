"""Issue 27: the pure-equilibrium verification of the board solvers
(mpctrack.games.solvers.pure: pure_nash_equilibria, eq. (6.17)-(6.18), and one tabu step's
"is this profile an equilibrium" check and move, thesis 6.5.3) against a plain-loop
definition and hand-built 3 × 3 games."""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np
import pytest

from mpctrack.games.solvers.pure import (
    _best_non_tabu_neighbour,
    _fetch_of,
    _MatrixLookup,
    _PayoffCache,
    _tabu_move,
    pure_nash_equilibria,
)


def brute(A: np.ndarray, B: np.ndarray) -> list[tuple[int, int]]:
    """(i, j) with A[i, j] ≥ every A[i', j] and B[i, j] ≥ every B[i, j'], by loops."""
    m, n = A.shape
    return [(i, j) for i, j in itertools.product(range(m), range(n))
            if all(A[i, j] >= A[k, j] for k in range(m))
            and all(B[i, j] >= B[i, k] for k in range(n))]


def test_pure_equilibria_equal_the_plain_definition_with_ties() -> None:
    rng = np.random.default_rng(7)
    found = 0
    for shape in [(1, 1), (1, 3), (3, 1), (2, 2), (3, 3), (2, 4), (4, 3)]:
        for _ in range(40):
            A = rng.integers(0, 3, shape).astype(float)  # few values: many ties
            B = rng.integers(-1, 2, shape).astype(float)
            got = pure_nash_equilibria(A, B)
            assert got == brute(A, B)
            assert all(type(i) is int and type(j) is int for i, j in got)
            found += len(got)
    assert found > 100


def test_pure_equilibria_by_hand() -> None:
    A = [[3.0, 0.0], [5.0, 1.0]]  # prisoner's dilemma: only (1, 1)
    B = [[3.0, 5.0], [0.0, 1.0]]
    assert pure_nash_equilibria(A, B) == [(1, 1)]
    assert pure_nash_equilibria([[1.0, -1.0], [-1.0, 1.0]],
                                [[-1.0, 1.0], [1.0, -1.0]]) == []  # matching pennies
    ones = np.ones((2, 3))
    assert pure_nash_equilibria(ones, ones) == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1),
                                                (1, 2)]
    with pytest.raises(ValueError):
        pure_nash_equilibria(np.ones((2, 2)), np.ones((2, 3)))


def cache(A, B) -> _PayoffCache:  # noqa: ANN001
    A, B = np.asarray(A, float), np.asarray(B, float)
    return _PayoffCache(A.shape, _fetch_of(_MatrixLookup(A, B)), None)


# rows: the pursuer's strategies; A[i, j] its payoff, B[i, j] the evader's
A3 = [[0.0, 2.0, 1.0], [4.0, 0.0, 0.0], [1.0, 3.0, 0.0]]
B3 = [[1.0, 0.0, 5.0], [0.0, 2.0, 1.0], [2.0, 0.0, 0.0]]


def test_a_tabu_step_verifies_an_equilibrium_on_the_full_row_and_column() -> None:
    A = np.array(A3)
    B = np.array(B3)
    eq = brute(A, B)
    for i, j in itertools.product(range(3), range(3)):
        c = cache(A, B)
        nxt, is_ne = _tabu_move(c, (i, j), deque())
        assert is_ne is ((i, j) in eq)
        if is_ne:
            assert nxt == (i, j)
        # it read A's column j and B's row i, every cell once: 3 + 3 − 1 cells
        assert c.evaluations == 5
        assert c.known[:, j].all() and c.known[i, :].all() and c.known.sum() == 5


def test_a_tabu_step_moves_to_the_larger_best_response_gain() -> None:
    A, B = np.array(A3), np.array(B3)
    # at (0, 0): the row player's best response is row 1 (gain 4 − 0 = 4), the column
    # player's column 2 (gain 5 − 1 = 4): equal gains, the row player moves first
    assert _tabu_move(cache(A, B), (0, 0), deque()) == ((1, 0), False)
    # at (0, 1): row gain 3 − 2 = 1 (row 2), column gain 5 − 0 = 5 (column 2): the larger
    assert _tabu_move(cache(A, B), (0, 1), deque()) == ((0, 2), False)
    # the row player's move tabu: the column player's
    assert _tabu_move(cache(A, B), (0, 0), deque([(1, 0)])) == ((0, 2), False)
    # at (1, 1): row gain 3 − 0 = 3 (to row 2), column gain 2 − 2 = 0: the row player
    assert _tabu_move(cache(A, B), (1, 1), deque()) == ((2, 1), False)
    # at (2, 1): row gain 0 (row 2 is best in column 1), column gain 2 − 0 = 2 (column 0)
    assert _tabu_move(cache(A, B), (2, 1), deque()) == ((2, 0), False)
    # the only improving move tabu: the best non-tabu deviation, though it loses
    # (from (2, 1), column 0 tabu: rows 0 / 1 of column 1 lose 1 / 3, column 2 of row 2
    # loses 0 for the column player: (2, 2))
    assert _tabu_move(cache(A, B), (2, 1), deque([(2, 0)])) == ((2, 2), False)
    # every neighbour tabu: None
    every = deque([(0, 1), (1, 1), (2, 0), (2, 2)])
    assert _tabu_move(cache(A, B), (2, 1), every) == (None, False)


def test_a_profile_where_only_one_player_can_gain_is_not_an_equilibrium() -> None:
    A = np.array([[1.0, 0.0], [1.0, 0.0]])  # the row player indifferent (gain 0)
    B = np.array([[0.0, 1e-9], [0.0, 0.0]])  # the column player gains 1e-9 at (0, 0)
    assert _tabu_move(cache(A, B), (0, 0), deque()) == ((0, 1), False)
    assert _tabu_move(cache(A, B), (1, 0), deque())[1] is True  # both gains exactly 0
    B = np.array([[0.0, 0.0], [0.0, 0.0]])
    A = np.array([[0.0, 0.0], [1e-9, 0.0]])  # the row player gains 1e-9 at (0, 0)
    assert _tabu_move(cache(A, B), (0, 0), deque()) == ((1, 0), False)


def test_a_tabu_best_response_is_skipped_for_the_other_players() -> None:
    # at (0, 0): the row player's best response (row 1, gain 0.5) is tabu; its second best
    # (row 2, gain 0.45) is no best response: the column player's (gain 0.4) is taken
    A = np.array([[0.0, 0.0], [0.5, 0.0], [0.45, 0.0]])
    B = np.array([[0.0, 0.4], [0.0, 0.0], [0.0, 0.0]])
    assert _tabu_move(cache(A, B), (0, 0), deque([(1, 0)])) == ((0, 1), False)


@pytest.mark.parametrize("col, row, profile, tabu, want", [
    # the row player's best deviation (row 2, gain 4) beats the column player's (1.5)
    ([3.0, 1.0, 5.0, 4.0], [0.0, 1.0, 2.5], (1, 1), [], (2, 1)),
    # ... also when the column player's payoffs are large (its gain 1.5, not 2 + 3.5)
    ([3.0, 1.0, 5.0, 4.0], [0.0, 2.0, 3.5], (1, 1), [], (2, 1)),
    # the column player's best (column 2, gain 3) beats the row player's (2)
    ([3.0, 1.0, 2.0], [0.0, 1.0, 4.0, 3.5], (1, 1), [], (1, 2)),
    # equal gains (2 and 2): the row player's deviation
    ([3.0, 1.0], [0.0, 1.0, 3.0], (1, 1), [], (0, 1)),
    # tabu (0, 1) blocks row 0 for the row player (same column); tabu (1, 2) blocks
    # column 2 for the column player (same row); (2, 0) blocks neither
    ([5.0, 1.0, 3.0], [0.0, 1.0, 9.0, 0.5], (1, 1), [(0, 1), (1, 2), (2, 0)], (2, 1)),
    # every deviation of the row player tabu: the column player's best, though it loses
    ([5.0, 1.0], [0.0, 1.0, 0.5], (1, 1), [(0, 1)], (1, 2)),
])
def test_best_non_tabu_deviation(col: list, row: list, profile: tuple, tabu: list,
                                 want: tuple) -> None:
    got = _best_non_tabu_neighbour(np.array(col), np.array(row), profile, deque(tabu))
    assert got == want
