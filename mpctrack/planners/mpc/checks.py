"""Every solver answer checked before it is used (docs/architecture.md, DESIGN "Answers are
checked"): written once here, called once by :meth:`MPCProblem.plan
<mpctrack.planners.mpc.core.MPCProblem.plan>` after the subclass's ``solve()`` returns, on
every path — RTI, sqpmethod, ipopt, fatrop (:mod:`~mpctrack.planners.mpc.nmpc`) and OSQP
(:mod:`~mpctrack.planners.mpc.ltv`). A solver's own "success" is not evidence.

An :class:`Answer` is what the solver returned, before anything clips it: the bank commands
φ_cmd,0 … φ_cmd,N−1, the shooting-node states when the solver has them as variables
(NMPC multiple shooting), the NFZ slacks when it has them, and any other bank sequences it
returned along the way (LTV-MPC: the full step of every QP). :func:`check_answer` measures,
each against its own tolerance option of :class:`~mpctrack.planners.mpc.core.MPCOptions`:

* ``finite`` — every returned number is finite;
* ``bounds`` — |φ_cmd,k| ≤ φmax and, with a bank-rate limit φ̇max (the aircraft's or the
  planner's), |φ_cmd,k − φ_k| ≤ φ̇max·δT with φ_0 the measured bank and φ_k = φ_cmd,k−1
  (the bank the model holds, eq. 2.3 with the rate limit of :class:`DubinsAircraft`);
  X_0 equal to the measured state; slacks ≥ 0 (``check_bound_tol``, rad or m);
* ``dynamics`` — the returned shooting-node states against the commands re-rolled with the
  shared model's exact sub-arcs (:meth:`MPCProblem.sub_states`): the largest |defect| of
  x, y (m), ψ, φ (rad) (``check_defect_tol``). RTI stops after one SQP step, whose states
  satisfy only the dynamics linearised at the shifted guess (its nonlinear defects are the
  step's second-order term, 180 m on ch5-road-simple's 2 s steps): there the defects are
  those of the linearised dynamics, A_j, B_j the Jacobians of the same sub-arc;
* ``nfz`` — at every constraint point of the re-rolled plan (the states that will be
  flown), d_i + s ≥ R_i + ``nfz_margin`` for every NFZ slot in use, s the returned slack
  (0 with hard constraints; with soft constraints and no returned slack the check is
  skipped), the excess over ``check_nfz_tol`` m.

The first violated check names the failure status (``violated:finite``, ``violated:bounds``,
``violated:dynamics``, ``violated:nfz``): the core counts it as a solver failure and as an
``answer_violations``, and falls back from it like from any failure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi
import numpy as np

from mpctrack.dynamics.xp import CASADI
from mpctrack.planners.mpc.buffered import Buffered
from mpctrack.planners.mpc.codegen import compiled_functions
from mpctrack.planners.mpc.horizon import Step

CHECKS = ("finite", "bounds", "dynamics", "nfz")


class MPCProblem(Protocol):
    """What the checks read of :class:`mpctrack.planners.mpc.core.MPCProblem` (which
    imports this module: a protocol instead of an import cycle)."""

    ac: Any
    model: Any
    opts: Any
    N: int
    m: int
    Kn: int
    dT: float
    rate: float | None
    _linstep: Any

    def rollout(self, state: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def sub_states(self, state: np.ndarray, u: np.ndarray) -> np.ndarray: ...


@dataclass
class Answer:
    """A solver's answer as returned (nothing clipped): see the module docstring."""

    u: np.ndarray  # (N,) bank commands
    states: np.ndarray | None = None  # (N·m+1, 4) shooting-node states (x, y, ψ, φ)
    slack: np.ndarray | None = None  # (N·m, Kn) NFZ slacks of nodes 1 … N·m
    other_u: list[np.ndarray] = field(default_factory=list)  # (N,) each, bounds only
    # RTI: the linearisation point (states (N·m+1, 4), banks (N,)) whose linearised
    # dynamics the one SQP step satisfies: the defects are measured against those
    lin: tuple[np.ndarray, np.ndarray] | None = None


def linear_step_function(pb: MPCProblem) -> casadi.Function:
    """``(X (4, n), b (1, n)) → (F, ∂F/∂X (4, 4n), ∂F/∂b (4, n))`` of one sub-arc δT/m of
    the shared model (``xp=CASADI``), mapped over n = N·m nodes; compiled with
    ``compile`` (:mod:`.codegen`)."""
    X, b = casadi.SX.sym("X", 4), casadi.SX.sym("b")
    F = casadi.vertcat(*pb.model.step(X[0], X[1], X[2], X[3], b, pb.dT / pb.m, CASADI))
    dense = [casadi.densify(J) for J in (casadi.jacobian(F, X), casadi.jacobian(F, b))]
    f = casadi.Function("mpc_linstep", [X, b], [F, *dense]).map(pb.N * pb.m)
    if pb.opts.compile:
        lib = compiled_functions("mpc_linstep", [f])
        if lib is not None:
            return lib[0]
    return f


