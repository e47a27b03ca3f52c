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
from typing import Any, Literal

import numpy as np

from mpctrack.games import (
    cooperative_nash,
    hierarchical_utility_max,
    local_minimax,
    minimax_one_ply,
    pareto_joint,
    sample_mixed,
    utility_max,
)
from mpctrack.games.payoffs import (
    BoardGame,
    evader_matrix,
    pursuer_matrix,
    team_matrix,
    zero_sum_factor,
    zero_sum_matrix,
)
from mpctrack.games.solvers._checks import argmax
from mpctrack.games.solvers.pure import TabuTables
from mpctrack.games.solvers.strategic import least_regret_profile, play_equilibrium
from mpctrack.interfaces import Context, Decision, Observation
from mpctrack.planners.board_model import (
    BoardModel,
    BoardOptions,
    CellRealiser,
    _cached,
    _equilibrium,
    _orbit_radius,
    _safe_goal,
)
from mpctrack.problem.config import ConfigValueError
from mpctrack.problem.registry import register_planner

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
        o, memo = self.opts, self.model.memo(game)
        A = _cached(memo, "A", lambda: pursuer_matrix(game, o))
        rule = self.rule
        info: dict[str, Any] = {}
        if rule == "mixed":
            eq = _cached(memo, "mixed", lambda: _equilibrium(game, A, o, self.zero_sum))
            if eq is not None:
                x, y, value, method = eq
                info.update(status="mixed" + "-bimatrix" * (method != "zero-sum"), cost=value)
                return play_equilibrium(x, y, A, o.mixed_play, self.rng), info
            info.update(status="mixed-failed", solver_failures=1, fallbacks=1)
            rule = "utility"
        if rule == "utility":
            i = utility_max(A, j_now)
            info.setdefault("status", "utility")
            info["cost"] = float(A[i, j_now])
            return i, info
        if rule == "local-minimax":
            passable = self.model.passable_of(game)
            # the evader minimises Z = A − v(j)/c, not A: it keeps out of buildings
            Z = A if self.zero_sum is None else _cached(
                memo, "Z", lambda: zero_sum_matrix(A, game, o, self.zero_sum))
            res = local_minimax(lambda p, e: Z[p, e], i_now, j_now,
                                lambda c: game.board.neighbours(c, passable), self.opts.depth)
            info.update(status="local-minimax", cost=res.values[0], iterations=res.iterations)
            return int(res.pure[0]), info
        B = _cached(memo, "B", lambda: evader_matrix(game, o))
        if rule == "nash":
            # the board's best responses, and its walks up to their first random draw
            tables = _cached(memo, "tabu", lambda: TabuTables(A, B))
            res = tables.search(start=(i_now, j_now), rng=self.rng,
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
                i, j = _cached(memo, "least-regret", lambda: least_regret_profile(A, B))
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
            self.real.set_goal(board, goal, self.model.passable_of(game))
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
        memo = self.model.memo(game)
        if rule == "team-mixed":
            # the (m², m) team matrix is built only for a board not met before; its
            # equilibrium and best response are kept in the board's memo
            eq = _cached(memo, "team-mixed", lambda: self._team_equilibrium(game))
            if eq is not None:
                x, value, method, br = eq
                k = br if o.mixed_play == "best-response" else sample_mixed(x, self.rng)
                status = "team-mixed" if method == "zero-sum" else "team-mixed-bimatrix"
                return (k // m, k % m), {"status": status, "cost": value}
            rule = "team-utility"
            info: dict[str, Any] = {"solver_failures": 1, "fallbacks": 1}
        else:
            info = {}
        T = _cached(memo, ("T", j_now), lambda: team_matrix(game, o, j_now))
        if rule == "coop-nash":
            res = cooperative_nash(T, T, start=starts, rng=self.rng, max_steps=o.tabu_steps,
                                   max_evals=o.tabu_evals)
            info.update(status=res.status, iterations=res.iterations,
                        fallbacks=int(res.status != "nash"))
            pair = res.pure
        elif rule == "pareto":
            def joint() -> tuple[int, int]:
                U = pursuer_matrix(game, o)[:, j_now]
                return pareto_joint(np.repeat(U[:, None], m, 1), np.repeat(U[None, :], m, 0))[0]
            pair = _cached(memo, ("pareto", j_now), joint)
            info["status"] = "pareto"
        elif rule == "hierarchical":
            def chain() -> tuple[int, int]:
                leader = utility_max(pursuer_matrix(game, o), j_now)
                return leader, hierarchical_utility_max(T, leader)
            pair = _cached(memo, ("hierarchical", j_now), chain)
            info["status"] = "hierarchical"
        else:
            flat = int(np.argmax(T))
            pair = (flat // m, flat % m)
            info.setdefault("status", "team-utility")
        info["cost"] = float(T[pair])
        return (int(pair[0]), int(pair[1])), info

    def _team_equilibrium(self, game: BoardGame
                          ) -> tuple[np.ndarray, float, str, int] | None:
        """The team's mixed equilibrium over joint cells: ``(x, value, method, best
        response to y)``, or None when the solver fails."""
        m = game.board.m
        T = team_matrix(game, self.opts).reshape(m * m, m)
        eq = _equilibrium(game, T, self.opts, self.zero_sum, team=True)
        if eq is None:
            return None
        x, y, value, method = eq
        # play_equilibrium's "best-response" (lowest index on ties), when it is played
        br = argmax(T @ y) if self.opts.mixed_play == "best-response" else -1
        return x, value, method, br

    def decide(self, obs: Observation) -> Decision:
        states = obs.uavs[list(self.uavs)]
        info: dict[str, Any] = {}
        if obs.t >= self.next_play - 1e-9:
            self.next_play = obs.t + self.opts.replan_s
            game = self.model.game(obs.target_xy, states[0, :2])
            board = game.board
            starts = tuple(board.cell_of(s[:2], clip=True) for s in states)
            pair, info = self._choose(game, starts, board.middle)
            passable = self.model.passable_of(game)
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
