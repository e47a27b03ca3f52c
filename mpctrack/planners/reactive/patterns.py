"""The pattern loiters among the literature baselines of Table 4.1 (thesis chapter 4).

* ``circle`` — loiter on a target-centred circle (Stolle & Rysdyk 2003; Quigley et al.
  2005; Rafi et al. 2006).
* ``two-arcs`` — segmented orbit of Stolle & Rysdyk (2003): two target-centred arcs of
  different radius.
* ``rose`` — Lee et al. (2003): rose-curve loitering for a slow target, sinusoidal mode
  along its track for a fast one.

(``target-aim``, η* = 0, lives in :mod:`mpctrack.planners.baselines`.) The patterns are
flown by the L1 path follower of :mod:`mpctrack.planners.reactive.guidance` in the target's
frame, with the sensing, NFZ laws and guard of :mod:`mpctrack.planners.reactive.base`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mpctrack.dynamics.camera import relative_geometry
from mpctrack.interfaces import Context, Observation
from mpctrack.planners.reactive import guidance as gd
from mpctrack.planners.reactive.base import Reactive, ReactiveOptions
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_planner


@dataclass(frozen=True)
class PatternOptions(ReactiveOptions):
    """Path following shared by the pattern baselines."""

    lookahead: float | None = option(
        "L1 look-ahead of the path follower, m (default "
        "2·ρ_min)",
        default=None, gt=0)
    direction: Literal["auto", "ccw", "cw"] = option(
        "orbit direction (auto: the side the target is on at the start)", default="auto")


class Pattern(Reactive):
    """Fly a closed pattern fixed to the (estimated) target, in its moving frame."""

    def __init__(self, ctx: Context, opts: PatternOptions) -> None:
        super().__init__(ctx, opts)
        self.lookahead = opts.lookahead or 2 * self.ac.rho_min
        self.follower: gd.PathFollower | None = None

    def clockwise(self, state: np.ndarray, target: np.ndarray) -> bool:
        if self.opts.direction != "auto":
            return self.opts.direction == "cw"
        e, _, _ = relative_geometry(state, self.h, target)
        return float(e) < 0  # target on the right: clockwise orbit

    def build(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def follow(self, state: np.ndarray, target: np.ndarray, velocity: np.ndarray) -> float:
        """Bank towards the follower's reference, with the wind-triangle correction."""
        assert self.follower is not None
        p = state[:2] - target
        ref = self.follower.reference(p)
        heading = gd.wind_triangle_heading(self.v, velocity, ref - p)
        return gd.heading_bank(state, self.v, heading, self.lookahead, self.g,
                               self.ac.bank_max)

    def nominal(self, obs: Observation, state: np.ndarray, visible: bool,
                target: np.ndarray) -> tuple[float, str]:
        if self.follower is None:
            self.follower = gd.PathFollower(self.build(state, target), True, self.lookahead)
        return self.follow(state, target, self.target_velocity()), "pattern"


@dataclass(frozen=True)
class CircleOptions(PatternOptions):
    """Options of ``circle``."""

    radius: float = option("loiter radius, m (choice, see the formulation)", default=60.0, gt=0)


