"""A proven lower bound on the continuous optimum of an instance's J_p (issue 24, item 2).

A best-first branch-and-bound over the continuous bank sequences, proven as follows.

Relaxation. A bank φ ∈ [−φmax, φmax] held for δT is a turn rate ω = −(g/v)·tan φ
(eq. 2.3), monotone in φ, so a box of banks is a box of turn rates. (A bank-rate limit only
shrinks the feasible set: the box [−ωmax, ωmax]^N, narrowed at step k to what k rate-limited
steps from the current bank reach, contains it; a lower bound over a superset is a lower
bound.) The NFZ is a soft term of J_p (eq. 5.1) here, as in every solver's objective.

Enclosure of the position after k steps, for every ω in a box Π[ω_j^lo, ω_j^hi]:
p_k = p_0 + k·δT·w + Σ_{j<k} ℓ_j·(cos θ_j, sin θ_j) (the exact arc of
:func:`mpctrack.dynamics.models.arc_step`; w the model's wind), with the chord
ℓ_j = v·δT·sinc(ω_j δT/2) and its direction θ_j = ψ_0 + δT·Σ_{i<j} ω_i + ω_j δT/2. Both are
monotone in each ω_i (sinc is even and decreasing on [0, π]; we require ωmax·δT/2 < π), so
their intervals are exact. Then

1. *sector bound*: for any unit vector u at angle a, u·(p_k − q) lies in the sum over j of
   the exact ranges of ℓ·cos(θ − a) over ℓ ∈ [ℓ_j], θ ∈ [θ_j], plus u·(p_0 + kδT·w − q);
   likewise the lateral component with sin. With u from the anchor q to the box centre's
   p_k, |p_k − q| ≥ √(ρ_min² + λ_min²) and ≤ √(ρ_max² + λ_max²) (ρ, λ the two components;
   ρ_min² = 0 when the range holds 0);
2. *Lipschitz bound*: two turn-rate sequences give headings ψ(s), ψ'(s) that differ by at
   most δT·Σ_{i<j}|Δω_i| + |Δω_j|(s − jδT) during step j; since |e^{iα} − e^{iβ}| ≤ |α − β|,
   |p_k − p'_k| ≤ v∫_0^{kδT}|ψ − ψ'| ds = v·δT²·Σ_{j<k}|Δω_j|(k − j − ½). With p' the box
   centre's path and |Δω_j| ≤ half the box width this is a disc R_k around it.

Both hold, so the distance to q lies in the intersection of the two intervals.

Stage bound. Every term of J_i^d is a monotone function of a distance to an anchor:
J_e = max(κ, λ) (eq. 5.2) with κ increasing and λ decreasing in the target distance d, so
min J_e ≥ max(κ(d_min), λ(d_max)); the tracking term |d − d*| ≥ max(d_min − d*, d* − d_max,
0); J_o (eq. 5.1) decreases with each NFZ distance; the shadow distance of eq. (5.3–5.5) is
|t − s_i| = |p − q_i|/c1 with q_i = (c1 + 1)·o_i − c1·t (the shadow centre is affine in p),
so J_sh^d ≥ Σ max(R_sh − d_max,i/c1, 0)²; J_f (eq. 5.6) from the exact heading interval
and the bearing range of the enclosure (:meth:`BoundProblem._fov_lb`). The costs module floors every
distance as √(d² + 10⁻¹²), a monotone map, applied to the bounds too. Each bound is
widened by 10⁻⁹ m + 10⁻¹² relative against rounding. A sum of per-stage minima never
exceeds the minimum of the sum, so LB(box) = Σ_k w_k·LB_k(box) ≤ min over the box of J_p.

Second-order bound (what makes the bounds meet: the sum of per-stage minima above loses
to first order in the box width). Let c be the box centre, Δ = ω − c, |Δ_j| ≤ r_j. (i) Every
term is a convex function φ_t of one distance d_t (the floor moved into a constant:
√(d² + f²) ∈ [d, d + f], so J_e + w_track·|d − d*| ≥ a piecewise-linear convex φ minus
(w_e + w_track)·f, and max(R − √(d²/c1² + f²), 0)² ≥ max(R − d/c1 − f, 0)², convex), so
φ_t(d) ≥ φ_t(d1) + s_t·(d − d1) for any d1 and s_t ∈ ∂φ_t(d1): the tangent at the centre's
distance, or, when a kink of the target term lies inside the box's distance interval, the
kink with any s_t of its subdifferential (chosen by coordinate ascent; every choice is
valid). (ii) d_t(ω) = d_t(c) + ∇d_t(c)·Δ + e_t with |e_t| ≤ ½(R_k²/d_min + M_k): along the
segment c → ω, d'' = (|p'|² − (u·p')²)/d + u·p'', |p'| ≤ R_k (the Lipschitz radius),
|p''| ≤ M_k = v·∫_0^{kδT}(Σ_j τ_j(s) r_j)² ds (p is v∫e^{iψ}, ψ linear in ω, τ_j(s) the time
spent in step j by time s; closed form per step), and d ≥ d_min > 0 on the box (terms with
d_min = 0 keep the interval bound). ∇d(c) = u·∂p/∂ω with ∂p_k/∂ω_j = i·v·∫_0^{kδT}
e^{iψ(s)} τ_j(s) ds, by 8-point Gauss–Legendre on each step (exact to ~1e-16 here). Hence
J_p ≥ Σ_t w_t[φ_t(d1) + s_t(d_t(c) − d1)] − Σ_j |Σ_t w_t s_t ∂_j d_t| r_j − Σ_t w_t|s_t||e_t|
over the whole box; near a (KKT) optimum the middle sum vanishes and the loss is O(r²).
The box's bound is the larger of the two.

Search. Boxes are split in two at the turn rate j that holds most of the Lipschitz radius
of the stages whose cost at the box centre is farthest above their bound; the box of least
LB is refined first; a box whose LB is not below the incumbent U (the least J_p known)
cannot hold a better plan. The optimum is therefore ≥ min(U, least LB of the open boxes),
the reported ``lower_bound``, whatever the budget. It stops when that is within
``bound_tol``·max(U, shift) of U, or after ``bound_boxes`` box evaluations.

"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Any

import numpy as np

from mpctrack.costs.thesis import DIST_FLOOR
from mpctrack.dynamics.models import arc_step, turn_rate

BOUND_BOXES = 100000  # default budget of box evaluations per instance (≲ 5 s CPU)
BOUND_TOL = 0.01  # default stopping tolerance of the branch-and-bound (that of certified)
SAFE_ABS, SAFE_REL = 1e-9, 1e-12  # widening of every distance bound against rounding
GL_X, GL_W = np.polynomial.legendre.leggauss(8)  # exact for σ·e^{iωσ} to ~1e-16 (|ω·δT| < 2)


@dataclass(frozen=True)
class Bounded:
    """What :func:`lower_bound` proved: ``lb`` ≤ the continuous optimum ≤ ``ub``."""

    lb: float
    ub: float
    banks: np.ndarray | None  # the bank sequence of ``ub`` if the search improved it
    boxes: int
    status: str  # "tol" (bounds met within the tolerance) | "budget"


class BoundProblem:
    """One instance posed for :func:`lower_bound` (the anchors of every distance term)."""

    def __init__(self, ev: Any, i: int) -> None:
        iset, ac, c = ev.iset, ev.ac, ev.cost
        self.ev, self.i = ev, i
        self.stage = ev.stage(i)
        self.n, self.dt, self.v = iset.horizon, iset.step_s, ac.speed
        self.state = np.asarray(iset.arrays["state"][i], float)
        self.w = ev.weights
        self.drift = (np.zeros(2) if ac.wind is None
                      else np.asarray(ac.wind, float).reshape(2) * self.dt)
        om = ac.omega_max
        if om * self.dt / 2 >= np.pi:
            raise ValueError("ωmax·δT/2 ≥ π: chord length not monotone (no bound)")
        lo, hi = np.full(self.n, -om), np.full(self.n, om)
        if ac.bank_rate_max is not None:  # banks reachable in k rate-limited steps
            k = np.arange(1, self.n + 1)
            b_lo = np.maximum(-ac.bank_max, self.state[3] - ac.bank_rate_max * self.dt * k)
            b_hi = np.minimum(ac.bank_max, self.state[3] + ac.bank_rate_max * self.dt * k)
            lo, hi = turn_rate(b_hi, ac.speed, ac.g), turn_rate(b_lo, ac.speed, ac.g)
        self.root = (lo, hi)
        self.exact_centres = ac.bank_rate_max is None
        scene = ev.near(i)
        tg = np.asarray(iset.arrays["targets"][i], float)
        self.c = c
        self.r_cr = ev.scene.nfz_margin if c.r_cr is None else c.r_cr
        occ = scene.occ_centers if c.w_sh > 0 else np.zeros((0, 2))
        nfz = scene.nfz_centers if c.w_o > 0 else np.zeros((0, 2))
        self.nfz_r = scene.nfz_radii if c.w_o > 0 else np.zeros(0)
        self.n_nfz, self.n_occ = len(nfz), len(occ)
        # anchors (N, M, 2): target, NFZ centres, shadow anchors (c1 + 1)·o − c1·t
        parts = [tg[:, None, :], np.broadcast_to(nfz[None], (self.n, len(nfz), 2)),
                 (c.c1 + 1.0) * occ[None] - c.c1 * tg[:, None, :]]
        self.anchors = np.concatenate(parts, axis=1)
        j = np.arange(self.n)
        kk = j[:, None] + 1  # steps flown at stage k
        self.lip = np.where(j[None] < kk, kk - j[None] - 0.5, 0.0)  # (K, J)
        self.sens = (self.w[:, None] * self.lip).sum(axis=0)  # (J,) branching weights

    def _centres(self, om: np.ndarray) -> np.ndarray:
        """States (x, y, ψ) (B, N, 3) along the arcs at turn rates ``om`` (B, N)."""
        x = np.full(len(om), self.state[0])
        y = np.full(len(om), self.state[1])
        psi = np.full(len(om), self.state[2])
        out = np.empty((*om.shape, 3))
        for k in range(self.n):
            x, y, psi = arc_step(x, y, psi, om[:, k], self.v, self.dt)
            x, y = x + self.drift[0], y + self.drift[1]
            out[:, k, 0], out[:, k, 1], out[:, k, 2] = x, y, psi
        return out

    def bound(self, lo: np.ndarray, hi: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """LB of J_p over each box [lo, hi] (B, N) of turn rates, J_p at its centre (the
        arcs of the centre's turn rates; a screen for the incumbent, re-costed exactly by
        :func:`lower_bound` before use) and the turn rate to split it at."""
        v, dt, n = self.v, self.dt, self.n
        oc, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
        states = self._centres(oc)
        stage_c = self.stage(states, np.arange(n))  # (B, K)
        cen = states[..., :2]  # (B, K, 2)
        a = self.anchors[None]  # (1, K, M, 2)
        # --- Lipschitz disc around the centre path
        rad = v * dt * dt * (r @ self.lip.T)  # (B, K)
        diff = cen[:, :, None, :] - a  # (B, K, M, 2)
        dc = np.sqrt(np.sum(diff * diff, axis=-1))
        dmin = np.maximum(dc - rad[..., None], 0.0)
        dmax = dc + rad[..., None]
        # --- sector bound: exact chord intervals projected on u (anchor → centre)
        cum_lo = np.concatenate([np.zeros((len(lo), 1)), np.cumsum(lo, axis=1)[:, :-1]], 1)
        cum_hi = np.concatenate([np.zeros((len(hi), 1)), np.cumsum(hi, axis=1)[:, :-1]], 1)
        th_lo = self.state[2] + dt * cum_lo + 0.5 * dt * lo  # (B, J)
        th_hi = self.state[2] + dt * cum_hi + 0.5 * dt * hi
        amin = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
        amax = np.maximum(np.abs(lo), np.abs(hi))
        l_lo, l_hi = v * dt * _sinc(0.5 * dt * amax), v * dt * _sinc(0.5 * dt * amin)
        ang = np.arctan2(diff[..., 1], diff[..., 0])  # (B, K, M)
        rel_lo = th_lo[:, None, :, None] - ang[:, :, None, :]  # (B, K, J, M)
        rel_hi = th_hi[:, None, :, None] - ang[:, :, None, :]
        mask = (self.lip > 0)[None, :, :, None]
        llo, lhi = l_lo[:, None, :, None], l_hi[:, None, :, None]
        base = self.state[:2] + (np.arange(1, n + 1)[:, None] * self.drift)[:, None, :] - a
        ua = np.stack([np.cos(ang), np.sin(ang)], -1)  # (B, K, M, 2)
        rho0 = np.sum(base * ua, -1)
        lam0 = np.sum(base * np.stack([-ua[..., 1], ua[..., 0]], -1), -1)
        c_lo, c_hi = _cos_range(rel_lo, rel_hi)
        s_lo, s_hi = _cos_range(rel_lo - 0.5 * np.pi, rel_hi - 0.5 * np.pi)
        rho_lo = rho0 + np.sum(np.where(mask, _prod_lo(llo, lhi, c_lo), 0.0), 2)
        rho_hi = rho0 + np.sum(np.where(mask, _prod_hi(llo, lhi, c_hi), 0.0), 2)
        lam_lo = lam0 + np.sum(np.where(mask, _prod_lo(llo, lhi, s_lo), 0.0), 2)
        lam_hi = lam0 + np.sum(np.where(mask, _prod_hi(llo, lhi, s_hi), 0.0), 2)
        dmin = np.maximum(dmin, np.sqrt(_sq_min(rho_lo, rho_hi) + _sq_min(lam_lo, lam_hi)))
        dmax = np.minimum(dmax, np.sqrt(np.maximum(rho_lo ** 2, rho_hi ** 2)
                                        + np.maximum(lam_lo ** 2, lam_hi ** 2)))
        dmin = np.maximum(dmin * (1 - SAFE_REL) - SAFE_ABS, 0.0)
        dmax = dmax * (1 + SAFE_REL) + SAFE_ABS
        terms = self._term_lb(dmin, dmax)  # (B, K, M)
        lb = terms.sum(-1) @ self.w
        lin = self._linear_lb(oc, r, rad, diff, dc, dmin, dmax, terms)
        if self.c.w_f > 0:  # a constant bound of its own, added to both
            fov = self._fov_lb(lo, hi, ang[..., 0], rho_lo[..., 0], rho_hi[..., 0],
                               lam_lo[..., 0], lam_hi[..., 0]) @ self.w
            lb, lin = lb + fov, lin + fov
        # where to split: the turn rate holding most of the radius of the stages whose
        # centre cost is farthest above their bound (ties: the Lipschitz sensitivity)
        gap = self.w * np.maximum(stage_c - terms.sum(-1), 0.0)  # (B, K)
        part = self.lip[None] * r[:, None, :]  # (B, K, J)
        share = part / np.maximum(part.sum(-1, keepdims=True), 1e-300)
        score = np.einsum("bk,bkj->bj", gap, share) + 1e-9 * r * self.sens
        return np.maximum(lb, lin), stage_c @ self.w, np.argmax(score, 1)

    def _linear_lb(self, oc: np.ndarray, r: np.ndarray, rad: np.ndarray, diff: np.ndarray,
                   dc: np.ndarray, dmin: np.ndarray, dmax: np.ndarray, terms: np.ndarray
                   ) -> np.ndarray:
        """The second-order bound of the module docstring (Taylor + supporting lines)."""
        v, dt, c, f = self.v, self.dt, self.c, DIST_FLOOR
        nb = len(oc)
        zero = np.zeros((nb, 1))
        psi = self.state[2] + dt * np.concatenate([zero, np.cumsum(oc, 1)[:, :-1]], 1)
        sig, wq = 0.5 * dt * (GL_X + 1.0), 0.5 * dt * GL_W
        e = np.exp(1j * (psi[..., None] + oc[..., None] * sig))  # (B, J, Q)
        e0, e1 = e @ wq, e @ (wq * sig)  # ∫ e^{iψ}, ∫ σ e^{iψ} over each step
        cs = np.cumsum(e0, 1)
        dp = 1j * v * (e1[:, None, :] + dt * (cs[:, :, None] - cs[:, None, :]))  # (B, K, J)
        dp = np.where(self.lip[None] > 0, dp, 0.0)
        u = diff / np.maximum(dc, 1e-300)[..., None]  # (B, K, M, 2)
        grad = (u[..., 0, None] * dp.real[:, :, None, :]
                + u[..., 1, None] * dp.imag[:, :, None, :])  # (B, K, M, J) ∂d/∂ω at centre
        acc = dt * np.concatenate([zero, np.cumsum(r, 1)[:, :-1]], 1)
        curv = v * np.cumsum(acc * acc * dt + acc * r * dt ** 2 + r * r * dt ** 3 / 3.0, 1)
        with np.errstate(divide="ignore"):
            rem = np.where(dmin > 0, 0.5 * (rad[..., None] ** 2 / np.where(dmin > 0, dmin, 1.0)
                                            + curv[..., None]), np.inf)  # (B, K, M)
        rem = rem * (1 + 1e-9) + SAFE_ABS
        # supporting lines of the convex minorants: const + s·(d − d0) (obstacles: tangent)
        const, slope = terms.copy(), np.zeros_like(terms)
        k_o, k_s = slice(1, 1 + self.n_nfz), slice(1 + self.n_nfz, None)
        if self.n_nfz:
            pen = np.maximum(self.r_cr + self.nfz_r - dc[..., k_o] - f, 0.0)
            const[..., k_o], slope[..., k_o] = c.w_o * pen * pen, -2.0 * c.w_o * pen
        if self.n_occ:
            pen = np.maximum(c.r_sh - dc[..., k_s] / c.c1 - f, 0.0)
            const[..., k_s], slope[..., k_s] = c.w_sh * pen * pen, -2.0 * c.w_sh / c.c1 * pen
        # the target's piecewise-linear convex term: a kink inside [d_min, d_max] gives a
        # free slope in its subdifferential, else the slope of the piece holding d0
        d0, dl, dh = dc[..., 0], dmin[..., 0], dmax[..., 0]
        kinks = [c.r_min, c.r_max - c.eps] + ([c.track_distance] if c.w_track > 0 else [])
        k_at = np.full(d0.shape, np.nan)
        for kv in kinks:
            inside = (dl <= kv) & (kv <= dh)
            better = inside & (np.isnan(k_at) | (np.abs(kv - d0) < np.abs(k_at - d0)))
            k_at = np.where(better, kv, k_at)
        free = ~np.isnan(k_at)
        d1 = np.where(free, k_at, d0)
        s_lo = np.where(free, self._slope(d1 - 1e-6), self._slope(d0))
        s_hi = np.where(free, self._slope(d1 + 1e-6), s_lo)
        const[..., 0] = self._piece(d1)
        slope[..., 0] = np.clip(self._slope(d0), s_lo, s_hi)
        bad = ~np.isfinite(rem)  # no Taylor bound (anchor within reach): interval term only
        const = np.where(bad, terms, const)
        slope = np.where(bad, 0.0, slope)
        rem = np.where(bad, 0.0, rem)
        w = self.w[None, :, None]
        off = d0 - d1  # the target's line is φ(d1) + s·(d − d1), d = d0 + ∇d·Δ ± e
        # obstacle terms: their tangent at d0 where it alone bounds better than the interval
        alone = const - np.abs(slope) * (np.einsum("bkmj,bj->bkm", np.abs(grad), r) + rem)
        tangent = alone > terms
        tangent[..., 0] = True  # (the target terms are chosen below)
        const = np.where(tangent, const, terms)
        slope = np.where(tangent, slope, 0.0)
        fix = np.ones_like(terms, bool)
        fix[..., 0] = False
        cfix = np.sum(np.where(fix, w * const, 0.0), (1, 2))
        gfix = np.einsum("bkm,bkmj->bj", np.where(fix, w * slope, 0.0), grad)
        pfix = np.sum(np.where(fix, w * np.abs(slope) * rem, 0.0), (1, 2))
        wk = self.w[None]
        g0, e0k = grad[..., 0, :], rem[..., 0]  # (B, K, J), (B, K)
        c_int, c_lin = wk * terms[..., 0], wk * const[..., 0]
        # each stage's target term: a line (slope in [s_lo, s_hi]) or its interval bound
        lin = ~bad[..., 0]
        sf = np.where(lin, slope[..., 0], 0.0)
        for _ in range(3):  # coordinate ascent (every choice gives a valid bound)
            for k in range(self.n):
                g_rest = gfix + np.einsum("bk,bkj->bj", wk * sf, g0) - (
                    self.w[k] * sf[:, k, None] * g0[:, k])
                den = self.w[k] * g0[:, k]  # (B, J)
                with np.errstate(divide="ignore", invalid="ignore"):
                    roots = np.where(den != 0, -g_rest / den, 0.0)
                cand = np.concatenate([s_lo[:, k, None], s_hi[:, k, None], np.zeros((nb, 1)),
                                       roots], 1)
                cand = np.clip(cand, s_lo[:, k, None], s_hi[:, k, None])
                val = (c_lin[:, k, None] + self.w[k] * cand * off[:, k, None]
                       - np.sum(np.abs(g_rest[:, None, :] + cand[..., None] * den[:, None, :])
                                * r[:, None, :], 2)
                       - self.w[k] * np.abs(cand) * e0k[:, k, None])
                best = np.argmax(val, 1)
                use = ~bad[:, k, 0] & (val[np.arange(nb), best]
                                       > c_int[:, k] - np.sum(np.abs(g_rest) * r, 1))
                sf[:, k] = np.where(use, cand[np.arange(nb), best], 0.0)
                lin[:, k] = use
        g = gfix + np.einsum("bk,bkj->bj", wk * sf, g0)
        val_k = np.where(lin, c_lin + wk * sf * off - wk * np.abs(sf) * e0k, c_int)
        return cfix - pfix + np.sum(val_k, 1) - np.sum(np.abs(g) * r, 1)

    def _piece(self, d: np.ndarray) -> np.ndarray:
        """The target term's convex minorant in the exact distance: w_e·max(d − R_max + ε,
        R_min − d, 0) + w_track·|d − d*| − (w_e + w_track)·10⁻⁶ (the distance floor)."""
        c = self.c
        out = c.w_e * np.maximum(np.maximum(d - c.r_max + c.eps, c.r_min - d), 0.0)
        if c.w_track > 0:
            out = out + c.w_track * np.abs(d - c.track_distance)
        return out - (c.w_e + c.w_track) * DIST_FLOOR

    def _slope(self, d: np.ndarray) -> np.ndarray:
        c = self.c
        s = c.w_e * (np.where(d > c.r_max - c.eps, 1.0, 0.0) - np.where(d < c.r_min, 1.0, 0.0))
        if c.w_track > 0:
            s = s + c.w_track * np.sign(d - c.track_distance)
        return s

    def _fov_lb(self, lo: np.ndarray, hi: np.ndarray, ang: np.ndarray, rho_lo: np.ndarray,
                rho_hi: np.ndarray, lam_lo: np.ndarray, lam_hi: np.ndarray) -> np.ndarray:
        """w_f·J_f lower bounds (B, K), eq. (5.6): the heading after k steps lies in the
        exact interval ψ_0 + δT·Σ_{j<k}[ω_j]; where the target-frame enclosure has ρ > 0 the
        bearing to the target is a + π + atan2(λ, ρ), whose range over the rectangle is
        reached at its corners; cos(η − α) then has an exact range over the error interval,
        and |cos_err| ≤ |cos(η − α)| (the floored distance is the larger):
        thesis 1 − cos² ≥ 1 − max cos², one-sided ½(1 − cos_err) ≥ ½(1 − max(cos, 0))."""
        c, dt = self.c, self.dt
        psi_lo = self.state[2] + dt * np.cumsum(lo, 1)
        psi_hi = self.state[2] + dt * np.cumsum(hi, 1)
        rp = np.where(rho_lo > 0, rho_lo, 1.0)
        rq = np.where(rho_lo > 0, rho_hi, 1.0)
        corners = np.stack([np.arctan2(lam_lo, rp), np.arctan2(lam_lo, rq),
                            np.arctan2(lam_hi, rp), np.arctan2(lam_hi, rq)])
        e_lo = ang + np.pi + corners.min(0) - psi_hi - self.ev.pan
        e_hi = ang + np.pi + corners.max(0) - psi_lo - self.ev.pan
        c_lo, c_hi = _cos_range(e_lo, e_hi)
        if c.fov_form == "one-sided":
            lb = 0.5 * (1.0 - np.maximum(c_hi, 0.0))
        else:
            lb = 1.0 - np.maximum(c_lo * c_lo, c_hi * c_hi)
        lb = np.maximum(lb - 1e-12, 0.0)  # rounding of the angles
        return c.w_f * np.where(rho_lo > 0, lb, 0.0)

    def _term_lb(self, dmin: np.ndarray, dmax: np.ndarray) -> np.ndarray:
        """Per-term lower bounds (B, K, M) from distance intervals to the anchors (M: the
        target's range and tracking terms, then each NFZ, then each shadow)."""
        c, f2 = self.c, DIST_FLOOR * DIST_FLOOR
        out = np.zeros(dmin.shape)
        dl, dh = np.sqrt(dmin[..., 0] ** 2 + f2), np.sqrt(dmax[..., 0] ** 2 + f2)
        lb = c.w_e * np.maximum(np.maximum(dl - c.r_max + c.eps, 0.0),
                                np.maximum(c.r_min - dh, 0.0))
        if c.w_track > 0:
            ds = c.track_distance
            lb = lb + c.w_track * np.maximum(np.maximum(dl - ds, ds - dh), 0.0)
        out[..., 0] = lb
        if self.n_nfz:
            dn = np.sqrt(dmax[..., 1:1 + self.n_nfz] ** 2 + f2)
            pen = np.maximum(self.r_cr + self.nfz_r - dn, 0.0)
            out[..., 1:1 + self.n_nfz] = c.w_o * pen * pen
        if self.n_occ:
            dsh = np.sqrt((dmax[..., 1 + self.n_nfz:] / c.c1) ** 2 + f2)
            pen = np.maximum(c.r_sh - dsh, 0.0)
            out[..., 1 + self.n_nfz:] = c.w_sh * pen * pen
        return out  # J_f ≥ 0 and the user terms (none in instance sets) ≥ 0

    def banks_of(self, om: np.ndarray) -> np.ndarray:
        """Banks of turn rates ω: φ = atan(−ω·v/g) (eq. 2.3 inverted)."""
        return np.arctan(-om * self.v / self.ev.ac.g)


def _sinc(u: np.ndarray) -> np.ndarray:
    return np.sinc(u / np.pi)


def _cos_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact [min, max] of cos over [lo, hi] (elementwise)."""
    two = 2 * np.pi
    cl, ch = np.cos(lo), np.cos(hi)
    top = np.floor(hi / two) >= np.ceil(lo / two)
    bot = np.floor((hi - np.pi) / two) >= np.ceil((lo - np.pi) / two)
    return (np.where(bot, -1.0, np.minimum(cl, ch)), np.where(top, 1.0, np.maximum(cl, ch)))


def _prod_lo(l_lo: np.ndarray, l_hi: np.ndarray, c: np.ndarray) -> np.ndarray:
    """min of ℓ·c over ℓ ∈ [l_lo, l_hi] (> 0), c its least value."""
    return np.where(c < 0, l_hi * c, l_lo * c)


def _prod_hi(l_lo: np.ndarray, l_hi: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.where(c > 0, l_hi * c, l_lo * c)


def _sq_min(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min of x² over [lo, hi]."""
    return np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(lo * lo, hi * hi))


