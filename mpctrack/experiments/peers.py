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

``rockit`` is not posed yet: asking for it is one line saying so.
"""

from __future__ import annotations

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


def unavailable(name: str) -> str | None:
    """Why the peer ``name`` cannot run here (None: it can)."""
    if name == "do-mpc":
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                import do_mpc  # noqa: F401
        except ImportError:
            return "do-mpc is not installed (pip install 'mpctrack[peers]')"
        return None
    return f"{name} is not posed in this version (do-mpc is)"


def make_peer(name: str, iset: Any, ctx: Any, over: dict[str, Any]) -> Any:
    """The peer ``name`` posed on ``iset``; a one-line error where it is not available."""
    if name == "do-mpc":
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                import do_mpc  # noqa: F401
        except ImportError:
            raise FormulationError(ARGS, "--planners", "do-mpc is not installed (pip install "
                                   "'mpctrack[peers]')") from None
        return DoMPCPeer(iset, ctx, over)
    raise FormulationError(ARGS, "--planners", f"peer {name!r} is not posed in this version "
                           "(do-mpc is)")


__all__ = ["DoMPCPeer", "make_peer", "unavailable"]
