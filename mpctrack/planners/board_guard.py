"""Board game, escape-guarding maximin (beyond the thesis; builds on 6.5.2 and 6.6).

``board-guard`` plays the board game of :mod:`mpctrack.planners.board` (the same board,
cell matrices, realisation and NFZ guard) with one rule of its own: the pursuer picks the
cell whose worst case over the evader's *escape set* is best,

    i* = argmax_i  min_{j ∈ R_r(j_now)}  Z[i, j],      Z = A − v(j)/c,

where A is the pursuer's payoff (eq. 6.6: visibility 6.2, traversability 6.3, proximity
6.4, centre 6.5), Z the strategically equivalent zero-sum game (the evader's P_E of eq.
6.16 is −c·A + u(i) + v(j), so the evader's best reply to i minimises Z[i, ·];
:func:`~mpctrack.games.payoffs.zero_sum_matrix`), and R_r(j_now) the cells the evader
can reach in ``escape_cells`` king moves over its free cells (ground map of 6.13; r = 1
is the 9-cell move set of the local adversarial search, 6.5.2).

How it differs from the thesis's rules:

* utility max (6.5.1) plays against the evader's current cell only: an orbit that sees
  that cell but not the one beside it loses the evader as soon as it steps aside;
* one-ply minimax (Fig. 6.9) lets the evader reply with any cell of the board, most of
  which it cannot reach before the next decision: the pursuer guards hideouts 40 m away;
* local minimax (6.5.2) limits the pursuer as well to its 9 neighbour cells, although it
  flies four times as fast as the evader and re-decides every second.

Here the pursuer may choose any cell of the board (its orbit kept clear of no-fly zones by
``nfz_map``, thesis 6.3) and the evader is limited to where it can actually be by the
time the pursuer is there. ``keep_margin`` adds hysteresis: the UAV keeps the cell it is
playing unless another is better by at least that much (a change of orbit costs seconds
of transit in which the shadow matrix, which assumes the UAV on its orbit, does not hold).
``route_in_view`` realises the choice (6.7, Fig. 6.11) by A* over the cells whose centre,
at the flight altitude, sees the evader's cell, where such a route exists: on the Table 6.2
board the losses left were in transit past the building inside the no-fly zone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mpctrack.games.board import Board, distance_map, visibility
from mpctrack.games.payoffs import BoardGame, pursuer_matrix, zero_sum_matrix
from mpctrack.games.routes import astar
from mpctrack.interfaces import Context, Observation
from mpctrack.planners.board import BoardOptions, BoardPlanner, CellRealiser
from mpctrack.planners.board_model import _cached
from mpctrack.problem.config import option
from mpctrack.problem.registry import register_planner


@dataclass(frozen=True)
class BoardGuardOptions(BoardOptions):
    """Options of ``board-guard``: those of the board planners plus the escape set."""

    escape_cells: int = option(
        "board-guard: the evader's escape set, cells within this many king moves of its "
        "cell over its free cells (1 = the 9-cell moves of 6.5.2)", ge=0, le=10, default=1)
    keep_margin: float = option(
        "board-guard: keep the cell being played unless another one's guarded value is "
        "higher by at least this (payoff units of eq. 6.6; 0 = re-choose every decision)",
        ge=0, default=0.0)
    w_move: float = option(
        "board-guard: weight of the pursuer's own cell term u(i) = w_move·D_uav(i), the "
        "distance map (Fig. 6.6) of the UAV's position: nearer orbits cost less transit "
        "(0 = none)", ge=0, default=0.0)
    route_in_view: bool = option(
        "board-guard: route (6.7, Fig. 6.11) over cells from which the evader's cell is in "
        "view where such a route exists (else over every NFZ-clear cell)", default=False)


def escape_set(board: Board, free: np.ndarray, start: int, radius: int) -> np.ndarray:
    """Cells reachable from ``start`` in at most ``radius`` king moves over ``free`` cells
    (breadth-first; ``start`` itself always included), sorted."""
    reached = {int(start)}
    frontier = [int(start)]
    for _ in range(radius):
        nxt = []
        for c in frontier:
            for n in board.neighbours(c, free):
                if n not in reached:
                    reached.add(n)
                    nxt.append(n)
        frontier = nxt
    return np.array(sorted(reached), dtype=np.int64)


def guarded_values(Z: np.ndarray, escape: np.ndarray, nfz: np.ndarray) -> np.ndarray:
    """``min_{j ∈ escape} Z[i, j]`` for every pursuer cell i, −inf where the orbit of i
    is not clear of no-fly zones (``nfz[i] > 0``)."""
    v = Z[:, escape].min(axis=1)
    return np.where(nfz > 0, -np.inf, v)


class InViewRealiser(CellRealiser):
    """The realisation of 6.7 with a preferred route: A* over the cells from which the
    evader's cell is in view (``in_view``), else, when no such route joins the UAV's cell
    to the goal, over every NFZ-clear cell as :class:`CellRealiser` does."""

    in_view: np.ndarray | None = None

    def _route_from(self, cell: int) -> list[int] | None:
        if self._route[0] != cell and self.in_view is not None:
            strict = self.passable & self.in_view
            strict[[cell, self.goal]] = self.passable[[cell, self.goal]]
            route = astar(self.board, strict, cell, self.goal)
            if route is not None:
                self._route = (cell, route)
        return super()._route_from(cell)


class BoardGuardPlanner(BoardPlanner):
    """One pursuer, the escape-guarding maximin rule (see the module docstring)."""

    def __init__(self, ctx: Context, opts: BoardGuardOptions) -> None:
        super().__init__(ctx, opts, "minimax")
        self.opts: BoardGuardOptions = opts
        if opts.route_in_view:
            self.real = InViewRealiser(ctx, opts, self.k, self.real.orbit)
        self.altitude = ctx.formulation.uavs[self.k].altitude

    def _in_view(self, board: Board, target_xy: np.ndarray) -> np.ndarray:
        """Cells whose centre, at the flight altitude, sees ``target_xy`` (line of sight
        and the camera's range, eq. 6.1 for one evader cell) (m,) bool."""
        c = board.centres
        obs = np.column_stack([c, np.zeros((len(c), 2)), np.full(len(c), self.altitude)])
        return visibility(self.model.world, obs, np.asarray(target_xy, float)[None],
                          self.model.camera)[:, 0]

    def _new_goal(self, board: Board, obs: Observation) -> None:
        """With ``route_in_view``, each play also gives the realisation its view map."""
        if self.opts.route_in_view:
            self.real.in_view = self._in_view(board, obs.target_xy)

    def _choose(self, game: BoardGame, state: np.ndarray, i_now: int, j_now: int
                ) -> tuple[int, dict[str, Any]]:
        o, memo = self.opts, self.model.memo(game)  # what the board alone gives, kept
        A = _cached(memo, "A", lambda: pursuer_matrix(game, o))
        # the evader's best reply minimises Z = A − v(j)/c (strategically zero-sum game);
        # with weights that are not, A itself (the pursuer's own worst case)
        Z = A if self.zero_sum is None else _cached(
            memo, "Z", lambda: zero_sum_matrix(A, game, o, self.zero_sum))
        escape = _cached(memo, ("escape", j_now), lambda: escape_set(
            game.board, game.ground == 0, j_now, o.escape_cells))
        if o.w_move > 0:  # u(i): a pursuer-only term, so the game stays strategically zero-sum
            Z = Z + o.w_move * distance_map(game.board, state[:2])[:, None]
        values = guarded_values(Z, escape, game.nfz)
        if not np.isfinite(values).any():  # no NFZ-clear orbit on the board
            values = Z[:, escape].min(axis=1)
        i = int(np.argmax(values))
        if o.keep_margin > 0 and np.isfinite(values[i_now]) and \
                values[i_now] >= values[i] - o.keep_margin:
            i = i_now
        status = "guard" if self.zero_sum is not None else "guard-own-payoff"
        return i, {"status": status, "cost": float(values[i]), "iterations": len(escape)}


@register_planner("board-guard", BoardGuardOptions,
                  "Board game, maximin over the evader's reachable escape cells (6.5.2, 6.6)")
def _board_guard(ctx: Context, opts: BoardGuardOptions) -> BoardGuardPlanner:
    """Board game, the pursuer's best worst case over the evader's escape set."""
    return BoardGuardPlanner(ctx, opts)


__all__ = ["BoardGuardOptions", "BoardGuardPlanner", "InViewRealiser", "escape_set",
           "guarded_values"]
