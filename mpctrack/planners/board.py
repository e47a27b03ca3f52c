"""Board-game planners: the loop of thesis Fig. 6.1 — discretise, decide, realise.

Every ``replan_s`` seconds (a choice; the thesis does not say) the planner

1. *discretises* (6.3): a board of ``cells × cells`` squares of ``cell_size`` m (thesis:
   about 100 cells of 5 m, 6.9.2) centred on the evader's last seen position, and its
   cell matrices (:mod:`mpctrack.games.board`, :mod:`mpctrack.games.payoffs`);
2. *decides* (6.5–6.6) a cell by one of the rules below;
3. *realises* it (6.7, Fig. 6.11): grid A* from the UAV's cell to the chosen cell over the
   cells clear of no-fly zones, then the L1 law (eq. 4.1) to a cell centre of that route,
   through the NFZ guard (:class:`~mpctrack.planners.safety.NFZGuard`).

What a fixed-wing UAV can realise: its turn radius ρ_min (14.6 m at 10 m/s and 35° of
bank) is larger than a 5 m cell, so it cannot hold a cell, only circle near it. A
strategy "cell i" is therefore realised, and *evaluated*, as an orbit of radius
``orbit_radius`` (default 1.25·ρ_min) about the cell centre: the shadow map of strategy
i is the fraction of the orbit from which each cell is hidden (``orbit_radius = 0`` is
the thesis's point observer over the cell centre). On the route the L1 law aims at the
first route cell at least ``lookahead`` m away (a 5 m L1 distance would demand more
than full bank); near the chosen cell it aims at a carrot point on the orbit.

Rules (one registered planner each):

* ``board-utility`` — utility maximisation against the evader's current cell (6.5.1);
* ``board-minimax`` — one-ply minimax, evader first (Fig. 6.9);
* ``board-local-minimax`` — depth-``depth`` alternating minimax over 9-neighbour moves
  with alpha-beta (6.5.2, local adversarial searching);
* ``board-nash`` — a pure Nash equilibrium by tabu best-response search (6.5.3, Sureka &
  Wurman 2005) started from the agents' current cells; when none is found within budget
  the ``nash_fallback`` rule decides — by default the pure profile closest to an
  equilibrium (least regret, an ε-equilibrium) — and a ``fallbacks`` count is reported.
  Hide-and-seek near an occluder has no pure equilibrium (the pursuer wants to see the
  evader's cell, the evader to leave the cells the pursuer sees), so expect fallbacks;
* ``board-mixed`` — a mixed Nash equilibrium (beyond the thesis, 6.5.2):
  :func:`~mpctrack.games.payoffs.board_equilibrium` (the zero-sum LP on A − v(j)/c when
  the weights make the game strategically zero-sum, checked when the planner is built,
  else the bimatrix game); ``mixed_play`` samples the pursuer's mix or plays the best
  response to the evader's mix;

and for two pursuers (``multi_uav``, thesis 6.6), on the team payoff V_team (6.7):

* ``board-coop-nash`` — cooperative pure Nash between the two pursuers (6.6.3), both
  players' payoff being the team payoff against the evader's current cell;
* ``board-pareto`` — the joint choice maximising U_P1 + U_P2 of the individual payoffs
  (6.6.4: "by summing up the individual interests of two agents");
* ``board-hierarchical`` — the leader (first UAV) maximises its own utility, the follower
  the team payoff given the leader's choice (6.6.1–6.6.2);
* ``board-team-utility`` — the joint cell pair maximising V_team (eq. 6.19);
* ``board-team-mixed`` — the team's mixed equilibrium over joint cells (as board-mixed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from mpctrack.games import (
    GameSolverError,
    cooperative_nash,
    hierarchical_utility_max,
    local_minimax,
    minimax_one_ply,
    pareto_joint,
    tabu_search,
    utility_max,
)
from mpctrack.games.board import (
    Board,
    ShadowPairs,
    astar,
    nearest_passable,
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
    evader_matrix,
    evader_utility,
    pursuer_matrix,
    team_matrix,
    zero_sum_factor,
    zero_sum_matrix,
)
from mpctrack.games.solvers.strategic import least_regret_profile, play_equilibrium
from mpctrack.interfaces import Context, Decision, Observation
from mpctrack.planners.reactive.guidance import l1_bank_to_point
from mpctrack.planners.safety import GuardOptions, guarded, make_guard
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_planner

SHADOW_CACHE = 64  # boards whose strategy shadow matrix a planner keeps
PAIR_CACHE = True  # also keep its entries arena-wide by cell pair (ShadowPairs; same numbers)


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
    team, the first commanded UAV's altitude, camera and orbit stand for both."""

    def __init__(self, ctx: Context, opts: BoardOptions, orbit: float) -> None:
        self.opts, self.world = opts, ctx.world
        self.altitude = ctx.formulation.uavs[ctx.uav].altitude
        self.camera = ctx.cameras[ctx.uav] if opts.camera_shadow else None
        self.orbit = orbit
        self._prox: np.ndarray | None = None
        self._shadow: dict[tuple, np.ndarray] = {}
        # the heading a point observer arrives with matters only to a limited-FOV camera
        fov = self.camera is not None and self.camera.cfg.kind != "disk"
        self.cacheable = not (fov and orbit == 0)
        self.pairs = ShadowPairs(self.world, self.altitude, self.camera, orbit, opts.orbit_samples,
                                 opts.cells, opts.cells) if PAIR_CACHE and self.cacheable else None

    def game(self, target_xy: np.ndarray, uav_xy: np.ndarray) -> BoardGame:
        o = self.opts
        board = Board.around(target_xy, o.cell_size, o.cells)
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


