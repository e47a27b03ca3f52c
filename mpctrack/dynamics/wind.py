"""Wind: a mean wind plus Dryden turbulence, and a wind estimate from the ground track.

* :func:`dryden_parameters` — σ_u, σ_v and the scale lengths L_u, L_v of the low-altitude
  Dryden model (MIL-HDBK-1797, h < 1000 ft): L_u = h/(0.177 + 0.000823 h)^1.2, L_v = L_u/2,
  σ_w = 0.1·W₂₀, σ_u = σ_v = σ_w/(0.177 + 0.000823 h)^0.4 (h in ft).
* :class:`DrydenGusts` — the longitudinal and lateral gust of each UAV, sampled along its
  path (frozen turbulence at airspeed V): H_u(s) = σ_u √(2L_u/πV)/(1 + (L_u/V)s) and
  H_v(s) = σ_v √(2L_v/πV)(1 + 2√3(L_v/V)s)/(1 + 2(L_v/V)s)², discretised exactly (zero
  order noise, Van Loan), started in their stationary distribution, turned from the body
  axes into the ground frame and clipped to the stated gust bound.
* :class:`WindField` — what the simulator flies the UAVs through: mean + gusts.
* :class:`GroundTrackWind` — a planner's estimate of the mean wind from its own ground
  track: the flown displacement minus the air-relative arc of its own command, low-pass
  filtered (the "estimated" wind model of the planners).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from scipy import linalg, signal

from mpctrack.dynamics.models import DubinsAircraft

FT = 0.3048  # m per ft
KT = 0.514444  # m/s per knot
W20_LEVELS = {"light": 15.0 * KT, "moderate": 30.0 * KT, "severe": 45.0 * KT}  # MIL-F-8785C
Z0_FT = 0.15  # MIL-F-8785C wind-shear surface roughness (flight phase C), ft


def w20_from_mean(mean_speed: float, altitude: float) -> float:
    """W₂₀ whose MIL-F-8785C log profile W(h) = W₂₀ ln(h/z₀)/ln(20/z₀) gives ``mean_speed``
    at ``altitude`` (m)."""
    h_ft = max(altitude / FT, 20.0)
    return mean_speed * math.log(20.0 / Z0_FT) / math.log(h_ft / Z0_FT)


def dryden_parameters(w20: float, altitude: float) -> tuple[float, float, float, float]:
    """(σ_u, σ_v, L_u, L_v) in m/s and m, low-altitude model (altitude clamped to 10–1000 ft)."""
    h = min(max(altitude / FT, 10.0), 1000.0)
    base = 0.177 + 0.000823 * h
    l_u = h / base**1.2 * FT
    sigma_w = 0.1 * w20
    sigma_u = sigma_w / base**0.4
    return sigma_u, sigma_u, l_u, l_u / 2.0


def _shaping_filter(num: list[float], den: list[float], sigma: float, dt: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of a filter driven by white noise, scaled so that its
    stationary output standard deviation is ``sigma``: (Φ, chol Q_d, C, stationary cov)."""
    a, b, c, _ = signal.tf2ss(num, den)
    n = a.shape[0]
    # Van Loan: Φ = e^{A dt}, Q_d = ∫ e^{Aτ} B Bᵀ e^{Aᵀτ} dτ (unit-intensity noise)
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = b @ b.T
    m[n:, n:] = a.T
    e = linalg.expm(m * dt)
    phi = e[n:, n:].T
    qd = phi @ e[:n, n:]
    qd = 0.5 * (qd + qd.T)
    p = linalg.solve_discrete_lyapunov(phi, qd)
    scale = sigma / math.sqrt(float((c @ p @ c.T).item()))
    chol = np.linalg.cholesky(qd + 1e-18 * np.eye(n)) * scale
    return phi, chol, c[0], p * scale**2


