"""Noisy detections and the target estimators that turn them into the planners' view.

Thesis 5.1 assumes "a precise UAV and target pose estimate"; its first item of future work
(6.10) is an estimator that "can replace the need for full information". Here:

* :class:`Detector` — the camera's detections (``[detection]`` of the formulation,
  :class:`~mpctrack.problem.disturbances.DetectionConfig`): a target in view is detected
  with probability p_d(L) = p_max·(1 − (L/D_max)^k), displaced by Gaussian noise
  σ(L) = σ₀ + s·L; false alarms arrive as a Poisson process, uniform over the D_max disc.
* :class:`KalmanEstimator` — a constant-velocity Kalman filter (white-acceleration model;
  ``filterpy``'s ``KalmanFilter`` and ``Q_discrete_white_noise``) with a χ² gate that
  rejects false alarms, re-initialised on the nearest detection after a track loss.
* :class:`RoadParticleFilter` — a particle filter on the road graph (the road-constrained
  estimation the thesis cites in 5.4.2): particles hold an edge, a distance along it and a
  speed; at a node they take a random onward road; the likelihood mixes a Gaussian with a
  clutter floor; systematic resampling drawn from the run's own generator
  (:func:`systematic_resample`; filterpy's draws from numpy's global state).

Every estimator answers :meth:`estimate` (position, velocity at the current time). The
simulator (``sim/loop.py``) gives planners the posterior at the last accepted detection
and its time, exactly as it gave them the last sighting before.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

__all__ = ["Detector", "KalmanEstimator", "RoadParticleFilter", "make_estimator"]


class Detector:
    """Detections of the target by each UAV's camera (see the module docstring)."""

    def __init__(self, cfg: Any, d_max: tuple[float, ...], dt: float,
                 rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.d_max = np.asarray(d_max, float)
        self.dt = dt
        self.rng = rng

    def p_detect(self, ground_range: np.ndarray, uav: int = 0) -> np.ndarray:
        """p_d(L) = p_max·(1 − (L/D_max)^k), floored at 0."""
        ratio = np.asarray(ground_range, float) / self.d_max[uav]
        return self.cfg.p_max * np.clip(1.0 - ratio**self.cfg.p_exponent, 0.0, 1.0)

    def sigma(self, ground_range: float) -> float:
        """σ(L) = σ₀ + s·L, m (floored at 1 cm so that the filters stay well posed)."""
        return max(self.cfg.sigma + self.cfg.sigma_slope * float(ground_range), 0.01)

    def detect(self, uav_xy: np.ndarray, in_view: np.ndarray, target_xy: np.ndarray
               ) -> list[tuple[int, np.ndarray, float]]:
        """``(uav, measured xy, σ)`` for each detection this tick (true ones first)."""
        out: list[tuple[int, np.ndarray, float]] = []
        rng, cfg = self.rng, self.cfg
        for i, xy in enumerate(np.asarray(uav_xy, float)):
            rng_i = float(np.linalg.norm(target_xy - xy))
            u = rng.random()
            if in_view[i] and u < float(self.p_detect(rng_i, i)):
                s = self.sigma(rng_i)
                out.append((i, target_xy + rng.normal(0.0, s, 2), s))
            if cfg.false_alarm_rate > 0:
                for _ in range(int(rng.poisson(cfg.false_alarm_rate * self.dt))):
                    r = self.d_max[i] * math.sqrt(rng.random())
                    a = 2 * math.pi * rng.random()
                    out.append((i, xy + r * np.array([math.cos(a), math.sin(a)]),
                                self.sigma(r)))
        return out


class KalmanEstimator:
    """Constant-velocity Kalman filter on (x, y, vₓ, v_y) with a χ² gate."""

    def __init__(self, cfg: Any, v_max: float) -> None:
        self.cfg = cfg
        self.v_max = max(v_max, 0.1)
        self.kf = KalmanFilter(dim_x=4, dim_z=2)
        self.kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
        self.ready = False
        self.t = 0.0
        self.last_update = -math.inf

    def _init(self, t: float, z: np.ndarray, sigma: float) -> None:
        self.kf.x = np.array([z[0], z[1], 0.0, 0.0])
        self.kf.P = np.diag([sigma**2, sigma**2, self.v_max**2, self.v_max**2])
        self.ready, self.t, self.last_update = True, t, t

    def _predict_to(self, t: float) -> None:
        dt = t - self.t
        if dt <= 0:
            return
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q = Q_discrete_white_noise(dim=2, dt=dt, var=self.cfg.accel_sigma**2, block_size=2,
                                   order_by_dim=False)
        self.kf.predict(F=f, Q=q)
        self.t = t

    def step(self, t: float, detections: list[tuple[int, np.ndarray, float]]) -> bool:
        """Predict to ``t`` and fold in the gated detections; True when one was accepted."""
        if not detections:
            if self.ready:
                self._predict_to(t)
            return False
        if not self.ready:
            _, z, s = detections[0]
            self._init(t, z, s)
            return True
        self._predict_to(t)
        best, best_d2 = None, math.inf
        for _, z, s in detections:
            r = np.eye(2) * s**2
            innov = z - self.kf.H @ self.kf.x
            big_s = self.kf.H @ self.kf.P @ self.kf.H.T + r
            d2 = float(innov @ np.linalg.solve(big_s, innov))
            if d2 < best_d2:
                best, best_d2 = (z, r), d2
        assert best is not None
        if best_d2 > self.cfg.gate:
            if t - self.last_update >= self.cfg.loss_after:  # track lost: start again
                _, z, s = min(detections, key=lambda d: float(np.sum((d[1] - self.kf.x[:2])**2)))
                self._init(t, z, s)
                return True
            return False
        self.kf.update(best[0], R=best[1])
        self.last_update = t
        return True

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) at the time of the last step."""
        return self.kf.x[:2].copy(), self.kf.x[2:].copy()


class RoadParticleFilter:
    """Particles on the road graph (node positions ``pos``, undirected ``edges``)."""

    def __init__(self, cfg: Any, positions: np.ndarray, graph: Any, v_max: float,
                 rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.pos = np.asarray(positions, float)
        self.v_max = max(v_max, 0.1)
        self.rng = rng
        self.edges = np.array(sorted((min(a, b), max(a, b)) for a, b in graph.edges()), int)
        n = len(self.pos)
        deg = np.array([graph.degree(k) for k in range(n)])
        self.nbr = np.full((n, max(1, int(deg.max()))), -1, int)
        for k in range(n):
            nb = sorted(graph.neighbors(k))
            self.nbr[k, :len(nb)] = nb
        self.deg = deg
        m = cfg.particles
        self.a = np.zeros(m, int)  # from node
        self.b = np.zeros(m, int)  # to node
        self.s = np.zeros(m)  # metres from a towards b
        self.v = np.zeros(m)
        self.w = np.full(m, 1.0 / m)
        self.ready = False
        self.t = 0.0
        self.last_update = -math.inf

    def _xy(self) -> np.ndarray:
        pa, pb = self.pos[self.a], self.pos[self.b]
        length = np.maximum(np.linalg.norm(pb - pa, axis=1), 1e-9)
        return pa + (pb - pa) * (self.s / length)[:, None]

    def _init(self, t: float, z: np.ndarray, sigma: float) -> None:
        pa, pb = self.pos[self.edges[:, 0]], self.pos[self.edges[:, 1]]
        d = pb - pa
        length = np.maximum(np.linalg.norm(d, axis=1), 1e-9)
        u = np.clip(np.einsum("ij,ij->i", z - pa, d) / length**2, 0.0, 1.0)
        dist = np.linalg.norm(pa + d * u[:, None] - z, axis=1)
        spread = max(sigma, 5.0)
        p = np.exp(-0.5 * ((dist - dist.min()) / spread) ** 2)
        m = self.cfg.particles
        k = self.rng.choice(len(self.edges), size=m, p=p / p.sum())
        s = np.clip(u[k] * length[k] + self.rng.normal(0.0, spread, m), 0.0, length[k])
        flip = self.rng.random(m) < 0.5
        self.a = np.where(flip, self.edges[k, 1], self.edges[k, 0])
        self.b = np.where(flip, self.edges[k, 0], self.edges[k, 1])
        self.s = np.where(flip, length[k] - s, s)
        self.v = self.rng.uniform(0.0, self.v_max, m)
        self.w = np.full(m, 1.0 / m)
        self.ready, self.t, self.last_update = True, t, t

    def _predict_to(self, t: float) -> None:
        dt = t - self.t
        if dt <= 0:
            return
        rng = self.rng
        self.v = np.clip(self.v + rng.normal(0.0, self.cfg.speed_sigma * math.sqrt(dt),
                                             len(self.v)), 0.0, self.v_max)
        self.s = self.s + self.v * dt
        for _ in range(1000):  # bounded: a step never crosses this many edges
            length = np.linalg.norm(self.pos[self.b] - self.pos[self.a], axis=1)
            over = np.flatnonzero(self.s >= length)
            if not len(over):
                break
            node, came = self.b[over], self.a[over]
            deg = self.deg[node]
            pick = (rng.random(len(over)) * np.maximum(deg - 1, 1)).astype(int)
            nb = self.nbr[node]
            # skip the road we came along unless it is a dead end
            cand = np.where(nb == came[:, None], -1, nb)
            order = np.argsort(cand < 0, axis=1, kind="stable")
            onward = np.take_along_axis(cand, order, axis=1)
            nxt = np.where(deg > 1, onward[np.arange(len(over)), np.minimum(pick, deg - 2)],
                           came)
            self.s[over] -= length[over]
            self.a[over], self.b[over] = node, nxt
        self.t = t

    def step(self, t: float, detections: list[tuple[int, np.ndarray, float]]) -> bool:
        """Predict to ``t``, weight by the detections; True when one was accepted."""
        if not detections:
            if self.ready:
                self._predict_to(t)
            return False
        if not self.ready or t - self.last_update >= self.cfg.loss_after * 30:
            _, z, s = detections[0]
            self._init(t, z, s)
            return True
        self._predict_to(t)
        xy = self._xy()
        like = np.ones(len(self.w))
        best = 0.0
        for _, z, s in detections:
            g = np.exp(-0.5 * np.sum((xy - z) ** 2, axis=1) / s**2)
            best = max(best, float(np.max(g)))
            like *= self.cfg.clutter_weight + g
        w = self.w * like
        if best < 1e-6 and t - self.last_update >= self.cfg.loss_after:
            _, z, s = detections[0]  # nothing near any particle: start again
            self._init(t, z, s)
            return True
        if not np.isfinite(w.sum()) or w.sum() <= 0:
            return False
        self.w = w / w.sum()
        if 1.0 / np.sum(self.w**2) < 0.5 * len(self.w):
            idx = systematic_resample(self.w, self.rng)
            self.a, self.b, self.s, self.v = self.a[idx], self.b[idx], self.s[idx], self.v[idx]
            self.w = np.full(len(self.w), 1.0 / len(self.w))
        if best < 1e-3:  # only clutter-like evidence: not a sighting
            return False
        self.last_update = t
        return True

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """(weighted mean position, weighted mean velocity) at the last step's time."""
        xy = self._xy()
        d = self.pos[self.b] - self.pos[self.a]
        u = d / np.maximum(np.linalg.norm(d, axis=1), 1e-9)[:, None]
        return self.w @ xy, self.w @ (u * self.v[:, None])


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices of a systematic resampling of ``weights`` (Kitagawa 1996): N points
    (u + k)/N, k = 0..N-1, one uniform offset u, through the cumulative weights. Particle
    i is drawn ⌊N·wᵢ⌋ or ⌈N·wᵢ⌉ times. The algorithm of ``filterpy.monte_carlo``'s, whose
    offset comes from numpy's global random state: it made a seeded run differ from
    itself (issue 17's robustness table), so the offset here comes from the run's stream."""
    n = len(weights)
    cum = np.cumsum(weights)
    cum[-1] = 1.0  # against rounding
    return np.searchsorted(cum, (rng.random() + np.arange(n)) / n, side="right")


def make_estimator(cfg: Any, world: Any, v_max: float, rng: np.random.Generator) -> Any:
    """The estimator named by ``cfg.estimator`` (not ``full``)."""
    if cfg.estimator == "kalman":
        return KalmanEstimator(cfg, v_max)
    if cfg.estimator == "road-pf":
        if world.roads is None:
            raise ValueError("road-pf needs a road network")
        return RoadParticleFilter(cfg, world.road_positions(), world.roads, v_max, rng)
    raise ValueError(f"no estimator {cfg.estimator!r}")
