"""The spiral planners of thesis chapter 4 (one row of Table 4.1).

* ``spiral`` — the thesis's strategy (4.3): η* from eq. (4.9) under (4.8), the mode switch
  of 4.3.3, the L1 law (4.1); out of sight, fly to where the target was last seen.
* ``spiral-in`` — Rysdyk (2003): a constant clock-angle path (a logarithmic spiral about
  the target in the target's frame, the target's motion entering as a wind) flown by the
  "good helmsman" course law; the same outer mode switch as ``spiral``.

Both share the sensing, NFZ laws and guard of :mod:`mpctrack.planners.reactive.base`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mpctrack.dynamics.xp import wrap_angle
from mpctrack.interfaces import Context, Observation
from mpctrack.planners.reactive import guidance as gd
from mpctrack.planners.reactive.base import ModeSwitch, StrategyOptions
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_planner

# ------------------------------------------------------------------------ spiral


@dataclass(frozen=True)
class SpiralOptions(StrategyOptions):
    """Options of ``spiral`` (thesis 4.3)."""

    lam: float = option(
        "λ, weight of J1 against J2 in eq. (4.9) (choice, see the "
        "formulation)",
        default=0.14, gt=0)
    focal_length: float | None = option(
        "f of eq. (4.9), pixels (default: the camera's; "
        "without one, 1 = normalised image plane)",
        default=None, gt=0)
    relative_speed: bool = option(
        "V of J1 = |V_d − V_t| (eq. 4.5) instead of V_d "
        "(eq. 4.9)",
        default=False)
    predict: bool = option(
        "dead-reckon the target (the thesis flies to where it was "
        "last seen: off)",
        default=False)
    nfz_avoidance: Literal["none", "bearing", "tangent"] = option(
        "NFZ law before the guard (default: the thesis's bearing law, 4.3)", default="bearing")


class Spiral(ModeSwitch):
    """The thesis's tracking strategy (4.3, Fig. 4.2 and 4.6)."""

    def __init__(self, ctx: Context, opts: SpiralOptions) -> None:
        super().__init__(ctx, opts)
        cfg = self.cam.cfg
        self.f = opts.focal_length or cfg.focal_length or 1.0
        self.alpha = 0.0 if cfg.kind in ("disk", "poor-sideways") else cfg.pan
        self.half_fov = math.pi if cfg.kind == "disk" else self.cam.half_aperture
        self.side = 1.0
        self._eta_star: dict[tuple[float, float], float] = {}

    def eta_star(self, speed: float) -> float:
        """η* ≥ 0 side-normalised (eq. 4.9 under 4.8), cached per (speed, side)."""
        key = (round(speed, 3), self.side)
        if key not in self._eta_star:
            self._eta_star[key] = gd.optimal_eta(max(speed, 1e-6), self.f, self.opts.lam,
                                                 self.alpha, self.half_fov, self.side)
        return self._eta_star[key]

    def nominal(self, obs: Observation, state: np.ndarray, visible: bool,
                target: np.ndarray) -> tuple[float, str]:
        eta, rho = self.geometry(state, visible, target)
        mode, entered = self.switch(rho)
        if entered and mode == gd.SPIRAL:
            self.side = 1.0 if eta >= 0 else -1.0
        if mode == gd.MOVE_IN:
            eta_des, status = 0.0, "in"
        elif mode == gd.MOVE_OUT:
            eta_des, status = math.pi, "out"
        elif not visible:
            eta_des, status = 0.0, "lost"  # 4.1.1: fly to where it was last seen
        else:
            speed = self.v
            if self.opts.relative_speed:
                vd = self.v * np.array([math.cos(state[2]), math.sin(state[2])])
                speed = float(np.hypot(*(vd - self.seen_vel)))
            eta_des, status = self.eta_star(speed), "spiral"
        bank = gd.l1_bank(self.v, rho, eta, eta_des, self.g, self.ac.bank_max)
        return bank, status


@register_planner("spiral", SpiralOptions)
def _spiral(ctx: Context, opts: SpiralOptions) -> Spiral:
    """Thesis spiral strategy: η* of eq. 4.9 under 4.8, mode switch 4.3.3, L1 law 4.1."""
    return Spiral(ctx, opts)


# ---------------------------------------------------------------------- spiral-in


