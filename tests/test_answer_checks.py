"""Issue 23 item 1: every MPC solver answer is checked (mpctrack.planners.mpc.checks).

Faults injected into the solver's answer while its status says success — banks out of
bounds, states off the dynamics, a plan into a no-fly zone — are caught on every path
(ipopt, sqpmethod, fatrop, RTI multiple shooting and condensed, LTV-MPC with OSQP):
the decision is a counted failure with status ``violated:<check>`` that falls back and
flies a bank within bounds; the honest decisions around it pass.

And a regression test on a QP recorded from our own closed loop (tests/data/
qrqp_rti_flight_w3.npz: the RTI QP of decision 278 of ch4-flight-test-w3's nmpc-wind, qrqp,
CasADi 3.8.2, dumped with the conic's ``dump_in``/``dump_out``): qrqp, warm-started as
sqpmethod starts it, reports success on an answer 0.61 rad outside its bank bounds whose
objective is 244 below the true minimum (Clarabel through cvxpy, independent of CasADi;
piqp agrees with it); the planner's check flags that answer and passes piqp's.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi
import cvxpy as cp
import numpy as np
import osqp
import pytest
from test_nmpc import _formulation, _obs, _planner

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.planners.mpc.buffered import Buffered
from mpctrack.planners.mpc.checks import Answer, check_answer
from mpctrack.planners.mpc.horizon import Step
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim import loop
from mpctrack.sim.loop import _streams, make_planners

DATA = Path(__file__).parent / "data" / "qrqp_rti_flight_w3.npz"
SAFE = [-300.0, 0.0, 0.0, 0.0]  # far from both NFZs: every path solves it
INTO_NFZ = [40.0, 0.0, 0.0, 0.0]  # heading at the NFZ (150, 0), R 50: straight enters it
# RTI's one QP step is infeasible at INTO_NFZ with hard NFZ constraints (a counted failure of
# its own, tests/test_rti_step.py); 40 m further back it is feasible and straight still enters
INTO_NFZ_RTI = [0.0, 0.0, 0.0, 0.0]
TARGET = [0.0, -80.0]

PATHS = {
    "ipopt": ("nmpc", dict(solver="ipopt")),
    "sqpmethod": ("nmpc", dict(solver="sqpmethod", qpsol="qpoases")),
    "fatrop": ("nmpc", dict(solver="fatrop")),
    "rti": ("nmpc", dict(solver="rti")),
    "rti-condensed": ("nmpc", dict(solver="rti", transcription="single-shooting",
                                   qpsol="daqp")),
    "ltv-osqp": ("ltv", dict(line_search=False)),
}


@pytest.fixture(scope="module")
def form(tmp_path_factory):
    return _formulation(tmp_path_factory.mktemp("checks"))


class NLPFault:
    """The planner's NLP solver, its answer edited by ``edit(pl, x)`` while ``on``."""

    def __init__(self, pl, edit) -> None:
        self.pl, self.inner, self.edit, self.on = pl, pl.solver, edit, False

    def __call__(self, **args):
        out = self.inner(**args)
        if self.on:
            out = dict(out, x=self.edit(self.pl, np.array(out["x"], float).ravel()))
        return out

    def stats(self):
        return self.inner.stats()


def _nlp_banks_out(pl, x):
    x[pl.lay.bank] = pl.ac.bank_max + 0.3
    return x


def _nlp_states_off(pl, x):
    x[np.stack(pl.lay.x[1:])[:, 0]] += 3.0  # every node but X_0 three metres east
    return x


def _nlp_straight(pl, x):
    x[pl.lay.bank] = 0.0  # straight on, into the NFZ (condensed: no states to contradict)
    return x


def _install(pl, kind, edit, monkeypatch):
    """A fault switch for the planner's solver: NLP answers edited, or OSQP's δφ."""
    if kind == "nmpc":
        fault = NLPFault(pl, edit)
        pl.solver = fault
        return fault
    fault = NLPFault.__new__(NLPFault)
    fault.on = False
    solve, qp = osqp.OSQP.solve, pl.qp
    ubar_of = pl._qp

    def traced(state, ubar, *a, **k):  # the linearisation plan of the QP being solved
        fault.ubar = ubar
        return ubar_of(state, ubar, *a, **k)

    def faulty(self, *a, **k):
        res = solve(self, *a, **k)
        if fault.on and self is qp:
            x = np.array(res.x, float)
            x[:pl.N] = edit(pl, fault.ubar)
            res.x = x
        return res

    monkeypatch.setattr(pl, "_qp", traced)
    monkeypatch.setattr(osqp.OSQP, "solve", faulty)
    return fault


