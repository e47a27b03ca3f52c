"""Strategically zero-sum bimatrix games and their equilibria (thesis 6.5.2-6.5.3).

A bimatrix game ``(A, B)`` (row player maximises ``A``, column player ``B``) is
*strategically zero-sum* (Moulin & Vial 1978) when ``B = -c·A + u(i) + v(j)`` for some
``c > 0`` and vectors ``u``, ``v``: adding a function of the opponent's strategy to a
player's payoff changes none of its best responses, so the game has the Nash equilibria
of the zero-sum game ``Z = A - v(j)/c`` (row maximises, column minimises), found by one LP.
The board game of chapter 6 is of this kind whenever the evader's weights on the shared
terms (visibility 6.2/6.12 and proximity 6.4/6.14) are the pursuer's times one factor c:
the evader's own cell terms (ground 6.13, centre 6.15, stealth 6.8) are ``v(j)``, the
pursuer's own (NFZ 6.3, centre 6.5) are ``u(i)``.  Solving the LP on ``A`` alone, as if
the evader minimised the pursuer's payoff, drops ``v``: the evader would be modelled
hiding inside buildings.

* :func:`zero_sum_equivalent` - detect the form from the matrices and return ``(Z, c)``;
* :func:`bimatrix_equilibrium` - a Nash equilibrium of a general-sum game (nashpy's
  Lemke-Howson, the first equilibrium whose check passes over a few starting labels),
  for weights that are not strategically zero-sum;
* :func:`mixed_equilibrium` - the one entry point: the zero-sum LP when the form holds,
  else the bimatrix equilibrium.
"""

from __future__ import annotations

import warnings

import numpy as np

from mpctrack.games.solvers._checks import argmax
from mpctrack.games.solvers.result import GameSolverError
from mpctrack.games.solvers.zero_sum import double_oracle, sample_mixed, solve_zero_sum

__all__ = ["additive_residual", "bimatrix_equilibrium", "least_regret_profile",
           "mixed_equilibrium", "play_equilibrium", "zero_sum_equivalent"]

Equilibrium = tuple[np.ndarray, np.ndarray, float, str]


def _double_centre(M: np.ndarray) -> np.ndarray:
    return M - M.mean(axis=0, keepdims=True) - M.mean(axis=1, keepdims=True) + M.mean()


def additive_residual(M: np.ndarray) -> float:
    """``max |M - u(i) - v(j)|`` for the best additive fit (0 iff ``M = u(i) + v(j)``)."""
    return float(np.abs(_double_centre(np.asarray(M, dtype=float))).max(initial=0.0))


