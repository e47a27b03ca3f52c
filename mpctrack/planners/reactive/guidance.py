"""Reactive guidance laws of thesis chapter 4 (pure functions; the planners that use them
are in :mod:`mpctrack.planners.reactive.spiral` and :mod:`mpctrack.planners.reactive.patterns`).

Conventions (thesis Fig. 4.1, 4.4): η is the bearing of the aim point from the velocity
vector, counter-clockwise positive, in (−π, π]; u is the lateral acceleration to the
*right*; the bank that produces it in a coordinated turn is φ = atan(u/g) (φ > 0 turns
right), clamped to ±φmax.

* Inner loop — the L1 law of Park, Deyst & How (2004), eq. (4.1):
  u = 2·V²/L1·sin(η* − η). With η* = 0 it is the autopilot form a = K·V²/L1·sin η,
  K = 2, towards the aim point ("target aim", Table 4.1).
* Measurement — η and L1 from image coordinates, eq. (4.2)–(4.4); white noise on η at a
  given signal-to-noise ratio, eq. (4.10).
* Outer loop — the spiral strategy (4.3): η* minimises eq. (4.9) under the FOV
  constraint (4.8); the mode switch of 4.3.3.
* NFZs — the thesis's bearing law u = K·cos θ / d inside R_sec (4.3, "Avoiding NFZs")
  and the tangent waypoint of Ducard, Kulling & Geering (2007).
* Patterns for the literature baselines of Table 4.1 (circle, segmented two-arc orbit,
  rose curve, sinusoid) and a progress-tracking L1 path follower (Park et al. 2004) that
  flies them, in the frame of a moving target (target motion as a wind, Rysdyk 2003) or
  on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, special

from mpctrack.dynamics.xp import NP, Namespace, wrap_angle

# ----------------------------------------------------------------------- inner loop


def l1_acceleration(v: Any, l1: Any, eta: Any, eta_star: Any = 0.0,
                    xp: Namespace = NP) -> Any:
    """Lateral acceleration command u = 2·V²/L1·sin(η* − η) (thesis eq. 4.1), m/s²."""
    return 2.0 * v * v / l1 * xp.sin(eta_star - eta)


def bank_for_acceleration(u: Any, g: float, bank_max: float, xp: Namespace = NP) -> Any:
    """Bank φ = atan(u/g) of a coordinated turn, clamped to ±φmax."""
    return xp.fmin(xp.fmax(xp.atan(u / g), -bank_max), bank_max)


def l1_bank(v: float, l1: float, eta: float, eta_star: float, g: float,
            bank_max: float) -> float:
    """Bank command of eq. (4.1) for a measured (η, L1) and a setpoint η*.

    Beyond a heading error |η* − η| of 90° the law's sine shrinks back to zero (an aim
    point straight behind is an unstable equilibrium); there the command saturates at
    full bank in the direction of the error, as L1 implementations do (Park et al. 2004).
    """
    err = float(wrap_angle(eta_star - eta))
    if abs(err) > np.pi / 2:
        return float(np.sign(err) * bank_max)
    return float(bank_for_acceleration(l1_acceleration(v, l1, eta, eta_star), g, bank_max))


def l1_bank_to_point(state: np.ndarray, v: float, point: np.ndarray, g: float,
                     bank_max: float, eta_star: float = 0.0, l1_min: float = 1.0) -> float:
    """Bank command steering a UAV at ``state`` (x, y, ψ, …) towards ``point`` (eq. 4.1)."""
    d = np.asarray(point, float) - state[:2]
    l1 = max(float(np.hypot(d[0], d[1])), l1_min)
    eta = float(wrap_angle(np.arctan2(d[1], d[0]) - state[2]))
    return l1_bank(v, l1, eta, eta_star, g, bank_max)


def heading_bank(state: np.ndarray, v: float, heading: float, l1: float, g: float,
                 bank_max: float) -> float:
    """Eq. (4.1) towards a carrot ``l1`` ahead along the ground ``heading`` (η* = 0)."""
    return l1_bank(v, l1, float(wrap_angle(heading - state[2])), 0.0, g, bank_max)


# ---------------------------------------------------------------------- measurement


def eta_l1_from_image(x_f: float, y_f: float, f: float, alpha: float, beta: float,
                      bank: float, altitude: float, l1_max: float = 1e6) -> tuple[float, float]:
    """``(η, L1)`` from image coordinates: η = α − atan(x_f/f) (eq. 4.4),
    δ = atan(y_f/f) + β + φ·sin η (eq. 4.3), L1 = h₀/tan δ (eq. 4.2).

    L1 is capped at ``l1_max`` when the line of sight reaches the horizon (δ ≤ 0).
    """
    eta = alpha - math.atan(x_f / f)
    delta = math.atan(y_f / f) + beta + bank * math.sin(eta)
    l1 = altitude / math.tan(delta) if delta > 0 else l1_max
    return float(wrap_angle(eta)), min(l1, l1_max)


def noise_amplitude(signal_amplitude: float, snr: float) -> float:
    """Noise amplitude for a signal-to-noise ratio SNR = (A_signal/A_noise)² (eq. 4.10)."""
    return signal_amplitude / math.sqrt(snr)


# ------------------------------------------------------------------ spiral strategy


def spiral_cost(eta_star: Any, v: float, f: float, lam: float, alpha: float) -> Any:
    """J = λ·V²·cos²η* + f²·tan²(α − η*) (thesis eq. 4.9; J1 eq. 4.5, J2 eq. 4.7)."""
    return lam * v * v * np.cos(eta_star) ** 2 + f * f * np.tan(alpha - eta_star) ** 2


def fov_interval(alpha: float, half_fov: float, pole_margin: float = 1e-4
                 ) -> tuple[float, float]:
    """The FOV constraint (4.8), η* ∈ [α − ‖FOV‖/2, α + ‖FOV‖/2], kept ``pole_margin``
    inside the poles of tan(α − η*) at α ± π/2 where J is infinite."""
    w = min(half_fov, np.pi / 2 - pole_margin)
    return alpha - w, alpha + w


def optimal_eta(v: float, f: float, lam: float, alpha: float, half_fov: float,
                side: float = 1.0, grid: int = 181) -> float:
    """η* minimising J (eq. 4.9) under the FOV constraint (4.8), numerically.

    J may have a minimum on each side of the optical axis α (with α = 0 they are mirror
    images, ±η*: "η* = α ± ‖FOV‖/2, depending from the side that the target is
    approached", 4.3.3). Each half-interval [lo, α] and [α, hi] is scanned on a grid and
    the best grid point refined by bounded Brent; the lower J wins, a tie (within 1e-12
    relative) going to ``side`` (+1: target on the left, −1: on the right).
    """
    lo, hi = fov_interval(alpha, half_fov)
    best: list[tuple[float, float]] = []
    for a, b in ((max(lo, min(alpha, hi)), hi), (lo, min(hi, max(alpha, lo)))):
        if b - a <= 0:
            continue
        xs = np.linspace(a, b, grid)
        k = int(np.argmin(spiral_cost(xs, v, f, lam, alpha)))
        ba, bb = xs[max(k - 1, 0)], xs[min(k + 1, grid - 1)]
        res = optimize.minimize_scalar(lambda e: float(spiral_cost(e, v, f, lam, alpha)),
                                       bounds=(ba, bb), method="bounded",
                                       options={"xatol": 1e-10})
        x = float(res.x) if res.fun <= spiral_cost(xs[k], v, f, lam, alpha) else float(xs[k])
        best.append((float(spiral_cost(x, v, f, lam, alpha)), x))
    jmin = min(j for j, _ in best)
    tied = [x for j, x in best if j <= jmin + 1e-12 * max(1.0, abs(jmin))]
    return max(tied, key=lambda x: side * x)


def optimal_eta_closed_form(v: float, f: float, lam: float) -> float:
    """η* ≥ 0 for a camera on the nose (α = 0) without an active FOV bound:
    dJ/dη* = 0 ⇔ cos⁴η* = f²/(λV²) (0 when f² ≥ λV², where η* = 0 is the minimum)."""
    r = f * f / (lam * v * v)
    return 0.0 if r >= 1.0 else math.acos(r ** 0.25)


# modes of the strategy of 4.3.3 (Fig. 4.6)
MOVE_IN, SPIRAL, MOVE_OUT = "in", "spiral", "out"


def spiral_mode(previous: str, rho: float, rho_min: float, d_max: float) -> str:
    """The mode switch of 4.3.3: move in (η = 0) beyond D_max, spiral (η = η*) in
    (ρ_min, D_max), and once inside ρ_min move out radially (η = π) *while* ρ ≤ D_max."""
    if previous == MOVE_OUT and rho <= d_max:
        return MOVE_OUT
    if rho >= d_max:
        return MOVE_IN
    if rho > rho_min:
        return SPIRAL
    return MOVE_OUT


# ------------------------------------------------------------------------------ NFZ


def nfz_nearest(world: Any, xy: np.ndarray, h: float = 0.25) -> tuple[float, np.ndarray]:
    """Clearance d to the nearest NFZ and the unit vector towards its nearest boundary
    point (minus the clearance gradient, by central differences: any NFZ shape)."""
    p = np.asarray(xy, float)
    pts = p + np.array([[0, 0], [h, 0], [-h, 0], [0, h], [0, -h]], float)
    c = world.nfz_clearance(pts)
    grad = np.array([c[1] - c[2], c[3] - c[4]]) / (2 * h)
    n = float(np.hypot(*grad))
    direction = -grad / n if n > 0 else np.array([1.0, 0.0])
    return float(c[0]), direction


def nfz_bearing_acceleration(d: float, theta: float, gain: float, d_floor: float = 1.0
                             ) -> float:
    """The thesis's NFZ law u = K·cos θ / d (4.3), turning away from the zone.

    θ is the bearing of the NFZ from the velocity (counter-clockwise positive); u > 0 is
    to the right. The sign makes θ = ±90° (flying tangentially) the equilibrium: a zone
    ahead pushes the nose away, a zone behind pulls it back, so the UAV goes around.
    """
    return float(np.sign(theta) or 1.0) * gain * math.cos(theta) / max(d, d_floor)


def tangent_waypoint(p: np.ndarray, goal: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                     heading: float) -> np.ndarray | None:
    """Ducard, Kulling & Geering (2007): if the segment p → goal crosses a (safety) circle,
    a waypoint on the tangent from p to the first such circle, on the side needing the
    smaller heading change; None when the way is clear. Inside a circle: straight out."""
    p, goal = np.asarray(p, float), np.asarray(goal, float)
    seg = goal - p
    len2 = float(seg @ seg)
    best, best_t = None, np.inf
    for c, r in zip(np.asarray(centers, float), np.asarray(radii, float), strict=True):
        dc = c - p
        dist = float(np.hypot(*dc))
        if dist <= r:  # inside the safety circle: leave radially
            out = -dc / dist if dist > 0 else np.array([math.cos(heading), math.sin(heading)])
            return p + out * 2 * r
        t = float(np.clip(dc @ seg / len2, 0.0, 1.0)) if len2 > 0 else 0.0
        if float(np.hypot(*(c - (p + t * seg)))) < r and t < best_t:
            best_t, best = t, (c, r, dist)
    if best is None:
        return None
    c, r, dist = best
    base = math.atan2(c[1] - p[1], c[0] - p[0])
    gamma = math.asin(min(r / dist, 1.0))
    reach = math.sqrt(max(dist * dist - r * r, 0.0))
    options = [base + gamma, base - gamma]
    ang = min(options, key=lambda a: abs(float(wrap_angle(a - heading))))
    return p + reach * np.array([math.cos(ang), math.sin(ang)])


# ---------------------------------------------------------------- patterns, follower


def circle_path(radius: float, n: int = 360, clockwise: bool = False) -> np.ndarray:
    """A circle about the origin (the target), flown counter-clockwise unless told."""
    th = np.linspace(0, 2 * np.pi, n, endpoint=False) * (-1 if clockwise else 1)
    return radius * np.stack([np.cos(th), np.sin(th)], axis=1)


def two_arc_path(r_near: float, r_far: float, axis: float, transition_in: float,
                 transition_out: float, n: int = 720, clockwise: bool = False) -> np.ndarray:
    """Segmented orbit of Stolle & Rysdyk (2003): two target-centred arcs of different
    radius, the far arc (r_far) centred on the polar angle ``axis``, the near arc opposite.

    Along the direction of flight the far arc hands over to the near arc through an
    inward transition of ``transition_in`` radians of polar angle, centred 90° after
    ``axis``, and the near arc back to the far one through an outward transition of
    ``transition_out`` radians centred 90° before it; the radius blends as a cosine.
    """
    s = -1.0 if clockwise else 1.0
    th = np.linspace(0, 2 * np.pi, n, endpoint=False) * s
    u = s * np.asarray(wrap_angle(th - axis))  # orbit phase: 0 mid far arc, ±π mid near arc

    def blend(x: np.ndarray, width: float) -> np.ndarray:
        return 0.5 * (1 - np.cos(np.pi * np.clip((x - (np.pi - width) / 2) / width, 0, 1)))

    b = np.where(u >= 0, blend(u, transition_in), blend(-u, transition_out))
    r = r_far + (r_near - r_far) * b
    return np.stack([r * np.cos(th), r * np.sin(th)], axis=1)


def rose_path(a: float, k: int, axis: float = 0.0, n: int = 1440) -> np.ndarray:
    """Rose curve r = a·cos(k(θ − axis)) of Lee et al. (2003), petals through the
    target; traced over θ ∈ [0, π) for odd k (k petals) or [0, 2π) for even k (2k)."""
    span = np.pi if k % 2 else 2 * np.pi
    th = np.linspace(0, span, n, endpoint=False)
    r = a * np.cos(k * th)
    th = th + axis
    return np.stack([r * np.cos(th), r * np.sin(th)], axis=1)


def rose_min_length(k: int, rho_min: float) -> float:
    """Least petal length a with the petal-tip radius a/(1 + k²) ≥ ρ_min (tip curvature
    of r = a cos kθ is (1 + k²)/a)."""
    return (1 + k * k) * rho_min


def sinusoid_ratio(m: float) -> float:
    """Along-track progress per unit arc length of y = A sin(kx) with m = (A·k)²:
    λ / arc length = 1 / ((2/π)·√(1+m)·E(m/(1+m)))."""
    return 1.0 / (2 / np.pi * math.sqrt(1 + m) * float(special.ellipe(m / (1 + m))))


def sinusoid_parameters(speed_ratio: float, curvature_max: float) -> tuple[float, float]:
    """Amplitude A and wavelength λ of the sinusoidal mode of Lee et al. (2003): the UAV's
    mean progress along the target's track equals the target speed (``speed_ratio`` =
    V_t/V_d) and the peak curvature A·(2π/λ)² equals ``curvature_max``."""
    r = min(max(speed_ratio, 1e-3), 1 - 1e-9)
    m = optimize.brentq(lambda m: sinusoid_ratio(m) - r, 0.0, 1e8, xtol=1e-12)
    k = curvature_max / math.sqrt(m)  # A·k² = κ_max and A·k = √m
    return m / curvature_max, 2 * np.pi / k


def wind_triangle_heading(v: float, target_velocity: np.ndarray, direction: np.ndarray
                          ) -> float:
    """Ground heading whose velocity V_d (|V_d| = v) makes the velocity relative to a
    target moving at ``target_velocity`` point along ``direction`` — the wind correction
    of Rysdyk (2003) with the target's motion as the wind. Falls back to ``direction``
    when the target outruns the UAV in that direction."""
    d = np.asarray(direction, float)
    d = d / max(float(np.hypot(*d)), 1e-12)
    vt = np.asarray(target_velocity, float)
    along = float(vt @ d)
    disc = along * along - float(vt @ vt) + v * v
    if disc < 0:
        return math.atan2(d[1], d[0])
    s = -along + math.sqrt(disc)
    if s <= 0:
        return math.atan2(d[1], d[0])
    vd = vt + s * d
    return math.atan2(vd[1], vd[0])


@dataclass
class PathFollower:
    """L1 reference on a polyline (Park, Deyst & How 2004): the path point ``lookahead``
    metres from the vehicle, ahead of its progress along the path.

    Progress is tracked (the nearest point is searched in a window ahead of the last
    one), so self-crossing paths (rose curves) are flown in order. Far from the path
    (beyond twice the look-ahead) the search is global and the reference is the nearest
    point: the vehicle flies straight back to the path.
    """

    points: np.ndarray  # (n, 2)
    closed: bool
    lookahead: float
    index: int | None = None
    spacing: float = field(init=False)

    def __post_init__(self) -> None:
        seg = np.diff(self.points, axis=0)
        self.spacing = float(np.mean(np.hypot(seg[:, 0], seg[:, 1])))

    def _ids(self, start: int, count: int) -> np.ndarray:
        n = len(self.points)
        ids = start + np.arange(count)
        return ids % n if self.closed else ids[ids < n]

    def reference(self, p: np.ndarray) -> np.ndarray:
        """The reference point for a vehicle at ``p`` (path coordinates)."""
        pts, n = self.points, len(self.points)
        window = int(3 * self.lookahead / max(self.spacing, 1e-9)) + 2
        if self.index is not None:
            ids = self._ids(self.index, min(window, n))
            d = np.hypot(*(pts[ids] - p).T)
            k = int(np.argmin(d))
            if d[k] <= 2 * self.lookahead:
                self.index = int(ids[k])
            else:
                self.index = None
        if self.index is None:
            d = np.hypot(*(pts - p).T)
            self.index = int(np.argmin(d))
            if d[self.index] > 2 * self.lookahead:
                return pts[self.index].copy()
        ahead = self._ids(self.index, min(window, n))
        far = np.flatnonzero(np.hypot(*(pts[ahead] - p).T) >= self.lookahead)
        if len(far):
            return pts[ahead[far[0]]].copy()
        return pts[ahead[-1]].copy()