def _ltv_banks_out(pl, ubar):
    return pl.ac.bank_max + 0.3 - ubar  # δφ taking every bank out of bounds


def _ltv_straight(pl, ubar):
    return -ubar  # δφ flying straight on


FAULTS = [  # (path, check, NLP edit, OSQP edit, faulted state)
    *[(p, "bounds", _nlp_banks_out, _ltv_banks_out, SAFE) for p in PATHS],
    *[(p, "dynamics", _nlp_states_off, None, SAFE)
      for p in ("ipopt", "sqpmethod", "fatrop", "rti")],
    ("rti-condensed", "nfz", _nlp_straight, None, INTO_NFZ_RTI),
    ("ltv-osqp", "nfz", None, _ltv_straight, INTO_NFZ),
]


@pytest.mark.parametrize("path, check, nlp_edit, qp_edit, state", FAULTS,
                         ids=[f"{f[0]}-{f[1]}" for f in FAULTS])
def test_a_violated_success_is_caught_counted_and_fallen_back_from(
        form, monkeypatch, path, check, nlp_edit, qp_edit, state):
    variant, opts = PATHS[path]
    pl = _planner(form, variant, greedy_init=False, **opts)
    fault = _install(pl, "nmpc" if variant == "nmpc" else "ltv",
                     nlp_edit if variant == "nmpc" else qp_edit, monkeypatch)
    honest = pl.plan(_obs(SAFE, TARGET, 0.0))
    assert honest.info["solver_failures"] == 0, honest.info
    assert honest.info["answer_violations"] == 0
    fault.on = True
    bad = pl.plan(_obs(state, TARGET, 2.0))
    fault.on = False
    info = bad.info
    assert info["status"] == f"violated:{check}", info
    assert info["answer_violations"] == 1 and info["solver_failures"] == 1
    assert info["fallbacks"] == 1 and info["fallback"] == "shifted"
    assert info["violation"] > {"bounds": pl.opts.check_bound_tol,
                                "dynamics": pl.opts.check_defect_tol,
                                "nfz": pl.opts.check_nfz_tol}[check]
    assert info["solver_status"] != info["status"]  # the solver's own word is kept
    assert abs(bad.bank) <= pl.ac.bank_max and np.isfinite(bad.cost)
    after = pl.plan(_obs(SAFE, TARGET, 4.0))
    assert after.info["solver_failures"] == 0 and after.info["answer_violations"] == 0


# ------------------------------------------------------- the recorded qrqp QP
def _recorded() -> tuple[dict, dict]:
    """The QP data and its H, A as CasADi sparse matrices (the recorded sparsity)."""
    d = dict(np.load(DATA))
    mats = {n: casadi.DM.triplet(d[n + "_row"].tolist(), d[n + "_col"].tolist(),
                                 casadi.DM(d[n + "_val"]), *(int(s) for s in d[n + "_shape"]))
            for n in ("h", "a")}
    return d, mats


def _conic(plugin: str, d: dict, mats: dict) -> tuple[bool, np.ndarray, float]:
    """One solve of the recorded QP, warm-started as sqpmethod started it."""
    opts: dict = {"error_on_fail": False}
    if plugin == "qrqp":
        opts.update(print_iter=False, print_header=False, print_info=False)
    h, a = mats["h"], mats["a"]
    solver = casadi.conic("recorded", plugin, {"h": h.sparsity(), "a": a.sparsity()}, opts)
    res = solver(h=h, g=d["g"], a=a, lba=d["lba"], uba=d["uba"], lbx=d["lbx"], ubx=d["ubx"],
                 x0=d["x0"], lam_x0=d["lam_x0"], lam_a0=d["lam_a0"])
    return bool(solver.stats()["success"]), np.array(res["x"]).ravel(), float(res["cost"])


def _clarabel(d: dict, mats: dict) -> tuple[np.ndarray, float]:
    """The same QP by Clarabel through cvxpy (no CasADi code), tight tolerances."""
    h = np.array(casadi.densify(mats["h"]))
    a = np.array(casadi.densify(mats["a"]))
    h = 0.5 * (h + h.T)
    x = cp.Variable(len(d["g"]))
    fin_l, fin_u = np.isfinite(d["lbx"]), np.isfinite(d["ubx"])
    cons = [a @ x >= d["lba"], a @ x <= d["uba"], x[fin_l] >= d["lbx"][fin_l],
            x[fin_u] <= d["ubx"][fin_u]]
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(h)) + d["g"] @ x), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert prob.status == cp.OPTIMAL
    return np.asarray(x.value).ravel(), float(prob.value)


