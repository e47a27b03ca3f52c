"""The board-game planners' discretisation and realisation (thesis 6.3, 6.7), shared by
the rules of :mod:`mpctrack.planners.board` and :mod:`mpctrack.planners.board_guard`:
their options, :class:`CellRealiser` (A* route, L1 law, NFZ guard) and
:class:`BoardModel` (the board around the evader's last seen position, its cell
matrices, and the games kept by board position with a memo of what the rules derive
from each)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import numpy as np

from mpctrack.games import GameSolverError
from mpctrack.games.board import (
    Board,
    ShadowPairs,
    nfz_map,
    proximity_matrix,
    shadow_map,
    strategy_shadow,
)
from mpctrack.games.payoffs import (
    BoardGame,
    EvaderWeights,
    PursuerWeights,
    board_equilibrium,
    build_game,
    evader_utility,
)
from mpctrack.games.routes import astar, nearest_passable
from mpctrack.interfaces import Context
from mpctrack.planners.reactive.guidance import l1_bank_to_point
from mpctrack.planners.safety import GuardOptions, guarded, make_guard
from mpctrack.problem.config import ConfigValueError, option

SHADOW_CACHE = 64  # boards whose strategy shadow matrix a planner keeps
PAIR_CACHE = True  # also keep its entries arena-wide by cell pair (ShadowPairs; same numbers)
# boards whose game, and what the rules derive from it alone, a planner keeps (boards recur:
# 14 distinct in 100 ch6 decisions; 64 kept 5 MiB more resident, past test_long_runs' bound)
GAME_CACHE = 16
T = TypeVar("T")


def _cached(memo: dict[Any, Any], key: Any, make: Callable[[], T]) -> T:
    """``memo[key]``, made by ``make()`` on first use (what a rule derives from one board's
    game alone: the same numbers whenever the board recurs)."""
    if key not in memo:
        memo[key] = make()
    return memo[key]


@dataclass(frozen=True)
class BoardOptions(GuardOptions, PursuerWeights, EvaderWeights):
    """Options of the board-game planners (thesis 6.2–6.7). The evader weights are the
    pursuer's model of the evader's payoff (used by minimax and Nash)."""

    cell_size: float = option("cell side, m (6.9.2: about 5 m)", gt=0, default=5.0)
    cells: int = option("cells per board side (10×10 = 100 cells, Fig. 6.16)", ge=2, le=60,
                        default=10)
    orbit_radius: float | None = option(
        "strategy realised as an orbit of this radius, m (default 1.25·ρ_min; 0 = point "
        "observer over the cell)", ge=0, default=None)
    orbit_samples: int = option("observers per orbit in the shadow matrix", ge=1, le=64,
                                default=6)
    replan_s: float = option("game decision period, s (choice)", gt=0, default=1.0)
    lookahead: float = option("L1 aim distance along the A* route, m", gt=0, default=15.0)
    camera_shadow: bool = option(
        "restrict the shadow maps by the camera's capture zone (Fig. 6.5)", default=True)
    nash_fallback: Literal["epsilon", "minimax", "utility"] = option(
        "board-nash: rule when no pure equilibrium is found — the least-regret pure "
        "profile (ε-equilibrium), one-ply minimax or utility max",
        default="epsilon")
    tabu_steps: int | None = option(
        "board-nash / coop-nash: tabu step budget (default 10·(m+n))", ge=1, default=None)
    tabu_evals: int | None = option(
        "board-nash / coop-nash: payoff evaluation budget (default none)", ge=1, default=None)
    mixed_solver: Literal["double-oracle", "lp"] = option(
        "board-mixed: double oracle (HiGHS) or one cvxpy LP", default="double-oracle")
    mixed_play: Literal["sample", "best-response"] = option(
        "board-mixed / team-mixed: sample the pursuer's equilibrium mix, or play the best "
        "response to the evader's equilibrium mix (lowest cell on ties)", default="sample")
    depth: int = option("board-local-minimax: plies", ge=1, le=6, default=2)

    def __post_init__(self) -> None:
        PursuerWeights.__post_init__(self)
        EvaderWeights.__post_init__(self)
        if self.cells * self.cell_size > 2000:
            raise ConfigValueError("cells", "board wider than 2 km")


# ------------------------------------------------------------------ realisation


class CellRealiser:
    """Thesis 6.7 for one UAV: A* route to the chosen cell, L1 law, NFZ guard.

    Near the chosen cell it orbits it, in the sense the UAV is already turning (the
    shadow matrix assumes clockwise orbits, which only a limited-FOV camera notices).
    """

    def __init__(self, ctx: Context, opts: BoardOptions, uav: int, orbit: float) -> None:
        self.k = uav
        self.ac = ctx.aircraft[uav]
        self.g = ctx.formulation.sim.g
        self.guard = make_guard(ctx, opts, uav)
        self.lookahead = opts.lookahead
        self.orbit = orbit
        self.board: Board | None = None
        self.goal = -1
        self.passable: np.ndarray | None = None
        self._route: tuple[int, list[int] | None] = (-2, None)
        self.fallbacks = 0

    def current_strategy(self, board: Board, state: np.ndarray) -> int:
        """The cell being played on ``board``: the current goal while the UAV orbits
        it, else the cell under the UAV (nearest board cell when off the board)."""
        if self.board is not None and self.goal >= 0:
            goal_xy = self.board.centre_of(self.goal)
            k = board.cell_of(goal_xy)
            if k >= 0 and np.hypot(*(state[:2] - goal_xy)) <= self.orbit + self.lookahead:
                return k
        return board.cell_of(state[:2], clip=True)

    def set_goal(self, board: Board, goal: int, passable: np.ndarray) -> None:
        self.board, self.goal, self.passable = board, int(goal), passable
        self._route = (-2, None)

    def _route_from(self, cell: int) -> list[int] | None:
        if self._route[0] != cell:
            route = astar(self.board, self.passable, cell, self.goal)
            if route is None:
                self.fallbacks += 1  # no clear route: aim straight, the guard keeps it safe
            self._route = (cell, route)
        return self._route[1]

    def aim(self, state: np.ndarray) -> tuple[np.ndarray, str]:
        """The point the L1 law steers to, and the mode."""
        goal_xy = self.board.centre_of(self.goal)
        p = state[:2]
        rel = p - goal_xy
        d = float(np.hypot(*rel))
        if self.orbit > 0 and d < self.orbit + 0.5 * self.lookahead:
            # carrot on the orbit, ahead in the current sense of rotation
            vel = np.array([math.cos(state[2]), math.sin(state[2])])
            sense = -1.0 if rel[0] * vel[1] - rel[1] * vel[0] < 0 else 1.0
            theta = math.atan2(rel[1], rel[0]) + sense * min(self.lookahead / self.orbit,
                                                              math.pi / 2)
            return goal_xy + self.orbit * np.array([math.cos(theta), math.sin(theta)]), "orbit"
        cell = self.board.cell_of(p)
        if cell < 0 or cell == self.goal:
            return goal_xy, "direct"
        route = self._route_from(cell)
        if route is None:
            return goal_xy, "direct"
        for k in route[1:]:
            c = self.board.centre_of(k)
            if np.hypot(*(c - p)) >= self.lookahead:
                return c, "route"
        return goal_xy, "route"

    def bank(self, state: np.ndarray, fallback_xy: np.ndarray) -> tuple[float, int, str]:
        """``(bank, guard overrides, mode)``."""
        if self.board is None:
            aim, mode = fallback_xy, "direct"
        else:
            aim, mode = self.aim(state)
        bank = l1_bank_to_point(state, self.ac.speed, aim, self.g, self.ac.bank_max)
        bank, over = guarded(self.guard, state, bank)
        return bank, over, mode


# ----------------------------------------------------------------- discretisation


class BoardModel:
    """Builds the board and its cell matrices around the evader's last seen position,
    caching the strategy shadow matrix by board position (the world is static). For a
    team, the first commanded UAV's altitude, camera and orbit stand for both.

    When the game depends on the board's position only (``cacheable``), the last
    ``GAME_CACHE`` games are kept with a memo each (:meth:`memo`): the evader stays in a
    cell for seconds, so most decisions meet a board already built (measured: 14 boards in
    100 decisions of ch6-medium · nash, 11 in 40 of ch6-four-occluders · team-mixed)."""

    def __init__(self, ctx: Context, opts: BoardOptions, orbit: float) -> None:
        self.opts, self.world = opts, ctx.world
        self.altitude = ctx.formulation.uavs[ctx.uav].altitude
        self.camera = ctx.cameras[ctx.uav] if opts.camera_shadow else None
        self.orbit = orbit
        self._prox: np.ndarray | None = None
        self._shadow: dict[tuple, np.ndarray] = {}
        self._games: dict[tuple, tuple[BoardGame, dict[Any, Any]]] = {}
        # the heading a point observer arrives with matters only to a limited-FOV camera
        fov = self.camera is not None and self.camera.cfg.kind != "disk"
        self.cacheable = not (fov and orbit == 0)
        self.pairs = ShadowPairs(self.world, self.altitude, self.camera, orbit, opts.orbit_samples,
                                 opts.cells, opts.cells) if PAIR_CACHE and self.cacheable else None

    def game(self, target_xy: np.ndarray, uav_xy: np.ndarray) -> BoardGame:
        o = self.opts
        board = Board.around(target_xy, o.cell_size, o.cells)
        keep = self.cacheable and GAME_CACHE > 0
        kept = self._games.get(board.key) if keep else None
        if kept is not None:
            return kept[0]
        game = self._build(board, uav_xy)
        if keep:
            if len(self._games) >= GAME_CACHE:
                self._games.pop(next(iter(self._games)))
            self._games[board.key] = (game, {})
        return game

    def memo(self, game: BoardGame) -> dict[Any, Any]:
        """The store of what the rules derive from ``game`` alone while it is kept (a
        fresh dict, kept nowhere, when it is not)."""
        kept = self._games.get(game.board.key)
        return kept[1] if kept is not None and kept[0] is game else {}

    def _build(self, board: Board, uav_xy: np.ndarray) -> BoardGame:
        o = self.opts
        shadow = self.pairs.shadow(board) if self.pairs is not None else (  # by cell pair
            self._shadow.get(board.key) if self.cacheable else None)
        if shadow is None:
            shadow = strategy_shadow(board, self.world, self.altitude, self.camera, self.orbit,
                                     o.orbit_samples, uav_xy)
            if self.cacheable:
                if len(self._shadow) >= SHADOW_CACHE:
                    self._shadow.pop(next(iter(self._shadow)))
                self._shadow[board.key] = shadow
        if self._prox is None:
            self._prox = proximity_matrix(board)
        return build_game(board, self.world, self.altitude, orbit_radius=self.orbit,
                          shadow=shadow, proximity=self._prox, evader_anchor=o.e_anchor)

    def evader_view(self, game: BoardGame, uav_states: np.ndarray) -> np.ndarray:
        """The evader's utility (6.16) of each cell against the UAVs' actual states
        (``uav_states`` (4,) or (n, 4)), hiding from line of sight (6.1)."""
        s = np.atleast_2d(uav_states)
        hidden = shadow_map(game.board, self.world, s, np.full(len(s), self.altitude))
        return evader_utility(game, hidden.prod(axis=0), s[:, :2], self.opts)

    def passable(self, board: Board) -> np.ndarray:
        """Cells the UAV may fly over on its route (NFZ-free squares, margin included)."""
        return nfz_map(board, self.world) == 0

    def passable_of(self, game: BoardGame) -> np.ndarray:
        """:meth:`passable` of ``game``'s board, kept in its memo (read-only)."""
        return _cached(self.memo(game), "passable", lambda: self.passable(game.board))


def _orbit_radius(ctx: Context, opts: BoardOptions, uav: int) -> float:
    if opts.orbit_radius is not None:
        return opts.orbit_radius
    return 1.25 * ctx.aircraft[uav].rho_min


def _equilibrium(game: BoardGame, A: np.ndarray, o: BoardOptions, c: float | None,
                 team: bool = False) -> tuple[np.ndarray, np.ndarray, float, str] | None:
    """:func:`~mpctrack.games.payoffs.board_equilibrium` with ``o.mixed_solver``, or None
    when the solver fails (a deterministic answer of the game: kept in its memo)."""
    try:
        return board_equilibrium(game, A, o, o, c, o.mixed_solver, team=team)
    except GameSolverError:
        return None


def _safe_goal(game: BoardGame, goal: int) -> tuple[int, int]:
    """The chosen cell, or the nearest one whose orbit is clear of NFZs: (cell, fallback)."""
    if not game.nfz[goal]:
        return goal, 0
    alt = nearest_passable(game.board, game.nfz == 0, goal)
    return (goal, 0) if alt is None else (alt, 1)


__all__ = ["GAME_CACHE", "PAIR_CACHE", "SHADOW_CACHE", "BoardModel", "BoardOptions",
           "CellRealiser"]
