"""Mixed-strategy equilibria of zero-sum games (thesis 6.5.2: "the minimax solution is
known to be a mixed strategy and for zero sum games is equivalent to the Nash
equilibrium"): one LP (:func:`solve_zero_sum`), the double oracle of McMahan, Gordon &
Blum (ICML 2003) (:func:`double_oracle_search`, :func:`double_oracle`) and
:func:`sample_mixed`.

The game is ``A`` alone: the row player maximises ``x^T A y``, the column player
minimises it.  LP failures raise :class:`GameSolverError`.  cvxpy and highspy are imported
on first use (cvxpy's import alone takes about a second).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
from scipy.optimize import linprog

from mpctrack.games.solvers._checks import argmax, as_matrix, check_positive_int
from mpctrack.games.solvers.result import GameSolution, GameSolverError

__all__ = ["double_oracle", "double_oracle_search", "sample_mixed", "solve_zero_sum"]

Solution = tuple[np.ndarray, np.ndarray, float]


# ------------------------------------------------------------------ one LP


def _normalise(p: np.ndarray, name: str) -> np.ndarray:
    p = np.clip(np.asarray(p, dtype=float).ravel(), 0.0, None)
    total = p.sum()
    if not np.isfinite(total) or total <= 0:
        raise GameSolverError(f"solver returned an invalid mixed strategy for {name}")
    return p / total


def _equilibrium_gap(A: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """``max_i (A y)_i - min_j (x^T A)_j >= 0``; zero exactly at an equilibrium."""
    return float((A @ y).max() - (x @ A).min())


def _gap_tolerance(A: np.ndarray) -> float:
    return 1e-6 * max(1.0, float(np.abs(A).max()))


@contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence file descriptor 1 (C-level prints) for the duration of the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _default_solver() -> str:
    import cvxpy as cp

    return "HIGHS" if "HIGHS" in cp.installed_solvers() else "CLARABEL"


def _cvxpy_row_lp(A: np.ndarray, solver: str) -> Solution:
    """Row player's LP ``max v s.t. A^T x >= v, sum x = 1, x >= 0``; the column player's
    strategy is the dual of ``A^T x >= v`` (LP duality)."""
    import cvxpy as cp

    x, v = cp.Variable(A.shape[0], nonneg=True), cp.Variable()
    guarantee = A.T @ x >= v
    problem = cp.Problem(cp.Maximize(v), [guarantee, cp.sum(x) == 1])
    try:
        with _quiet_stdout():  # HiGHS prints a licence banner once per process
            problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise GameSolverError(f"cvxpy solver {solver} failed: {exc}") from exc
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or x.value is None:
        raise GameSolverError(f"cvxpy solver {solver} returned status {problem.status!r}")
    if guarantee.dual_value is None:
        raise GameSolverError(f"cvxpy solver {solver} returned no dual values")
    return _normalise(x.value, "x"), _normalise(guarantee.dual_value, "y"), float(v.value)


def solve_zero_sum(A: object, solver: str | None = None) -> Solution:
    """Mixed-strategy equilibrium ``(x, y, value)`` of the zero-sum game ``A`` (row player
    maximises ``x^T A y``) by linear programming in cvxpy.

    ``solver`` is any installed cvxpy LP solver; default ``"HIGHS"`` if available, else
    ``"CLARABEL"``.  One LP is solved, the column strategy taken from its duals; the result
    is then checked: ``max_i (A y)_i - min_j (x^T A)_j`` must be ``<= 1e-6 * max(1, |A|)``.
    If the duals fail that check, the column player's LP is solved explicitly; if that also
    fails, :class:`GameSolverError` is raised.  ``x`` and ``y`` are clipped at 0 and
    normalised to sum 1.
    """
    import cvxpy as cp

    A_arr = as_matrix(A, "A")
    solver = _default_solver() if solver is None else solver
    if solver not in cp.installed_solvers():
        raise ValueError(f"solver {solver!r} is not installed; have {cp.installed_solvers()}")
    x, y, value = _cvxpy_row_lp(A_arr, solver)
    if _equilibrium_gap(A_arr, x, y) > _gap_tolerance(A_arr):
        y, _, neg_value = _cvxpy_row_lp(-A_arr.T, solver)  # column player's own LP
        gap = _equilibrium_gap(A_arr, x, y)
        if gap > _gap_tolerance(A_arr) or abs(value + neg_value) > _gap_tolerance(A_arr):
            raise GameSolverError(f"{solver} solution is not an equilibrium (gap {gap:.3g})")
    return x, y, value


def _linprog_zero_sum(A: np.ndarray) -> Solution:
    """The row player's LP in ``scipy.optimize.linprog(method="highs")``, the column
    strategy from the inequality marginals (no cvxpy canonicalisation overhead)."""
    m, n = A.shape
    c = np.zeros(m + 1)
    c[-1] = -1.0  # minimise -v
    a_ub = np.hstack([-A.T, np.ones((n, 1))])  # v - (A^T x)_j <= 0
    a_eq = np.append(np.ones(m), 0.0)[None, :]
    bounds = [(0.0, None)] * m + [(None, None)]
    res = linprog(c, a_ub, np.zeros(n), a_eq, [1.0], bounds=bounds, method="highs")
    if res.status != 0 or res.x is None:
        raise GameSolverError(f"scipy linprog(highs) failed: {res.message}")
    x, y = _normalise(res.x[:m], "x"), _normalise(-res.ineqlin.marginals, "y")
    return x, y, float(-res.fun)


# ------------------------------------------------------------------ double oracle


class _RestrictedGame:
    """The double oracle's restricted game ``A[rows][:, cols]``, re-solved from scratch
    each time by ``solve_fn`` (scipy linprog or :func:`solve_zero_sum`).

    :attr:`col_block` is ``A[:, cols]`` laid out as the fancy index lays it out (each
    column contiguous: Fortran order), so that ``col_block @ y`` is the same BLAS call on
    the same numbers; its columns are stored once each, as rows of a buffer that doubles
    when full, instead of gathered afresh at every iteration (on a team board of 10,000
    rows the gather was most of the double oracle's time)."""

    def __init__(self, A: np.ndarray, solve_fn: Callable[[np.ndarray], Solution] | None) -> None:
        self.A, self.rows, self.cols, self._solve_fn = A, [], [], solve_fn
        self._buf = np.empty((8, A.shape[0]))  # row c: column cols[c] of A

    def add_row(self, i: int) -> None:
        self.rows.append(i)

    def add_col(self, j: int) -> None:
        k = len(self.cols)
        if k == len(self._buf):
            grown = np.empty((2 * k, self.A.shape[0]))
            grown[:k] = self._buf
            self._buf = grown
        self._buf[k] = self.A[:, j]
        self.cols.append(j)

    @property
    def col_block(self) -> np.ndarray:
        """``A[:, cols]`` (a view, Fortran-ordered like the fancy index's result)."""
        return self._buf[:len(self.cols)].T

    def solve(self) -> Solution:
        return self._solve_fn(self.A[np.ix_(self.rows, self.cols)])


class _IncrementalHighsGame(_RestrictedGame):
    """Restricted game kept as ONE HiGHS LP (via ``highspy``) that grows in place.

    LP: minimise ``-v`` s.t. ``sum_r x_r = 1`` (row 0) and ``v - sum_r A[r, c] x_r <= 0``
    for each restricted column ``c``; HiGHS column 0 is ``v``.  A new row strategy is a
    new LP column, a new column strategy a new LP row, and each re-solve warm-starts
    the simplex from the previous basis.  ``y`` is minus the duals of the ``<=`` rows.
    """

    def __init__(self, A: np.ndarray) -> None:
        import highspy

        super().__init__(A, solve_fn=None)
        self._hs, self._inf = highspy, highspy.kHighsInf
        with _quiet_stdout():  # highspy prints a licence banner on the first Highs()
            self._h = highspy.Highs()
        self._h.setOptionValue("output_flag", False)
        none_i, none_f = np.zeros(0, dtype=np.int32), np.zeros(0)
        self._h.addCol(-1.0, -self._inf, self._inf, 0, none_i, none_f)  # v
        self._h.addRow(1.0, 1.0, 0, none_i, none_f)  # sum x = 1

    def add_row(self, i: int) -> None:
        super().add_row(i)
        idx = np.arange(len(self.cols) + 1, dtype=np.int32)
        vals = np.concatenate([[1.0], -self.A[i, self.cols]])
        self._h.addCol(0.0, 0.0, self._inf, idx.size, idx, vals)

    def add_col(self, j: int) -> None:
        super().add_col(j)
        idx = np.arange(len(self.rows) + 1, dtype=np.int32)
        vals = np.concatenate([[1.0], -self.A[self.rows, j]])
        self._h.addRow(-self._inf, 0.0, idx.size, idx, vals)

    def solve(self) -> Solution:
        try:
            self._h.run()
        except Exception as exc:  # noqa: BLE001 - any HiGHS fault is a solver failure
            raise GameSolverError(f"HiGHS raised {type(exc).__name__}: {exc}") from exc
        status = self._h.getModelStatus()
        if status != self._hs.HighsModelStatus.kOptimal:
            raise GameSolverError(f"HiGHS failed: {self._h.modelStatusToString(status)}")
        sol = self._h.getSolution()
        x = _normalise(np.asarray(sol.col_value)[1:], "x")
        y = _normalise(-np.asarray(sol.row_dual)[1:], "y")
        return x, y, float(sol.col_value[0])


def _restricted_game(A: np.ndarray, solver: str | None) -> _RestrictedGame:
    if solver is None:
        return _IncrementalHighsGame(A)
    if solver == "scipy":
        return _RestrictedGame(A, _linprog_zero_sum)
    return _RestrictedGame(A, lambda M: solve_zero_sum(M, solver))


def double_oracle_search(
    A: object, tol: float = 1e-9, max_iter: int | None = None, solver: str | None = None
) -> GameSolution:
    """Double oracle (McMahan, Gordon & Blum, ICML 2003) for the zero-sum game ``A``.

    Starts from the pure maximin row and the pure minimax column; repeatedly solves the
    restricted game on the current supports, computes both players' best responses in the
    FULL game and adds them, until neither best response beats the restricted value by
    more than ``tol * max(1, |A|)`` (or both are already in the supports).  On games whose
    equilibrium has small support (e.g. board games built from distances) this solves a
    few dozen small LPs instead of one ``m x n`` LP.

    Restricted-game LP (``solver``): ``None`` (default) keeps one HiGHS LP through
    ``highspy`` and grows it in place, warm-starting each re-solve - measured about 6x
    faster than re-solving with ``scipy.optimize.linprog(method="highs")`` (``"scipy"``),
    which is itself about 3x faster than cvxpy's per-problem canonicalisation (any cvxpy
    solver name, via :func:`solve_zero_sum`).  Raises :class:`GameSolverError` if
    ``max_iter`` (default ``m + n``: each iteration adds a strategy) is exhausted or the
    final full-game gap ``max_i (A y)_i - min_j (x^T A)_j`` exceeds ``1e-6 * max(1, |A|)``.

    Returns a :class:`GameSolution` with ``strategies=(x, y)`` over the full game,
    ``values=(value, -value)``, ``status="optimal"`` and ``support=(rows, cols)``.
    """
    t0 = time.perf_counter()
    A_arr = as_matrix(A, "A")
    m, n = A_arr.shape
    if not np.isfinite(tol) or tol < 0:
        raise ValueError(f"tol must be a finite non-negative number, got {tol!r}")
    max_iter = check_positive_int(m + n if max_iter is None else max_iter, "max_iter")
    scale = max(1.0, float(np.abs(A_arr).max()))
    threshold = tol * scale
    game = _restricted_game(A_arr, solver)
    game.add_row(int(np.argmax(A_arr.min(axis=1))))  # pure maximin row
    game.add_col(int(np.argmin(A_arr.max(axis=0))))  # pure minimax column
    for iteration in range(1, max_iter + 1):
        x_r, y_c, value = game.solve()
        row_payoffs = game.col_block @ y_c  # every row against y
        col_payoffs = x_r @ A_arr[game.rows, :]  # x against every column
        i_br, j_br = argmax(row_payoffs), int(np.argmin(col_payoffs))
        grow_rows = row_payoffs[i_br] - value > threshold and i_br not in game.rows
        grow_cols = value - col_payoffs[j_br] > threshold and j_br not in game.cols
        if not (grow_rows or grow_cols):
            x, y = np.zeros(m), np.zeros(n)
            x[game.rows], y[game.cols] = x_r, y_c
            gap = float(row_payoffs[i_br] - col_payoffs[j_br])
            if gap > 1e-6 * scale:  # _gap_tolerance(A_arr)
                raise GameSolverError(f"restricted LP inaccurate: equilibrium gap {gap:.3g}")
            return GameSolution(
                strategies=(x, y),
                values=(value, -value),
                status="optimal",
                iterations=iteration,
                time_s=time.perf_counter() - t0,
                support=(tuple(game.rows), tuple(game.cols)),
            )
        if grow_rows:
            game.add_row(i_br)
        if grow_cols:
            game.add_col(j_br)
    raise GameSolverError(f"double oracle did not converge in {max_iter} iterations")


def double_oracle(
    A: object, tol: float = 1e-9, max_iter: int | None = None, solver: str | None = None
) -> Solution:
    """``(x, y, value)`` of the zero-sum game ``A`` by :func:`double_oracle_search` (the
    algorithm and its diagnostics are there)."""
    sol = double_oracle_search(A, tol=tol, max_iter=max_iter, solver=solver)
    return sol.strategies[0], sol.strategies[1], sol.values[0]


def sample_mixed(x: object, rng: np.random.Generator) -> int:
    """Draw a pure strategy from the mixed strategy ``x`` (1-D, non-negative, summing to
    1 within 1e-6) using ``rng``."""
    p = np.asarray(x, dtype=float)
    if p.ndim != 1 or p.size == 0 or not np.all(np.isfinite(p)):
        raise ValueError("x must be a non-empty, finite 1-D probability vector")
    if p.min() < -1e-9 or abs(p.sum() - 1.0) > 1e-6:
        raise ValueError(f"x must be non-negative and sum to 1, got sum {p.sum():.9g}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng)}")
    cdf = np.cumsum(np.clip(p, 0.0, None))
    k = int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right"))
    return min(k, p.size - 1)
