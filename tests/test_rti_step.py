"""Issue 23: the real-time iteration is one full SQP step (mpctrack.planners.mpc.rti), checked
against an independent reference — CasADi's own ``sqpmethod`` stopped after one iteration
with no line search (``max_iter = 1``, ``max_iter_ls = 0``), on the same compiled NLP — and
a QP that fails is a counted failure, never an RTI "success".

Before, ``solver = "rti"`` was sqpmethod with ``max_iter = 1``: its default merit line
search shortened the step (not the real-time iteration of Diehl et al. 2005, nor acados'
SQP_RTI), and it accepted "Maximum_Iterations_Exceeded" after one iteration even when the
QP inside had not converged (hpipm below) or was infeasible.
"""

from __future__ import annotations

import casadi
import numpy as np
import pytest
from test_nmpc import _formulation, _obs, _planner

from mpctrack.planners.mpc.buffered import Buffered
from mpctrack.planners.mpc.rti import RealTimeIteration

INTO_NFZ = [40.0, 0.0, 0.0, 0.0]  # heading at the NFZ (150, 0), R 50, 60 m from its edge
TARGET = [0.0, -80.0]


@pytest.fixture(scope="module")
def form(tmp_path_factory):
    return _formulation(tmp_path_factory.mktemp("rti"), rate=15.0)


class _OneSQPStep:
    """sqpmethod, one iteration, full step: the reference. Its status after the one
    iteration it is allowed is "Maximum_Iterations_Exceeded"; reported here as the
    success of that one step when its QP succeeded (the RTI's own definition)."""

    def __init__(self, pl) -> None:
        opts = {**pl._solver_opts(pl.opts), "max_iter": 1, "max_iter_ls": 0}
        self.f = Buffered(casadi.nlpsol("ref", "sqpmethod", pl._nlp, opts))

    def __call__(self, **args):
        return self.f(**args)

    def stats(self):
        st = self.f.stats()
        one = st["iter_count"] == 1 and st["return_status"] == "Maximum_Iterations_Exceeded"
        return {**st, "return_status": "Solve_Succeeded" if one else st["return_status"],
                "success": one}


class _AllRows:
    """The RTI step with every constraint row in its QP (the planner leaves a parked NFZ
    slot's rows out: ``keep_g``)."""

    def __init__(self, rti: RealTimeIteration) -> None:
        self.rti, self.dropped = rti, 0

    def __call__(self, **args):
        self.dropped += args.pop("keep_g", None) is not None
        return self.rti(**args)

    def stats(self):
        return self.rti.stats()


@pytest.mark.parametrize("o", [dict(nfz_slack=50.0), dict(),
                               dict(qpsol="qpoases", transcription="single-shooting"),
                               dict(step_s=1.0), dict(hessian="gauss-newton", nfz_slack=50.0)],
                         ids=["slack", "hard", "condensed", "shifted-duals", "gauss-newton"])
