"""Two baselines that prove the loop (foundation issue): ``target-aim`` and ``random-arcs``.

* ``target-aim`` — head for the last seen target position with the L1 law and η* = 0
  (thesis Table 4.1's "Target Aim").
* ``random-arcs`` — pseudo-random arcs around the area, the thesis's test case of 6.9
  ("the drone is commanded to perform pseudo-random arcs around the area"): hold a random
  bank for a random time, and steer back towards the area centre when near its edge.

Both pass their command through :class:`~mpctrack.planners.safety.NFZGuard`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpctrack.interfaces import Context, Decision, Observation
from mpctrack.planners.reactive.guidance import l1_bank_to_point
from mpctrack.planners.safety import GuardOptions, guarded, make_guard
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_planner


@dataclass(frozen=True)
class TargetAimOptions(GuardOptions):
    """Options of ``target-aim``."""


class TargetAim:
    """Head for the last seen target position (L1 law with η* = 0, thesis Table 4.1)."""

    def __init__(self, ctx: Context, opts: TargetAimOptions) -> None:
        self.k = ctx.uav
        self.ac = ctx.aircraft[self.k]
        self.g = ctx.formulation.sim.g
        self.guard = make_guard(ctx, opts)

    def decide(self, obs: Observation) -> Decision:
        state = obs.uavs[self.k]
        bank = l1_bank_to_point(state, self.ac.speed, obs.target_xy, self.g, self.ac.bank_max)
        bank, over = guarded(self.guard, state, bank)
        return Decision(bank, {"safety_overrides": over})


@register_planner("target-aim", TargetAimOptions)
def _target_aim(ctx: Context, opts: TargetAimOptions) -> TargetAim:
    """Head for the last seen target position (η* = 0, thesis Table 4.1)."""
    return TargetAim(ctx, opts)


@dataclass(frozen=True)
class RandomArcsOptions(GuardOptions):
    """Options of ``random-arcs`` (thesis 6.9 test case); defaults are a choice."""

    arc_min_s: float = option("shortest arc, s", gt=0, default=5.0)
    arc_max_s: float = option("longest arc, s", gt=0, default=20.0)
    bank_min_frac: float = option("least |bank| / φmax", ge=0, le=1, default=0.2)
    straight_prob: float = option("chance of a straight leg", ge=0, le=1, default=0.2)
    edge_margin: float = option(
        "turn back this far inside the "
        "area, m",
        ge=0, default=50.0)

    def __post_init__(self) -> None:
        if self.arc_min_s > self.arc_max_s:
            raise ConfigValueError("arc_min_s", "exceeds arc_max_s")


class RandomArcs:
    """Pseudo-random arcs around the area (thesis 6.9 "Test Case (Random Movement)")."""

    def __init__(self, ctx: Context, opts: RandomArcsOptions) -> None:
        self.k = ctx.uav
        self.ac = ctx.aircraft[self.k]
        self.g = ctx.formulation.sim.g
        self.opts = opts
        self.rng = ctx.rng
        self.world = ctx.world
        self.guard = make_guard(ctx, opts)
        self.bank = 0.0
        self.until = -np.inf

    def _new_arc(self, t: float) -> None:
        o = self.opts
        if self.rng.random() < o.straight_prob:
            self.bank = 0.0
        else:
            mag = self.rng.uniform(o.bank_min_frac, 1.0) * self.ac.bank_max
            self.bank = mag if self.rng.random() < 0.5 else -mag
        self.until = t + self.rng.uniform(o.arc_min_s, o.arc_max_s)

    def decide(self, obs: Observation) -> Decision:
        state = obs.uavs[self.k]
        x0, y0, x1, y1 = self.world.bounds
        m = self.opts.edge_margin
        inside = (x0 + m <= state[0] <= x1 - m) and (y0 + m <= state[1] <= y1 - m)
        if not inside:
            bank = l1_bank_to_point(state, self.ac.speed, self.world.center, self.g,
                                    self.ac.bank_max)
            self.until = -np.inf
        else:
            if obs.t >= self.until:
                self._new_arc(obs.t)
            bank = self.bank
        bank, over = guarded(self.guard, state, bank)
        return Decision(bank, {"safety_overrides": over})


@register_planner("random-arcs", RandomArcsOptions)
def _random_arcs(ctx: Context, opts: RandomArcsOptions) -> RandomArcs:
    """Pseudo-random arcs around the area (thesis 6.9 test case)."""
    return RandomArcs(ctx, opts)
