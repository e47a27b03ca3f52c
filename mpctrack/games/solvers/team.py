"""Utility maximisation (thesis 6.5.1, 6.6.2) and two cooperating pursuers (thesis 6.6):
the hierarchical scheme (eq. 6.19), the cooperative Nash equilibrium (eq. 6.20-6.21) and
the Pareto joint choice (6.6.4).

``A[i, j]``: the row player's payoff (maximised); ties go to the lowest index, row-major
for joint profiles.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from mpctrack.games.solvers._checks import Profile, argmax, as_matrix, as_pair, check_index
from mpctrack.games.solvers.pure import tabu_search
from mpctrack.games.solvers.result import GameSolution

__all__ = ["argmax", "cooperative_nash", "hierarchical_utility_max", "pareto_joint", "utility_max"]


def utility_max(A: object, j_current: int) -> int:
    """Thesis 6.5.1: the row maximising ``A[:, j_current]`` (``argmax(P_P)`` against the
    opponent's *current* strategy); ties go to the lowest row index."""
    A_arr = as_matrix(A, "A")
    j = check_index(j_current, A_arr.shape[1], "j_current")
    return argmax(A_arr[:, j])


def hierarchical_utility_max(team_payoff: object, leader_choice: int) -> int:
    """Thesis 6.6.1-6.6.2, eq. (6.19): hierarchical scheme.  The leader's choice (row of
    ``team_payoff``, e.g. from :func:`utility_max`) is fixed; the follower picks the
    column maximising the team payoff ``team_payoff[leader_choice, :]`` (lowest index on
    ties)."""
    T = as_matrix(team_payoff, "team_payoff")
    return argmax(T[check_index(leader_choice, T.shape[0], "leader_choice"), :])


def pareto_joint(U1: object, U2: object) -> tuple[Profile, bool]:
    """Thesis 6.6.4: the joint choice ``(k1, k2)`` maximising ``U1 + U2`` (first in
    row-major order on ties), and whether it is Pareto-optimal.

    A maximiser of the sum is always Pareto-optimal (a Pareto improvement would raise the
    sum); the flag is nevertheless computed, vectorised, rather than assumed.
    """
    U1_arr, U2_arr = as_pair(U1, U2, ("U1", "U2"))
    flat = int(np.argmax(U1_arr + U2_arr))
    k1, k2 = np.unravel_index(flat, U1_arr.shape)
    u1, u2 = U1_arr[k1, k2], U2_arr[k1, k2]
    dominated = (U1_arr >= u1) & (U2_arr >= u2) & ((U1_arr > u1) | (U2_arr > u2))
    return (int(k1), int(k2)), not bool(dominated.any())


def cooperative_nash(
    U1: object,
    U2: object,
    start: tuple[int, int] | None = None,
    rng: np.random.Generator | None = None,
    **tabu_options: Any,
) -> GameSolution:
    """Thesis 6.6.3, eq. (6.20)-(6.21): cooperative pure Nash equilibrium between
    pursuer 1 (rows, payoff ``U1``) and pursuer 2 (columns, payoff ``U2``), found by the
    same tabu search as 6.5.3 (``tabu_options`` as
    :func:`~mpctrack.games.solvers.pure.tabu_search_lazy`), started from the pursuers'
    current cells ``start``.

    ``status="nash"``: the search's verified equilibrium.  Otherwise ``status="best_joint"``:
    the best joint profile ``argmax U1 + U2`` (:func:`pareto_joint`).  ``iterations`` and
    ``evaluations`` are the tabu search's in both cases.
    """
    t0 = time.perf_counter()
    U1_arr, U2_arr = as_pair(U1, U2, ("U1", "U2"))
    search = tabu_search(U1_arr, U2_arr, start=start, rng=rng, **tabu_options)
    if search.pure is not None:
        return dataclasses.replace(search, time_s=time.perf_counter() - t0)
    profile = pareto_joint(U1_arr, U2_arr)[0]
    return GameSolution.of_pure(
        profile,
        U1_arr.shape,
        (U1_arr[profile], U2_arr[profile]),
        status="best_joint",
        iterations=search.iterations,
        time_s=time.perf_counter() - t0,
        evaluations=search.evaluations,
    )
