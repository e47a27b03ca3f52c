"""Adversarial search (thesis 6.5.2): one-ply minimax of Fig. 6.9 and local alpha-beta.

``A[i, j]`` / ``B[i, j]``: the pursuer's (row) and the evader's (column) payoffs, both
maximised; ties go to the lowest index.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Sequence

import numpy as np

from mpctrack.games.solvers._checks import (
    Profile,
    argmax,
    as_pair,
    check_index,
    check_positive_int,
)
from mpctrack.games.solvers.result import GameSolution

__all__ = ["local_minimax", "minimax_one_ply"]


def minimax_one_ply(A: object, B: object, i_current: int, j_current: int) -> Profile:
    """Thesis 6.5.2, Fig. 6.9: one-ply minimax, evader first.

    The column player (evader) best-replies to the row player's *current* strategy,
    ``j* = argmax_j B[i_current, j]``; the row player (pursuer) then best-responds to that
    speculative choice, ``i* = argmax_i A[i, j*]``.  ``j_current`` is validated but, as in
    Fig. 6.9, does not enter the rule.  Ties go to the lowest index.  Returns ``(i*, j*)``.
    """
    A_arr, B_arr = as_pair(A, B)
    m, n = A_arr.shape
    i_now = check_index(i_current, m, "i_current")
    check_index(j_current, n, "j_current")
    j_star = argmax(B_arr[i_now, :])
    return argmax(A_arr[:, j_star]), j_star


def local_minimax(
    value_fn: Callable[[Hashable, Hashable], float],
    start_p: Hashable,
    start_e: Hashable,
    neighbours: Callable[[Hashable], Sequence[Hashable]],
    depth: int,
    *,
    prune: bool = True,
) -> GameSolution:
    """Thesis 6.5.2 "Local adversarial searching": depth-limited alternating minimax.

    The pursuer (maximiser) moves first from ``start_p``, then the evader (minimiser) from
    ``start_e``, alternating for ``depth`` plies in total (``depth=1``: the pursuer's move
    only; ``depth=2``: pursuer then evader; ...); each node expands only to
    ``neighbours(cell)`` (the thesis's <= 9 cells including staying, obstacles removed -
    both are up to the callable).  ``value_fn(p_cell, e_cell)`` is the pursuer's zero-sum
    value at a leaf; a node whose mover has no moves is treated as a leaf.

    With ``prune=True`` alpha-beta pruning (thesis 2.4, "Adversarial searching") skips
    branches that cannot change the decision; the returned move and value are identical to
    plain minimax (``prune=False``).  Ties between first moves go to the earliest in
    ``neighbours``' order.

    Returns the pursuer's decision only: ``pure == (move,)``, ``values == (minimax
    value,)``, ``strategies`` one-hot over ``neighbours(start_p)`` and ``iterations`` the
    number of tree nodes visited (root and leaves included).
    """
    t0 = time.perf_counter()
    depth = check_positive_int(depth, "depth")
    root_moves = list(neighbours(start_p))
    if not root_moves:
        raise ValueError("neighbours(start_p) returned no moves for the pursuer")
    nodes = 1  # the root

    def search(p: Hashable, e: Hashable, plies: int, alpha: float, beta: float) -> float:
        nonlocal nodes
        nodes += 1
        pursuer_to_move = (depth - plies) % 2 == 0
        moves = list(neighbours(p if pursuer_to_move else e)) if plies else []
        if not moves:
            return float(value_fn(p, e))
        best = -np.inf if pursuer_to_move else np.inf
        for cell in moves:
            if pursuer_to_move:
                best = max(best, search(cell, e, plies - 1, alpha, beta))
                alpha = max(alpha, best)
            else:
                best = min(best, search(p, cell, plies - 1, alpha, beta))
                beta = min(beta, best)
            if prune and alpha >= beta:
                break
        return best

    best_k, best_value = 0, -np.inf
    for k, cell in enumerate(root_moves):
        alpha = best_value if prune else -np.inf
        value = search(cell, start_e, depth - 1, alpha, np.inf)
        if value > best_value:
            best_k, best_value = k, value
    return GameSolution.of_pure(
        (root_moves[best_k],),
        (len(root_moves),),
        (best_value,),
        indices=(best_k,),
        status="minimax",
        iterations=nodes,
        time_s=time.perf_counter() - t0,
    )