class CircleLoiter(Pattern):
    """Target-centred circle (Stolle & Rysdyk 2003; Quigley et al. 2005; Rafi et al. 2006)."""

    def __init__(self, ctx: Context, opts: CircleOptions) -> None:
        super().__init__(ctx, opts)
        if opts.radius < self.ac.rho_min:  # refused when the run is set up, not mid-run
            raise ConfigValueError("radius", f"below the minimum turning radius "
                                             f"{self.ac.rho_min:.1f} m")

    def build(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        return gd.circle_path(self.opts.radius, clockwise=self.clockwise(state, target))


@register_planner("circle", CircleOptions)
def _circle(ctx: Context, opts: CircleOptions) -> CircleLoiter:
    """Loiter on a target-centred circle (Stolle & Rysdyk; Quigley; Rafi)."""
    return CircleLoiter(ctx, opts)


@dataclass(frozen=True)
class TwoArcsOptions(PatternOptions):
    """Options of ``two-arcs``."""

    r_near: float = option("radius of the near arc, m (choice)", default=40.0, gt=0)
    r_far: float = option("radius of the far arc, m (choice)", default=110.0, gt=0)
    transition_in_deg: float = option(
        "polar width of the inward (far → near) transition, "
        "deg",
        default=120.0, gt=0, le=180)
    transition_out_deg: float = option(
        "polar width of the outward (near → far) "
        "transition, deg",
        default=45.0, gt=0, le=180)


class TwoArcs(Pattern):
    """Stolle & Rysdyk (2003) segmented orbit: two target-centred arcs of different radius.

    The far arc lies behind a moving target (upwind, the target's motion playing the wind
    of the paper) and, for a static target, on the UAV's side at the start.
    """

    def __init__(self, ctx: Context, opts: TwoArcsOptions) -> None:
        super().__init__(ctx, opts)
        if min(opts.r_near, opts.r_far) < self.ac.rho_min:  # refused at set-up, not mid-run
            raise ConfigValueError("r_near", "an arc radius is below the minimum turning "
                                             f"radius {self.ac.rho_min:.1f} m")

    def build(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        o = self.opts
        vt = self.target_velocity()
        if float(np.hypot(*vt)) > 1e-6:
            axis = math.atan2(-vt[1], -vt[0])
        else:
            axis = math.atan2(state[1] - target[1], state[0] - target[0])
        return gd.two_arc_path(o.r_near, o.r_far, axis, math.radians(o.transition_in_deg),
                               math.radians(o.transition_out_deg),
                               clockwise=self.clockwise(state, target))


@register_planner("two-arcs", TwoArcsOptions)
def _two_arcs(ctx: Context, opts: TwoArcsOptions) -> TwoArcs:
    """Segmented two-arc orbit (Stolle & Rysdyk 2003)."""
    return TwoArcs(ctx, opts)


@dataclass(frozen=True)
class RoseOptions(PatternOptions):
    """Options of ``rose`` (Lee et al. 2003)."""

    petals_k: int = option(
        "k of r = a·cos kθ (k petals if odd, 2k if even)", default=2, ge=1, le=12)
    petal_length: float | None = option(
        "a, m (default: 0.9 × camera range, at least the "
        "flyable (1 + k²)·ρ_min)",
        default=None, gt=0)
    sine_above: float = option("sinusoidal mode when V_t ≥ this × V_d (choice)", default=0.7, ge=0)
    sine_curvature: float = option("peak sinusoid curvature × 1/ρ_min", default=0.7, gt=0, le=1)


class Rose(Pattern):
    """Lee et al. (2003): rose-curve loitering, sinusoidal mode for a fast target.

    Loitering: the rose r = a·cos kθ about the target (petals through it), flown in the
    target's frame. Sinusoidal mode (V_t ≥ ``sine_above``·V_d): a ground sinusoid along the
    target's track whose amplitude and wavelength make the UAV's mean progress equal the
    target's speed at a set peak curvature (:func:`guidance.sinusoid_parameters`). It is
    locked on (phase 0 at the UAV) once target aim has brought the UAV within a quarter
    wavelength of the target, so the UAV's mean position stays over the target as in the
    paper, and re-locked when tracking errors let it drift more than ¾ wavelength away.
    """

    def __init__(self, ctx: Context, opts: RoseOptions) -> None:
        super().__init__(ctx, opts)
        a_min = gd.rose_min_length(opts.petals_k, self.ac.rho_min)
        self.a = max(opts.petal_length or 0.9 * self.cam.d_max, a_min)
        self.track: tuple[np.ndarray, np.ndarray, float, float] | None = None  # o, e_x, A, λ
        self.sine: gd.PathFollower | None = None
        self.sine_x0 = 0.0

    def build(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        axis = math.atan2(state[1] - target[1], state[0] - target[0])
        return gd.rose_path(self.a, self.opts.petals_k, axis)

    def _lay(self, x_from: float) -> None:
        """The ground sinusoid from whole wavelengths before ``x_from`` on, 12 waves."""
        assert self.track is not None
        origin, ex, amp, lam = self.track
        self.sine_x0 = math.floor(x_from / lam) * lam
        x = np.linspace(self.sine_x0, self.sine_x0 + 12 * lam, 12 * 90 + 1)
        y = amp * np.sin(2 * np.pi * x / lam)
        ey = np.array([-ex[1], ex[0]])
        # a look-ahead of at most λ/8 keeps the follower from cutting the waves short
        self.sine = gd.PathFollower(origin + x[:, None] * ex + y[:, None] * ey, False,
                                    min(self.lookahead, lam / 8))

    def _sine_bank(self, state: np.ndarray, target: np.ndarray, vt: np.ndarray
                   ) -> tuple[float, str]:
        speed = float(np.hypot(*vt))
        ex = vt / speed
        if self.track is not None:
            _, _, amp, lam = self.track
            if abs(float((state[:2] - target) @ ex)) > 0.75 * lam:
                self.track = None  # drifted off the target: re-approach
        if self.track is None:
            amp, lam = gd.sinusoid_parameters(speed / self.v,
                                              self.opts.sine_curvature / self.ac.rho_min)
            if float(np.hypot(*(target - state[:2]))) > max(amp, lam / 4):
                return gd.l1_bank_to_point(state, self.v, target, self.g,
                                           self.ac.bank_max), "approach"
            self.track = (target + float((state[:2] - target) @ ex) * ex, ex, amp, lam)
            self._lay(0.0)
        origin, ex, _, lam = self.track
        x_uav = float((state[:2] - origin) @ ex)
        if not (self.sine_x0 <= x_uav <= self.sine_x0 + 9 * lam):
            self._lay(x_uav - lam)
        assert self.sine is not None
        ref = self.sine.reference(state[:2])
        heading = math.atan2(ref[1] - state[1], ref[0] - state[0])
        return gd.heading_bank(state, self.v, heading, self.sine.lookahead, self.g,
                               self.ac.bank_max), "sine"

    def nominal(self, obs: Observation, state: np.ndarray, visible: bool,
                target: np.ndarray) -> tuple[float, str]:
        vt = self.target_velocity()
        if float(np.hypot(*vt)) >= max(self.opts.sine_above * self.v, 1e-6):
            return self._sine_bank(state, target, vt)
        self.track = None
        bank, _ = super().nominal(obs, state, visible, target)
        return bank, "rose"


@register_planner("rose", RoseOptions)
def _rose(ctx: Context, opts: RoseOptions) -> Rose:
    """Rose-curve loiter and sinusoidal mode (Lee et al. 2003)."""
    return Rose(ctx, opts)


__all__ = ["CircleLoiter", "CircleOptions", "Pattern", "PatternOptions", "Rose", "RoseOptions",
           "TwoArcs", "TwoArcsOptions"]
