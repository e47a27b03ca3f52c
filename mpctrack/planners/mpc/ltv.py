"""Linearised (LTV) MPC of the chapter-5 objective: one sparse QP per decision, OSQP.

The problem of :mod:`mpctrack.planners.mpc.core` (same J_p of eq. 5.7, 5.11 from
:mod:`mpctrack.costs.thesis`, same predictor, model, bounds and NFZ margin), linearised about the
previous plan shifted by the elapsed time (or the best constant-bank path, ``greedy_init``):

* dynamics: δX_{k+1} = A_k δX_k + B_k δφ_k, Jacobians of the shared model's exact arc step
  (``xp=CASADI``) along the rollout of the linearisation plan (so the defects are 0);
* cost: per stage, the gradient and Hessian of w_k J_i^d in (x, y, ψ) at the rollout,
  the Hessian made convex by clipping its eigenvalues at 0 (the hinge terms are not
  convex: J_o and J_sh push *away* from a point), plus proximal terms ½ρ‖δφ‖² and
  ½σ‖δx, δy‖² (the latter conditions the QP where J_p is flat: ADMM crawls on LPs);
* each NFZ as the half-plane tangent to its inflated circle (R_i + margin) at the point
  the rollout predicts, at every constraint point of every interval: nᵀ(p − c) ≥ R + m
  with n = (p̄ − c)/|p̄ − c| — conservative, the disc lies beyond the line; optional L1
  slack as in the NMPC;
* bank bounds, the bank-rate bound, and a trust region |δφ_k| ≤ Δ.

Variables ``[δφ (N), δX_1 … δX_N (3N), slacks]``; the QP's sparsity pattern is fixed at
construction, and each decision only updates the numbers in place
(``OSQP.update(Px=, Ax=, q=, l=, u=)``), warm-started with zero primal step and the shifted
duals. The step is accepted along α ∈ {1, ½, ¼} only if it lowers the exact J_p plus an
NFZ-violation penalty (else the linearisation plan is kept). Failures fall back as in
:mod:`mpctrack.planners.mpc.core` (shifted plan, then greedy), counted; the command passes
the NFZ guard.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi
import numpy as np
import osqp
import scipy.sparse as sp

from mpctrack.dynamics.xp import CASADI
from mpctrack.planners.mpc.buffered import registered
from mpctrack.planners.mpc.checks import Answer
from mpctrack.planners.mpc.codegen import compiled_functions
from mpctrack.planners.mpc.core import MPCOptions, MPCProblem, Step, Stored
from mpctrack.problem.config import option
from mpctrack.problem.registry import register_planner

if TYPE_CHECKING:
    from mpctrack.interfaces import Context

ACCEPTED = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)


@dataclass(frozen=True)
class LTVOptions(MPCOptions):
    """Options of ``ltv-mpc``; defaults are our choices."""

    trust_region: float = option(
        "Δ, largest bank change per QP from the linearisation plan", angle=True, gt=0, default=0.35)
    prox: float = option("ρ of the proximal term ½ρ‖δφ‖², cost per rad²", ge=0, default=10.0)
    prox_x: float = option(
        "σ of a proximal term ½σ‖δx, δy‖² on the planned positions, cost per m² (conditions "
        "the QP where J_p is flat)",
        ge=0, default=1e-2)
    qp_iterations: int = option(
        "QPs per decision (1: LTV-MPC; more: sequential convex programming)", ge=1, le=200,
        default=1)
    line_search: bool = option(
        "accept the step only if it lowers the exact J_p (+ NFZ violation penalty)", default=True)
    eps: float = option("OSQP eps_abs = eps_rel", gt=0, default=1e-4)
    osqp_max_iter: int = option("OSQP iteration limit", ge=1, default=20000)
    warm_start_dual: bool = option(
        "warm-start OSQP with the previous duals shifted (primal: zero step)", default=True)


class _Dense:
    """A CasADi function called through its FunctionBuffer (no DM objects per call; see
    :mod:`mpctrack.planners.mpc.buffered`), its outputs returned as dense 2-D arrays: the
    numbers of ``np.asarray(DM)`` of the plain call, structural zeros included (the
    Jacobians and Hessians here are sparse, which :class:`~.buffered.Buffered` refuses).
    Every input is given (dense)."""

    def __init__(self, f: casadi.Function) -> None:
        self.f = f
        self._buf, self._eval, self.args, self.res = registered(f)
        self.out = []
        for i in range(f.n_out()):
            rows, cols = f.sparsity_out(i).get_triplet()
            self.out.append((tuple(f.size_out(i)), np.asarray(rows, int), np.asarray(cols, int)))

    def __call__(self, *inputs: Any) -> list[np.ndarray]:
        for a, v in zip(self.args, inputs, strict=True):
            v = np.asarray(v, float)
            a[:] = v.ravel(order="F") if v.ndim > 1 else v
        self._eval()
        if self._buf.ret():
            raise RuntimeError(f"{self.f.name()}: evaluation failed (flag {self._buf.ret()})")
        outs = []
        for r, (shape, rows, cols) in zip(self.res, self.out, strict=True):
            full = np.zeros(shape)
            full[rows, cols] = r
            outs.append(full)
        return outs


class _Pattern:
    """COO entries in a fixed order, and their place in the CSC data array."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self.rows: list[int] = []
        self.cols: list[int] = []

    def add(self, rows: Any, cols: Any) -> slice:
        r, c = np.broadcast_arrays(np.atleast_1d(rows), np.atleast_1d(cols))
        start = len(self.rows)
        self.rows += list(r.ravel())
        self.cols += list(c.ravel())
        return slice(start, len(self.rows))

    def finish(self) -> None:
        n = len(self.rows)
        marker = sp.csc_matrix((np.arange(1, n + 1, dtype=float), (self.rows, self.cols)),
                               shape=self.shape)
        marker.sort_indices()
        if marker.nnz != n:
            raise ValueError("duplicate entries in a QP sparsity pattern")
        self.perm = marker.data.astype(int) - 1  # csc position → COO entry
        self.indices, self.indptr = marker.indices.copy(), marker.indptr.copy()
        self.values = np.zeros(n)

    def csc_data(self) -> np.ndarray:
        return self.values[self.perm]

    def matrix(self) -> sp.csc_matrix:
        return sp.csc_matrix((self.csc_data(), self.indices, self.indptr), shape=self.shape)