def lower_bound(bp: BoundProblem, ub: float, shift: float = 1.0, tol: float = BOUND_TOL,
                max_boxes: int = BOUND_BOXES, batch: int = 128) -> Bounded:
    """Branch-and-bound lower bound of J_p over continuous bank sequences (module doc)."""
    lo0, hi0 = bp.root
    lbs, jc, split = bp.bound(lo0[None], hi0[None])
    best_banks = None
    boxes = 1
    store_lo, store_hi, store_j = [lo0], [hi0], [int(split[0])]
    heap = [(float(lbs[0]), 0)]

    def incumbent(lo: np.ndarray, hi: np.ndarray, jc: np.ndarray) -> None:
        nonlocal ub, best_banks
        k = int(np.argmin(jc))
        if not bp.exact_centres or not jc[k] < ub:
            return
        banks = bp.banks_of(0.5 * (lo[k] + hi[k]))
        j, _ = bp.ev.cost_of_banks(bp.i, banks)  # the flown plan's exact J_p
        if j < ub:
            ub, best_banks = j, banks

    incumbent(lo0[None], hi0[None], jc)
    while heap and boxes < max_boxes and heap[0][0] < ub - tol * max(abs(ub), shift):
        take = []
        while heap and len(take) < batch and heap[0][0] < ub - tol * max(abs(ub), shift):
            take.append(heapq.heappop(heap)[1])
        lo = np.array([store_lo[k] for k in take])
        hi = np.array([store_hi[k] for k in take])
        j = np.array([store_j[k] for k in take])
        mid = 0.5 * (lo[np.arange(len(take)), j] + hi[np.arange(len(take)), j])
        lo_a, hi_a = lo.copy(), hi.copy()
        hi_a[np.arange(len(take)), j] = mid
        lo_b, hi_b = lo.copy(), hi.copy()
        lo_b[np.arange(len(take)), j] = mid
        clo, chi = np.concatenate([lo_a, lo_b]), np.concatenate([hi_a, hi_b])
        lbs, jc, split = bp.bound(clo, chi)
        boxes += len(clo)
        incumbent(clo, chi, jc)
        for k in range(len(clo)):
            if lbs[k] < ub:
                store_lo.append(clo[k])
                store_hi.append(chi[k])
                store_j.append(int(split[k]))
                heapq.heappush(heap, (float(lbs[k]), len(store_lo) - 1))
    lb = min(ub, heap[0][0]) if heap else ub
    status = "tol" if ub - lb <= tol * max(abs(ub), shift) else "budget"
    return Bounded(float(lb), float(ub), best_banks, boxes, status)


__all__ = ["BoundProblem", "Bounded", "lower_bound"]
