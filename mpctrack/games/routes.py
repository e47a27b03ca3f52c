"""Routes on a board (thesis 6.7, Fig. 6.11): the realisation of a chosen cell as a grid
A* route, and the nearest passable cell to one that is not."""

from __future__ import annotations

import heapq
import math

import numpy as np

from mpctrack.games.board import Board

_SQRT2 = math.sqrt(2.0)


def astar(board: Board, passable: np.ndarray, start: int, goal: int) -> list[int] | None:
    """Shortest 8-connected route of cells ``start → goal`` through ``passable`` cells
    (thesis 6.7, Fig. 6.11), or None.

    Steps cost their length (1 or √2 cells); the heuristic is the octile distance
    (admissible and consistent, so the route is optimal). A diagonal step may not cut the
    corner of an impassable cell. The start cell is allowed even if impassable (the agent
    is already there). A hand-written A*: the board changes at every decision, and
    building a networkx graph per decision costs more than searching this one.
    """
    nx_ = board.nx
    ok = np.asarray(passable, dtype=bool).copy()
    ok[start] = True
    if not ok[goal]:
        return None
    gr, gc = divmod(goal, nx_)

    def h(k: int) -> float:
        r, c = divmod(k, nx_)
        dr, dc = abs(r - gr), abs(c - gc)
        return (dr + dc) + (_SQRT2 - 2.0) * min(dr, dc)

    best = {start: 0.0}
    parent: dict[int, int] = {}
    heap = [(h(start), 0.0, start)]
    done = set()
    while heap:
        _, g, k = heapq.heappop(heap)
        if k in done:
            continue
        if k == goal:
            path = [k]
            while k in parent:
                k = parent[k]
                path.append(k)
            return path[::-1]
        done.add(k)
        r, c = divmod(k, nx_)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if not (dr or dc):
                    continue
                rr, cc = r + dr, c + dc
                if not (0 <= rr < board.ny and 0 <= cc < nx_):
                    continue
                n = rr * nx_ + cc
                if not ok[n] or n in done:
                    continue
                if dr and dc and not (ok[r * nx_ + cc] and ok[rr * nx_ + c]):
                    continue  # no corner cutting
                g2 = g + (_SQRT2 if dr and dc else 1.0)
                if g2 < best.get(n, math.inf) - 1e-12:
                    best[n] = g2
                    parent[n] = k
                    heapq.heappush(heap, (g2 + h(n), g2, n))
    return None


def nearest_passable(board: Board, passable: np.ndarray, k: int) -> int | None:
    """The passable cell closest (Euclidean, then lowest index) to cell ``k``."""
    ok = np.flatnonzero(np.asarray(passable, dtype=bool))
    if not len(ok):
        return None
    d = np.linalg.norm(board.centres[ok] - board.centres[k], axis=1)
    return int(ok[np.argmin(d)])


__all__ = ["astar", "nearest_passable"]