def _orbit_radius(ctx: Context, opts: BoardOptions, uav: int) -> float:
    if opts.orbit_radius is not None:
        return opts.orbit_radius
    return 1.25 * ctx.aircraft[uav].rho_min


def _safe_goal(game: BoardGame, goal: int) -> tuple[int, int]:
    """The chosen cell, or the nearest one whose orbit is clear of NFZs: (cell, fallback)."""
    if not game.nfz[goal]:
        return goal, 0
    alt = nearest_passable(game.board, game.nfz == 0, goal)
    return (goal, 0) if alt is None else (alt, 1)


# ------------------------------------------------------------------ one pursuer

Rule = Literal["utility", "minimax", "local-minimax", "nash", "mixed"]


class BoardPlanner:
    """One pursuer playing the board game against the evader (thesis 6.5)."""

    def __init__(self, ctx: Context, opts: BoardOptions, rule: Rule) -> None:
        self.opts, self.rule, self.rng = opts, rule, ctx.rng
        self.k = ctx.uav
        orbit = _orbit_radius(ctx, opts, self.k)
        self.model = BoardModel(ctx, opts, orbit)
        self.real = CellRealiser(ctx, opts, self.k, orbit)
        self.next_play = -math.inf
        self.zero_sum = zero_sum_factor(opts, opts)  # None: solve the bimatrix game

    def _choose(self, game: BoardGame, state: np.ndarray, i_now: int, j_now: int
                ) -> tuple[int, dict[str, Any]]:
        A = pursuer_matrix(game, self.opts)
        rule = self.rule
        info: dict[str, Any] = {}
        if rule == "mixed":
            try:
                o = self.opts
                x, y, value, method = board_equilibrium(game, A, o, o, self.zero_sum,
                                                        o.mixed_solver)
                info.update(status="mixed" + "-bimatrix" * (method != "zero-sum"), cost=value)
                return play_equilibrium(x, y, A, o.mixed_play, self.rng), info
            except GameSolverError:
                info.update(status="mixed-failed", solver_failures=1, fallbacks=1)
                rule = "utility"
        if rule == "utility":
            i = utility_max(A, j_now)
            info.setdefault("status", "utility")
            info["cost"] = float(A[i, j_now])
            return i, info
        if rule == "local-minimax":
            passable = self.model.passable(game.board)
            # the evader minimises Z = A − v(j)/c, not A: it keeps out of buildings
            Z = A if self.zero_sum is None else zero_sum_matrix(A, game, self.opts,
                                                                self.zero_sum)
            res = local_minimax(lambda p, e: Z[p, e], i_now, j_now,
                                lambda c: game.board.neighbours(c, passable), self.opts.depth)
            info.update(status="local-minimax", cost=res.values[0], iterations=res.iterations)
            return int(res.pure[0]), info
        B = evader_matrix(game, self.opts)
        if rule == "nash":
            res = tabu_search(A, B, start=(i_now, j_now), rng=self.rng,
                              max_steps=self.opts.tabu_steps, max_evals=self.opts.tabu_evals)
            info["iterations"] = res.iterations
            if res.pure is not None:
                i, j = res.pure
                info.update(status="nash", cost=float(A[i, j]))
                return int(i), info
            info.update(status=f"nash-fallback-{self.opts.nash_fallback}", fallbacks=1)
            if self.opts.nash_fallback == "utility":
                i = utility_max(A, j_now)
                info["cost"] = float(A[i, j_now])
                return i, info
            if self.opts.nash_fallback == "epsilon":
                i, j = least_regret_profile(A, B)
                info["cost"] = float(A[i, j])
                return i, info
        # Fig. 6.9: the evader's alternatives "given the current pursuer position" — its
        # utility (6.16) against where the UAV is now, not against an orbit strategy
        B = B.copy()
        B[i_now] = self.model.evader_view(game, state)
        i, j = minimax_one_ply(A, B, i_now, j_now)
        info.setdefault("status", "minimax")
        info["cost"] = float(A[i, j])
        return i, info

    def decide(self, obs: Observation) -> Decision:
        state = obs.uavs[self.k]
        info: dict[str, Any] = {}
        if obs.t >= self.next_play - 1e-9:
            self.next_play = obs.t + self.opts.replan_s
            game = self.model.game(obs.target_xy, state[:2])
            board = game.board
            i_now = self.real.current_strategy(board, state)
            goal, info = self._choose(game, state, i_now, board.middle)
            goal, moved = _safe_goal(game, goal)
            info["fallbacks"] = info.get("fallbacks", 0) + moved
            self.real.set_goal(board, goal, self.model.passable(board))
            self._new_goal(board, obs)
        before = self.real.fallbacks
        bank, over, _ = self.real.bank(state, obs.target_xy)
        info["safety_overrides"] = over
        info["fallbacks"] = info.get("fallbacks", 0) + self.real.fallbacks - before
        return Decision(bank, info)

    def _new_goal(self, board: Any, obs: Observation) -> None:
        """Called after each new play has set the realisation's goal (a hook for
        subclasses; the board planners themselves need nothing here)."""


