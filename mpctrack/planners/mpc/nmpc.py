"""Nonlinear MPC of the chapter-5 objective (CasADi): the continuous counterpart of greedy/A*.

The problem, its slots, initial guesses, fallbacks and guard are those of
:mod:`mpctrack.planners.mpc.core`; here it is transcribed as one NLP, built once per planner
(an ``nlpsol`` Function), each decision only setting parameters, bounds and the initial
guess (primal and dual shifted by the elapsed time; docs/architecture.md):

* direct multiple shooting (:class:`Layout`): each interval δT is split into m =
  ``nfz_substeps`` exact sub-arcs with the bank held, every sub-arc end a shooting node
  X_j = (x, y, ψ, φ); gap constraints X_{j+1} − F(X_j, ·) = 0 with F the shared model's
  exact arc step (``xp=CASADI``); one bank command per interval; X_0 pinned to the
  measured state by its bounds;
* |φ_cmd| ≤ φmax as bounds; with a bank-rate limit (the aircraft's or the planner's
  ``bank_rate_max_deg``), |φ_cmd,k − φ_k| ≤ φ̇max·δT as stage constraints (φ is a state, so
  the problem keeps the stage structure fatrop and hpipm exploit);
* no-fly zones as hard constraints d_i ≥ R_i + ``nfz_margin`` at every node, optionally
  softened (``nfz_slack`` = w_s > 0) by a slack s ≥ 0 per node and zone costing
  w_s·(s + s²/2) — an exact penalty for w_s above the multipliers;
* the cost J_p = Σ_i w_i J_i^d (eq. 5.7, 5.11) at the interval ends, with the smooth hinges.

Option ``transcription = "single-shooting"`` condenses it instead: the N bank commands
(and the slacks) are the only variables, the states the same exact sub-arcs chained from the
measured X_0 (a parameter), rate and NFZ constraints functions of the banks — each RTI step
one small dense QP (:meth:`NMPC._build_condensed`).

Solvers (option ``solver``): ``ipopt``; ``sqpmethod`` with a QP solver (``qpsol``: ``piqp``
by default, ``qrqp``, ``osqp``, ``hpipm``, ``proxqp``, ``highs``, ``daqp``, ``qpoases``);
``fatrop`` (structure detected); ``rti``, one full SQP step from the shifted solution
(:mod:`.rti`). Refused, measured (test_nmpc_qp.py): hpipm with NFZ slacks or condensed, DAQP
with NFZ slacks in multiple shooting, fatrop condensed.

The NLP is one SX graph; with ``compile`` (default on where a C compiler is found) the
solver evaluates C generated from it (:mod:`mpctrack.planners.mpc.codegen`, cached on disk
per structure). Each decision's info carries ``fun_ms``, ``qp_ms`` (CPU: ``fun_cpu_ms``,
``qp_cpu_ms``), the solver call's ``call_ms``, ``call_cpu_ms``, ``prepare_ms``, ``solve_ms``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import casadi
import numpy as np

from mpctrack.costs.residuals import Residual, gauss_newton_hessian
from mpctrack.dynamics.xp import CASADI
from mpctrack.planners.mpc.buffered import Buffered
from mpctrack.planners.mpc.checks import Answer
from mpctrack.planners.mpc.codegen import compiled_nlpsol
from mpctrack.planners.mpc.core import MPCOptions, MPCProblem, Step, Stored
from mpctrack.planners.mpc.rti import RealTimeIteration
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_planner

if TYPE_CHECKING:
    from mpctrack.interfaces import Context

@dataclass(frozen=True)
class NMPCOptions(MPCOptions):
    """Options of ``nmpc``: which CasADi solver optimises the NLP."""

    solver: Literal["ipopt", "sqpmethod", "fatrop", "rti"] = option(
        "ipopt | sqpmethod | fatrop | rti (real-time iteration: one full SQP step per "
        "decision, mpctrack.planners.mpc.rti)", default="ipopt")
    qpsol: Literal["piqp", "qrqp", "osqp", "hpipm", "daqp", "qpoases", "proxqp", "highs"] = option(
        "QP solver of sqpmethod and rti, CasADi's conic plugins: piqp (default: interior "
        "point, sparse; measured the fastest plugin with no answer failing the checks on "
        "the ch4/ch5 RTI closed loops, still air, wind and NFZ slacks); hpipm, osqp, proxqp, "
        "highs; daqp, qpoases (dense active-set, best with transcription = single-shooting); "
        "qrqp reports success on wrong answers (CasADi 3.8.2: 66 of 400 RTI steps of "
        "ch4-flight-test-w3's nmpc-wind left the bank bounds by up to 0.38 rad, "
        "tests/test_answer_checks.py; the answer check makes them counted failures)",
        default="piqp")
    transcription: Literal["multiple-shooting", "single-shooting"] = option(
        "multiple-shooting: states are decision variables, tied by gap constraints; "
        "single-shooting (condensed): the N bank commands (and NFZ slacks) are the only "
        "variables, states, rate and NFZ constraints are functions of them, so each "
        "RTI step is one small dense QP; fatrop needs multiple-shooting",
        default="multiple-shooting")
    convexify: Literal["eigen-reflect", "eigen-clip", "regularize"] = option(
        "sqpmethod/rti Hessian convexification (exact Hessian only)", default="eigen-reflect")
    convexify_margin: float = option("sqpmethod/rti: smallest eigenvalue the convexified "
                                     "Hessian keeps (1e-7: sqpmethod's default; 1e-4: acados "
                                     "MIRROR's ε)", gt=0, le=1.0, default=1e-7)
    hessian: Literal["exact", "gauss-newton"] = option(
        "sqpmethod/rti Hessian: exact (of the Lagrangian, convexified) or gauss-newton "
        "(generalised Gauss-Newton of the cost's residuals, mpctrack.costs.residuals: "
        "positive semidefinite, no convexification, no constraint curvature)",
        default="exact")
    eig_iter: int = option(
        "iterations of sqpmethod's eigen decomposition for eigen-reflect/eigen-clip; 0: "
        "CasADi's 50 with multiple shooting (small stage blocks), 20000 condensed (the dense "
        "N × N Hessian: with 50, 15 of 120 RTI steps on ch5-road-simple stopped unsolved)",
        ge=0, le=1000000, default=0)
    tol: float = option(
        "tolerance: ipopt/fatrop tol; sqpmethod primal 10·tol (m), dual 100·tol", gt=0,
        default=1e-6)
    warm_start: bool = option(
        "shift the previous solution, primal and dual (false: every solve starts cold, "
        "holding the current bank with zero multipliers)",
        default=True)


# --------------------------------------------------------------------------- NMPC
@dataclass
class Layout:
    """Where each stage's variables and constraints sit in the NLP vectors.

    Shooting nodes j = 0 … N·m (m = ``nfz_substeps``), every interval δT split in m exact
    sub-arcs with the bank held, so that every NFZ constraint bears on a state variable
    (CasADi's sqpmethod convexification fails on constraints composed with the dynamics).
    Stage j holds ``[X_j, bank_k if j = k·m, slacks_j if j ≥ 1]``; its constraints are
    ``[rate, NFZ rows, gap X_{j+1} − F(X_j, ·)]`` (fatrop/hpipm stage order).
    """

    nw: int = 0
    ng: int = 0
    x: list[np.ndarray] = field(default_factory=list)  # per node: 4 indices
    bank: list[int] = field(default_factory=list)  # per interval k
    slack: list[np.ndarray] = field(default_factory=list)  # per node (empty at j = 0)
    g_rate: list[int] = field(default_factory=list)
    g_nfz: list[np.ndarray] = field(default_factory=list)  # per node (empty at j = 0)
    g_gap: list[np.ndarray] = field(default_factory=list)  # per interval j < N·m
    equality: list[bool] = field(default_factory=list)
    nodes: int = 0  # N·m + 1 shooting nodes, whether or not their states are variables
    condensed: bool = False  # single shooting: no state variables, X_0 a parameter

    def add_w(self, n: int) -> np.ndarray:
        idx = np.arange(self.nw, self.nw + n)
        self.nw += n
        return idx

    def add_g(self, n: int, eq: bool) -> np.ndarray:
        idx = np.arange(self.ng, self.ng + n)
        self.ng += n
        self.equality += [eq] * n
        return idx


class NMPC(MPCProblem):
    """CasADi NMPC of the chapter-5 objective (see the module docstring)."""

    def __init__(self, ctx: Context, opts: NMPCOptions) -> None:
        super().__init__(ctx, opts)
        t0 = time.perf_counter()
        nlp, self.lay = self._build_nlp()
        self._nlp = nlp
        sopts = self._solver_opts(opts)
        if opts.solver == "rti":  # one full SQP step: a compiled QP step (rti.py)
            self.solver: Any = RealTimeIteration(
                nlp, opts.qpsol, sopts["qpsol_options"], hess=sopts.get("hess_lag"),
                convexify=opts.convexify, margin=opts.convexify_margin,
                eig_iter=sopts.get("max_iter_eig", 0),
                compile=opts.compile)
            self.compiled = self.solver.compiled
        else:
            lib = compiled_nlpsol("nmpc", opts.solver, nlp, sopts) if opts.compile else None
            # called through its FunctionBuffer: numpy in and out, no DM objects per decision
            self.solver = Buffered(lib if lib is not None else
                                   casadi.nlpsol("nmpc", opts.solver, nlp, sopts))
            self.compiled = lib is not None
        self.build_s = time.perf_counter() - t0
        self.lbx, self.ubx = self._bounds()
        self.lbg, self.ubg = self.constraint_bounds()  # constant per planner
        # index arrays of the layout, made once (pack, unpack and solve use them every call)
        lay = self.lay
        self._xi = np.stack(lay.x) if lay.x else np.zeros((0, 4), int)
        self._bi = np.asarray(lay.bank, int)
        self._slack_rows = np.array([j for j, idx in enumerate(lay.slack) if len(idx)], int)
        self._slack_idx = (np.stack([lay.slack[j] for j in self._slack_rows])
                           if len(self._slack_rows) else np.zeros((0, 0), int))
        self._slack_all = np.concatenate(lay.slack) if lay.slack else np.zeros(0, int)
        # per-node slack and NFZ-row indices of nodes 1 … N·m (equal lengths), for the shift
        self._node_groups = [np.stack(groups[1:]).reshape(lay.nodes - 1, -1)
                             for groups in (lay.slack, lay.g_nfz)]
        self.last: dict[str, np.ndarray] | None = None

    # ------------------------------------------------------------------- building
    def _build_nlp(self) -> tuple[dict[str, Any], Layout]:
        """The multiple-shooting NLP, stage by stage (see :class:`Layout`)."""
        if self.opts.transcription == "single-shooting":
            return self._build_condensed()
        N, m, Kn = self.N, self.m, self.Kn
        h = self.dT / m
        p = casadi.SX.sym("p", self.n_params())
        tgt, nfz, occ, partners = self.split_params(p)
        wt = self.weight_symbols(p[p.shape[0] - self.n_weights():])
        lay = Layout(nodes=N * m + 1)
        xs = [casadi.SX.sym(f"X_{j}", 4) for j in range(N * m + 1)]
        w, g = [], []
        cost = 0
        res: list[Residual] = []
        for j in range(N * m + 1):
            xj = xs[j]
            w.append(xj)
            lay.x.append(lay.add_w(4))
            bank = xj[3]  # held bank inside an interval
            if j % m == 0 and j < N * m:
                bank = casadi.SX.sym(f"U_{j // m}")
                w.append(bank)
                lay.bank.append(int(lay.add_w(1)[0]))
            sj = None
            if j >= 1 and self.slack:
                sj = casadi.SX.sym(f"S_{j}", Kn)
                w.append(sj)
                lay.slack.append(lay.add_w(Kn))
                cost = cost + wt["w_s"] * (casadi.sum1(sj) + 0.5 * casadi.sumsqr(sj))
            else:
                lay.slack.append(np.zeros(0, int))
            if j < N * m:
                x1, y1, psi1, b1 = self.model.step(xj[0], xj[1], xj[2], xj[3], bank, h, CASADI)
                g.append(xs[j + 1] - casadi.vertcat(x1, y1, psi1, b1))
                lay.g_gap.append(lay.add_g(4, True))
            if j % m == 0 and j < N * m and self.rate is not None:
                g.append(bank - xj[3])
                lay.g_rate.append(int(lay.add_g(1, False)[0]))
            if j >= 1 and Kn:
                for s in range(Kn):  # d_i + slack ≥ R_i + margin (margin in lbg)
                    d = casadi.sqrt((xj[0] - nfz[0, s]) ** 2 + (xj[1] - nfz[1, s]) ** 2 + 1e-6)
                    g.append(d - nfz[2, s] + (sj[s] if sj is not None else 0))
                lay.g_nfz.append(lay.add_g(Kn, False))
            else:
                lay.g_nfz.append(np.zeros(0, int))
            if j >= 1 and j % m == 0:  # J_i^d at node k + 1 = j / m, eq. (5.7), (5.11)
                k = j // m - 1
                pxy = [(q[0, k], q[1, k], on) for q, on in partners]
                cost = cost + wt[f"depth:{k}"] * self.stage_cost(
                    xj[0], xj[1], xj[2], tgt[0, k], tgt[1, k], occ, pxy, wt)
                if self.opts.hessian == "gauss-newton":
                    res += self._scaled(wt[f"depth:{k}"], self.stage_residuals(
                        xj[0], xj[1], xj[2], tgt[0, k], tgt[1, k], occ, pxy, wt))
        nlp = {"x": casadi.vertcat(*w), "p": p, "f": cost, "g": casadi.vertcat(*g)}
        self._gn_residuals = res
        return nlp, lay

    def _build_condensed(self) -> tuple[dict[str, Any], Layout]:
        """The single-shooting (condensed) NLP: variables ``[U_0 … U_{N−1}, S_1 … S_{N·m}]``
        (slacks only with ``nfz_slack``), parameters ``[p, X_0]``; the states are the shared
        model's exact sub-arcs chained from X_0 (the same functions as the multiple-shooting
        gaps, so both NLPs have the same solutions); constraints per node ``[rate, NFZ]``."""
        N, m, Kn = self.N, self.m, self.Kn
        h = self.dT / m
        p = casadi.SX.sym("p", self.n_params())
        x0 = casadi.SX.sym("X_0", 4)
        tgt, nfz, occ, partners = self.split_params(p)
        wt = self.weight_symbols(p[p.shape[0] - self.n_weights():])
        lay = Layout(nodes=N * m + 1, condensed=True)
        U = casadi.SX.sym("U", N)
        lay.bank = [int(i) for i in lay.add_w(N)]
        w, g, cost = [U], [], 0
        res: list[Residual] = []
        xj = x0
        lay.slack.append(np.zeros(0, int))
        lay.g_nfz.append(np.zeros(0, int))
        for j in range(N * m + 1):
            if j >= 1:
                sj = None
                if self.slack:
                    sj = casadi.SX.sym(f"S_{j}", Kn)
                    w.append(sj)
                    lay.slack.append(lay.add_w(Kn))
                    cost = cost + wt["w_s"] * (casadi.sum1(sj) + 0.5 * casadi.sumsqr(sj))
                else:
                    lay.slack.append(np.zeros(0, int))
                if Kn:
                    for s in range(Kn):  # d_i + slack ≥ R_i + margin (margin in lbg)
                        d = casadi.sqrt((xj[0] - nfz[0, s]) ** 2 + (xj[1] - nfz[1, s]) ** 2
                                        + 1e-6)
                        g.append(d - nfz[2, s] + (sj[s] if sj is not None else 0))
                    lay.g_nfz.append(lay.add_g(Kn, False))
                else:
                    lay.g_nfz.append(np.zeros(0, int))
                if j % m == 0:  # J_i^d at node k + 1 = j / m, eq. (5.7), (5.11)
                    k = j // m - 1
                    pxy = [(q[0, k], q[1, k], on) for q, on in partners]
                    cost = cost + wt[f"depth:{k}"] * self.stage_cost(
                        xj[0], xj[1], xj[2], tgt[0, k], tgt[1, k], occ, pxy, wt)
                    if self.opts.hessian == "gauss-newton":
                        res += self._scaled(wt[f"depth:{k}"], self.stage_residuals(
                            xj[0], xj[1], xj[2], tgt[0, k], tgt[1, k], occ, pxy, wt))
            if j == N * m:
                break
            bank = xj[3]  # held bank inside an interval
            if j % m == 0:
                bank = U[j // m]
                if self.rate is not None:
                    g.append(bank - xj[3])
                    lay.g_rate.append(int(lay.add_g(1, False)[0]))
            xj = casadi.vertcat(*self.model.step(xj[0], xj[1], xj[2], xj[3], bank, h, CASADI))
        nlp = {"x": casadi.vertcat(*w), "p": casadi.vertcat(p, x0), "f": cost,
               "g": casadi.vertcat(*g)}
        self._gn_residuals = res
        return nlp, lay

    @staticmethod
    def _scaled(weight: Any, residuals: list[Residual]) -> list[Residual]:
        """The residuals with their weights multiplied by the depth weight."""
        return [dataclasses.replace(r, weight=weight * r.weight) for r in residuals]

    def _gn_hessian(self, nlp: dict[str, Any]) -> casadi.Function:
        """sqpmethod's ``hess_lag`` (x, p, lam_f, lam_g) → H (symmetric): σ·(Σ w J_rᵀ φ'' J_r + the
        slacks' w_s·I, exact), the Gauss-Newton Hessian of the objective (eq. 5.7, 5.11)."""
        x, p = nlp["x"], nlp["p"]
        lam_f = casadi.SX.sym("lam_f")
        lam_g = casadi.SX.sym("lam_g", nlp["g"].shape[0])
        h = gauss_newton_hessian(self._gn_residuals, x)
        if self.slack:
            wt = self.weight_symbols(p[p.shape[0] - self.n_weights() - (4 if self.lay.condensed
                                                                       else 0):])
            diag = np.zeros(self.lay.nw)
            diag[np.concatenate(self.lay.slack)] = 1.0
            h = h + wt["w_s"] * casadi.diag(casadi.DM(diag))
        return casadi.Function("nlp_hess_l", [x, p, lam_f, lam_g], [lam_f * h],
                               ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])

    def _solver_opts(self, opts: NMPCOptions) -> dict[str, Any]:
        common: dict[str, Any] = {"print_time": False}
        if opts.solver == "ipopt":
            ip = {"print_level": 0, "sb": "yes", "max_iter": opts.max_iter, "tol": opts.tol}
            if opts.warm_start:
                ip.update(warm_start_init_point="yes", warm_start_bound_push=1e-6,
                          warm_start_mult_bound_push=1e-6, mu_init=1e-3)
            return {**common, "ipopt": ip}
        if opts.solver == "fatrop":
            return {**common, "structure_detection": "auto", "equality": self.lay.equality,
                    "fatrop": {"print_level": 0, "max_iter": opts.max_iter, "tol": opts.tol}}
        qp: dict[str, Any] = {"error_on_fail": False}
        if opts.qpsol == "qrqp":
            qp.update(print_iter=False, print_header=False, print_info=False)
        elif opts.qpsol == "qpoases":
            qp.update(printLevel="none")
        elif opts.qpsol == "highs":
            qp["highs"] = {"output_flag": False}
        elif opts.qpsol == "osqp":
            qp["osqp"] = {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True,
                          "max_iter": 10000}
        eig = opts.eig_iter or (20000 if opts.transcription == "single-shooting" else 0)
        if eig:
            common["max_iter_eig"] = eig
        if opts.hessian == "gauss-newton":  # PSD: no convexification
            common["hess_lag"] = self._gn_hessian(self._nlp)
        else:
            common["convexify_strategy"] = opts.convexify
            common["convexify_margin"] = opts.convexify_margin
        return {**common, "qpsol": opts.qpsol, "qpsol_options": qp, "max_iter": opts.max_iter,
                "tol_pr": 10 * opts.tol,
                "tol_du": 100 * opts.tol, "print_header": False, "print_iteration": False,
                "print_status": False, "error_on_fail": False}

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lbx = np.full(self.lay.nw, -np.inf)
        ubx = np.full(self.lay.nw, np.inf)
        lbx[self.lay.bank], ubx[self.lay.bank] = -self.ac.bank_max, self.ac.bank_max
        for idx in self.lay.slack:
            lbx[idx] = 0.0
        return lbx, ubx

    def constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """lbg, ubg (empty NFZ slots are parked far away and stay satisfied)."""
        lbg, ubg = np.zeros(self.lay.ng), np.zeros(self.lay.ng)
        if self.rate is not None:
            lbg[self.lay.g_rate], ubg[self.lay.g_rate] = -self.rate * self.dT, self.rate * self.dT
        for idx in self.lay.g_nfz:
            lbg[idx], ubg[idx] = self.opts.nfz_margin, np.inf
        return lbg, ubg

    # ------------------------------------------------------------------- solving
    def pack(self, sub: np.ndarray, u: np.ndarray, nfz: np.ndarray) -> np.ndarray:
        """Decision vector from sub-node states (N·m+1, 4), banks (N,) and NFZ slots; the
        slacks are set to the least that makes the guess feasible."""
        w = np.zeros(self.lay.nw)
        if self.lay.x:
            w[self._xi] = sub
        w[self._bi] = u
        if self.slack:
            d = np.linalg.norm(sub[:, None, :2] - nfz[:2].T[None], axis=2)  # (nodes, Kn)
            need = np.maximum(nfz[2][None] + self.opts.nfz_margin - d, 0.0)
            if len(self._slack_rows):
                w[self._slack_idx] = need[self._slack_rows]
        return w

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(sub-node states (N·m+1, 4), banks (N,))`` of a decision vector (condensed:
        no states in it, an empty (0, 4) array)."""
        w = np.asarray(w, float).ravel()
        sub = w[self._xi] if self.lay.x else np.zeros((0, 4))
        return sub, w[self._bi]

    def _shift_duals(self, duals: tuple[np.ndarray, np.ndarray], shift: int
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Multipliers of the plan ``shift`` intervals ago, moved to the new stages."""
        lam_x, lam_g = (np.array(d, float) for d in duals)
        lay, jm = self.lay, shift * self.m
        if shift > 0:
            nodes = lay.nodes
            src = np.minimum(np.arange(nodes) + jm, nodes - 1)
            new_x, new_g = np.zeros_like(lam_x), np.zeros_like(lam_g)
            for grid, lam, new in zip(self._node_groups, (lam_x, lam_g), (new_x, new_g),
                                      strict=True):  # node j ← node src[j], j = 1 … N·m
                new[grid] = lam[grid[src[1:] - 1]]
            ints = np.minimum(np.arange(self.N) + shift, self.N - 1)
            new_x[lay.bank] = lam_x[np.asarray(lay.bank)[ints]]
            if lay.g_rate:
                new_g[lay.g_rate] = lam_g[np.asarray(lay.g_rate)[ints]]
            if lay.g_gap:
                gaps = np.stack(lay.g_gap)
                new_g[gaps] = lam_g[gaps[np.minimum(np.arange(len(gaps)) + jm, len(gaps) - 1)]]
            lam_x, lam_g = new_x, new_g
        if lay.x:
            lam_x[lay.x[0]] = 0.0  # X_0 is pinned: its multipliers are new
        return lam_x, lam_g

    def _solve(self, step: Step) -> tuple[bool, Answer, dict[str, Any], Stored | None]:
        state = step.state
        # m = 1: the shooting nodes are the rollout's own states (the same arcs)
        sub = step.guess_x if self.m == 1 else self.sub_states(state, step.guess_u)
        w0 = self.pack(sub, step.guess_u, step.nfz)
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        if self.lay.condensed:  # X_0 is a parameter
            p = np.concatenate([step.p, state])
        else:  # X_0 pinned by its bounds
            p = step.p
            lbx[self.lay.x[0]] = ubx[self.lay.x[0]] = state
        lbg, ubg = self.lbg, self.ubg
        args: dict[str, Any] = dict(x0=w0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if self.opts.solver == "rti" and self.Kn and not step.active.all():
            args["keep_g"] = keep = np.ones(self.lay.ng, bool)  # a parked slot cannot bind
            keep[self._node_groups[1][:, ~step.active].ravel()] = False
        if step.duals is not None and self.opts.warm_start:
            args["lam_x0"], args["lam_g0"] = self._shift_duals(step.duals, step.shift)
        t0, c0 = time.perf_counter(), time.thread_time()
        sol = self.solver(**args)
        call_ms, call_cpu_ms = 1e3 * (time.perf_counter() - t0), 1e3 * (time.thread_time() - c0)
        try:
            st = self.solver.stats()
        except RuntimeError:  # CasADi leaves no status when an internal step fails
            st = {"return_status": "internal_failure", "success": False}
        w = np.asarray(sol["x"], float).ravel()
        status = str(st.get("return_status", st.get("success")))
        iters = int(st.get("iter_count", -1))
        ok = bool(st.get("success", False))  # RTI: its one QP's (rti.py)
        if self.opts.solver == "fatrop":  # fatrop reports an integer code
            status = "Solve_Succeeded" if ok else f"fatrop_{status}"
        states, u = self.unpack(w)
        self.last = {"w": w, "g": np.asarray(sol["g"], float).ravel(), "lbg": lbg, "ubg": ubg,
                     "lbx": lbx, "ubx": ubx}
        info = {"status": status, "iterations": iters,
                "nlp_cost": float(np.asarray(sol["f"], float).ravel()[0]),
                "fun_ms": 1e3 * sum(float(v) for k, v in st.items()
                                    if k.startswith("t_wall_nlp")),
                "qp_ms": 1e3 * float(st.get("t_wall_QP", 0.0)),
                "fun_cpu_ms": 1e3 * sum(float(v) for k, v in st.items()
                                        if k.startswith("t_proc_nlp")),
                "qp_cpu_ms": 1e3 * float(st.get("t_proc_QP", 0.0)),
                "call_ms": call_ms, "call_cpu_ms": call_cpu_ms}
        if self.slack:
            info["slack_max_m"] = float(np.max(w[self._slack_all], initial=0.0))
        stored = Stored(0.0, u.copy(), np.asarray(sol["lam_x"], float).ravel(),
                        np.asarray(sol["lam_g"], float).ravel())
        answer = Answer(u.copy(), states if self.lay.x else None,
                        w[self._slack_idx] if self.slack else None)
        if self.opts.solver == "rti" and self.lay.x:  # one step: linearised dynamics
            answer.lin = (sub, step.guess_u)
        return ok, answer, info, stored


@register_planner("nmpc", NMPCOptions)
def _nmpc(ctx: Context, opts: NMPCOptions) -> NMPC:
    """CasADi NMPC of the chapter-5 cost (ipopt | sqpmethod | fatrop | rti)."""
    if opts.solver == "fatrop" and not casadi.has_nlpsol("fatrop"):
        raise ConfigValueError("solver", "the installed CasADi has no fatrop plugin")
    sqp = opts.solver in ("sqpmethod", "rti")  # the solvers with a QP solver of their own
    if sqp and not casadi.has_conic(opts.qpsol):
        raise ConfigValueError("qpsol", f"the installed CasADi has no {opts.qpsol} plugin")
    if sqp and opts.qpsol == "hpipm" and opts.nfz_slack > 0:
        raise ConfigValueError("nfz_slack", "CasADi's hpipm interface mis-solves the QPs with "
                                            "NFZ slacks (measured); use qrqp or nfz_slack = 0")
    if opts.hessian == "gauss-newton" and not sqp:
        raise ConfigValueError("hessian", "gauss-newton is a Hessian of sqpmethod and rti")
    if opts.hessian == "gauss-newton" and opts.fov_smooth_moving_m > 0:
        raise ConfigValueError("fov_smooth_moving_m", "the Gauss-Newton residuals take a "
                                                      "constant δ; use hessian = exact")
    condensed = opts.transcription == "single-shooting"
    if condensed and opts.solver == "fatrop":
        raise ConfigValueError("transcription", "fatrop needs multiple-shooting's stages")
    if condensed and sqp and opts.qpsol == "hpipm":
        raise ConfigValueError("transcription", "CasADi's hpipm interface finds no stage "
                                                "structure in the condensed QP (it fails to "
                                                "build); use daqp or qpoases")
    if not condensed and sqp and opts.qpsol == "daqp" and opts.nfz_slack > 0:
        raise ConfigValueError("nfz_slack", "DAQP mis-solves the multiple-shooting QPs with "
                                            "NFZ slacks (measured, tests/test_nmpc_qp.py); use "
                                            "transcription = single-shooting or qpoases")
    return NMPC(ctx, opts)


__all__ = ["Layout", "NMPC", "NMPCOptions"]