def _bound_excess(d: dict, x: np.ndarray) -> float:
    return float(max(np.max(d["lbx"] - x), np.max(x - d["ubx"])))


def test_recorded_qrqp_qp_reports_success_outside_its_bounds():
    d, mats = _recorded()
    ok, x, cost = _conic("qrqp", d, mats)
    assert np.array_equal(x, d["qrqp_x"])  # the answer qrqp gave inside the closed loop
    ref_x, ref = _clarabel(d, mats)
    assert _bound_excess(d, ref_x) < 1e-7
    assert ok  # qrqp says success ...
    assert _bound_excess(d, x) > 0.5  # ... 0.61 rad outside the bank bounds
    assert cost < ref - 100.0  # and "below" the true minimum (−871.4 against −627.5)
    ok_p, x_p, cost_p = _conic("piqp", d, mats)
    assert ok_p and _bound_excess(d, x_p) < 1e-6
    assert cost_p == pytest.approx(ref, rel=1e-6, abs=1e-6)


@pytest.fixture(scope="module")
def flight_planner():
    form = load_formulation(find_formulation("ch4-flight-test-w3"))
    spec = form.planners["nmpc-wind"]
    o = dataclasses.replace(spec.options, qpsol="qrqp", compile=False)
    return form, make_planners(form, PlannerSpec("nmpc-wind", "nmpc", o), _streams(0, 1))[0][0]


def test_the_planner_flags_qrqps_recorded_answer_and_passes_the_true_one(flight_planner):
    """The recorded step added to the recorded linearisation point, as the planner's RTI
    would return it: qrqp's fails the bounds check; piqp's passes every check."""
    _, pl = flight_planner
    d, mats = _recorded()
    assert pl.Kn == 0 and len(d["nlp_x0"]) == pl.lay.nw
    state = d["state"]
    step = Step(float(d["t"]), state, np.zeros((pl.N, 2)), None, np.zeros(0),
                np.zeros((3, 0)), np.zeros(0, bool), np.zeros((2, 0)), [], {})
    lin = pl.unpack(d["nlp_x0"])
    verdicts = {}
    for name, dx in (("qrqp", d["qrqp_x"]), ("piqp", _conic("piqp", d, mats)[1])):
        states, u = pl.unpack(d["nlp_x0"] + dx)
        verdicts[name] = check_answer(pl, step, Answer(u, states, None, lin=lin))
    assert verdicts["qrqp"][0] == "violated:bounds" and verdicts["qrqp"][1]["bounds"] > 0.3
    assert verdicts["piqp"][0] is None, verdicts["piqp"]
    assert verdicts["piqp"][1]["dynamics"] < 1e-6  # the QP's own linearised dynamics


def test_qrqp_closed_loop_violations_are_counted(flight_planner, monkeypatch):
    """The closed loop the QP was recorded from (30 s of it): qrqp's lies are caught as
    they happen, every one a success by the solver's own status."""
    form, _ = flight_planner
    infos: list[dict] = []
    call = Buffered.__call__

    spec = form.planners["nmpc-wind"]
    o = dataclasses.replace(spec.options, qpsol="qrqp", compile=False)
    decide = loop.make_planners

    def spy(*a, **k):
        out = decide(*a, **k)
        for pl, _ in out:
            inner = pl.decide

            def recorded(obs, inner=inner):
                dec = inner(obs)
                infos.append(dec.info)
                return dec
            pl.decide = recorded
        return out

    monkeypatch.setattr(loop, "make_planners", spy)
    res = simulate(form, PlannerSpec("nmpc-wind", "nmpc", o), seed=0, duration=30.0)
    bad = [i for i in infos if i["status"].startswith("violated")]
    assert len(bad) >= 5, len(bad)  # 7 with RTI's full step (more than 10 with the old line search)
    assert {i["status"] for i in bad} == {"violated:bounds"}
    assert {i["solver_status"] for i in bad} <= {"Solve_Succeeded", "Maximum_Iterations_Exceeded"}
    assert res.metrics["solver_failures"] == sum(i["solver_failures"] for i in infos)
    assert call is Buffered.__call__
    if "answer_violations" in loop.COUNTERS:  # the simulator sums it (sim/loop.py)
        assert res.metrics["answer_violations"] == len(bad)