def _linear_defect(pb: MPCProblem, ans: Answer) -> float:
    """Largest |X_{j+1} − F̄_j − A_j δX_j − B_j δb_j| of the returned states about the
    linearisation point (δb_j = δφ_cmd,k at j = k·m, else δφ_j: the bank held)."""
    xbar, ubar = ans.lin
    assert ans.states is not None
    n, m = pb.N * pb.m, pb.m
    bbar = xbar[:-1, 3].copy()
    bbar[::m] = ubar
    if pb._linstep is None:
        pb._linstep = Buffered(linear_step_function(pb))
    F, A, B = pb._linstep(xbar[:-1].T, bbar[None])
    A = A.reshape(4, n, 4).transpose(1, 0, 2)  # (n, 4, 4)
    dx = ans.states - xbar
    db = dx[:-1, 3].copy()
    db[::m] = np.asarray(ans.u, float) - ubar
    pred = F.T + np.einsum("nij,nj->ni", A, dx[:-1]) + B.T * db[:, None]
    return float(np.max(np.abs(ans.states[1:] - pred)))


def _bank_excess(pb: MPCProblem, state: np.ndarray, u: np.ndarray) -> float:
    """How far ``u`` leaves |φ| ≤ φmax and the bank-rate bound, rad (0 inside)."""
    ex = float(np.max(np.abs(u) - pb.ac.bank_max, initial=0.0))
    if pb.rate is not None:
        prev = np.concatenate([[state[3]], u[:-1]])
        ex = max(ex, float(np.max(np.abs(u - prev) - pb.rate * pb.dT, initial=0.0)))
    return max(ex, 0.0)


def answer_excess(pb: MPCProblem, step: Step, ans: Answer) -> dict[str, float]:
    """The measures of :func:`check_answer`: ``finite`` (count of non-finite numbers),
    ``bounds`` (rad / m), ``dynamics`` (m / rad) and ``nfz`` (m), each ≥ 0 (0: satisfied).
    Only the finite count is measured when some number is not finite."""
    state = step.state
    arrays = [ans.u, *ans.other_u] + [a for a in (ans.states, ans.slack) if a is not None]
    bad = sum(int(np.size(a) - np.count_nonzero(np.isfinite(a))) for a in arrays)
    out = {"finite": float(bad), "bounds": 0.0, "dynamics": 0.0, "nfz": 0.0}
    if bad:
        return out
    u = np.asarray(ans.u, float)
    bounds = max([_bank_excess(pb, state, v) for v in (u, *ans.other_u)])
    if ans.slack is not None and ans.slack.size:
        bounds = max(bounds, float(-np.min(ans.slack)))
    if ans.states is not None:
        x0 = np.abs(ans.states[0] - state)
        bounds = max(bounds, float(np.max(x0)))
    out["bounds"] = max(bounds, 0.0)
    feasible, _ = pb.rollout(state, u)  # clipped to the bounds and rate, as flown
    sub = pb.sub_states(state, feasible)
    if ans.states is not None:
        out["dynamics"] = (_linear_defect(pb, ans) if ans.lin is not None else
                           float(np.max(np.abs(ans.states - sub))))
    soft = pb.opts.nfz_slack > 0
    if pb.Kn and step.active.any() and (not soft or ans.slack is not None):
        act = step.active
        d = np.hypot(sub[1:, None, 0] - step.nfz[0, act], sub[1:, None, 1] - step.nfz[1, act])
        s = ans.slack[:, act] if soft else 0.0
        need = step.nfz[2, act] + pb.opts.nfz_margin - d - s
        out["nfz"] = max(float(np.max(need)), 0.0)
    return out


def check_answer(pb: MPCProblem, step: Step, ans: Answer) -> tuple[str | None, dict[str, float]]:
    """``(None, measures)`` for an answer within every tolerance, else ``("violated:<check>",
    measures)`` naming the first violated check of :data:`CHECKS`."""
    o = pb.opts
    ex = answer_excess(pb, step, ans)
    tol = {"finite": 0.0, "bounds": o.check_bound_tol, "dynamics": o.check_defect_tol,
           "nfz": o.check_nfz_tol}
    for name in CHECKS:
        if ex[name] > tol[name]:
            return f"violated:{name}", ex
    return None, ex


__all__ = ["CHECKS", "Answer", "answer_excess", "check_answer"]
