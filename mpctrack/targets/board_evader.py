"""The board-game evader (thesis 6.9.1): "the evader uses a decision method that maximizes
its utility".

Target behaviour ``board-evader``: a :class:`~mpctrack.targets.neutral.CarTarget` that runs the
loop of Fig. 6.1 on its own board, centred on itself, every ``replan_s`` seconds:

1. discretise: the board's cells, the ground-obstacle map (occluder footprints grown by
   ``clearance``, and everything outside the world bounds — the arena is closed, 6.9.1),
   the shadow map (6.1) cast from every pursuer's *current* state through the exact
   occluder geometry (hidden = hidden from all pursuers);
2. decide: the cell maximising P_E (6.16, :func:`~mpctrack.games.payoffs.evader_utility`),
   optionally attracted by the indicator of stealthiness (6.8);
3. realise: grid A* over obstacle-free cells (no corner cutting), then drive to the next
   cell centre of the route — turning on the spot when the heading error is large, so
   that the car stays inside the free cells — and stop in the chosen cell.

The evader knows where the pursuers are (complete information, as in the thesis's game).
With ``commit`` it keeps its goal while it is hidden and on its way (a variant: re-planning
every second against the pursuer's current position, the evader keeps a goal about 1.3 s
and rarely reaches a hideout before the next decision moves it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpctrack.dynamics.xp import wrap_angle
from mpctrack.games.board import (
    Board,
    footprint_clearance,
    shadow_map,
    visibility,
)
from mpctrack.games.payoffs import BoardGame, EvaderWeights, build_game, evader_utility
from mpctrack.games.routes import astar, nearest_passable
from mpctrack.games.stealth import StealthMap, shadow_length
from mpctrack.interfaces import Context
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_target
from mpctrack.targets.neutral import CarTarget

GAME_CACHE = 64  # boards whose cell maps the evader keeps


@dataclass(frozen=True)
class BoardEvaderOptions(EvaderWeights):
    """Options of ``board-evader``; defaults are a choice unless cited."""

    cell_size: float = option("cell side, m (6.9.2)", gt=0, default=5.0)
    cells: int = option("cells per board side", ge=2, le=60, default=10)
    replan_s: float = option("decision period, s", gt=0, default=1.0)
    clearance: float = option("keep this far from occluder footprints, m", ge=0, default=1.0)
    camera_shadow: bool = option(
        "the evader knows the pursuers' capture zones (Fig. 6.5); default: it hides "
        "from line of sight only (6.1)",
        default=False)
    stealth_cell: float | None = option(
        "L_sh of the stealth map, m (default eq. 6.22 at stealth_distance)", gt=0, default=None)
    stealth_distance: float = option("d_eye of eq. 6.22, m", gt=0, default=50.0)
    start_spread: float = option(
        "start at a random free point within this distance of target.position, m "
        "(drawn from the run's target stream, so seeds differ)",
        ge=0, default=0.0)
    turn_in_place_deg: float = option(
        "stop and turn when the heading error exceeds this, degrees", gt=0, le=180, default=30.0)
    commit: bool = option(
        "keep the chosen cell until reached or seen by a pursuer (line of sight, and the "
        "capture zone with camera_shadow); default: re-plan every replan_s (choice)",
        default=False)

    def __post_init__(self) -> None:
        EvaderWeights.__post_init__(self)
        if self.cells * self.cell_size > 2000:
            raise ConfigValueError("cells", "board wider than 2 km")


class BoardEvader(CarTarget):
    """Utility-maximising evader on its own board (see the module docstring)."""

    def __init__(self, ctx: Context, opts: BoardEvaderOptions) -> None:
        super().__init__(ctx)
        cfg = ctx.formulation.target
        if cfg.speed_min > 0:
            raise ConfigValueError("target.speed_min", "board-evader stops in its chosen cell: "
                                   "must be 0", absolute=True)
        self.opts = opts
        self.world = ctx.world
        self.cruise = cfg.speed
        self.altitudes = np.array([u.altitude for u in ctx.formulation.uavs])
        self.cameras = ctx.cameras if opts.camera_shadow else None
        self.stealth = None
        if opts.e_stealth > 0:
            _, _, heights = ctx.world.occluder_discs()
            h_obs = float(np.mean(heights)) if len(heights) else 0.0
            cell = opts.stealth_cell or shadow_length(opts.stealth_distance, h_obs,
                                                      float(self.altitudes.min()))
            if not math.isfinite(cell):
                raise ConfigValueError("stealth_cell", "occluders taller than the UAVs: give "
                                                       "stealth_cell explicitly")
            self.stealth = StealthMap.build(ctx.world, max(cell, opts.cell_size))
        if opts.start_spread > 0:
            self.state[:2] = self._free_start(ctx.rng, opts.start_spread)
        self.next_play = -math.inf
        self.board: Board | None = None
        self.goal = -1
        self.passable: np.ndarray | None = None
        self._route: tuple[int, list[int] | None] = (-2, None)
        self.decisions = 0
        self._games: dict[tuple, tuple[BoardGame, np.ndarray]] = {}  # by board position

    def _free_start(self, rng: np.random.Generator, spread: float) -> np.ndarray:
        """A uniform point of the disc of radius ``spread`` about the configured start,
        inside the bounds and ``clearance`` away from every occluder footprint."""
        centre = self.state[:2].copy()
        x0, y0, x1, y1 = self.world.bounds
        room = self.opts.clearance + self.opts.cell_size  # a free cell around the start
        for _ in range(1000):
            r, a = spread * math.sqrt(rng.random()), 2 * math.pi * rng.random()
            p = centre + r * np.array([math.cos(a), math.sin(a)])
            inside = x0 + room <= p[0] <= x1 - room and y0 + room <= p[1] <= y1 - room
            if inside and footprint_clearance(self.world, p) > room:
                return p
        raise ConfigValueError("start_spread", "no free start point found near "
                                               "target.position")

    def _game(self, board: Board) -> tuple[BoardGame, np.ndarray]:
        """The evader's cell maps of ``board`` and its passable cells, kept for the last
        ``GAME_CACHE`` boards (they depend on the board's position only: the evader meets
        the same board again and again while it stays in a cell)."""
        kept = self._games.get(board.key)
        if kept is None:
            o = self.opts
            game = build_game(board, self.world, 0.0, stealth=self.stealth, strategies=False,
                              ground_pad=o.clearance, evader_anchor=o.e_anchor)
            kept = (game, game.ground == 0)
            if GAME_CACHE > 0:
                if len(self._games) >= GAME_CACHE:
                    self._games.pop(next(iter(self._games)))
                self._games[board.key] = kept
        return kept

    def _play(self, uav_states: np.ndarray) -> None:
        o = self.opts
        board = Board.around(self.state[:2], o.cell_size, o.cells)
        game, passable = self._game(board)
        hidden = shadow_map(board, self.world, uav_states, self.altitudes, self.cameras)
        utility = evader_utility(game, hidden.prod(axis=0), uav_states[:, :2], o)
        goal = int(np.argmax(utility))  # utility maximisation, lowest index on ties
        if not passable[goal]:
            goal = nearest_passable(board, passable, goal)
        self.board, self.passable = board, passable
        self.goal = board.middle if goal is None else goal
        self._route = (-2, None)
        self.decisions += 1

    def _committed(self, uav_states: np.ndarray) -> bool:
        """``commit``: on the way to its goal (not there yet) and hidden from every
        pursuer, the evader keeps its goal."""
        if not self.opts.commit or self.board is None:
            return False
        if self.board.cell_of(self.state[:2]) == self.goal:
            return False
        obs = np.concatenate([uav_states[:, :4], self.altitudes[:, None]], axis=1)
        here = self.state[None, :2]
        for n in range(len(obs)):
            cam = None if self.cameras is None else self.cameras[n]
            if visibility(self.world, obs[n:n + 1], here, cam)[0, 0]:
                return False
        return True

    def act(self, t: float, uav_states: np.ndarray) -> None:
        if t >= self.next_play - 1e-9:
            self.next_play = t + self.opts.replan_s
            states = np.asarray(uav_states, dtype=float)
            if not self._committed(states):
                self._play(states)
        p = self.state[:2]
        board = self.board
        cell = board.cell_of(p)
        goal_xy = board.centre_of(self.goal)
        if cell < 0 or cell == self.goal:
            aim = goal_xy
        else:
            if self._route[0] != cell:
                self._route = (cell, astar(board, self.passable, cell, self.goal))
            route = self._route[1]
            aim = p if route is None else board.centre_of(route[1])
        d = aim - p
        dist = float(np.hypot(*d))
        if dist < 0.25:
            self.v_cmd, self.omega_cmd = 0.0, 0.0
            return
        err = float(wrap_angle(math.atan2(d[1], d[0]) - self.state[2]))
        dt = self.ctx.dt
        self.omega_cmd = float(np.clip(err / dt, -self.model.turn_rate_max,
                                       self.model.turn_rate_max))
        if abs(err) > math.radians(self.opts.turn_in_place_deg):
            self.v_cmd = 0.0
        else:
            self.v_cmd = min(self.cruise, dist / dt)


@register_target("board-evader", BoardEvaderOptions)
def _board_evader(ctx: Context, opts: BoardEvaderOptions) -> BoardEvader:
    """Evader maximising its board-game utility P_E (thesis 6.9.1, eq. 6.12–6.16)."""
    return BoardEvader(ctx, opts)