def _single(rule: Rule, doc: str) -> None:
    def factory(ctx: Context, opts: BoardOptions) -> BoardPlanner:
        return BoardPlanner(ctx, opts, rule)

    factory.__doc__ = doc
    register_planner(f"board-{rule}", BoardOptions, doc)(factory)


_single("utility", "Board game, utility maximisation (thesis 6.5.1)")
_single("minimax", "Board game, one-ply minimax, evader first (thesis 6.5.2, Fig. 6.9)")
_single("local-minimax", "Board game, local alpha-beta minimax over 9-neighbour moves (6.5.2)")
_single("nash", "Board game, pure Nash equilibrium by tabu search (thesis 6.5.3)")
_single("mixed", "Board game, mixed Nash equilibrium (zero-sum LP on A − v(j), or bimatrix)")


# ---------------------------------------------------------------- two pursuers

TeamRule = Literal["coop-nash", "pareto", "hierarchical", "team-utility", "team-mixed"]


class TeamBoardPlanner:
    """Two pursuers playing the board game as a team (thesis 6.6)."""

    def __init__(self, ctx: Context, opts: BoardOptions, rule: TeamRule) -> None:
        if len(ctx.uav_indices) != 2:
            raise ConfigValueError("kind", f"board-{rule} commands exactly two UAVs, the "
                                           f"formulation has {len(ctx.uav_indices)}")
        self.opts, self.rule, self.rng = opts, rule, ctx.rng
        self.uavs = ctx.uav_indices
        orbit = _orbit_radius(ctx, opts, self.uavs[0])
        self.model = BoardModel(ctx, opts, orbit)
        self.real = [CellRealiser(ctx, opts, k, _orbit_radius(ctx, opts, k)) for k in self.uavs]
        self.next_play = -math.inf
        self.zero_sum = zero_sum_factor(opts, opts)  # None: solve the bimatrix game

    def _choose(self, game: BoardGame, starts: tuple[int, int], j_now: int
                ) -> tuple[tuple[int, int], dict[str, Any]]:
        o, rule = self.opts, self.rule
        m = game.board.m
        if rule == "team-mixed":
            T = team_matrix(game, o).reshape(m * m, m)
            try:
                x, y, value, method = board_equilibrium(game, T, o, o, self.zero_sum,
                                                        o.mixed_solver, team=True)
                k = play_equilibrium(x, y, T, o.mixed_play, self.rng)
                status = "team-mixed" if method == "zero-sum" else "team-mixed-bimatrix"
                return (k // m, k % m), {"status": status, "cost": value}
            except GameSolverError:
                rule = "team-utility"
                info: dict[str, Any] = {"solver_failures": 1, "fallbacks": 1}
        else:
            info = {}
        T = team_matrix(game, o, j_now)
        if rule == "coop-nash":
            res = cooperative_nash(T, T, start=starts, rng=self.rng, max_steps=o.tabu_steps,
                                   max_evals=o.tabu_evals)
            info.update(status=res.status, iterations=res.iterations,
                        fallbacks=int(res.status != "nash"))
            pair = res.pure
        elif rule == "pareto":
            U = pursuer_matrix(game, o)[:, j_now]
            pair, _ = pareto_joint(np.repeat(U[:, None], m, 1), np.repeat(U[None, :], m, 0))
            info["status"] = "pareto"
        elif rule == "hierarchical":
            leader = utility_max(pursuer_matrix(game, o), j_now)
            pair = (leader, hierarchical_utility_max(T, leader))
            info["status"] = "hierarchical"
        else:
            flat = int(np.argmax(T))
            pair = (flat // m, flat % m)
            info.setdefault("status", "team-utility")
        info["cost"] = float(T[pair])
        return (int(pair[0]), int(pair[1])), info

    def decide(self, obs: Observation) -> Decision:
        states = obs.uavs[list(self.uavs)]
        info: dict[str, Any] = {}
        if obs.t >= self.next_play - 1e-9:
            self.next_play = obs.t + self.opts.replan_s
            game = self.model.game(obs.target_xy, states[0, :2])
            board = game.board
            starts = tuple(board.cell_of(s[:2], clip=True) for s in states)
            pair, info = self._choose(game, starts, board.middle)
            passable = self.model.passable(board)
            for real, goal in zip(self.real, pair, strict=True):
                goal, moved = _safe_goal(game, goal)
                info["fallbacks"] = info.get("fallbacks", 0) + moved
                real.set_goal(board, goal, passable)
        banks, overrides, fb = np.zeros(2), 0, 0
        for n, (real, s) in enumerate(zip(self.real, states, strict=True)):
            before = real.fallbacks
            banks[n], over, _ = real.bank(s, obs.target_xy)
            overrides += over
            fb += real.fallbacks - before
        info["safety_overrides"] = overrides
        info["fallbacks"] = info.get("fallbacks", 0) + fb
        return Decision(banks, info)


def _team(rule: TeamRule, doc: str) -> None:
    def factory(ctx: Context, opts: BoardOptions) -> TeamBoardPlanner:
        return TeamBoardPlanner(ctx, opts, rule)

    factory.__doc__ = doc
    register_planner(f"board-{rule}", BoardOptions, doc, multi_uav=True)(factory)


_team("coop-nash", "Two pursuers, cooperative pure Nash on the team payoff (thesis 6.6.3)")
_team("pareto", "Two pursuers, joint choice maximising U_P1 + U_P2 (thesis 6.6.4)")
_team("hierarchical", "Two pursuers, leader utility max, follower team utility (6.6.1–6.6.2)")
_team("team-utility", "Two pursuers, joint cells maximising V_team (thesis eq. 6.19)")
_team("team-mixed", "Two pursuers, a mixed equilibrium over joint cells (zero-sum LP on "
                   "T − v(j), or bimatrix)")

__all__ = ["BoardModel", "BoardOptions", "BoardPlanner", "CellRealiser", "TeamBoardPlanner",
           "least_regret_profile"]
