"""What the reactive planners of thesis chapter 4 share: sensing, target estimate, NFZ laws.

:class:`Reactive` gives every planner of :mod:`mpctrack.planners.reactive.spiral` and
:mod:`mpctrack.planners.reactive.patterns` one sensor model (η measured, through the image
coordinates of eq. 4.2–4.4 when the camera has a focal length; optional white noise at an
SNR, eq. 4.10), a target estimate (the last sighting, optionally dead-reckoned), optional
NFZ laws (the thesis's bearing law, 4.3; Ducard et al.'s tangent waypoint) and the NFZ
guard as the last line of defence; subclasses give the nominal bank. :class:`ModeSwitch`
adds the move-in / spiral / move-out loop of 4.3.3 (Fig. 4.6). The laws themselves are
the pure functions of :mod:`mpctrack.planners.reactive.guidance`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mpctrack.dynamics.camera import relative_geometry
from mpctrack.dynamics.wind import ModelWind
from mpctrack.dynamics.xp import wrap_angle
from mpctrack.interfaces import Context, Decision, Observation
from mpctrack.planners.reactive import guidance as gd
from mpctrack.planners.safety import GuardOptions, guarded, make_guard
from mpctrack.problem.config import ConfigValueError, option


@dataclass(frozen=True)
class ReactiveOptions(GuardOptions):
    """Sensor, prediction and NFZ settings shared by the chapter-4 planners."""

    snr: float | None = option(
        "sensor SNR = (A_signal/A_noise)² of the white noise on η "
        "(eq. 4.10); none: no noise",
        default=None, gt=0)
    noise: Literal["gaussian", "uniform"] = option(
        "distribution of the white noise on η at the SNR: 'uniform' on ±A_noise (peak "
        "amplitude A_noise, the Table 4.2 reading, issue 16) or 'gaussian' with mean "
        "|noise| = A_noise (the first reading, kept as the default of the code)",
        default="gaussian")
    noise_signal_deg: float | None = option(
        "A_signal, deg (default: running mean of |η| "
        "measured so far)",
        default=None, gt=0)
    predict: bool = option(
        "dead-reckon the target from its last sighting at its last "
        "seen velocity (else: the last seen position)",
        default=True)
    nfz_avoidance: Literal["none", "bearing", "tangent"] = option(
        "NFZ law before the guard: thesis bearing law u = K cos θ / d (4.3) or "
        "tangent waypoints (Ducard et al. 2007)",
        default="none")
    nfz_r_sec: float | None = option(
        "R_sec, m from the NFZ boundary (default 3·ρ_min + "
        "world.nfz_margin)",
        default=None, gt=0)
    nfz_gain: float | None = option(
        "K of the bearing law, m²/s² (default g·tan φmax·R_sec: "
        "full bank for a zone dead ahead at R_sec)",
        default=None, gt=0)
    wind: Literal["ignored", "known", "estimated"] = option(
        "wind triangle of the L1 law (Park et al. 2004): ignored (steer the nose at the "
        "airspeed, the thesis's laws) | known / estimated mean wind (steer the ground course "
        "at the ground speed, bearings taken from the ground velocity)", default="ignored")


@dataclass(frozen=True)
class StrategyOptions(ReactiveOptions):
    """The mode switch of 4.3.3, shared by ``spiral`` and ``spiral-in``."""

    d_max_frac: float = option(
        "D_max of the mode switch / camera range (choice: switch "
        "a little inside the detection radius)",
        default=0.9, gt=0, le=1)
    rho_min_factor: float = option(
        "ρ_min of the mode switch / minimum turning radius", default=1.0, gt=0)


class Reactive:
    """Shared sensing, target estimate, NFZ laws and guard; subclasses give ``nominal``."""

    def __init__(self, ctx: Context, opts: ReactiveOptions) -> None:
        self.opts = opts
        self.k = ctx.uav
        self.ac = ctx.aircraft[self.k]
        self.v = self.ac.speed
        self.h = self.ac.altitude
        self.cam = ctx.cameras[self.k]
        self.g = ctx.formulation.sim.g
        self.rng = ctx.rng
        self.world = ctx.world
        self.guard = make_guard(ctx, opts)
        self.wind = ModelWind(opts.wind, ctx.formulation.wind.mean, self.ac)
        self.r_sec = (opts.nfz_r_sec if opts.nfz_r_sec is not None else
                      3 * self.ac.rho_min + ctx.world.nfz_margin)
        self.nfz_gain = (opts.nfz_gain if opts.nfz_gain is not None else
                         self.g * math.tan(self.ac.bank_max) * self.r_sec)
        self.seen_xy: np.ndarray | None = None
        self.seen_t = 0.0
        self.seen_vel = np.zeros(2)
        self.eta = 0.0  # last measured η (noisy when an SNR is set)
        self.l1 = 0.0
        self._eta_abs = [0.0, 0]  # running sum |η|, count: A_signal of eq. (4.10)

    # -- sensing (eq. 4.2–4.4, 4.10)
    def _measure(self, state: np.ndarray, target_xy: np.ndarray) -> tuple[float, float]:
        cfg = self.cam.cfg
        if cfg.focal_length is not None:
            xf, yf = self.cam.image_coordinates(state, self.h, target_xy)
            eta, l1 = gd.eta_l1_from_image(float(xf), float(yf), cfg.focal_length, cfg.pan,
                                           cfg.tilt, float(state[3]), self.h)
        else:
            e, d, _ = relative_geometry(state, self.h, target_xy)
            eta, l1 = float(e), float(d)
        if self.opts.snr is not None:
            self._eta_abs[0] += abs(eta)
            self._eta_abs[1] += 1
            a_sig = (math.radians(self.opts.noise_signal_deg) if self.opts.noise_signal_deg
                     else self._eta_abs[0] / self._eta_abs[1])
            a_noise = gd.noise_amplitude(a_sig, self.opts.snr)
            if self.opts.noise == "uniform":  # white noise of peak amplitude A_noise
                n = self.rng.uniform(-a_noise, a_noise)
            else:  # white Gaussian noise whose mean absolute value is A_noise
                n = self.rng.normal(0.0, a_noise * math.sqrt(math.pi / 2))
            eta = float(wrap_angle(eta + n))
        return eta, l1

    def sense(self, obs: Observation, state: np.ndarray) -> bool:
        """Update the perceived target; True when this UAV sees it now."""
        own = bool(obs.visible[self.k])
        if own:
            self.eta, self.l1 = self._measure(state, obs.target_xy)
            a = state[2] + self.eta
            self.seen_xy = state[:2] + self.l1 * np.array([math.cos(a), math.sin(a)])
        if own or obs.target_visible or self.seen_xy is None:
            if not own:
                self.seen_xy = np.asarray(obs.target_xy, float).copy()
            self.seen_t = obs.target_seen_t
            self.seen_vel = obs.target_velocity
        return own

    def target_estimate(self, t: float) -> np.ndarray:
        """Last sighting, dead-reckoned if ``predict``."""
        assert self.seen_xy is not None
        if not self.opts.predict:
            return self.seen_xy
        return self.seen_xy + self.seen_vel * (t - self.seen_t)

    def target_velocity(self) -> np.ndarray:
        return self.seen_vel if self.opts.predict else np.zeros(2)

    # -- NFZ laws (4.3, Ducard et al. 2007)
    def avoid(self, state: np.ndarray, goal: np.ndarray) -> float | None:
        """Bank of the NFZ law when it takes over, else None."""
        mode = self.opts.nfz_avoidance
        if mode == "none" or not self.world.has_nfz:
            return None
        d, towards = gd.nfz_nearest(self.world, state[:2])
        if d > self.r_sec:
            return None
        if mode == "bearing":
            theta = float(wrap_angle(math.atan2(towards[1], towards[0]) - state[2]))
            u = gd.nfz_bearing_acceleration(d, theta, self.nfz_gain)
            return float(gd.bank_for_acceleration(u, self.g, self.ac.bank_max))
        centers, radii = self.world.nfz_discs()
        safe = radii + self.world.nfz_margin + self.ac.rho_min
        wp = gd.tangent_waypoint(state[:2], goal, centers, safe, float(state[2]))
        if wp is None:
            return None
        return gd.l1_bank_to_point(state, self.v, wp, self.g, self.ac.bank_max)

    def nominal(self, obs: Observation, state: np.ndarray, visible: bool,
                target: np.ndarray) -> tuple[float, str]:
        raise NotImplementedError

    def decide(self, obs: Observation) -> Decision:
        state = obs.uavs[self.k]
        visible = self.sense(obs, state)
        target = self.target_estimate(obs.t)
        w = self.wind.update(obs.t, state)
        if w is None:
            bank, status = self.nominal(obs, state, visible, target)
            nfz = self.avoid(state, target)
        else:  # wind triangle: the laws steer the ground velocity (Park et al. 2004)
            steer, crab, self.v = course_state(state, self.ac.speed, w)
            eta = self.eta
            self.eta = float(wrap_angle(eta + crab))  # bearing from the ground velocity
            bank, status = self.nominal(obs, steer, visible, target)
            nfz = self.avoid(steer, target)
            self.eta, self.v = eta, self.ac.speed
        if nfz is not None:
            bank, status = nfz, "nfz"
        bank, over = guarded(self.guard, state, bank)
        self.wind.commanded(bank)
        return Decision(bank, {"safety_overrides": over, "status": status})


def course_state(state: np.ndarray, airspeed: float, wind: tuple[float, float]
                 ) -> tuple[np.ndarray, float, float]:
    """The wind triangle: ``(state with ψ replaced by the ground course χ, crab ψ − χ,
    ground speed V_g)`` for the ground velocity V(cos ψ, sin ψ) + w."""
    vg = airspeed * np.array([math.cos(state[2]), math.sin(state[2])]) + np.asarray(wind)
    chi = math.atan2(vg[1], vg[0])
    steer = np.array(state, float).copy()
    steer[2] = chi
    return steer, float(wrap_angle(state[2] - chi)), max(float(np.hypot(*vg)), 0.1)


class ModeSwitch(Reactive):
    """The loop of 4.3.3 (Fig. 4.6), used by ``spiral`` and ``spiral-in``."""

    def __init__(self, ctx: Context, opts: StrategyOptions) -> None:
        super().__init__(ctx, opts)
        self.mode = gd.MOVE_IN
        self.d_max = opts.d_max_frac * self.cam.d_max
        self.rho_min = opts.rho_min_factor * self.ac.rho_min
        if self.rho_min >= self.d_max:
            raise ConfigValueError("rho_min_factor", f"ρ_min of the switch ({self.rho_min:.1f} "
                                   f"m) must be below D_max ({self.d_max:.1f} m)")

    def geometry(self, state: np.ndarray, visible: bool, target: np.ndarray
                 ) -> tuple[float, float]:
        """(η, ρ): measured when in sight, else towards the target estimate."""
        if visible:
            return self.eta, max(self.l1, 1.0)
        e, d, _ = relative_geometry(state, self.h, target)
        return float(e), max(float(d), 1.0)

    def switch(self, rho: float) -> tuple[str, bool]:
        """The new mode and whether it was just entered."""
        new = gd.spiral_mode(self.mode, rho, self.rho_min, self.d_max)
        entered = new != self.mode
        self.mode = new
        return new, entered


__all__ = ["ModeSwitch", "Reactive", "ReactiveOptions", "StrategyOptions"]