def test_rti_step_is_sqpmethods_one_full_step(form, o):
    """Along a closed loop (warm starts, multipliers shifted at 1 s decisions, greedy seeds
    winning or not) the RTI planner flies what the one-full-step sqpmethod planner flies:
    banks, costs, paths, stored plans and multipliers equal to 1e-12."""
    fast, ref = (_planner(form, horizon=6, solver="rti", **o) for _ in range(2))
    assert isinstance(fast.solver, RealTimeIteration)  # both interpreted (the suite's setting)
    fast.solver = _AllRows(fast.solver)  # the same QP as sqpmethod's (parked rows: below)
    ref.solver = _OneSQPStep(ref)
    state, target = np.array([-250.0, -40.0, 0.2, 0.0]), np.array([-60.0, -120.0])
    inits = set()
    for i in range(8):
        obs = _obs(state, target, t=1.0 * i)
        a, b = fast.plan(obs), ref.plan(obs)
        assert a.info["status"] == b.info["status"] == "Solve_Succeeded", (a.info, b.info)
        assert a.bank == pytest.approx(b.bank, abs=1e-12)
        assert a.cost == pytest.approx(b.cost, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(a.path, b.path, rtol=0, atol=1e-9)
        for k in ("u", "lam_x", "lam_g"):
            np.testing.assert_allclose(getattr(fast.stored, k), getattr(ref.stored, k),
                                       rtol=1e-10, atol=1e-10, err_msg=k)
        assert a.info["nlp_cost"] == pytest.approx(b.info["nlp_cost"], rel=1e-10, abs=1e-10)
        inits.add(a.info["init"])
        state = np.array(fast.ac.step(*state, a.bank, 1.0))
    assert "shift" in inits


def test_a_qp_stopped_unconverged_is_a_counted_failure(tmp_path):
    """piqp held to 2 iterations stops unconverged on this QP (no obstacles, target 600 m to
    the right): the RTI decision is a counted failure with the QP's status and flies the
    fallback; one sqpmethod iteration over the same QP solver returned that unconverged
    step ("Maximum_Iterations_Exceeded", which RTI used to accept), an answer outside the
    bank bounds. (hpipm stops unconverged here too, but crashed a test worker once.)"""
    form = _formulation(tmp_path, nfz=False, occluders=False)
    obs = _obs([0.0, 0.0, 0.0, 0.0], [0.0, -600.0])
    short = {"error_on_fail": False, "piqp": {"max_iter": 2}}
    pl = _planner(form, greedy_init=False, solver="rti")
    sopts = pl._solver_opts(pl.opts)
    pl.solver = RealTimeIteration(pl._nlp, "piqp", short, hess=sopts.get("hess_lag"),
                                  compile=False)
    p = pl.plan(obs)
    assert p.info["status"].startswith("QP_") and p.info["solver_failures"] == 1, p.info
    assert p.info["fallback"] == "greedy" and abs(p.bank) <= pl.ac.bank_max
    assert pl.solver.stats()["success"] is False
    good = _planner(form, greedy_init=False, solver="rti").plan(obs)
    assert good.info["status"] == "Solve_Succeeded" and good.info["solver_failures"] == 0
    old = casadi.nlpsol("old", "sqpmethod", pl._nlp, {**sopts, "max_iter": 1,
                                                       "qpsol_options": short})
    ref = _planner(form, greedy_init=False, solver="rti")
    ref.solver = _OneSQPStep.__new__(_OneSQPStep)
    ref.solver.f = Buffered(old)
    q = ref.plan(obs)
    assert ref.solver.f.stats()["return_status"] == "Maximum_Iterations_Exceeded"
    # the old RTI took that step as its answer; it leaves the bank bounds (the check says so)
    assert q.info["solver_status"] == "Solve_Succeeded", q.info
    assert q.info["status"] == "violated:bounds" and q.info["solver_failures"] == 1


@pytest.mark.parametrize("transcription", ["multiple-shooting", "single-shooting"])
def test_an_infeasible_rti_qp_is_a_counted_failure(tmp_path, transcription):
    """Hard NFZ constraints, flying at the NFZ: the linearised constraints of the one RTI
    step cannot all hold (piqp: primal infeasible). A counted failure that flies the
    shifted plan (the decision before, far from it, succeeded)."""
    form = _formulation(tmp_path)
    pl = _planner(form, greedy_init=False, solver="rti", transcription=transcription)
    assert pl.plan(_obs([-300.0, 0.0, 0.0, 0.0], TARGET, 0.0)).info["solver_failures"] == 0
    p = pl.plan(_obs(INTO_NFZ, TARGET, 2.0))
    assert p.info["status"] == "QP_primal infeasible", p.info
    assert p.info["solver_failures"] == 1 and p.info["fallback"] == "shifted"


def test_parked_slots_rows_leave_the_qp_and_change_nothing(tmp_path):
    """Four NFZ slots for two NFZs: the RTI's QP leaves the two parked slots' rows out;
    along a closed loop its plans equal those of the QP with every row to 1e-4 rad and their
    J_p to 1e-6 (an interior-point solver's answer moves within its tolerance when inactive
    rows go), and the rows left out carry multiplier 0."""
    form = _formulation(tmp_path)
    fast, full = (_planner(form, horizon=6, solver="rti", nfz_slots=4) for _ in range(2))
    full.solver = _AllRows(full.solver)
    kept: list[np.ndarray] = []
    inner = fast.solver

    def spy(**args):
        kept.append(args.get("keep_g"))
        return inner(**args)

    fast.solver, spy.stats = spy, inner.stats
    state, target = np.array([-250.0, -40.0, 0.2, 0.0]), np.array([-60.0, -120.0])
    for i in range(6):
        obs = _obs(state, target, t=1.0 * i)
        a, b = fast.plan(obs), full.plan(obs)
        assert a.info["status"] == b.info["status"] == "Solve_Succeeded"
        np.testing.assert_allclose(fast.stored.u, full.stored.u, rtol=0, atol=1e-4)
        assert a.cost == pytest.approx(b.cost, rel=1e-6, abs=1e-9)
        keep = kept[-1]
        assert keep is not None and 0 < (~keep).sum() < len(keep)
        assert np.all(fast.stored.lam_g[~keep] == 0.0)
        state = np.array(fast.ac.step(*state, a.bank, 1.0))
    assert full.solver.dropped == 6  # the reference was asked to drop them too, and did not
