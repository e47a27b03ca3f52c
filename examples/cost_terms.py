"""A plugin with a predictor and a cost term, used by the shipped search and MPC planners.

    mpctrack run demo-arena --plugin examples/cost_terms.py \\
        --set planners.astar-standoff.kind=astar \\
        --set planners.astar-standoff.predictor=constant-velocity \\
        --set 'planners.astar-standoff.cost.terms.stand-off={weight = 0.01, d_star = 70.0}' \\
        --planner astar-standoff

* ``constant-velocity`` — the target keeps its last seen velocity (straight on, no roads);
* ``stand-off`` — (d − d*)², "stay near distance d*": unlike the thesis's flat range band
  (eq. 5.2) it has a unique best distance. It is ≥ 0, as every user term must be (A*'s
  heuristic bounds only the thesis terms, so a non-negative addition keeps it admissible),
  and written once over the array namespace ``xp``, so greedy, A*, NMPC and LTV-MPC all
  optimise it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpctrack import option
from mpctrack.problem.registry import register_cost_term, register_predictor


class ConstantVelocity:
    """Target positions at ``times`` (s from now), straight on from the last sighting."""

    def predict(self, obs, times: np.ndarray) -> np.ndarray:
        t = obs.target_age + np.asarray(times, float)
        return obs.target_xy[None, :] + t[:, None] * obs.target_velocity[None, :]


@register_predictor("constant-velocity")
def make_constant_velocity(ctx, opts) -> ConstantVelocity:
    """The target goes straight on at its last seen velocity."""
    return ConstantVelocity()


@dataclass(frozen=True)
class StandOff:
    d_star: float = option("wanted ground range to the target, m", gt=0, default=60.0)


@register_cost_term("stand-off", StandOff)
def stand_off(xp, uav_xy, target_xy, scene, p: StandOff):
    """(d − d*)² with d the UAV–target ground range (floored at 1 µm like the thesis terms)."""
    dx, dy = uav_xy[0] - target_xy[0], uav_xy[1] - target_xy[1]
    d = xp.sqrt(dx * dx + dy * dy + 1e-12)
    return (d - p.d_star) ** 2
