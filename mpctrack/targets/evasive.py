"""Evasive target behaviours of thesis 5.4.2–5.4.3 (the neutral ones live in targets.py).

* ``road-stealthy`` — drives the road network and, at each decision waypoint (a node of
  degree ≥ 3), takes the onward road most distant from the UAV(s): stealthy navigation,
  eq. (5.13), Fig. 5.10–5.11;
* ``offroad-evasive`` — a Dubins car doing greedy on its own cost J_i^t (eq. 5.9, 5.14–5.16):
  shadow attraction, ground-obstacle avoidance, direction inertia, plus a term that keeps it
  inside the world bounds (ours; Fig. 5.13's target is "obliged to stay within a virtual
  area").

Both use the target models of :mod:`mpctrack.targets.prediction`, so a predicting UAV assumes the
very rule the target follows (the thesis's rational-player assumption, 5.4.2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mpctrack.costs.thesis import Scene, TargetCostOptions
from mpctrack.problem.config import option
from mpctrack.problem.registry import register_target
from mpctrack.targets.neutral import CarTarget, RoadOptions, RoadTarget
from mpctrack.targets.prediction import road_points, stealthy_choice, target_greedy

if TYPE_CHECKING:
    from mpctrack.interfaces import Context


@dataclass(frozen=True)
class StealthyOptions(RoadOptions):
    """Options of ``road-stealthy``."""

    lookahead_m: float | None = option(
        "judge each onward road at the point this far along it, m (default: its next "
        "waypoint, eq. 5.13)",
        gt=0, default=None)
    random_prob: float = option(
        "chance of a random choice instead at a decision waypoint", ge=0, le=1, default=0.0)


class StealthyRoadTarget(RoadTarget):
    """Stealthy navigation at decision waypoints (eq. 5.13); straight on elsewhere."""

    def __init__(self, ctx: Context, opts: StealthyOptions) -> None:
        super().__init__(ctx, opts.start_node)
        self.opts = opts
        self.decisions = 0  # decision waypoints met (the thesis's "bifurcations")

    def choose(self, node: int, previous: int) -> int:
        succ = self.successors(node, previous)
        if len(succ) == 1:
            return succ[0]
        self.decisions += 1
        if self.opts.random_prob > 0 and self.rng.random() < self.opts.random_prob:
            return succ[int(self.rng.integers(len(succ)))]
        pts = road_points(self.vehicle.positions, node, succ, self.opts.lookahead_m)
        return stealthy_choice(succ, pts, self.uavs[:, :2])


@register_target("road-stealthy", StealthyOptions, requires_roads=True)
def _road_stealthy(ctx: Context, opts: StealthyOptions) -> StealthyRoadTarget:
    """Road network, stealthy choice at crossroads (eq. 5.13)."""
    return StealthyRoadTarget(ctx, opts)


@dataclass(frozen=True)
class OffroadEvasiveOptions:
    """Options of ``offroad-evasive`` (defaults are our choices; the thesis gives none)."""

    decide_every_s: float = option("time between decisions, s", gt=0, default=1.0)
    steps: int = option("M, greedy horizon in steps", ge=1, le=1000, default=10)
    step_s: float = option("δT of the target's greedy, s", gt=0, default=1.0)
    turn_values: int = option("D_t, turn-rate values tried", ge=1, le=1001, default=9)
    cost: TargetCostOptions = option("J_i^t weights (eq. 5.9)", default_factory=TargetCostOptions)
    random_prob: float = option(
        "chance, at each decision, of a random turn rate instead (a less predictable "
        "driver)",
        ge=0, le=1, default=0.0)


class OffroadEvasiveTarget(CarTarget):
    """Off-road evader: greedy on J_i^t every ``decide_every_s`` (5.4.2 III, 5.4.3)."""

    def __init__(self, ctx: Context, opts: OffroadEvasiveOptions) -> None:
        super().__init__(ctx)
        self.opts = opts
        self.scene = Scene.from_world(ctx.world)
        self.next_t = -np.inf

    def act(self, t: float, uav_states: np.ndarray) -> None:
        if t < self.next_t:
            return
        o = self.opts
        self.next_t = t + o.decide_every_s - 1e-9
        if o.random_prob > 0 and self.ctx.rng.random() < o.random_prob:
            w = self.model.turn_rate_max
            self.omega_cmd = float(self.ctx.rng.choice(np.linspace(-w, w, o.turn_values)))
            return
        self.omega_cmd, _, _ = target_greedy(self.state, uav_states[:, :2], self.scene, o.cost,
                                             self.model, o.steps, o.step_s, o.turn_values)


@register_target("offroad-evasive", OffroadEvasiveOptions)
def _offroad_evasive(ctx: Context, opts: OffroadEvasiveOptions) -> OffroadEvasiveTarget:
    """Off-road Dubins car doing greedy on its cost J_i^t (eq. 5.9)."""
    return OffroadEvasiveTarget(ctx, opts)
