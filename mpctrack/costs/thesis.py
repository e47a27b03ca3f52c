"""The evaluation functions of thesis chapter 5, written once over an array namespace.

Every term takes plain components (``x``, ``y``, ``ψ`` of the UAV, ``tx``, ``ty`` of the
target, …) and an ``xp`` namespace (:mod:`mpctrack.dynamics.xp`): with ``NP`` they evaluate numpy
arrays of any shape (greedy and A* cost all candidate paths at once); with ``CASADI`` they
build CasADi expressions of scalar or column-vector symbols (NMPC). Obstacle data — NFZ
and occluder centres and radii — are numpy constants in both cases.

UAV side (5.3.1), per configuration:

* :func:`nfz_cost` — J_o, eq. (5.1): Σ max(R_cr + R_i − d_i, 0)²;
* :func:`range_cost` — J_e, eq. (5.2a–c): max(κ, λ), κ = max(d − R_max + ε, 0),
  λ = max(R_min − d, 0);
* :func:`shadow_cost` — J_sh^d, eq. (5.5) with the shadow centres of eq. (5.3–5.4)
  (:func:`mpctrack.world.geometry.shadow_centre`): Σ max(R_sh − d_i^sh, 0)²;
* :func:`fov_cost` — J_f, eq. (5.6);
* :func:`uav_stage_cost` — J_i^d, eq. (5.7), the weighted sum;
* :func:`depth_weights` / :func:`path_cost` — eq. (5.8), (5.11–5.12): J_p = Σ w_i J_i with
  w_1 = 1, w_i = α·w_{i−1};
* :func:`overlap_cost` — the no-overlap principle of two-UAV tracking (5.6.1, no equation
  number in the thesis).

Target side (5.4.3), for the off-road evader and its prediction:

* :func:`ground_obstacle_cost` — J_go, eq. (5.14);
* :func:`shadow_attraction_cost` — J_sh^t, eq. (5.15);
* :func:`inertia_cost` — J_in, eq. (5.16);
* :func:`bounds_cost` — keeps the evader inside the world (our addition, a choice: the
  thesis's evader was "obliged to stay within a virtual area", Fig. 5.13);
* :func:`target_stage_cost` — J_i^t, eq. (5.9).

Non-smooth hinges. max(z, 0)² (eq. 5.1, 5.5, 5.14, 5.15) is C¹ already; the linear hinges
of eq. (5.2) are not. ``smooth_m`` > 0 replaces every hinge max(z, 0) by the smooth
stand-in ½(z + √(z² + μ²)) (μ = ``smooth_m``, metres; error ≤ μ/2, vanishing as μ → 0),
and max(κ, λ) of eq. (5.2c) by κ + λ (equal to it whenever R_min < R_max − ε, since κ and λ
are then never positive together). It needs only ``sqrt``, so both namespaces share it.
The smoothing is for gradient-based planners only (NMPC); the search planners use the
exact terms by default, and the simulator always scores exact geometry.

:class:`Scene` carries the obstacles from a :class:`~mpctrack.world.world.World` and can drop
those that cannot contribute near a decision (:meth:`Scene.near`), without changing any
cost value.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import casadi
import numpy as np

from mpctrack.costs.scene import Scene
from mpctrack.costs.user import CostTerms, user_terms_cost
from mpctrack.dynamics.xp import NP, Namespace, wrap_angle
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.world.geometry import shadow_centre

if TYPE_CHECKING:
    pass

__all__ = [
    "CostOptions",
    "Scene",
    "TargetCostOptions",
    "bounds_cost",
    "depth_weights",
    "fov_cost",
    "ground_obstacle_cost",
    "hinge",
    "inertia_cost",
    "nfz_cost",
    "overlap_cost",
    "path_cost",
    "range_cost",
    "shadow_attraction_cost",
    "shadow_cost",
    "target_stage_cost",
    "tracking_cost",
    "cost_weights",
    "uav_stage_cost",
]



# ----------------------------------------------------------------------------- options
@dataclass(frozen=True)
class CostOptions:
    """Weights and parameters of the UAV configuration cost J_i^d (eq. 5.7, 5.11–5.12).

    The thesis gives none of the weights; the defaults are our choices (NFZ avoidance
    first, thesis 5.3.2: "higher priorities in some mission criteria … i.e. NFZ
    avoidance"). Formulations set them explicitly. Units: J_e is in metres, J_o and J_sh
    in square metres, J_f is dimensionless.
    """

    w_e: float = option("w_e, weight of the range term J_e", ge=0, default=1.0)
    w_o: float = option("w_o, weight of the NFZ term J_o", ge=0, default=10.0)
    w_sh: float = option("w_sh, weight of the shadow term J_sh^d", ge=0, default=1.0)
    w_f: float = option(
        "w_f, weight of the FOV term J_f (0 for a "
        "full-FOV camera)",
        ge=0, default=0.0)
    r_min: float = option("R_min of eq. 5.2b, m", ge=0, default=30.0)
    r_max: float = option("R_max of eq. 5.2a, m", gt=0, default=150.0)
    eps: float = option("ε of eq. 5.2a, m", ge=0, default=10.0)
    r_cr: float | None = option(
        "R_cr of eq. 5.1, m (default: world.nfz_margin)", ge=0, default=None)
    r_sh: float = option("R_sh, shadow radius of eq. 5.5, m", gt=0, default=25.0)
    c1: float = option("c1 of eq. 5.3–5.4 (thesis: 3)", gt=0, default=3.0)
    alpha: float = option("α of eq. 5.12, depth discount (1 = none)", ge=0, le=1, default=1.0)
    fov_form: Literal["thesis", "one-sided"] = option(
        "J_f form: thesis sin²(η−α) | one-sided sin²((η−α)/2)", default="thesis")
    smooth_m: float = option(
        "μ of the smooth hinge stand-in, m (0 = exact max(·,0))", ge=0, default=0.0)
    terms: CostTerms = option(
        "user cost terms added to J_i^d: [cost.terms.<name>] weight = w, then the term's "
        "params (registered with mpctrack.problem.registry.register_cost_term)",
        default=CostTerms())
    w_track: float = option(
        "w_track, weight of the tracking term |d − d*| (ours, off by default: a non-flat J_p, "
        "mpctrack compare's non-flat instance sets)", ge=0, default=0.0)
    d_track: float | None = option(
        "d* of the tracking term, m (default: mid-band (R_min + R_max − ε)/2)", gt=0,
        default=None)

    @property
    def track_distance(self) -> float:
        """d* of :func:`tracking_cost` (default: the middle of eq. 5.2's flat band)."""
        return self.d_track if self.d_track is not None else 0.5 * (self.r_min + self.r_max
                                                                    - self.eps)

    def __post_init__(self) -> None:
        if self.r_min >= self.r_max - self.eps:
            raise ConfigValueError("r_min", "must be < r_max − eps (eq. 5.2: the band where "
                                            "J_e = 0 would be empty)")


@dataclass(frozen=True)
class TargetCostOptions:
    """Weights and parameters of the off-road target cost J_i^t (eq. 5.9, 5.14–5.16).

    Defaults are our choices (the thesis gives no weights).
    """

    w_in: float = option("w_in, weight of direction inertia J_in", ge=0, default=100.0)
    w_go: float = option("w_go, weight of ground obstacles J_go", ge=0, default=10.0)
    w_sh: float = option("w_sh, weight of shadow attraction J_sh^t", ge=0, default=1.0)
    w_b: float = option("weight of the world-bounds term (ours)", ge=0, default=10.0)
    r_cr: float = option(
        "R_cr of eq. 5.14: clearance kept from "
        "ground obstacles, m",
        ge=0, default=3.0)
    r_sh: float = option("R_sh of eq. 5.15, m", ge=0, default=10.0)
    c1: float = option("c1 of eq. 5.3–5.4", gt=0, default=3.0)
    bounds_margin: float = option(
        "the bounds term starts this far inside world.bounds, m", ge=0, default=50.0)
    smooth_m: float = option("μ of the smooth hinge, m (0 = exact)", ge=0, default=0.0)


# ----------------------------------------------------------------- namespace plumbing
def _grid(values: list[Any], consts: list[np.ndarray], xp: Namespace) -> list[Any]:
    """Broadcast expressions ``values`` (...) against obstacle constants ``consts`` (k,).

    Returns the values then the constants, the values on the (..., k) grid and the
    constants as given, (k,), which numpy broadcasts against them (numpy), or each as an
    (r × k) matrix (CasADi: scalars and (r × 1) columns; CasADi broadcasts scalars only).
    """
    if xp.name == "numpy":  # (np.broadcast_arrays/broadcast_to cost more than the arithmetic)
        arrs = [np.asarray(v, float) for v in values]
        zero = np.zeros(np.broadcast(*arrs).shape + (len(consts[0]),))
        return [a[..., None] + zero for a in arrs] + list(consts)
    vals = [v if isinstance(v, casadi.SX | casadi.MX | casadi.DM) else casadi.DM(float(v))
            for v in values]
    rows = max(v.shape[0] for v in vals)
    k = len(consts[0])
    out = [casadi.repmat(v, rows // v.shape[0], k) for v in vals]
    return out + [casadi.repmat(casadi.DM(c).T, rows, 1) for c in consts]


def _sum_pairs(m: Any, xp: Namespace) -> Any:
    """Sum over the obstacle axis made by :func:`_grid`."""
    if xp.name == "numpy":
        return np.sum(m, axis=-1)
    return casadi.sum2(m)


def _min_pairs(m: Any, xp: Namespace) -> Any:
    """Minimum over the obstacle axis made by :func:`_grid`."""
    if xp.name == "numpy":
        return np.min(m, axis=-1)
    return casadi.vertcat(*[casadi.mmin(m[i, :]) for i in range(m.shape[0])])


def _shadow_distances(x: Any, y: Any, tx: Any, ty: Any, occ_centers: np.ndarray, c1: float,
                      xp: Namespace) -> Any:
    """Distance from the target to each shadow centre cast from the UAV (eq. 5.3–5.4)."""
    gx, gy, gtx, gty, ox, oy = _grid([x, y, tx, ty], [occ_centers[:, 0], occ_centers[:, 1]],
                                     xp)
    sx, sy = shadow_centre(gx, gy, ox, oy, c1, xp)
    return distance(gtx - sx, gty - sy, xp)


# Distances are floored at 1 µm, √(Δx² + Δy² + DIST_FLOOR²): √ has an infinite derivative
# at 0, which a gradient-based solver (NMPC) meets whenever a path runs through a point
# exactly; the values change by less than 1e-6 m.
DIST_FLOOR = 1e-6


def distance(dx: Any, dy: Any, xp: Namespace = NP) -> Any:
    """√(Δx² + Δy²), differentiable everywhere (floored at ``DIST_FLOOR``)."""
    return xp.sqrt(dx * dx + dy * dy + DIST_FLOOR * DIST_FLOOR)


def _zero_like(a: Any, xp: Namespace) -> Any:
    return 0.0 * a


def hinge(z: Any, smooth_m: float = 0.0, xp: Namespace = NP) -> Any:
    """max(z, 0); with ``smooth_m`` = μ > 0 the smooth stand-in ½(z + √(z² + μ²))."""
    if smooth_m > 0:
        return 0.5 * (z + xp.sqrt(z * z + smooth_m * smooth_m))
    return xp.fmax(z, 0.0)


# ----------------------------------------------------------------------- UAV terms
def nfz_cost(x: Any, y: Any, centers: np.ndarray, radii: np.ndarray, r_cr: float,
             smooth_m: float = 0.0, xp: Namespace = NP) -> Any:
    """J_o = Σ_i max(R_cr + R_i − d_i, 0)², eq. (5.1); d_i the UAV–NFZ-centre distance."""
    if len(radii) == 0:
        return _zero_like(x, xp)
    gx, gy, cx, cy, rad = _grid([x, y], [centers[:, 0], centers[:, 1], r_cr + radii], xp)
    d = distance(gx - cx, gy - cy, xp)
    pen = hinge(rad - d, smooth_m, xp)
    return _sum_pairs(pen * pen, xp)


def range_cost(x: Any, y: Any, tx: Any, ty: Any, r_min: float, r_max: float, eps: float,
               smooth_m: float = 0.0, xp: Namespace = NP) -> Any:
    """J_e = max(κ, λ), κ = max(d − R_max + ε, 0), λ = max(R_min − d, 0), eq. (5.2a–c)."""
    d = distance(tx - x, ty - y, xp)
    kappa = hinge(d - r_max + eps, smooth_m, xp)
    lam = hinge(r_min - d, smooth_m, xp)
    return kappa + lam if smooth_m > 0 else xp.fmax(kappa, lam)


def shadow_cost(x: Any, y: Any, tx: Any, ty: Any, occ_centers: np.ndarray, r_sh: float,
                c1: float = 3.0, smooth_m: float = 0.0, xp: Namespace = NP) -> Any:
    """J_sh^d = Σ_i max(R_sh − d_i^sh, 0)², eq. (5.5).

    d_i^sh is the distance between the target and the centre of occluder i's shadow as
    seen from the UAV, x_s = (c1+1)/c1·x_o − x_p/c1 (eq. 5.4).
    """
    if len(occ_centers) == 0:
        return _zero_like(x, xp)
    d = _shadow_distances(x, y, tx, ty, occ_centers, c1, xp)
    pen = hinge(r_sh - d, smooth_m, xp)
    return _sum_pairs(pen * pen, xp)


def fov_cost(x: Any, y: Any, psi: Any, tx: Any, ty: Any, pan: float = 0.0,
             form: str = "thesis", xp: Namespace = NP, smooth_m: float = 0.0) -> Any:
    """J_f, eq. (5.6): zero when the target lies on the camera's horizontal axis.

    With η the target bearing from the nose and α the camera pan, the thesis writes
    J_f = cos² θ_f for a sideways camera, θ_f measured from the nose: that is
    sin²(η − α) with α = ±90°, the form used here for any pan (``form="thesis"``). It is
    also zero with the target straight *opposite* the axis; ``form="one-sided"`` uses
    sin²((η − α)/2) = (1 − cos(η − α))/2, zero only on the axis. Computed from
    cos(η − α) = (Δx cos(ψ+α) + Δy sin(ψ+α))/d, smooth except at d = 0. With ``smooth_m``
    = δ > 0 (the optimisers' smooth stand-in, like :func:`hinge`'s μ) d becomes √(d² + δ²):
    cos(η − α) then fades to 0 within ~δ of the target instead of flipping sign as the
    UAV passes over it.
    """
    dx, dy = tx - x, ty - y
    d = distance(dx, dy, xp) if smooth_m <= 0 else xp.sqrt(dx * dx + dy * dy + smooth_m ** 2)
    cos_err = (dx * xp.cos(psi + pan) + dy * xp.sin(psi + pan)) / d
    if form == "one-sided":
        return 0.5 * (1.0 - cos_err)
    return 1.0 - cos_err * cos_err


def cost_weights(opts: CostOptions) -> dict[str, float]:
    """The weights of J_i^d (eq. 5.7) by name: ``w_e``, ``w_o``, ``w_sh``, ``w_f``,
    ``w_track`` and ``term:<i>`` for the i-th user term — the numbers
    :func:`uav_stage_cost` multiplies its terms by (its ``weights`` argument overrides
    them, e.g. with CasADi parameters: one compiled NMPC serves every value)."""
    w = {"w_e": opts.w_e, "w_o": opts.w_o, "w_sh": opts.w_sh, "w_f": opts.w_f,
         "w_track": opts.w_track}
    w.update({f"term:{i}": t.weight for i, t in enumerate(opts.terms)})
    return w


def uav_stage_cost(x: Any, y: Any, psi: Any, tx: Any, ty: Any, scene: Scene,
                   opts: CostOptions, pan: float = 0.0, xp: Namespace = NP,
                   weights: Mapping[str, Any] | None = None) -> Any:
    """J_i^d = w_e J_e + w_o J_o + w_f J_f + w_sh J_sh^d, eq. (5.7), plus the user terms
    Σ w_u f_u of ``opts.terms`` (each ≥ 0, :mod:`mpctrack.costs.user`).

    Which terms are summed is decided by ``opts`` (a term whose weight is 0 there is left
    out); the weights they are multiplied by are ``weights`` (names of
    :func:`cost_weights`; default: ``opts``'s own numbers)."""
    w = cost_weights(opts) if weights is None else weights
    r_cr = scene.nfz_margin if opts.r_cr is None else opts.r_cr
    mu = opts.smooth_m
    j = w["w_e"] * range_cost(x, y, tx, ty, opts.r_min, opts.r_max, opts.eps, mu, xp)
    if opts.w_o > 0:
        j = j + w["w_o"] * nfz_cost(x, y, scene.nfz_centers, scene.nfz_radii, r_cr, mu, xp)
    if opts.w_sh > 0:
        j = j + w["w_sh"] * shadow_cost(x, y, tx, ty, scene.occ_centers, opts.r_sh, opts.c1,
                                        mu, xp)
    if opts.w_f > 0:
        j = j + w["w_f"] * fov_cost(x, y, psi, tx, ty, pan, opts.fov_form, xp)
    if opts.terms:
        terms = opts.terms if weights is None else type(opts.terms)(
            dataclasses.replace(t, weight=w[f"term:{i}"]) for i, t in enumerate(opts.terms))
        j = j + user_terms_cost(x, y, tx, ty, scene, terms, xp)
    if opts.w_track > 0:  # ours, off by default (CostOptions.w_track)
        j = j + w["w_track"] * tracking_cost(x, y, tx, ty, opts.track_distance, mu, xp)
    return j


def tracking_cost(x: Any, y: Any, tx: Any, ty: Any, d_star: float, smooth_m: float = 0.0,
                  xp: Namespace = NP) -> Any:
    """|d − d*| = max(d − d*, 0) + max(d* − d, 0) (ours, no thesis equation): a V-shaped
    range term that makes J_p non-flat inside eq. (5.2)'s band; smooth like the hinges."""
    d = distance(tx - x, ty - y, xp)
    return hinge(d - d_star, smooth_m, xp) + hinge(d_star - d, smooth_m, xp)


def overlap_cost(x: Any, y: Any, px: Any, py: Any, tx: Any, ty: Any,
                 xp: Namespace = NP) -> Any:
    """No-overlap term of two-UAV tracking (thesis 5.6.1; our form, no thesis equation).

    ((1 + cos γ)/2)², γ the angle at the target between this UAV and its partner: 1 when
    both see the target from the same side, 0 from opposite sides ("all UAVs have a
    different viewing angle to the target").
    """
    ax, ay = x - tx, y - ty
    bx, by = px - tx, py - ty
    na, nb = distance(ax, ay, xp), distance(bx, by, xp)
    c = 0.5 * (1.0 + (ax * bx + ay * by) / (na * nb))
    return c * c


# ------------------------------------------------------------------- path integration
def depth_weights(n: int, alpha: float = 1.0) -> np.ndarray:
    """w_1 … w_N with w_1 = 1, w_i = α·w_{i−1}, eq. (5.12); α = 1 gives eq. (5.8)."""
    return alpha ** np.arange(n, dtype=float)


def path_cost(stage: Any, alpha: float = 1.0, xp: Namespace = NP) -> Any:
    """J_p = Σ_i w_i J_i over the last axis (numpy) or the rows (CasADi column), eq. (5.11)."""
    if xp.name == "numpy":
        stage = np.asarray(stage, float)
        return stage @ depth_weights(stage.shape[-1], alpha)
    return casadi.dot(casadi.DM(depth_weights(stage.shape[0], alpha)), stage)


# -------------------------------------------------------------------- target terms
def ground_obstacle_cost(tx: Any, ty: Any, occ_centers: np.ndarray, occ_radii: np.ndarray,
                         r_cr: float, smooth_m: float = 0.0, xp: Namespace = NP) -> Any:
    """J_go = Σ_i max(R_cr + R_i − d_i, 0)², eq. (5.14): the target's ground obstacles."""
    return nfz_cost(tx, ty, occ_centers, occ_radii, r_cr, smooth_m, xp)


def shadow_attraction_cost(tx: Any, ty: Any, uav_x: Any, uav_y: Any,
                           occ_centers: np.ndarray, r_sh: float, c1: float = 3.0,
                           smooth_m: float = 0.0, xp: Namespace = NP) -> Any:
    """J_sh^t = max(d − R_sh, 0)², eq. (5.15), d the distance from the target to the
    closest shadow centre cast (eq. 5.4) from the UAV at (``uav_x``, ``uav_y``).

    Several UAVs: call once per UAV and sum (the target must hide from each).
    Non-smooth in the choice of the closest shadow (a min); used by numpy search only.
    """
    if len(occ_centers) == 0:
        return _zero_like(tx, xp)
    d = _min_pairs(_shadow_distances(uav_x, uav_y, tx, ty, occ_centers, c1, xp), xp)
    pen = hinge(d - r_sh, smooth_m, xp)
    return pen * pen


def inertia_cost(theta: Any, theta_prev: Any, xp: Namespace = NP) -> Any:
    """J_in = |θ_t(k) − θ_t(k−1)|², eq. (5.16), the difference wrapped to (−π, π]."""
    d = wrap_angle(theta - theta_prev, xp)
    return d * d


def bounds_cost(tx: Any, ty: Any, bounds: np.ndarray, margin: float,
                smooth_m: float = 0.0, xp: Namespace = NP) -> Any:
    """Σ over the four sides of max(margin − distance inside the side, 0)² (ours, a choice)."""
    x0, y0, x1, y1 = (float(b) for b in bounds)
    out = _zero_like(tx, xp)
    for bound, inside in ((x0, tx - x0), (x1, x1 - tx), (y0, ty - y0), (y1, y1 - ty)):
        if np.isfinite(bound):  # an unbounded side costs nothing
            pen = hinge(margin - inside, smooth_m, xp)
            out = out + pen * pen
    return out


def target_stage_cost(tx: Any, ty: Any, theta: Any, theta_prev: Any, uav_xy: np.ndarray,
                      scene: Scene, opts: TargetCostOptions, xp: Namespace = NP) -> Any:
    """J_i^t = w_in J_in + w_go J_go + w_sh J_sh^t (eq. 5.9) + w_b·bounds (ours).

    ``uav_xy`` (n, 2): the UAVs the target hides from (numpy constants; the thesis has
    one, we sum J_sh^t over them).
    """
    mu = opts.smooth_m
    j = opts.w_in * inertia_cost(theta, theta_prev, xp)
    if opts.w_go > 0:
        j = j + opts.w_go * ground_obstacle_cost(tx, ty, scene.occ_centers, scene.occ_radii,
                                                 opts.r_cr, mu, xp)
    if opts.w_sh > 0:
        for ux, uy in np.asarray(uav_xy, float).reshape(-1, 2):
            j = j + opts.w_sh * shadow_attraction_cost(tx, ty, ux, uy, scene.occ_centers,
                                                       opts.r_sh, opts.c1, mu, xp)
    if opts.w_b > 0:
        j = j + opts.w_b * bounds_cost(tx, ty, scene.bounds, opts.bounds_margin, mu, xp)
    return j
