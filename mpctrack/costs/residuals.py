"""The thesis UAV costs as residuals with convex outer functions, for a generalised
Gauss–Newton Hessian (NMPC option ``hessian = "gauss-newton"``).

Each term of J_i^d (eq. 5.7) of :mod:`mpctrack.costs.thesis` is w·φ(r(x)) with φ convex:

* J_o (5.1) and J_sh^d (5.5): Σ_i r_i², r_i = hinge(R − d_i) — exactly the thesis
  functions' own squares (the same :func:`~mpctrack.costs.thesis.hinge`);
* J_e (5.2), smooth form κ + λ: φ(z) = hinge_μ(z), convex, of z_1 = d − R_max + ε and
  z_2 = R_min − d (likewise the tracking term |d − d*| of ``w_track``);
* J_f (5.6): with a = (Δx, Δy)/d the unit bearing to the target and b the camera axis,
  the thesis form 1 − (a·b)² = (a × b)² + (1 − |a|²) and the one-sided form
  ½(1 − a·b) = ¼|a − b|² + ¼(1 − |a|²): the squares of the residuals a × b and ½(a − b);
  the radial remainder (1 − |a|²) is 1e-12/d² with the distance floor (δ²/(d² + δ²) with
  ``fov_smooth_m`` = δ) and is left out of the Hessian;
* no-overlap (5.6.1): r², r = (1 + cos γ)/2, exactly the term.

A GGN Hessian Σ w J_rᵀ ∇²φ(r) J_r is positive semidefinite (w ≥ 0, φ convex): no
convexification. The NLP's objective stays the thesis functions themselves (the default
exact Hessian comes from them); tests/test_nmpc_gn.py checks Σ w φ(r) against them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi
import numpy as np

from mpctrack.costs.thesis import CostOptions, Scene, distance, hinge
from mpctrack.dynamics.xp import CASADI
from mpctrack.problem.config import ConfigValueError
from mpctrack.world.geometry import shadow_centre


@dataclass
class Residual:
    """w·φ(r): ``outer`` is ``"square"`` (φ = r²) or ``"hinge"`` (φ = hinge_μ(r))."""

    weight: Any
    r: Any
    outer: str
    mu: float = 0.0

    def value(self) -> Any:
        """w·φ(r)."""
        if self.outer == "square":
            return self.weight * self.r * self.r
        return self.weight * hinge(self.r, self.mu, CASADI)

    def curvature(self) -> Any:
        """w·φ''(r): 2w, or w·½μ²/(r² + μ²)^{3/2}."""
        if self.outer == "square":
            return 2.0 * self.weight
        return self.weight * 0.5 * self.mu ** 2 / (self.r * self.r + self.mu ** 2) ** 1.5


def fov_residuals(x: Any, y: Any, psi: Any, tx: Any, ty: Any, pan: float, form: str,
                  smooth_m: float = 0.0) -> list[Any]:
    """The residuals of J_f (eq. 5.6, module docstring): a × b (thesis) or ½(a − b)."""
    dx, dy = tx - x, ty - y
    d = (distance(dx, dy, CASADI) if smooth_m <= 0 else
         casadi.sqrt(dx * dx + dy * dy + smooth_m ** 2))
    ax, ay = dx / d, dy / d
    bx, by = casadi.cos(psi + pan), casadi.sin(psi + pan)
    if form == "one-sided":
        return [0.5 * (ax - bx), 0.5 * (ay - by)]
    return [ax * by - ay * bx]


def uav_stage_residuals(x: Any, y: Any, psi: Any, tx: Any, ty: Any, scene: Scene,
                        opts: CostOptions, pan: float, weights: Mapping[str, Any],
                        fov_smooth_m: float = 0.0) -> list[Residual]:
    """The residuals of :func:`~mpctrack.costs.thesis.uav_stage_cost` (same terms, same
    weights ``weights``), CasADi; ``opts.smooth_m`` > 0 (the optimiser's smooth hinges)."""
    mu = opts.smooth_m
    if mu <= 0:
        raise ConfigValueError("smooth_m", "the Gauss-Newton Hessian needs the smooth hinges")
    if opts.terms:
        raise ConfigValueError("hessian", "user cost terms have no residual form: use "
                                          "hessian = exact")
    w = weights
    d = distance(tx - x, ty - y, CASADI)
    out = [Residual(w["w_e"], d - opts.r_max + opts.eps, "hinge", mu),
           Residual(w["w_e"], opts.r_min - d, "hinge", mu)]
    if opts.w_o > 0:
        r_cr = scene.nfz_margin if opts.r_cr is None else opts.r_cr
        for (cx, cy), rad in zip(scene.nfz_centers, scene.nfz_radii, strict=True):
            z = r_cr + rad - distance(x - cx, y - cy, CASADI)
            out.append(Residual(w["w_o"], hinge(z, mu, CASADI), "square"))
    if opts.w_sh > 0:
        out += shadow_residuals(x, y, tx, ty, scene.occ_centers, opts, w["w_sh"])
    if opts.w_f > 0:
        out += [Residual(w["w_f"], r, "square")
                for r in fov_residuals(x, y, psi, tx, ty, pan, opts.fov_form, fov_smooth_m)]
    if opts.w_track > 0:
        ds = opts.track_distance
        out += [Residual(w["w_track"], d - ds, "hinge", mu),
                Residual(w["w_track"], ds - d, "hinge", mu)]
    return out


def shadow_residuals(x: Any, y: Any, tx: Any, ty: Any, occ_centers: np.ndarray,
                     opts: CostOptions, weight: Any) -> list[Residual]:
    """J_sh^d (eq. 5.5) as Σ_i r_i², r_i = hinge(R_sh − d_i^sh) (shadow centre eq. 5.4)."""
    out = []
    for ox, oy in np.asarray(occ_centers, float).reshape(-1, 2):
        sx, sy = shadow_centre(x, y, ox, oy, opts.c1, CASADI)
        z = opts.r_sh - distance(tx - sx, ty - sy, CASADI)
        out.append(Residual(weight, hinge(z, opts.smooth_m, CASADI), "square"))
    return out


def overlap_residual(x: Any, y: Any, px: Any, py: Any, tx: Any, ty: Any,
                     weight: Any) -> Residual:
    """The no-overlap term (thesis 5.6.1) as r², r = (1 + cos γ)/2."""
    ax, ay = x - tx, y - ty
    bx, by = px - tx, py - ty
    na, nb = distance(ax, ay, CASADI), distance(bx, by, CASADI)
    return Residual(weight, 0.5 * (1.0 + (ax * bx + ay * by) / (na * nb)), "square")


def gauss_newton_hessian(residuals: list[Residual], v: Any) -> Any:
    """Σ w J_rᵀ φ''(r) J_r over ``residuals``, J_r = ∂r/∂v (symmetric, PSD)."""
    if not residuals:
        return casadi.SX(v.shape[0], v.shape[0])
    r = casadi.vertcat(*[res.r for res in residuals])
    c = casadi.vertcat(*[res.curvature() for res in residuals])
    jac = casadi.jacobian(r, v)
    return casadi.mtimes(jac.T, casadi.mtimes(casadi.diag(c), jac))


__all__ = ["Residual", "fov_residuals", "gauss_newton_hessian", "overlap_residual",
           "shadow_residuals", "uav_stage_residuals"]
