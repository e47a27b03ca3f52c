"""Issue 26: the double oracle keeps its restricted columns A[:, cols] as a grown block
(zero_sum._RestrictedGame.col_block) instead of gathering them at every iteration: the
block is the fancy index's array (values and memory layout), and the search gives, bit
for bit, what the gathering loop gave."""

from __future__ import annotations

import numpy as np

from mpctrack.games.solvers._checks import argmax
from mpctrack.games.solvers.zero_sum import (
    _IncrementalHighsGame,
    _RestrictedGame,
    double_oracle_search,
)


def test_col_block_is_the_fancy_index() -> None:
    rng = np.random.default_rng(3)
    A = rng.normal(size=(300, 40))
    game = _RestrictedGame(A, None)
    for j in rng.integers(0, 40, 21).tolist():  # past two doublings of the buffer (8, 16)
        game.add_col(j)
        ref = A[:, game.cols]
        block = game.col_block
        assert np.array_equal(block, ref) and block.strides == ref.strides
        y = rng.random(len(game.cols))
        assert (block @ y).tobytes() == (ref @ y).tobytes()


def gathering_double_oracle(A: np.ndarray, tol: float = 1e-9) -> tuple:
    """The loop before issue 26, verbatim but for the result: A[:, cols] gathered anew."""
    m, n = A.shape
    threshold = tol * max(1.0, float(np.abs(A).max()))
    game = _IncrementalHighsGame(A)
    game.add_row(int(np.argmax(A.min(axis=1))))
    game.add_col(int(np.argmin(A.max(axis=0))))
    for iteration in range(1, m + n + 1):
        x_r, y_c, value = game.solve()
        row_payoffs = A[:, game.cols] @ y_c
        col_payoffs = x_r @ A[game.rows, :]
        i_br, j_br = argmax(row_payoffs), int(np.argmin(col_payoffs))
        grow_rows = row_payoffs[i_br] - value > threshold and i_br not in game.rows
        grow_cols = value - col_payoffs[j_br] > threshold and j_br not in game.cols
        if not (grow_rows or grow_cols):
            x, y = np.zeros(m), np.zeros(n)
            x[game.rows], y[game.cols] = x_r, y_c
            return x.tobytes(), y.tobytes(), value, iteration, tuple(game.rows), \
                tuple(game.cols)
        if grow_rows:
            game.add_row(i_br)
        if grow_cols:
            game.add_col(j_br)
    raise AssertionError("no convergence")


def test_double_oracle_equals_the_gathering_loop() -> None:
    rng = np.random.default_rng(26)
    grown = 0
    for shape in [(3, 3), (40, 12), (400, 30), (1500, 25)]:
        for _ in range(3):
            A = rng.normal(size=shape) + rng.normal(size=(1, shape[1]))
            sol = double_oracle_search(A)
            got = (sol.strategies[0].tobytes(), sol.strategies[1].tobytes(), sol.values[0],
                   sol.iterations, *sol.support)
            assert got == gathering_double_oracle(A)
            grown += len(sol.support[1]) > 8
    assert grown  # some supports outgrew the first buffer