class DrydenGusts:
    """Body-axis Dryden gusts (u along the nose, v to the left) for ``n`` UAVs."""

    def __init__(self, n: int, sigma_u: float, sigma_v: float, l_u: float, l_v: float,
                 airspeed: float, dt: float, gust_max: float, rng: np.random.Generator) -> None:
        tu, tv = l_u / airspeed, 2.0 * l_v / airspeed
        self.filters = [_shaping_filter([1.0], [tu, 1.0], sigma_u, dt),
                        _shaping_filter([2.0 * math.sqrt(3.0) * l_v / airspeed, 1.0],
                                        [tv * tv, 2.0 * tv, 1.0], sigma_v, dt)]
        self.rng = rng
        self.gust_max = gust_max
        self.x = [rng.multivariate_normal(np.zeros(len(f[2])), f[3], size=n)
                  for f in self.filters]

    def sample(self, psi: np.ndarray) -> np.ndarray:
        """The current gust of each UAV in the ground frame (n, 2), then advance one step."""
        u, v = (x @ f[2] for x, f in zip(self.x, self.filters, strict=True))
        c, s = np.cos(psi), np.sin(psi)
        g = np.stack([u * c - v * s, u * s + v * c], axis=-1)
        norm = np.linalg.norm(g, axis=-1, keepdims=True)
        g = np.where(norm > self.gust_max, g * (self.gust_max / np.maximum(norm, 1e-12)), g)
        for i, (phi, chol, _, _) in enumerate(self.filters):
            w = self.rng.standard_normal(self.x[i].shape)
            self.x[i] = self.x[i] @ phi.T + w @ chol.T
        return g


class WindField:
    """The wind each UAV flies through: the formulation's mean wind plus Dryden gusts
    (``cfg`` a :class:`~mpctrack.problem.disturbances.WindConfig`)."""

    def __init__(self, cfg: Any, aircraft: tuple[DubinsAircraft, ...], dt: float,
                 rng: np.random.Generator) -> None:
        self.mean = np.array(cfg.mean, float)
        self.gusts: list[DrydenGusts] = []
        if cfg.turbulence:
            w20 = (w20_from_mean(cfg.speed, aircraft[0].altitude) if cfg.intensity == "from-wind"
                   else W20_LEVELS[cfg.intensity])
            for ac in aircraft:  # each UAV its own altitude and airspeed
                su, sv, lu, lv = dryden_parameters(w20, ac.altitude)
                self.gusts.append(DrydenGusts(1, su, sv, lu, lv, ac.speed, dt, cfg.gust_max,
                                              rng))

    def sample(self, states: np.ndarray) -> np.ndarray:
        """Wind (n, 2) at the UAVs' states (n, 4) for the coming step."""
        w = np.repeat(self.mean[None], len(states), axis=0)
        for i, g in enumerate(self.gusts):
            w[i] += g.sample(states[i:i + 1, 2])[0]
        return w


class GroundTrackWind:
    """Mean-wind estimate from the UAV's own ground track (choice: low-pass τ seconds).

    Between two decisions the flown displacement minus the air-relative displacement of
    the command held is the wind's drift (exact for a constant wind without a bank-rate
    limit); an exponential filter of time constant ``tau`` averages the gusts out.
    """

    def __init__(self, aircraft: DubinsAircraft, tau: float = 20.0) -> None:
        self.ac = dataclasses.replace(aircraft, wind=None)
        self.tau = tau
        self.w = np.zeros(2)
        self._prev: tuple[float, np.ndarray, float] | None = None

    def update(self, t: float, state: np.ndarray) -> np.ndarray:
        """Fold in the state at time ``t``; returns the current estimate (2,)."""
        if self._prev is not None:
            t0, s0, bank = self._prev
            dt = t - t0
            if dt > 0:
                air = self.ac.step_array(s0, np.asarray(bank), dt)
                meas = (np.asarray(state[:2], float) - air[:2]) / dt
                self.w = self.w + min(1.0, dt / self.tau) * (meas - self.w)
        self._prev = (t, np.asarray(state, float).copy(), float(state[3]))
        return self.w

    def commanded(self, bank: float) -> None:
        """Record the bank commanded for the coming period."""
        if self._prev is not None:
            self._prev = (self._prev[0], self._prev[1], float(bank))


WIND_MODELS = ("ignored", "known", "estimated")


class ModelWind:
    """The mean wind a planner puts in its own model: ``ignored`` (still air), ``known``
    (the formulation's mean wind) or ``estimated`` (:class:`GroundTrackWind`)."""

    def __init__(self, mode: str, mean: tuple[float, float], aircraft: DubinsAircraft) -> None:
        if mode not in WIND_MODELS:
            raise ValueError(f"wind model {mode!r} is not one of {', '.join(WIND_MODELS)}")
        self.mode = mode
        self.mean = (float(mean[0]), float(mean[1]))
        self.est = GroundTrackWind(aircraft) if mode == "estimated" else None

    def update(self, t: float, state: np.ndarray) -> tuple[float, float] | None:
        """The wind to assume now (None: still air, the model unchanged)."""
        if self.mode == "ignored":
            return None
        if self.est is None:
            return self.mean
        w = self.est.update(t, state)
        return (float(w[0]), float(w[1]))

    def commanded(self, bank: float) -> None:
        """Tell the ground-track estimate which bank was commanded."""
        if self.est is not None:
            self.est.commanded(bank)