@dataclass(frozen=True)
class SpiralInOptions(StrategyOptions):
    """Options of ``spiral-in`` (Rysdyk 2003, clock-angle helmsman)."""

    clock_margin_deg: float = option(
        "clock angle ε = α + ‖FOV‖/2 minus this margin, deg "
        "(the widest angle the camera allows, 4.3.3)",
        default=5.0, ge=0, lt=90)
    helmsman_lookahead: float | None = option(
        "Δ = 1/a of the helmsman law, m (default "
        "2·ρ_min)",
        default=None, gt=0)
    course_gain: float = option("k_χ, course-error gain, 1/s", default=1.0, gt=0)


class SpiralIn(ModeSwitch):
    """Rysdyk (2003): keep the line of sight at a constant clock angle ε.

    In the target's frame a constant angle ε between the relative velocity and the line
    of sight is a logarithmic spiral r(θ) = r₀·exp(−s·(θ − θ₀)·cot ε) (s = +1 when the
    target is on the left). On entering the spiral phase the path through the UAV is
    fixed; the good-helmsman law commands the course χ_c = χ_p + s·atan(e/Δ) (e the
    radial offset from the path, Δ the look-ahead), the target's velocity enters through
    the wind triangle, and the bank is φ = −atan(V·(ω_path + k_χ·(χ_c − χ))/g) with the
    path's turn rate ω_path = s·|V_rel|·sin ε / r as feed-forward.
    """

    def __init__(self, ctx: Context, opts: SpiralInOptions) -> None:
        super().__init__(ctx, opts)
        cfg = self.cam.cfg
        self.alpha = 0.0 if cfg.kind in ("disk", "poor-sideways") else cfg.pan
        half = math.pi / 2 if cfg.kind == "disk" else self.cam.half_aperture
        # the widest clock angle on the camera's side (either side for a camera on the nose)
        self.eps = (min(abs(self.alpha) + half, math.pi / 2)
                    - math.radians(opts.clock_margin_deg))
        if self.eps <= 0:
            raise ConfigValueError("clock_margin_deg", "leaves no clock angle in the FOV")
        self.delta = opts.helmsman_lookahead or 2 * self.ac.rho_min
        self.side = 1.0
        self.r0 = self.theta0 = self.theta = 0.0

    def nominal(self, obs: Observation, state: np.ndarray, visible: bool,
                target: np.ndarray) -> tuple[float, str]:
        eta, rho = self.geometry(state, visible, target)
        mode, entered = self.switch(rho)
        rel = state[:2] - target
        theta = math.atan2(rel[1], rel[0])
        self.theta += float(wrap_angle(theta - self.theta))
        if mode == gd.MOVE_IN:
            return gd.l1_bank(self.v, rho, eta, 0.0, self.g, self.ac.bank_max), "in"
        if mode == gd.MOVE_OUT:
            return gd.l1_bank(self.v, rho, eta, math.pi, self.g, self.ac.bank_max), "out"
        if not visible:
            return gd.l1_bank(self.v, rho, eta, 0.0, self.g, self.ac.bank_max), "lost"
        if entered:
            self.side = float(np.sign(self.alpha)) or (1.0 if eta >= 0 else -1.0)
            self.r0, self.theta0 = rho, self.theta
        s, eps = self.side, self.eps
        r_path = self.r0 * math.exp(-s * (self.theta - self.theta0) / math.tan(eps))
        e = float(np.hypot(*rel)) - r_path
        chi_p = theta + math.pi - s * eps
        chi_c = chi_p + s * math.atan(e / self.delta)
        vt = self.target_velocity()
        heading = gd.wind_triangle_heading(self.v, vt, np.array([math.cos(chi_c),
                                                                 math.sin(chi_c)]))
        vd = self.v * np.array([math.cos(heading), math.sin(heading)])
        v_rel = float(np.hypot(*(vd - vt)))
        omega = s * v_rel * math.sin(eps) / max(rho, 1.0)
        omega += self.opts.course_gain * float(wrap_angle(heading - state[2]))
        bank = -math.atan(self.v * omega / self.g)
        return float(np.clip(bank, -self.ac.bank_max, self.ac.bank_max)), "spiral"


@register_planner("spiral-in", SpiralInOptions)
def _spiral_in(ctx: Context, opts: SpiralInOptions) -> SpiralIn:
    """Rysdyk 2003 clock-angle helmsman guidance (SpiralIn of Table 4.1)."""
    return SpiralIn(ctx, opts)


__all__ = ["Spiral", "SpiralIn", "SpiralInOptions", "SpiralOptions"]