class LTVMPC(MPCProblem):
    """LTV-MPC with OSQP (see the module docstring)."""

    def __init__(self, ctx: Context, opts: LTVOptions) -> None:
        super().__init__(ctx, opts)
        t0 = time.perf_counter()
        self._build_functions()
        self._build_pattern()
        self.qp = osqp.OSQP()
        self.qp.setup(self.P.matrix(), np.zeros(self.nz), self.A.matrix(), self.lo.copy(),
                      self.hi.copy(), eps_abs=opts.eps, eps_rel=opts.eps,
                      max_iter=opts.osqp_max_iter, verbose=False, polishing=False,
                      warm_starting=True)
        self.build_s = time.perf_counter() - t0

    # ----------------------------------------------------------------- CasADi parts
    def _build_functions(self) -> None:
        """Linearisations, built once and mapped over the horizon."""
        N = self.N
        X = casadi.SX.sym("X", 3)
        u = casadi.SX.sym("u")
        x1, y1, p1, _ = self.model.step(X[0], X[1], X[2], u, u, self.dT, CASADI)
        F = casadi.vertcat(x1, y1, p1)
        dyn = casadi.Function("dyn", [X, u], [F, casadi.jacobian(F, X), casadi.jacobian(F, u)])
        self.dyn = dyn.map(N)
        pts = casadi.vertcat(*[casadi.vertcat(px, py) for px, py in
                               self.substep_positions(casadi.vertcat(X, u), u)])
        sub = casadi.Function("sub", [X, u], [pts, casadi.jacobian(pts, X),
                                               casadi.jacobian(pts, u)])
        self.sub = sub.map(N)
        t = casadi.SX.sym("t", 2)
        occ = casadi.SX.sym("occ", 2, self.Ko)
        part = casadi.SX.sym("part", 3, self.n_partners)
        pxy = [(part[0, q], part[1, q], part[2, q]) for q in range(self.n_partners)]
        wsym = casadi.SX.sym("w", self.n_weights())  # weights_as_params: an input
        j = self.stage_cost(X[0], X[1], X[2], t[0], t[1], occ, pxy, self.weight_symbols(wsym))
        hess, grad = casadi.hessian(j, X)
        self.quad = casadi.Function("quad", [X, t, occ, part, wsym], [j, grad, hess]).map(N)
        self._w_in = np.tile(self.weight_values[:self.n_weights(), None], (1, N))
        self.compiled = False
        if self.opts.compile:
            lib = compiled_functions("ltv", [self.dyn, self.sub, self.quad])
            if lib is not None:
                (self.dyn, self.sub, self.quad), self.compiled = lib, True
        self.dyn, self.sub, self.quad = _Dense(self.dyn), _Dense(self.sub), _Dense(self.quad)

    def set_weight(self, name: str, value: float) -> None:
        """:meth:`MPCProblem.set_weight`, and the weight input of the mapped stage terms."""
        super().set_weight(name, value)
        self._w_in = np.tile(self.weight_values[:self.n_weights(), None], (1, self.N))

    # -------------------------------------------------------------------- pattern
    def _build_pattern(self) -> None:
        N, m, Kn = self.N, self.m, self.Kn
        ns = N * m * Kn if self.slack else 0
        self.iu = np.arange(N)
        self.ix = N + np.arange(3 * N).reshape(N, 3)  # δX_1 … δX_N
        self.isl = N + 3 * N + np.arange(ns).reshape(N, m, Kn) if ns else None
        nz = self.nz = 4 * N + ns
        # P (upper triangle): prox on δφ, 3×3 stage blocks, slack curvature
        P = _Pattern((nz, nz))
        self.p_u = P.add(self.iu, self.iu)
        iu, ju = np.triu_indices(3)
        self.tri = (iu, ju)
        self.p_x = [P.add(self.ix[k][iu], self.ix[k][ju]) for k in range(N)]
        self.p_s = P.add(self.isl.ravel(), self.isl.ravel()) if ns else None
        P.finish()
        # A rows: dynamics, bank bounds, rate, NFZ, slack bounds
        rows_dyn = np.arange(3 * N).reshape(N, 3)
        r = 3 * N
        rows_bank = r + np.arange(N)
        r += N
        rows_rate = r + np.arange(N) if self.rate is not None else None
        r += N if self.rate is not None else 0
        rows_nfz = r + np.arange(N * m * Kn).reshape(N, m, Kn)
        r += N * m * Kn
        rows_sl = r + np.arange(ns).reshape(N, m, Kn) if ns else None
        r += ns
        A = _Pattern((r, nz))
        self.a_dyn_I = [A.add(rows_dyn[k], self.ix[k]) for k in range(N)]
        self.a_dyn_A = [A.add(rows_dyn[k][:, None], self.ix[k - 1][None, :])
                        for k in range(1, N)]
        self.a_dyn_B = [A.add(rows_dyn[k], self.iu[k]) for k in range(N)]
        self.a_bank = A.add(rows_bank, self.iu)
        if rows_rate is not None:
            self.a_rate0 = A.add(rows_rate, self.iu)
            self.a_rate1 = A.add(rows_rate[1:], self.iu[:-1])
        self.a_nfz_u, self.a_nfz_x, self.a_nfz_s = [], [], []
        for k in range(N):
            rk = rows_nfz[k].ravel()  # (m·Kn,) ordered (j, slot)
            self.a_nfz_u.append(A.add(rk, self.iu[k]))
            if k >= 1:
                self.a_nfz_x.append(A.add(rk[:, None], self.ix[k - 1][None, :]))
            if ns:
                self.a_nfz_s.append(A.add(rk, self.isl[k].ravel()))
        if ns:
            self.a_sl = A.add(rows_sl.ravel(), self.isl.ravel())
        A.finish()
        self.P, self.A = P, A
        self.rows = dict(dyn=rows_dyn, bank=rows_bank, rate=rows_rate, nfz=rows_nfz, sl=rows_sl)
        self.lo, self.hi = np.full(r, -np.inf), np.full(r, np.inf)
        self.lo[rows_dyn.ravel()] = self.hi[rows_dyn.ravel()] = 0.0
        if ns:
            self.lo[rows_sl.ravel()] = 0.0
        # rows of each interval, for shifting the duals
        per = [rows_dyn, rows_bank[:, None]] + ([rows_rate[:, None]] if rows_rate is not None
                                                 else [])
        per += [rows_nfz.reshape(N, -1)] + ([rows_sl.reshape(N, -1)] if ns else [])
        self.stage_rows = np.hstack(per)
        self.y: np.ndarray | None = None

    # ------------------------------------------------------------------- solving
    def _penalised(self, state: np.ndarray, u: np.ndarray, step: Step
                   ) -> tuple[float, np.ndarray, np.ndarray]:
        """Exact J_p plus a penalty on NFZ violation at the constraint points."""
        u, xs = self.rollout(state, u)
        merit = self.exact_cost(xs, step.stage)
        nfz, active = step.nfz, step.active
        if self.Kn and active.any():
            sub = self.sub_states(state, u)[1:, :2]
            d = np.linalg.norm(sub[:, None] - nfz[:2, active].T[None], axis=2)
            viol = np.maximum(nfz[2, active] + self.opts.nfz_margin - d, 0.0)
            merit += 1e4 * float(viol.sum())
        return merit, u, xs

    def _qp(self, state: np.ndarray, ubar: np.ndarray, xs: np.ndarray, step: Step,
            part: np.ndarray, y0: np.ndarray | None) -> Any:
        """Set the numbers of the QP about (ū, X̄) in place and solve it.

        The mapped CasADi outputs are stacked horizontally, stage k in columns k·c … .
        """
        o: LTVOptions = self.opts  # type: ignore[assignment]
        N, m, Kn = self.N, self.m, self.Kn
        nfz, active = step.nfz, step.active
        X = xs[:-1, :3].T  # (3, N) linearisation states X_0 … X_{N−1}
        F, Aj, Bj = (np.asarray(v) for v in self.dyn(X, ubar[None]))
        Aj = Aj.reshape(3, N, 3).transpose(1, 0, 2)  # (N, 3, 3)
        Bj = Bj.T  # (N, 3)
        _, gq, hq = self.quad(xs[1:, :3].T, step.targets.T, np.tile(step.occ, (1, N)), part,
                              self._w_in)
        gq = np.asarray(gq).T * self.weights[:, None]  # (N, 3)
        hq = np.asarray(hq).reshape(3, N, 3).transpose(1, 0, 2)
        ev, V = np.linalg.eigh(hq * self.weights[:, None, None])
        hq = np.einsum("kij,kj,klj->kil", V, np.maximum(ev, 0.0), V)  # convexified
        Pv, Av = self.P.values, self.A.values
        Pv[self.p_u] = o.prox
        iu, ju = self.tri
        hq[:, 0, 0] += o.prox_x
        hq[:, 1, 1] += o.prox_x
        for k in range(N):
            Pv[self.p_x[k]] = hq[k][iu, ju]
        q = np.zeros(self.nz)
        q[self.ix] = gq
        if self.slack:
            Pv[self.p_s] = o.nfz_slack
            q[self.isl] = o.nfz_slack
        for k in range(N):
            Av[self.a_dyn_I[k]] = 1.0
            Av[self.a_dyn_B[k]] = -Bj[k]
            if k >= 1:
                Av[self.a_dyn_A[k - 1]] = -Aj[k].ravel()
        lo, hi = self.lo.copy(), self.hi.copy()
        lo[self.rows["dyn"]] = hi[self.rows["dyn"]] = (F.T - xs[1:, :3])  # zero by rollout
        Av[self.a_bank] = 1.0
        lo[self.rows["bank"]] = np.maximum(-self.ac.bank_max - ubar, -o.trust_region)
        hi[self.rows["bank"]] = np.minimum(self.ac.bank_max - ubar, o.trust_region)
        if self.rate is not None:
            Av[self.a_rate0] = 1.0
            Av[self.a_rate1] = -1.0
            prev = np.concatenate([[state[3]], ubar[:-1]])
            step = self.rate * self.dT
            lo[self.rows["rate"]] = -step - (ubar - prev)
            hi[self.rows["rate"]] = step - (ubar - prev)
        if Kn:
            pts, Cx, Cu = (np.asarray(v) for v in self.sub(X, ubar[None]))
            pts = pts.T.reshape(N, m, 2)
            Cx = Cx.reshape(2 * m, N, 3).transpose(1, 0, 2).reshape(N, m, 2, 3)
            Cu = Cu.T.reshape(N, m, 2)
            rel = pts[:, :, None, :] - nfz[:2].T[None, None]  # (N, m, Kn, 2)
            dist = np.linalg.norm(rel, axis=3)
            n = rel / np.maximum(dist, 1e-9)[..., None]
            bound = np.where(active, nfz[2] + self.opts.nfz_margin, -np.inf)  # (Kn,)
            for k in range(N):
                Av[self.a_nfz_u[k]] = np.einsum("jsd,jd->js", n[k], Cu[k]).ravel()
                if k >= 1:
                    Av[self.a_nfz_x[k - 1]] = np.einsum("jsd,jde->jse", n[k], Cx[k]).reshape(-1)
                if self.slack:
                    Av[self.a_nfz_s[k]] = 1.0
            lo[self.rows["nfz"]] = bound[None, None] - dist
            if self.slack:
                Av[self.a_sl] = 1.0
        self.qp.update(Px=self.P.csc_data(), Ax=self.A.csc_data(), q=q, l=lo, u=hi)
        self.qp.warm_start(x=np.zeros(self.nz), y=y0 if y0 is not None else np.zeros(len(lo)))
        return self.qp.solve(raise_error=False)

    def _shift_y(self, shift: int) -> np.ndarray | None:
        if self.y is None:
            return None
        y = self.y.copy()
        if shift > 0:
            src = np.minimum(np.arange(self.N) + shift, self.N - 1)
            y[self.stage_rows] = self.y[self.stage_rows[src]]
        return y

    def _solve(self, step: Step) -> tuple[bool, Answer, dict[str, Any], Stored | None]:
        """The QPs about the linearisation plan; the answer is the accepted plan as the QP
        returned it (not clipped), with every QP's full step and the last accepted QP's
        NFZ slacks (checked by the core, :mod:`.checks`)."""
        o: LTVOptions = self.opts  # type: ignore[assignment]
        N, state = self.N, step.state
        part = np.zeros((3, self.n_partners * N))
        for q, path in enumerate(step.partners[:self.n_partners]):
            part[:2, q::self.n_partners] = path.T
            part[2, q::self.n_partners] = 1.0
        ubar, xs = step.guess_u, step.guess_x
        y = self._shift_y(step.shift) if step.init == "shift" and o.warm_start_dual else None
        merit, _, _ = self._penalised(state, ubar, step)
        iters, status, obj = 0, "", float("nan")
        answer = Answer(ubar)
        for _ in range(o.qp_iterations):
            res = self._qp(state, ubar, xs, step, part, y)
            iters += int(res.info.iter)
            status, obj = str(res.info.status), float(res.info.obj_val)
            if res.info.status_val not in ACCEPTED:
                return False, answer, {"status": status, "iterations": iters}, None
            du = np.asarray(res.x[:N], float)
            answer.other_u.append(ubar + du)
            if not np.all(np.isfinite(res.x)):  # the core's check fails it
                answer.u = ubar + du
                break
            y = self.y = np.asarray(res.y, float).copy()
            accepted = False
            for alpha in ((1.0, 0.5, 0.25) if o.line_search else (1.0,)):
                raw = ubar + alpha * du
                m_new, u_new, xs_new = self._penalised(state, raw, step)
                if not o.line_search or m_new <= merit:
                    answer.u, answer.slack = raw, self._slacks(res.x, alpha)
                    ubar, xs, merit, accepted = u_new, xs_new, m_new, True
                    break
            if not accepted or float(np.max(np.abs(du))) < 1e-6:
                break
        return True, answer, {"status": status, "iterations": iters, "qp_cost": obj}, None

    def _slacks(self, x: np.ndarray, alpha: float) -> np.ndarray | None:
        """The QP's NFZ slacks (N·m, Kn) of a full step (``alpha`` = 1); None without slacks
        or for a shortened step (no slack of the QP belongs to it: the core's NFZ check of
        soft constraints is then skipped)."""
        if self.isl is None or alpha != 1.0:
            return None
        return np.asarray(x, float)[self.isl.reshape(-1, self.Kn)]


@register_planner("ltv-mpc", LTVOptions)
def _ltv(ctx: Context, opts: LTVOptions) -> LTVMPC:
    """Linearised MPC of the chapter-5 cost: one sparse OSQP QP per decision."""
    return LTVMPC(ctx, opts)


__all__ = ["LTVMPC", "LTVOptions"]
