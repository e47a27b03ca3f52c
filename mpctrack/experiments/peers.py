"""The same chapter-5 OCP posed in peer toolboxes, for ``mpctrack compare`` (issue 14).

``do-mpc`` (extra ``peers``): a discrete-time do-mpc model whose step is the shared
Dubins model's exact arc over δT (:class:`~mpctrack.dynamics.models.DubinsAircraft`, CasADi
namespace), stage and terminal costs J_i^d from :mod:`mpctrack.costs.thesis` (through
:meth:`~mpctrack.planners.mpc.core.MPCProblem.stage_cost`, smooth hinges as in our NMPC),
the NFZ slots as nonlinear constraints d ≥ R + margin at the nodes, and the frozen
prediction and slots as time-varying parameters; solved by do-mpc's own IPOPT
transcription. Our NMPC (ipopt, one constraint point per interval) is built alongside
only to prepare each instance (slots, exact J_p); the plan flown is do-mpc's, rolled out
through the shared model and costed exactly, like every other solver's.

do-mpc's stage k costs x_k; ours costs X_{k+1} against target k, so target k − 1 is
given at stage k (k = 1 … N, terminal cost at N); the constant x_0 term does not change
the optimum. Depth weights other than 1 (α ≠ 1, eq. 5.12) are not posed.

``rockit`` (extra ``peers``, package ``rockit-meco``): the same OCP as a rockit ``Ocp`` of
N control intervals of δT, discrete-time (``set_next`` with the shared model's exact arc, CasADi
MX), multiple shooting, IPOPT (``expand``) through rockit's Opti transcription, called as
rockit's MPC idiom ``ocp.to_function``. Node k (k = 1 … N) costs the same
:meth:`~mpctrack.planners.mpc.core.MPCProblem.stage_cost` (eq. 5.7, 5.11, smooth hinges)
against target k − 1, a ``grid='control'`` parameter (node 0's term is a constant); the NFZ
slots d ≥ R + margin at X_1 … X_N; |U| ≤ φ_max and the bank-rate bound when one is set; the
slots and X_0 are parameters. It is thus our NMPC's NLP (ipopt, one constraint point per
interval), and starts where it does: cold from the held bank's flown path (or, with
``rockit[greedy_init=true]`` / ``[astar_init=b]``, the cheaper seed), warm from the shifted
plan. Its plan is rolled out and costed exactly like every other solver's. α ≠ 1 is
not posed.
"""

from __future__ import annotations

import importlib.util
import sys
import warnings
from typing import Any

import numpy as np

from mpctrack.problem.config import FormulationError

ARGS = "<command line>"


