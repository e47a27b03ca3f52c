"""The chapter-5 OCP in acados (issue 23 item 5): a peer for ``compare``, the benchmark and
closed loop (planner ``acados`` with ``--plugin mpctrack.experiments.acados_planner``).

The OCP is posed from the package's own sources, not a hand copy: the discrete dynamics
are the shared model's exact arc over δT (:meth:`~mpctrack.dynamics.models.DubinsAircraft.step`,
CasADi namespace, the mean wind when known), the stage and terminal costs are
:meth:`~mpctrack.planners.mpc.core.MPCProblem.stage_cost` — J_i^d of eq. (5.7) from
:mod:`mpctrack.costs.thesis` with the optimiser's smooth hinges — and the constraints are the
formulation's:

* acados stage k = 0 … N−1 holds X_k and U_k; its EXTERNAL cost is w·J^d(X_k) with the
  per-stage parameters p_k = (w, target, NFZ slots, occluder slots): w_0 = 0 (X_0 is fixed),
  w_k = the depth weight of target k − 1 (eq. 5.12), so Σ_k = J_p of eq. (5.11), any α;
  the terminal stage costs X_N against target N − 1. The prediction is thus a per-stage
  parameter;
* |U_k| ≤ φmax (bounds), the bank-rate bound |U_k − φ_k| ≤ φ̇max·δT as a linear constraint;
* the NFZ slots d ≥ R + ``nfz_margin`` as nonlinear constraints at nmpc's constraint
  points, each on the variable nmpc puts it on: node X_k's on X_k at stage k (switched off
  at stage 0 by a parameter: X_0 is fixed; X_N's at the terminal stage), the
  ``nfz_substeps`` − 1 points inside interval k as functions h(X_k, U_k) (nmpc makes
  them sub-node states: with ``nfz_substeps`` = 1, the benchmark's and compare's setting,
  the two OCPs are the same NLP); soft with the slack cost w_s(s + s²/2) when
  ``nfz_slack`` > 0;
* ``nlp_solver = "rti"`` (SQP_RTI: one SQP step per decision) or ``"sqp"`` (SQP to ``tol``),
  ``qp_solver`` PARTIAL_CONDENSING_HPIPM by default, exact Hessian convexified by
  ``regularize`` (MIRROR: the eigenvalue reflection of our ``eigen-reflect``, with a fixed
  ε = 1e-4: nmpc's ``convexify_margin`` = 1e-4 is the same convexification; nmpc's
  default is sqpmethod's 1e-7).

Everything around the solve is :class:`~mpctrack.planners.mpc.core.MPCProblem`'s: the
slots, the prediction, the initial guess (shifted plan or greedy seed, set as acados'
primal guess; while the shifted plan is the guess, acados' own multipliers shifted with it
by nmpc's rule, zero otherwise), the fallbacks, the guard, the flown-model rollout and the
exact J_p. With ``nfz_substeps`` = 1 and ``convexify_margin`` = 1e-4, acados RTI and
nmpc's RTI take the same steps (tests/test_acados_peer.py: the same banks to 1e-5 rad).
Before use, the answer goes through the core's checks (:mod:`mpctrack.planners.mpc.checks`:
finite, bank bounds and rate, the dynamics defects of acados' node states — of its
linearised dynamics for RTI — with one constraint point per interval, the NFZ constraints
along the rollout that flies); a violated answer is a counted failure, fallen back from.

Generated solvers are cached by a hash of the problem (the serialised CasADi functions and
every number baked into the generated C) under the peer's directory
(:mod:`mpctrack.experiments.acados_env`), so ``make`` runs once per structure and machine.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib.util
import io
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import casadi
import numpy as np

from mpctrack.dynamics.xp import CASADI
from mpctrack.experiments import acados_env
from mpctrack.planners.mpc.checks import Answer
from mpctrack.planners.mpc.core import FAR, MPCOptions, MPCProblem, Step, Stored
from mpctrack.problem.config import ConfigValueError, FormulationError, option
from mpctrack.problem.registry import register_planner

if TYPE_CHECKING:
    from mpctrack.interfaces import Context

ARGS = "<command line>"
INF = 1e6  # m: acados has no infinite bound on h; every distance here is far below it
BUILDS: list[str] = []  # problem keys generated and compiled by this process (tests count)


@dataclass(frozen=True)
class AcadosOptions(MPCOptions):
    """Options of the acados peer (planner ``acados``): which acados solver optimises the
    same OCP as ``nmpc`` (module docstring)."""

    nlp_solver: Literal["rti", "sqp"] = option(
        "rti: SQP_RTI, one SQP step per decision; sqp: SQP iterated to tol", default="rti")
    qp_solver: Literal["PARTIAL_CONDENSING_HPIPM", "FULL_CONDENSING_HPIPM",
                       "FULL_CONDENSING_QPOASES"] = option(
        "acados' QP solver", default="PARTIAL_CONDENSING_HPIPM")
    regularize: Literal["MIRROR", "PROJECT", "CONVEXIFY", "PROJECT_REDUC_HESS"] = option(
        "convexification of the exact Hessian (MIRROR reflects negative eigenvalues, as "
        "nmpc's eigen-reflect)", default="MIRROR")
    tol: float = option("tolerance of sqp, as nmpc's sqpmethod: equality, inequality and "
                        "complementarity 10·tol, stationarity 100·tol", gt=0, default=1e-6)
    globalization: Literal["MERIT_BACKTRACKING", "FIXED_STEP"] = option(
        "sqp's step: a merit-function line search, or full steps (rti always takes the "
        "full step)", default="MERIT_BACKTRACKING")
    warm_start: bool = option(
        "shift acados' multipliers with the plan while the shifted plan is the guess, as "
        "nmpc shifts its own (false: zero multipliers at every decision, a cold solve)",
        default=True)
    wrapper: Literal["auto", "cython", "ctypes"] = option(
        "acados' Python wrapper: cython (about 3x faster per step, needs Cython in the "
        "peer's tools), ctypes; auto: cython where installed", default="auto")


def _signature(f: casadi.Function) -> str:
    return f.serialize()


class AcadosNMPC(MPCProblem):
    """The chapter-5 OCP solved by acados (module docstring); ``plan(obs)`` like ``nmpc``."""

    def __init__(self, ctx: Context, opts: AcadosOptions) -> None:
        super().__init__(ctx, opts)
        if self.n_partners:
            raise ConfigValueError("w_ov", "the acados peer poses one UAV (no partners' paths)")
        self.at = acados_env.load()
        t0 = time.perf_counter()
        self.solver, self.key, self.built = self._make_solver()
        self.build_s = time.perf_counter() - t0
        self.compiled = True
        self.np = 4 + 3 * self.Kn + 2 * self.Ko
        self._pv = np.zeros((self.N + 1, self.np))
        self._pv[0, 0] = 0.0
        self._pv[1:, 0] = self.weights
        self._pv[1:, -1] = 1.0  # ``on``: the node's NFZ rows (off at stage 0)
        self._lam_sizes: list[int] | None = None
        # the plan whose multipliers acados holds: after a failed or rejected solve (the core
        # keeps its earlier plan) they are that solve's, and the next decision zeroes them
        # (nmpc would shift the earlier plan's; reading them back after every solve to keep
        # them costs acados 0.09 ms per step, measured, and failures are rare)
        self._held: Stored | None = None

    # ------------------------------------------------------------------ the OCP
    def _expressions(self) -> dict[str, Any]:
        """The CasADi pieces of the OCP, from the shared model and costs.

        The NFZ constraint points are nmpc's nodes 1 … N·m, each on the acados variable
        nmpc puts it on: the node X_k itself at stage k (off at stage 0 by the parameter
        ``on``: X_0 is fixed and nmpc does not constrain it; X_N at the terminal stage), the
        m − 1 points inside interval k as functions of (X_k, U_k). The same constraint on
        the same variable gives the same Lagrangian Hessian blocks, so the same
        convexification (a distance on X_{k+1} written as d(f(X_k, U_k)) would put its
        curvature in stage k's block instead, and MIRROR would reflect other eigenvalues)."""
        Kn, Ko = self.Kn, self.Ko
        x, u = casadi.SX.sym("x", 4), casadi.SX.sym("u", 1)
        p = casadi.SX.sym("p", 4 + 3 * Kn + 2 * Ko)
        w, tx, ty = p[0], p[1], p[2]
        nfz = casadi.reshape(p[3:3 + 3 * Kn], 3, Kn)
        occ = casadi.reshape(p[3 + 3 * Kn:3 + 3 * Kn + 2 * Ko], 2, Ko)
        on = p[-1]  # 0 at stage 0, 1 elsewhere
        nxt = casadi.vertcat(*self.model.step(x[0], x[1], x[2], x[3], u[0], self.dT, CASADI))
        cost = w * self.stage_cost(x[0], x[1], x[2], tx, ty, occ)

        def rows(px: Any, py: Any) -> list[Any]:  # d_i − R_i ≥ margin, as nmpc's
            return [casadi.sqrt((px - nfz[0, s]) ** 2 + (py - nfz[1, s]) ** 2 + 1e-6)
                    - nfz[2, s] for s in range(Kn)]

        h, h_e = [], []
        if Kn:
            h = [on * r + (1 - on) * INF / 10 for r in rows(x[0], x[1])]
            for px, py in self.substep_positions(x, u[0])[:-1]:
                h += rows(px, py)
            h_e = rows(x[0], x[1])
        return {"x": x, "u": u, "p": p, "f": nxt, "cost": cost,
                "h": casadi.vertcat(*h) if h else None,
                "h_e": casadi.vertcat(*h_e) if h_e else None}

    def _numbers(self) -> dict[str, Any]:
        """Every number baked into the generated solver (part of its cache key)."""
        o: AcadosOptions = self.opts  # type: ignore[assignment]
        return {"N": self.N, "dT": self.dT, "bank_max": self.ac.bank_max, "rate": self.rate,
                "margin": o.nfz_margin, "slack": o.nfz_slack if self.slack else 0.0,
                "nlp_solver": o.nlp_solver, "qp_solver": o.qp_solver,
                "regularize": o.regularize, "tol": o.tol, "max_iter": o.max_iter,
                "globalization": o.globalization,
                "wheel": acados_env.WHEEL_VERSION, "casadi": casadi.__version__}

    def _ocp(self, e: dict[str, Any], name: str, folder: Path) -> Any:
        at, o = self.at, self.opts
        model = at.AcadosModel()
        model.name = name
        model.x, model.u, model.p = e["x"], e["u"], e["p"]
        model.disc_dyn_expr = e["f"]
        model.cost_expr_ext_cost = e["cost"]
        model.cost_expr_ext_cost_e = e["cost"]
        ocp = at.AcadosOcp()
        ocp.model = model
        ocp.dims.N = self.N
        ocp.cost.cost_type = "EXTERNAL"
        ocp.cost.cost_type_e = "EXTERNAL"
        c = ocp.constraints
        c.x0 = np.zeros(4)
        c.lbu, c.ubu, c.idxbu = np.array([-self.ac.bank_max]), np.array([self.ac.bank_max]), \
            np.array([0])
        if self.rate is not None:  # |U_k − φ_k| ≤ φ̇max·δT
            c.C, c.D = np.array([[0.0, 0.0, 0.0, -1.0]]), np.array([[1.0]])
            c.lg, c.ug = np.array([-self.rate * self.dT]), np.array([self.rate * self.dT])
        if e["h"] is not None:
            nh, ne = e["h"].shape[0], e["h_e"].shape[0]
            model.con_h_expr, model.con_h_expr_e = e["h"], e["h_e"]
            c.lh, c.uh = np.full(nh, o.nfz_margin), np.full(nh, INF)
            c.lh_e, c.uh_e = np.full(ne, o.nfz_margin), np.full(ne, INF)
            if self.slack:  # w_s·(s + s²/2) per constraint point and zone, as nmpc's
                c.idxsh, c.idxsh_e = np.arange(nh), np.arange(ne)
                ws, we = np.full(nh, o.nfz_slack), np.full(ne, o.nfz_slack)
                ocp.cost.zl, ocp.cost.Zl, ocp.cost.zu, ocp.cost.Zu = ws, ws, ws, ws
                ocp.cost.zl_e, ocp.cost.Zl_e, ocp.cost.zu_e, ocp.cost.Zu_e = we, we, we, we
        ocp.parameter_values = np.zeros(e["p"].shape[0])
        s = ocp.solver_options
        s.tf = float(self.N)  # unit steps: acados scales stage k's cost by its step length
        # (the discrete dynamics carry δT themselves), which would weigh J_p's stages 1 … N−1
        # by δT against the terminal one (measured: 2x on 2 s steps, other optima)
        s.integrator_type = "DISCRETE"
        s.nlp_solver_type = "SQP_RTI" if o.nlp_solver == "rti" else "SQP"
        s.qp_solver = o.qp_solver
        s.hessian_approx = "EXACT"
        s.regularize_method = o.regularize
        s.nlp_solver_max_iter = max(o.max_iter, 1)
        s.nlp_solver_tol_eq = s.nlp_solver_tol_ineq = s.nlp_solver_tol_comp = 10 * o.tol
        s.nlp_solver_tol_stat = 100 * o.tol
        if o.nlp_solver == "sqp":
            s.globalization = o.globalization
        s.print_level = 0
        ocp.code_export_directory = str(folder)
        return ocp

    def _make_solver(self) -> tuple[Any, str, bool]:
        """The generated solver of this problem: from the cache, or generated and built
        into it (under a file lock: concurrent runs build once)."""
        o: AcadosOptions = self.opts  # type: ignore[assignment]
        e = self._expressions()
        self._ns = e["h"].shape[0] if e["h"] is not None and self.slack else 0  # soft rows
        fun = casadi.Function("ocp", [e["x"], e["u"], e["p"]],
                              [e["f"], e["cost"]] + ([e["h"], e["h_e"]] if e["h"] is not None
                                                     else []))
        cython = o.wrapper == "cython" or (o.wrapper == "auto" and acados_env.has_cython())
        if o.wrapper == "cython" and not acados_env.has_cython():
            raise ConfigValueError("wrapper", "no Cython beside the acados peer (run: mpctrack "
                                              "peers install acados)")
        numbers = {**self._numbers(), "cython": cython}
        source = Path(__file__).read_text()  # how the numbers become an OCP
        key = hashlib.sha256("\n".join([_signature(fun), json.dumps(numbers, sort_keys=True),
                                        source]).encode()).hexdigest()
        name = f"mpct_{key[:16]}"
        cache = acados_env.acados_dir() / "solvers"
        cache.mkdir(parents=True, exist_ok=True)
        folder = cache / name
        json_file = folder / "ocp.json"
        done = folder / ("acados_ocp_solver_pyx.so" if cython else
                         f"libacados_ocp_solver_{name}.so")
        built = False
        ocp = self._ocp(e, name, folder)
        with open(cache / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not done.exists():
                built = True
                env = acados_env.build_environment()
                old = {k: os.environ.get(k) for k in env}
                os.environ.update(env)
                try:
                    with contextlib.redirect_stdout(io.StringIO()):
                        folder.mkdir(parents=True, exist_ok=True)
                        self.at.AcadosOcpSolver.generate(ocp, json_file=str(json_file))
                        self.at.AcadosOcpSolver.build(str(folder), with_cython=cython,
                                                      verbose=False)
                finally:
                    for k, v in old.items():
                        if v is None:
                            os.environ.pop(k, None)
                        else:
                            os.environ[k] = v
                if not done.exists():
                    raise RuntimeError(f"acados could not build {done.name} in {folder}")
                BUILDS.append(key)
        with contextlib.redirect_stdout(io.StringIO()):
            if cython:
                solver = self._cython_solver(folder, name)
            else:
                solver = self.at.AcadosOcpSolver(ocp, json_file=str(json_file), build=False,
                                                 generate=False, verbose=False)
        return solver, key, built

    def _cython_solver(self, folder: Path, name: str) -> Any:
        """acados' Cython wrapper of the generated solver, imported from its path (its
        ``create_cython_solver`` imports by a path relative to the working directory)."""
        mod_name = f"_mpctrack_acados_{name}.acados_ocp_solver_pyx"
        spec = importlib.util.spec_from_file_location(mod_name,
                                                      folder / "acados_ocp_solver_pyx.so")
        if spec is None or spec.loader is None:
            raise RuntimeError(f"cannot load acados' Cython wrapper from {folder}")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        kind = "SQP_RTI" if self.opts.nlp_solver == "rti" else "SQP"  # type: ignore[attr-defined]
        return mod.AcadosOcpSolverCython(name, kind, self.N)

    # ------------------------------------------------------------------ solving
    def stage_params(self, step: Step) -> np.ndarray:
        """Per-stage parameters (N+1, np): (w_k, target k − 1, NFZ slots, occluder slots,
        ``on``)."""
        pv = self._pv.copy()
        tg = step.targets
        pv[1:, 1:3] = tg
        pv[0, 1:3] = step.state[:2] + FAR  # w_0 = 0; a target far off keeps 0·J^d finite
        if self.Kn:
            pv[:, 3:3 + 3 * self.Kn] = step.nfz.T.reshape(-1)
        if self.Ko:
            pv[:, 3 + 3 * self.Kn:-1] = step.occ.T.reshape(-1)
        return pv

    def _zero_duals(self) -> None:
        """Zero multipliers (a cold start; acados' ``reset`` of this version leaves NaN in
        the next QP's first Hessian block, measured)."""
        s = self.solver
        if self._lam_sizes is None:
            self._lam_sizes = [len(np.ravel(s.get(k, "lam"))) for k in range(self.N + 1)]
        for k in range(self.N):
            s.set(k, "pi", np.zeros(4))
        for k, n in enumerate(self._lam_sizes):
            if n:
                s.set(k, "lam", np.zeros(n))

    def _lam_layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the node X_k's NFZ multipliers sit in a middle stage's ``lam`` and in the
        terminal's, and where a middle stage's entries go in stage 0's (acados orders
        ``lam``: lower bounds on u, x; g; h; then the upper ones; then the slacks' lower
        bounds, upper ones; stage 0 has the 2 × 4 bounds on X_0 more)."""
        s, N, Kn, ns = self.solver, self.N, self.Kn, self._ns
        if self._lam_sizes is None:
            self._lam_sizes = [len(np.ravel(s.get(k, "lam"))) for k in range(N + 1)]
        ng, nh = int(self.rate is not None), self.m * Kn
        n1 = 2 * (1 + ng + nh) + 2 * ns
        ne = Kn * (2 + 2 * (ns > 0))
        if self._lam_sizes[1:N] != [n1] * (N - 1) or self._lam_sizes[0] != n1 + 8 \
                or self._lam_sizes[N] != ne:
            raise RuntimeError(f"acados multipliers of an unknown layout {self._lam_sizes}")
        r = np.arange(Kn)
        node = [1 + ng + r, 2 + 2 * ng + nh + r] + ([n1 - 2 * ns + r, n1 - ns + r] if ns else [])
        term = [r, Kn + r] + ([2 * Kn + r, 3 * Kn + r] if ns else [])
        i = np.arange(n1)
        to0 = i + 4 * (i >= 1) + 4 * (i >= 2 + ng + nh)
        return np.concatenate(node).astype(int), np.concatenate(term).astype(int), to0

    def _shift_duals(self, shift: int) -> None:
        """The last solution's multipliers moved ``shift`` stages earlier, as nmpc moves
        its own (:meth:`~mpctrack.planners.mpc.nmpc.NMPC._shift_duals`): π_k (dynamics
        k → k+1) and stage k's bank, rate and inner-point multipliers from stage
        min(k + shift, N − 1); node X_k's NFZ multipliers from node min(k + shift, N) (the
        terminal stage's beyond N − 1); the terminal stage keeps its own; stage 0's bounds
        on X_0 and its (switched off) node rows get zero (X_0 is new)."""
        s, N = self.solver, self.N
        src = np.minimum(np.arange(N) + shift, N - 1)
        pis = [np.array(s.get(k, "pi"), float) for k in range(N)]
        for k in range(N):
            s.set(k, "pi", pis[src[k]])
        if N < 2:
            return
        node, term, to0 = self._lam_layout()
        old = [np.array(s.get(k, "lam"), float) for k in range(N + 1)]
        for k in range(N):
            new = old[max(src[k], 1)].copy()
            if k == 0:
                new[node] = 0.0
                lam0 = np.zeros(self._lam_sizes[0])
                lam0[to0] = new
                s.set(0, "lam", lam0)
                continue
            if k + shift >= N:
                new[node] = old[N][term]
            s.set(k, "lam", new)

    def _solve(self, step: Step) -> tuple[bool, Answer, dict[str, Any], Stored | None]:
        """One acados solve from the prepared guess; the core checks the answer."""
        o: AcadosOptions = self.opts  # type: ignore[assignment]
        s, N = self.solver, self.N
        state = step.state
        pv = self.stage_params(step)
        t0, c0 = time.perf_counter(), time.thread_time()
        if not (o.warm_start and step.init == "shift") or self.stored is not self._held:
            self._zero_duals()  # cold, or acados holds a failed or rejected solve's
        elif step.shift > 0:  # the stored plan's multipliers, shifted with it (as nmpc's)
            self._shift_duals(step.shift)
        s.constraints_set(0, "lbx", state)
        s.constraints_set(0, "ubx", state)
        gx, gu = step.guess_x, step.guess_u
        for k in range(N + 1):
            s.set(k, "p", pv[k])
            s.set(k, "x", gx[k])
        for k in range(N):
            s.set(k, "u", gu[k:k + 1])
        status = int(s.solve())
        u = np.array([float(s.get(k, "u")[0]) for k in range(N)])
        xs = np.array([s.get(k, "x") for k in range(N + 1)], float)
        call_ms, call_cpu_ms = 1e3 * (time.perf_counter() - t0), 1e3 * (time.thread_time() - c0)
        iters = int(np.ravel(s.get_stats("sqp_iter"))[0])
        ok = status == 0
        st = "Solve_Succeeded" if ok else f"acados_status_{status}"
        answer = Answer(u.copy(), xs if self.m == 1 else None)  # states: interval nodes only
        if self.slack:  # nodes 1 … N·m: interval k's inner points, then node k + 1's
            sl = [np.ravel(s.get(k, "sl")).reshape(-1, self.Kn) for k in range(N + 1)]
            answer.slack = np.concatenate([np.vstack([sl[k][1:], sl[k + 1][:1]])
                                           for k in range(N)])
        if o.nlp_solver == "rti" and self.m == 1:  # one step: linearised at the guess
            answer.lin = (gx, gu)
        info = {"status": st, "iterations": iters, "nlp_cost": float(np.ravel(s.get_cost())[0]),
                "qp_ms": 1e3 * float(np.sum(s.get_stats("time_qp"))),
                "fun_ms": 1e3 * float(np.sum(s.get_stats("time_lin"))),
                "acados_ms": 1e3 * float(np.sum(s.get_stats("time_tot"))),
                "reg_ms": 1e3 * float(np.sum(s.get_stats("time_reg"))),
                "call_ms": call_ms, "call_cpu_ms": call_cpu_ms}
        self._held = stored = Stored(0.0, u.copy())  # acados holds its multipliers
        return ok, answer, info, stored


def _unavailable_error() -> None:
    why = acados_env.unavailable()
    if why:
        raise ConfigValueError("kind", why)


@register_planner("acados-peer", AcadosOptions, internal=True)
def acados_planner(ctx: Context, opts: AcadosOptions) -> AcadosNMPC:
    """acados (SQP_RTI or SQP, HPIPM) on the same OCP as nmpc, from the same model and costs.

    Registered internal (the benchmark's and compare's own, not listed: the suites that fly
    every listed planner on random worlds would generate a solver per world); formulations
    name it as kind ``acados`` with ``--plugin mpctrack.experiments.acados_planner``."""
    _unavailable_error()
    return AcadosNMPC(ctx, opts)


OPTIONS = tuple(f for f in AcadosOptions.__dataclass_fields__ if f not in (
    "horizon", "step_s", "cost"))


def make_acados_peer(iset: Any, ctx: Any, over: dict[str, Any]) -> AcadosNMPC:
    """``acados[key=value,…]`` of ``mpctrack compare`` on instance set ``iset``: its horizon,
    δT and costs, one constraint point per interval (as do-mpc's and rockit's), started
    like rockit (cold: the held bank; ``greedy_init=true`` the greedy seed)."""
    why = acados_env.unavailable()
    if why:
        raise FormulationError(ARGS, "--planners", why)
    unknown = sorted(set(over) - set(OPTIONS))
    if unknown:
        raise FormulationError(ARGS, "--planners", f"acados: no option {unknown[0]!r}")
    kw = {"greedy_init": False, "nfz_substeps": 1, **over}
    try:
        opts = AcadosOptions(horizon=iset.horizon, step_s=iset.step_s, cost=iset.cost, **kw)
        return AcadosNMPC(ctx, opts)
    except (ConfigValueError, TypeError) as err:
        raise FormulationError(ARGS, "--planners", f"acados: {err}") from None


__all__ = ["AcadosNMPC", "AcadosOptions", "acados_planner", "make_acados_peer"]
