"""Mixed Nash equilibria of general-sum bimatrix games, from nashpy.

Thesis 6.5.3 looks for pure Nash equilibria (eq. 6.17-6.18, :mod:`.pure`); a general-sum
game may have none, and then only mixed equilibria exist (matching pennies), or it has
pure and mixed ones (Battle of the Sexes: two pure, one mixed at (3/5, 2/5)). Two
classical algorithms, from nashpy (MIT, Knight & Campbell, JOSS 2018) as far as it is
reliable:

* :func:`support_enumeration` - every equilibrium of a non-degenerate game (Nisan et al.
  2007, Algorithm 3.4): for each pair of supports (nashpy's enumeration), solve the
  indifference conditions and keep the profiles that are best responses. The
  indifference solve is ours (:func:`_indifferent`): nashpy's treats a rounding error of
  -2e-17 as a negative probability and its final test compares floats with ``==``, so
  it misses mixed equilibria of ordinary float games. Exponential in the game's size.
* :func:`lemke_howson` - one equilibrium by complementary pivoting (Algorithm 3.6),
  nashpy's lexicographic integer pivoting, polynomial per pivot.

Conventions are the package's (:mod:`mpctrack.games.solvers`): ``A[i, j]`` is the row
player's payoff, ``B[i, j]`` the column player's, both maximise. Every returned profile is
checked here to be an equilibrium to within ``tol`` (no pure strategy gains more than
``tol`` over the mixed one, for either player); a profile nashpy returns that fails the
check is never returned: :func:`lemke_howson` tries the next initial label, then falls
back to the enumeration (and says so in ``status``).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import replace
from math import comb

import numpy as np

from mpctrack.games.solvers._checks import as_pair, check_positive_int
from mpctrack.games.solvers.result import GameSolution, GameSolverError

__all__ = ["equilibrium_gaps", "lemke_howson", "support_enumeration", "support_pairs"]

MAX_SUPPORT_PAIRS = 1 << 20  # support enumeration refuses larger games (use lemke_howson)


def _tol(A: np.ndarray, B: np.ndarray, tol: float | None) -> float:
    if tol is not None:
        return float(tol)
    return 1e-9 * max(1.0, float(np.abs(A).max()), float(np.abs(B).max()))


def equilibrium_gaps(A: object, B: object, x: object, y: object) -> tuple[float, float]:
    """``(max_i (A y)_i - x^T A y, max_j (x^T B)_j - x^T B y)``: what each player gains
    at most by deviating from the mixed profile ``(x, y)``; both are 0 at a Nash
    equilibrium (and never negative for probability vectors)."""
    A_arr, B_arr = as_pair(A, B)
    xv, yv = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if xv.shape != (A_arr.shape[0],) or yv.shape != (A_arr.shape[1],):
        raise ValueError(f"strategies of shapes {xv.shape} and {yv.shape} do not fit a "
                         f"{A_arr.shape} game")
    ay, xb = A_arr @ yv, xv @ B_arr
    return float(ay.max() - xv @ ay), float(xb.max() - xb @ yv)


def _verified(A: np.ndarray, B: np.ndarray, x: object, y: object, tol: float
              ) -> tuple[np.ndarray, np.ndarray] | None:
    """``(x, y)`` cleaned (tiny negatives clipped, renormalised) when it is a probability
    profile and an equilibrium to within ``tol``; else None."""
    try:
        xv = np.asarray(x, dtype=float).ravel()
        yv = np.asarray(y, dtype=float).ravel()
    except (TypeError, ValueError):
        return None
    if xv.shape != (A.shape[0],) or yv.shape != (A.shape[1],):
        return None
    if not (np.all(np.isfinite(xv)) and np.all(np.isfinite(yv))):
        return None
    if xv.min() < -tol or yv.min() < -tol:
        return None
    xv, yv = np.clip(xv, 0.0, None), np.clip(yv, 0.0, None)
    if abs(xv.sum() - 1.0) > 1e-6 or abs(yv.sum() - 1.0) > 1e-6:
        return None
    xv, yv = xv / xv.sum(), yv / yv.sum()
    gap_row, gap_col = equilibrium_gaps(A, B, xv, yv)
    if gap_row > tol or gap_col > tol:
        return None
    return xv, yv


def _solution(A: np.ndarray, B: np.ndarray, x: np.ndarray, y: np.ndarray, iterations: int,
              t0: float) -> GameSolution:
    support = (tuple(int(i) for i in np.flatnonzero(x > 0)),
               tuple(int(j) for j in np.flatnonzero(y > 0)))
    return GameSolution((x, y), (float(x @ A @ y), float(x @ B @ y)), "nash", iterations,
                        time.perf_counter() - t0, support=support)


def _indifferent(M: np.ndarray, rows: tuple[int, ...], cols: tuple[int, ...], tol: float
                 ) -> np.ndarray | None:
    """The mixed strategy on ``cols`` that makes the opponent (payoffs ``M``, rows = its
    strategies) indifferent among ``rows``: ``M[rows][:, cols] q = u·1``, ``Σ q = 1``;
    None when that system has no unique solution with ``q ≥ -tol``.

    nashpy's own indifference step rejects a probability of ``-2e-17`` as negative (and
    then misses equilibria of ordinary float games), hence this tolerant version."""
    sub = M[np.ix_(rows, cols)]
    k, c = sub.shape
    # unknowns (q_1 … q_c, u): sub q - u = 0 (k rows), Σ q = 1
    lhs = np.zeros((k + 1, c + 1))
    lhs[:k, :c], lhs[:k, c], lhs[k, :c] = sub, -1.0, 1.0
    rhs = np.zeros(k + 1)
    rhs[k] = 1.0
    sol, _, rank, _ = np.linalg.lstsq(lhs, rhs, rcond=None)
    if rank < c + 1 or not np.allclose(lhs @ sol, rhs, atol=1e-9):
        return None
    q = sol[:c]
    if q.min() < -tol:
        return None
    out = np.zeros(M.shape[1])
    out[list(cols)] = np.clip(q, 0.0, None)
    return out


def support_pairs(shape: tuple[int, int], non_degenerate: bool = False) -> int:
    """How many support pairs :func:`support_enumeration` examines for a game of
    ``shape``: every pair of non-empty supports, or only equal-sized ones when
    ``non_degenerate``."""
    m, n = shape
    if non_degenerate:
        return sum(comb(m, k) * comb(n, k) for k in range(1, min(m, n) + 1))
    return (2 ** m - 1) * (2 ** n - 1)


def support_enumeration(A: object, B: object, *, non_degenerate: bool = False,
                        tol: float | None = None,
                        max_pairs: int = MAX_SUPPORT_PAIRS) -> list[GameSolution]:
    """All Nash equilibria found by support enumeration (nashpy), each a
    :class:`GameSolution` with ``status="nash"``, ``strategies=(x, y)``,
    ``values=(x^T A y, x^T B y)``, ``support`` the two supports and ``iterations`` the
    number of support pairs examined (the same for every entry). Sorted by support size,
    then row-major by supports (nashpy's order). ``non_degenerate=True`` examines only
    equal-sized supports (enough for a non-degenerate game). For a non-degenerate game the
    list is every equilibrium, an odd number of them; a degenerate game (e.g. a continuum
    of equilibria) yields the verified ones nashpy finds. Raises ``ValueError`` for
    invalid input or when more than ``max_pairs`` support pairs would be examined."""
    t0 = time.perf_counter()
    A_arr, B_arr = as_pair(A, B)
    max_pairs = check_positive_int(max_pairs, "max_pairs")
    pairs = support_pairs(A_arr.shape, non_degenerate)
    if pairs > max_pairs:
        raise ValueError(f"support enumeration of a {A_arr.shape} game examines {pairs} "
                         f"support pairs (> max_pairs={max_pairs}); use lemke_howson")
    from nashpy.algorithms.support_enumeration import potential_support_pairs

    eps = _tol(A_arr, B_arr, tol)
    found: list[tuple[np.ndarray, np.ndarray]] = []
    for rows, cols in potential_support_pairs(A_arr, B_arr, non_degenerate=non_degenerate):
        y = _indifferent(A_arr, rows, cols, eps)
        x = None if y is None else _indifferent(B_arr.T, cols, rows, eps)
        ok = None if x is None else _verified(A_arr, B_arr, x, y, eps)
        if ok is not None and not any(np.allclose(ok[0], f[0], atol=1e-9) and
                                      np.allclose(ok[1], f[1], atol=1e-9) for f in found):
            found.append(ok)
    return [_solution(A_arr, B_arr, x, y, pairs, t0) for x, y in found]


def lemke_howson(A: object, B: object, initial_dropped_label: int = 0, *,
                 tol: float | None = None) -> GameSolution:
    """One Nash equilibrium by the Lemke-Howson algorithm (nashpy, lexicographic integer
    pivoting). Labels are ``0 … m+n-1`` (rows first, then columns); the path starts by
    dropping ``initial_dropped_label``. If nashpy's profile is not an equilibrium to
    within ``tol`` (possible on degenerate games), the next labels are tried in turn;
    ``iterations`` counts the labels tried (1 when the first path succeeded).
    ``status="nash"``, ``values=(x^T A y, x^T B y)``. When no label gives a verified
    equilibrium (nashpy's pivoting fails on a few percent of small random float games),
    the first equilibrium of the equal-support enumeration is returned instead, with
    ``status="support_fallback"`` and ``iterations=m+n``, so a caller can count it;
    :class:`GameSolverError` only when that finds none either (a degenerate game too
    large to enumerate). ``ValueError`` for invalid input."""
    t0 = time.perf_counter()
    A_arr, B_arr = as_pair(A, B)
    m, n = A_arr.shape
    if isinstance(initial_dropped_label, bool) or not isinstance(initial_dropped_label,
                                                                  int | np.integer):
        raise ValueError(f"initial_dropped_label must be an integer, got "
                         f"{initial_dropped_label!r}")
    if not 0 <= int(initial_dropped_label) < m + n:
        raise ValueError(f"initial_dropped_label={initial_dropped_label} is out of range "
                         f"for {m + n} labels")
    eps = _tol(A_arr, B_arr, tol)
    if m == 1 or n == 1:  # nashpy's tableaux fail here; one player has no choice
        x, y = np.zeros(m), np.zeros(n)
        if m == 1:
            x[0], y[int(np.argmax(B_arr[0]))] = 1.0, 1.0
        else:
            y[0], x[int(np.argmax(A_arr[:, 0]))] = 1.0, 1.0
        return _solution(A_arr, B_arr, x, y, 0, t0)
    import nashpy

    game = nashpy.Game(A_arr, B_arr)
    labels = [(int(initial_dropped_label) + k) % (m + n) for k in range(m + n)]
    for tried, label in enumerate(labels, start=1):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # nashpy's shape warning: verified below
            try:
                x, y = game.lemke_howson(initial_dropped_label=label)
            except (ValueError, IndexError, KeyError, ZeroDivisionError, RuntimeError,
                    np.linalg.LinAlgError):
                continue  # nashpy lost its way (degenerate pivots): next label
        ok = _verified(A_arr, B_arr, x, y, eps)
        if ok is not None:
            return _solution(A_arr, B_arr, ok[0], ok[1], tried, t0)
    if support_pairs((m, n), True) <= MAX_SUPPORT_PAIRS:
        # nashpy's pivoting loses its way on some ordinary float games (its issue #83):
        # the equal-support enumeration (complete for a non-degenerate game) stands in
        found = support_enumeration(A_arr, B_arr, non_degenerate=True, tol=eps)
        if found:
            x, y = found[0].strategies
            sol = _solution(A_arr, B_arr, x, y, m + n, t0)
            return replace(sol, status="support_fallback")
    raise GameSolverError(f"Lemke-Howson found no verified equilibrium of the {A_arr.shape} "
                          f"game from any of its {m + n} initial labels")
