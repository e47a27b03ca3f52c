"""The δ of the smooth J_f chosen from the observed target speed (option
``fov_smooth_moving_m`` of :class:`~mpctrack.planners.mpc.options.MPCOptions`).

The optimisers see J_f (eq. 5.6) with the target distance d → √(d² + δ²) (option
``fov_smooth_m``). Measured on Table 4.1 (formulations/ch4-static.toml): a small δ tracks a
static target best, a large one a moving target. :class:`FovDeltaSwitch` picks one of the two
from the last *observed* target speed (never from the formulation), with hysteresis; δ enters
the compiled NLP as a parameter (:data:`FOV_DELTA`, beside the cost weights), so switching
never recompiles.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi

from mpctrack.problem.config import ConfigValueError

if TYPE_CHECKING:
    from mpctrack.planners.mpc.options import MPCOptions

FOV_DELTA = "fov_delta"  # name of the parameter δ among the weights (core.MPCProblem)


def smooth_fov_cost(x: Any, y: Any, psi: Any, tx: Any, ty: Any, pan: float, form: str,
                    delta: Any) -> Any:
    """J_f of eq. (5.6) with d → √(d² + δ²) for a *symbolic* δ (CasADi): the formula of
    :func:`mpctrack.costs.thesis.fov_cost` with ``smooth_m`` = δ, whose ``smooth_m ≤ 0``
    branch needs a number (tests/test_nmpc_adaptive.py checks the two agree)."""
    dx, dy = tx - x, ty - y
    cos_err = (dx * casadi.cos(psi + pan) + dy * casadi.sin(psi + pan)) / casadi.sqrt(
        dx * dx + dy * dy + delta * delta)
    if form == "one-sided":
        return 0.5 * (1.0 - cos_err)
    return 1.0 - cos_err * cos_err


def check_adaptive_options(opts: MPCOptions, w_f: float) -> None:
    """The δ switch needs a smoothed J_f whose δ is a parameter (options.py)."""
    if opts.fov_smooth_m <= 0 or w_f <= 0:
        raise ConfigValueError("fov_smooth_moving_m", "needs fov_smooth_m > 0 and cost.w_f > 0")
    if not opts.weights_as_params:
        raise ConfigValueError("fov_smooth_moving_m", "needs weights_as_params = true (δ is a "
                                                      "parameter of the NLP)")
    if opts.fov_smooth_band >= opts.fov_smooth_speed:
        raise ConfigValueError("fov_smooth_band", "must be below fov_smooth_speed")


class FovDeltaSwitch:
    """δ = ``moving`` once the observed speed exceeds ``speed``, back to ``static`` once it
    drops below ``speed − band`` (hysteresis: a noisy speed near the threshold does not flip
    δ at every decision)."""

    def __init__(self, static: float, moving: float, speed: float, band: float) -> None:
        self.static, self.moving, self.speed, self.band = static, moving, speed, band
        self.is_moving = False

    def __call__(self, target_speed: float) -> float:
        """δ for a decision whose last observed target speed is ``target_speed`` m/s."""
        v = float(target_speed)
        if self.is_moving:
            self.is_moving = v >= self.speed - self.band
        else:
            self.is_moving = v > self.speed
        return self.moving if self.is_moving else self.static


__all__ = ["FOV_DELTA", "FovDeltaSwitch", "check_adaptive_options", "smooth_fov_cost"]