def zero_sum_equivalent(A: np.ndarray, B: np.ndarray, rtol: float = 1e-9
                        ) -> tuple[np.ndarray, float] | None:
    """``(Z, c)`` with ``B = -c·A + u(i) + v(j)``, ``c > 0``, ``Z = A - v(j)/c`` (the
    column's best responses to any row mix minimise ``Z``, the row's maximise it), or
    None when ``(A, B)`` is not strategically zero-sum within ``rtol`` of its scale."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.shape != B.shape or A.ndim != 2:
        raise ValueError(f"A {A.shape} and B {B.shape} must be matrices of one shape")
    a, b = _double_centre(A), _double_centre(B)
    scale = max(1.0, float(np.abs(A).max()), float(np.abs(B).max()))
    aa = float(np.sum(a * a))
    if aa <= (rtol * scale) ** 2:  # A is additive: its row player ignores the column
        c = 1.0
        if additive_residual(B) > rtol * scale:
            return None
    else:
        c = -float(np.sum(a * b)) / aa  # least-squares factor of b ≈ -c·a
        # c·‖a‖ within rounding of 0: B is additive (its column player ignores the row), and a
        # factor that is rounding noise (+1.7e-16) would give entries of 1e16 in A − v/c
        if c * np.sqrt(aa) <= rtol * scale or float(np.abs(b + c * a).max()) > rtol * scale:
            return None
    v = (B + c * A).mean(axis=0)
    return A - v[None, :] / c, c


def _is_equilibrium(A: np.ndarray, B: np.ndarray, x: np.ndarray, y: np.ndarray,
                    tol: float) -> bool:
    return bool((A @ y).max() - x @ A @ y <= tol and (x @ B).max() - x @ B @ y <= tol)


def bimatrix_equilibrium(A: np.ndarray, B: np.ndarray, labels: int = 8
                         ) -> tuple[np.ndarray, np.ndarray]:
    """A Nash equilibrium ``(x, y)`` of the general-sum game ``(A, B)``: the issue-13
    solver ``mpctrack.games.solvers.bimatrix`` when present, else nashpy's Lemke-Howson
    from the first ``labels`` initial dropped labels, keeping the first profile that
    passes the equilibrium check. Raises :class:`GameSolverError` when none does."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    tol = 1e-6 * max(1.0, float(np.abs(A).max()), float(np.abs(B).max()))
    try:  # the general-sum module of issue 13, when it has landed
        from mpctrack.games.solvers import bimatrix  # type: ignore[attr-defined]
    except ImportError:
        bimatrix = None
    if bimatrix is not None and hasattr(bimatrix, "lemke_howson"):
        try:
            sol = bimatrix.lemke_howson(A, B)
            x, y = (np.asarray(s, float) for s in sol.strategies)
            if _is_equilibrium(A, B, x, y, tol):
                return x, y
        except Exception:  # noqa: BLE001 - fall through to nashpy
            pass
    import nashpy

    game = nashpy.Game(A, B)
    for label in range(min(labels, A.shape[0] + A.shape[1])):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                x, y = game.lemke_howson(initial_dropped_label=label)
        except Exception:  # noqa: BLE001 - nashpy raises assorted errors on degeneracy
            continue
        x, y = np.asarray(x, float), np.asarray(y, float)
        if x.shape == (A.shape[0],) and np.all(np.isfinite(x)) and np.all(np.isfinite(y)):
            x, y = np.clip(x, 0, None), np.clip(y, 0, None)
            if x.sum() > 0 and y.sum() > 0:
                x, y = x / x.sum(), y / y.sum()
                if _is_equilibrium(A, B, x, y, tol):
                    return x, y
    raise GameSolverError("Lemke-Howson found no equilibrium (degenerate game)")


def mixed_equilibrium(A: np.ndarray, B: np.ndarray | None, solver: str = "double-oracle",
                      zero_sum: tuple[np.ndarray, float] | None = None) -> Equilibrium:
    """``(x, y, value, method)``: a mixed Nash equilibrium of ``(A, B)`` and the row
    player's payoff ``x·A·y``. ``method`` is ``"zero-sum"`` (the LP / double oracle on
    the equivalent zero-sum game; ``zero_sum`` may pass ``(Z, c)`` already known) or
    ``"bimatrix"`` (:func:`bimatrix_equilibrium`; ``B`` may be None only with
    ``zero_sum``). Raises :class:`GameSolverError`."""
    A = np.asarray(A, dtype=float)
    eq = zero_sum if zero_sum is not None else zero_sum_equivalent(A, B)
    if eq is not None:
        solve = double_oracle if solver == "double-oracle" else solve_zero_sum
        x, y, _ = solve(eq[0])
        return x, y, float(x @ A @ y), "zero-sum"
    x, y = bimatrix_equilibrium(A, B)
    return x, y, float(x @ A @ y), "bimatrix"


def least_regret_profile(A: np.ndarray, B: np.ndarray) -> tuple[int, int]:
    """The pure profile minimising the larger of the two players' gains from a unilateral
    deviation, max(max_i' A[i', j] − A[i, j], max_j' B[i, j'] − B[i, j]): an
    ε-equilibrium with the least ε (ε = 0 exactly at the pure Nash equilibria of
    eq. 6.17–6.18). Lowest row-major index on ties."""
    regret = np.maximum(A.max(axis=0, keepdims=True) - A, B.max(axis=1, keepdims=True) - B)
    i, j = np.unravel_index(int(np.argmin(regret)), regret.shape)
    return int(i), int(j)


def play_equilibrium(x: np.ndarray, y: np.ndarray, A: np.ndarray, mode: str,
                     rng: np.random.Generator) -> int:
    """The row player's strategy from an equilibrium ``(x, y)``: a sample of ``x``
    (``mode="sample"``) or its best response to ``y`` in ``A`` (``"best-response"``,
    lowest index on ties)."""
    if mode == "best-response":
        return int(argmax(A @ y))
    return sample_mixed(x, rng)