class DoMPCPeer:
    """do-mpc's MPC of the same OCP (see the module docstring); ``plan(obs)`` like ours."""

    def __init__(self, iset: Any, ctx: Any, over: dict[str, Any]) -> None:
        import casadi

        from mpctrack.dynamics.xp import CASADI
        from mpctrack.planners.mpc.nmpc import NMPC, NMPCOptions

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import do_mpc
        if iset.cost.alpha != 1.0:
            raise FormulationError(ARGS, "--planners", "do-mpc: only α = 1 is posed")
        opts = NMPCOptions(horizon=iset.horizon, step_s=iset.step_s, cost=iset.cost,
                           nfz_substeps=1, warm_start=False, greedy_init=False,
                           **{k: v for k, v in over.items() if k in ("tol", "max_iter")})
        self.ours = ours = NMPC(ctx, opts)
        N, Kn, Ko = ours.N, ours.Kn, ours.Ko
        model = do_mpc.model.Model("discrete")
        x, y = model.set_variable("_x", "x"), model.set_variable("_x", "y")
        psi, phi = model.set_variable("_x", "psi"), model.set_variable("_x", "phi")
        u = model.set_variable("_u", "bank")
        tgt = model.set_variable("_tvp", "tgt", (2, 1))
        nfz = model.set_variable("_tvp", "nfz", (3, max(Kn, 1)))
        occ = model.set_variable("_tvp", "occ", (2, max(Ko, 1)))
        nxt = ours.model.step(x, y, psi, phi, u, ours.dT, CASADI)
        for name, rhs in zip(("x", "y", "psi", "phi"), nxt, strict=True):
            model.set_rhs(name, rhs)
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = N
        mpc.settings.t_step = ours.dT
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                                    "ipopt.tol": opts.tol, "ipopt.max_iter": opts.max_iter}
        j = ours.stage_cost(x, y, psi, tgt[0], tgt[1], occ[:, :Ko])
        mpc.set_objective(lterm=j, mterm=j)
        mpc.set_rterm(bank=0.0)
        mpc.bounds["lower", "_u", "bank"] = -ours.ac.bank_max
        mpc.bounds["upper", "_u", "bank"] = ours.ac.bank_max
        for s in range(Kn):
            d = casadi.sqrt((x - nfz[0, s]) ** 2 + (y - nfz[1, s]) ** 2 + 1e-6)
            mpc.set_nl_cons(f"nfz{s}", nfz[2, s] + opts.nfz_margin - d, ub=0.0)
        self.template = mpc.get_tvp_template()
        self.step: Any = None
        mpc.set_tvp_fun(self._tvp)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mpc.setup()
        self.mpc = mpc
        self.warm = False  # compare's cold mode resets this through the snapshot
        self.stored = None

    @property
    def predictor(self) -> Any:
        return self.ours.predictor

    @predictor.setter
    def predictor(self, value: Any) -> None:
        self.ours.predictor = value

    def _tvp(self, t_now: float) -> Any:
        step = self.step
        if step is None:  # do-mpc's set-up probe
            return self.template
        for k in range(self.ours.N + 1):
            self.template["_tvp", k, "tgt"] = step.targets[max(k - 1, 0)]
            if self.ours.Kn:
                self.template["_tvp", k, "nfz"] = step.nfz
            if self.ours.Ko:
                self.template["_tvp", k, "occ"] = step.occ
        return self.template

    def plan(self, obs: Any, partners: Any = ()) -> Any:
        from mpctrack.planners.search import Plan

        ours = self.ours
        ours.stored = None
        self.step = step = ours.prepare(obs)
        state = step.state.copy()
        if self.stored is None:  # cold: do-mpc's guess from the state, holding the bank
            self.mpc.x0 = state
            self.mpc.u0 = np.array([state[3]])
            self.mpc.set_initial_guess()
        self.mpc.make_step(state)
        self.stored = True
        seq = np.array([float(self.mpc.opt_x_num["_u", k, 0]) for k in range(ours.N)])
        stats = self.mpc.solver_stats
        ok = bool(stats.get("success", False))
        _, xs = ours.rollout(state, seq)
        info = {"status": str(stats.get("return_status")), "iterations":
                int(stats.get("iter_count", -1)), "solver_failures": int(not ok),
                "fallbacks": 0}
        return Plan(float(seq[0]), ours.times, xs[1:, :2], ours.exact_cost(xs, step.stage), info)


ROCKIT_OPTIONS = ("tol", "max_iter", "greedy_init", "astar_init")  # rockit[key=value,…]


