"""A plugin planner, outside the package: a proportional bearing law.

Run it without installing anything::

    mpctrack run demo-arena --plugin examples/proportional.py --planner proportional
    mpctrack bench demo-arena --plugin examples/proportional.py --planners proportional \\
        --seeds 4 --workers 2

Conventions (docs/conventions.md): heading ψ is counter-clockwise from +x, and a positive
bank φ turns RIGHT (ψ̇ = −(g/v)·tan φ, thesis eq. 2.3) — so a target on the left, a positive
bearing error, needs a negative bank. The simulator passes this planner's commands through
its NFZ guard like every other planner's: the plugin never has to care about no-fly zones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpctrack import Decision, Observation, option, register_planner


@dataclass(frozen=True)
class ProportionalOptions:
    """Options of ``proportional`` (every one can be set in [planners.<variant>])."""

    gain: float = option("bank per radian of bearing error", gt=0, default=1.5)


class Proportional:
    """φ = −k·(bearing to the last sighting − ψ), clipped to ±φmax."""

    def __init__(self, bank_max: float, gain: float, uav: int) -> None:
        self.bank_max, self.gain, self.uav = bank_max, gain, uav

    def decide(self, obs: Observation) -> Decision:
        x, y, psi, _ = obs.uavs[self.uav]
        dx, dy = obs.target_xy - np.array([x, y])
        error = math.remainder(math.atan2(dy, dx) - psi, math.tau)  # > 0: target on the left
        bank = float(np.clip(-self.gain * error, -self.bank_max, self.bank_max))
        return Decision(bank, {"cost": abs(error)})


@register_planner("proportional", ProportionalOptions)
def make_proportional(ctx, opts: ProportionalOptions) -> Proportional:
    """Proportional bearing law (a plugin example, not from the thesis)."""
    return Proportional(ctx.aircraft[ctx.uav].bank_max, opts.gain, ctx.uav)