class RockitPeer:
    """rockit's OCP of the same problem (see the module docstring); ``plan(obs)`` like ours."""

    def __init__(self, iset: Any, ctx: Any, over: dict[str, Any]) -> None:
        import casadi

        from mpctrack.dynamics.xp import CASADI
        from mpctrack.planners.mpc.nmpc import NMPC, NMPCOptions

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import rockit
        if iset.cost.alpha != 1.0:
            raise FormulationError(ARGS, "--planners", "rockit: only α = 1 is posed")
        unknown = sorted(set(over) - set(ROCKIT_OPTIONS))
        if unknown:
            raise FormulationError(ARGS, "--planners", f"rockit: no option {unknown[0]!r} "
                                   f"(it takes {', '.join(ROCKIT_OPTIONS)})")
        # warm_start here only lets prepare() shift the stored plan (the solver is rockit's)
        kw = {"greedy_init": False, **over}
        opts = NMPCOptions(horizon=iset.horizon, step_s=iset.step_s, cost=iset.cost,
                           nfz_substeps=1, warm_start=True, compile=False, **kw)
        self.ours = ours = NMPC(ctx, opts)
        N, Kn, Ko = ours.N, ours.Kn, ours.Ko
        ocp = rockit.Ocp(T=N * ours.dT)
        x, u = ocp.state(4), ocp.control()
        x0, tgt = ocp.parameter(4), ocp.parameter(2, grid="control", include_last=True)
        nfz, occ = ocp.parameter(3, max(Kn, 1)), ocp.parameter(2, max(Ko, 1))
        nxt = ours.model.step(x[0], x[1], x[2], x[3], u, ours.dT, CASADI)
        ocp.set_next(x, casadi.vertcat(*nxt))
        # J_i^d of node k against target k − 1, k = 1 … N (node 0's term is a constant)
        ocp.add_objective(ocp.sum(ours.stage_cost(x[0], x[1], x[2], tgt[0], tgt[1],
                                                  occ[:, :Ko]), include_last=True))
        ocp.subject_to(ocp.at_t0(x) == x0)
        ocp.subject_to(-ours.ac.bank_max <= (u <= ours.ac.bank_max))
        if ours.rate is not None:
            ocp.subject_to(-ours.rate * ours.dT <= (u - x[3] <= ours.rate * ours.dT))
        for s in range(Kn):  # at X_1 … X_N, as ours (nfz_substeps = 1)
            d = casadi.sqrt((x[0] - nfz[0, s]) ** 2 + (x[1] - nfz[1, s]) ** 2 + 1e-6)
            ocp.subject_to(d - nfz[2, s] >= opts.nfz_margin, include_first=False)
        ocp.solver("ipopt", {"print_time": False, "expand": True, "ipopt": {
            "print_level": 0, "sb": "yes", "tol": opts.tol, "max_iter": opts.max_iter}})
        ocp.method(rockit.MultipleShooting(N=N))
        for par in (x0, tgt, nfz, occ):  # placeholders: the transcription asks for values
            ocp.set_value(par, np.zeros(par.shape if par is not tgt else (2, N + 1)))
        _, xs = ocp.sample(x, grid="control")
        _, us = ocp.sample(u, grid="control-")
        _, tgs = ocp.sample(tgt, grid="control")
        # (X_0, targets (2, N + 1), NFZ slots, occluder slots, guess X (4, N+1), U (1, N)) → U
        self.fun = ocp.to_function("rockit_peer", [x0, tgs, nfz, occ, xs, us], [us])
        self.shapes = (nfz.shape, occ.shape)
        self.stored = None  # the last plan (Stored): compare's warm mode shifts it

    @property
    def predictor(self) -> Any:
        return self.ours.predictor

    @predictor.setter
    def predictor(self, value: Any) -> None:
        self.ours.predictor = value

    def plan(self, obs: Any, partners: Any = ()) -> Any:
        from mpctrack.planners.mpc.core import Stored
        from mpctrack.planners.search import Plan

        ours = self.ours
        ours.stored = self.stored  # cold: None → the held bank; warm: the shifted plan
        step = ours.prepare(obs)
        state = step.state.copy()
        nfz = step.nfz if ours.Kn else np.zeros(self.shapes[0])
        occ = step.occ if ours.Ko else np.zeros(self.shapes[1])
        try:
            tg = np.vstack([step.targets[:1], step.targets]).T
            seq = np.asarray(self.fun(state, tg, nfz, occ, step.guess_x.T,
                                      step.guess_u[None]), float).ravel()
            stats = self.fun.stats()
        except Exception as err:  # noqa: BLE001 - a solver fault is a counted failure
            stats, seq = {"return_status": f"exception:{type(err).__name__}"}, step.guess_u
        ok = bool(stats.get("success", False)) and bool(np.all(np.isfinite(seq)))
        if not ok:  # the plan flown is then the initial guess (counted as a failure)
            seq = step.guess_u
        seq, xs = ours.rollout(state, seq)
        self.stored = Stored(obs.t, seq.copy()) if ok else None
        info = {"status": str(stats.get("return_status")), "iterations":
                int(stats.get("iter_count", -1)), "solver_failures": int(not ok),
                "fallbacks": 0}
        return Plan(float(seq[0]), ours.times, xs[1:, :2], ours.exact_cost(xs, step.stage), info)


MODULES = {"do-mpc": ("do_mpc", "do-mpc"), "rockit": ("rockit", "rockit-meco")}


def unavailable(name: str) -> str | None:
    """Why the peer ``name`` cannot run here (None: it can)."""
    if name == "acados":  # its own cache, not an import (mpctrack peers install acados)
        from mpctrack.experiments.acados_env import unavailable as acados_unavailable

        return acados_unavailable()
    if name not in MODULES:
        return f"{name} is not posed in this version (do-mpc, rockit and acados are)"
    module, package = MODULES[name]
    try:  # a fixed name, looked up without importing anything user-given
        found = sys.modules.get(module, True) is not None and \
            importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        return f"{package} is not installed (pip install 'mpctrack[peers]')"
    return None


def make_peer(name: str, iset: Any, ctx: Any, over: dict[str, Any]) -> Any:
    """The peer ``name`` posed on ``iset``; a one-line error where it is not available."""
    why = unavailable(name)
    if why:
        raise FormulationError(ARGS, "--planners", why)
    if name == "acados":
        from mpctrack.experiments.acados_peer import make_acados_peer

        return make_acados_peer(iset, ctx, over)
    return (DoMPCPeer if name == "do-mpc" else RockitPeer)(iset, ctx, over)


__all__ = ["DoMPCPeer", "RockitPeer", "make_peer", "unavailable"]
