"""Issue 15 item 3: the condensed (single-shooting) transcription and the dense QP solvers
DAQP and qpOASES for RTI, against independent references: the multiple-shooting NLP at the
same banks, and ipopt on the QP of the RTI step built here from the NLP's own derivatives.

The QP of a cold RTI step (zero multipliers) is min ½ dᵀH̃d + ∇fᵀd subject to the
linearised constraints and bounds, H̃ = V|Λ|Vᵀ the eigen-reflected Hessian of the cost
(CasADi's default ``convexify_strategy``, margin 1e-7). It is convex, so ipopt solves it to
1e-12; a QP solver through sqpmethod must return the same step. The states are a UAV flying
at an NFZ, beside it, far away, near it heading off, and in a hard turn towards it
(where qrqp leaves the bank bounds: shown, not refused — it is selectable, no longer the
default, and the planner's answer check catches it: tests/test_answer_checks.py).
"""

from __future__ import annotations

import dataclasses

import casadi
import numpy as np
import pytest
from test_nmpc import _formulation, _obs, _planner

from mpctrack.planners.mpc.nmpc import NMPC, NMPCOptions
from mpctrack.problem import registry
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim.loop import _streams, make_planners

STATES = ([-10.0, 0.0, 0.0, 0.0], [95.0, 0.0, 0.0, 0.0], [-200.0, 0.0, 0.0, 0.0],
          [40.0, 60.0, -0.5, 0.0], [0.0, -200.0, 1.0, 0.3])
TARGET = [150.0, 0.0]
SLACK = 100.0
TOL = 1e-6  # rad / m: the QP steps agree to this (ipopt on the QP: tol 1e-12)


@pytest.fixture(scope="module")
def form(tmp_path_factory):
    return _formulation(tmp_path_factory.mktemp("qp"), rate=15.0)


def _rti(form, **o):
    """An RTI planner whose solver calls are recorded (the arguments of the last one)."""
    pl = _planner(form, greedy_init=False, compile=False, solver="rti", nfz_slack=SLACK, **o)
    calls: dict = {}
    inner = pl.solver

    class Spy:
        def __call__(self, **args):
            calls.update(args)
            return inner(**args)

        def stats(self):
            return inner.stats()

    pl.solver = Spy()
    return pl, calls


def _cold_step(pl, calls, state):
    pl.stored = None  # every decision cold: zero multipliers, the held bank
    pl.plan(_obs(state, TARGET))
    return pl.last["w"] - calls["x0"], dict(calls)


def _qp_reference(pl, args) -> np.ndarray:
    """ipopt on the cold RTI step's QP, built from the NLP's own Hessian and Jacobian."""
    nlp, _ = pl._build_nlp()
    x, p = nlp["x"], nlp["p"]
    hess, _ = casadi.hessian(nlp["f"], x)
    fn = casadi.Function("qp_data", [x, p], [hess, casadi.gradient(nlp["f"], x), nlp["g"],
                                             casadi.jacobian(nlp["g"], x)])
    h, grad, g, a = (np.array(v, float) for v in fn(args["x0"], args["p"]))
    lam, vec = np.linalg.eigh(0.5 * (h + h.T))
    h = (vec * np.maximum(np.abs(lam), 1e-7)) @ vec.T
    d = casadi.SX.sym("d", len(grad))
    qp = {"x": d, "f": 0.5 * casadi.bilin(casadi.DM(h), d, d) + casadi.dot(casadi.DM(grad), d),
          "g": casadi.mtimes(casadi.DM(a), d)}
    sol = casadi.nlpsol("ref", "ipopt", qp, {"print_time": False, "ipopt": {
        "print_level": 0, "sb": "yes", "tol": 1e-12}})
    g = g.ravel()
    r = sol(x0=0, lbx=args["lbx"] - args["x0"], ubx=args["ubx"] - args["x0"],
            lbg=args["lbg"] - g, ubg=args["ubg"] - g)
    assert sol.stats()["success"]
    return np.array(r["x"]).ravel()


def test_condensed_nlp_is_the_multiple_shooting_nlp(form):
    """At the same banks (states from the shared model's rollout) the condensed NLP's cost
    and NFZ/rate constraints equal the multiple-shooting NLP's, and its gaps are zero."""
    ms = _planner(form, compile=False, transcription="multiple-shooting", nfz_slack=SLACK)
    ss = _planner(form, compile=False, transcription="single-shooting", nfz_slack=SLACK)
    assert ss.lay.nw == ss.N + ss.N * ss.m * ss.Kn and not ss.lay.x
    nlp_ms, nlp_ss = ms._build_nlp()[0], ss._build_nlp()[0]
    f_ms = casadi.Function("f", [nlp_ms["x"], nlp_ms["p"]], [nlp_ms["f"], nlp_ms["g"]])
    f_ss = casadi.Function("f", [nlp_ss["x"], nlp_ss["p"]], [nlp_ss["f"], nlp_ss["g"]])
    rng = np.random.default_rng(1)
    for state in STATES:
        step = ms.prepare(_obs(state, TARGET))
        u = rng.uniform(-0.3, 0.3, ms.N)
        u, _ = ms.rollout(step.state, u)
        sub = ms.sub_states(step.state, u)
        w_ms = ms.pack(sub, u, step.nfz)
        w_ss = ss.pack(sub, u, step.nfz)
        c_ms, g_ms = (np.array(v).ravel() for v in f_ms(w_ms, step.p))
        c_ss, g_ss = (np.array(v).ravel() for v in f_ss(w_ss, np.r_[step.p, step.state]))
        assert c_ss == pytest.approx(c_ms, rel=1e-9)
        gaps = np.concatenate(ms.lay.g_gap)
        assert np.max(np.abs(g_ms[gaps])) < 1e-9
        assert len(g_ss) == len(g_ms) - len(gaps)
        for group in ("g_rate", "g_nfz"):  # the same rows, in each layout's own places
            i_ms = np.hstack(getattr(ms.lay, group)).astype(int)
            i_ss = np.hstack(getattr(ss.lay, group)).astype(int)
            assert len(i_ms) == len(i_ss) > 0
            assert np.max(np.abs(g_ss[i_ss] - g_ms[i_ms])) < 1e-9


@pytest.mark.parametrize("qpsol, states", [("daqp", STATES), ("qpoases", STATES),
                                           ("qrqp", STATES[:4])])
def test_condensed_rti_step_solves_its_qp(form, qpsol, states):
    """With NFZ slacks, the condensed RTI step of each dense solver is ipopt's solution of
    the same QP to 1e-6 (qrqp too, except in the hard turn: see the module docstring)."""
    pl, calls = _rti(form, qpsol=qpsol, transcription="single-shooting")
    for state in states:
        d, args = _cold_step(pl, calls, state)
        ref = _qp_reference(pl, args)
        assert np.max(np.abs(d - ref)) < TOL, (state, np.max(np.abs(d - ref)))


def test_qrqp_leaves_the_bounds_in_the_hard_turn(form):
    """Why qrqp is not the reference above: on the hard-turn QP its step leaves the bank
    bounds while qpOASES's is ipopt's (qrqp stays selectable; the answer check flags it)."""
    pl, calls = _rti(form, qpsol="qrqp", transcription="single-shooting")
    d, args = _cold_step(pl, calls, STATES[4])
    w = args["x0"] + d
    assert np.max(w - args["ubx"]) > 0.1 or np.max(args["lbx"] - w) > 0.1


def test_multiple_shooting_rti_steps_agree(form):
    """With NFZ slacks in multiple shooting, qpOASES's RTI step is qrqp's where qrqp keeps
    its bounds (the first four states) to 2e-5 m/rad (the bank and φ directions of this QP
    have curvature 1e-7, the convexification margin: looser than the condensed QP), and
    within its bounds everywhere."""
    qpo, c_qpo = _rti(form, qpsol="qpoases", transcription="multiple-shooting")
    qr, c_qr = _rti(form, qpsol="qrqp", transcription="multiple-shooting")
    for i, state in enumerate(STATES):
        d, args = _cold_step(qpo, c_qpo, state)
        w = args["x0"] + d
        assert np.all(w >= args["lbx"] - TOL) and np.all(w <= args["ubx"] + TOL)
        if i < 4:
            d_qr, _ = _cold_step(qr, c_qr, state)
            assert np.max(np.abs(d - d_qr)) < 2e-5, (state, np.max(np.abs(d - d_qr)))


registry.register_planner("test-nmpc-unchecked", NMPCOptions, internal=True)(NMPC)  # unrefused


def _violation(pl, args, d) -> float:
    """How far the step ``d`` leaves the bounds and linearised constraints of its QP."""
    nlp, _ = pl._build_nlp()
    fn = casadi.Function("lin", [nlp["x"], nlp["p"]],
                         [nlp["g"], casadi.jacobian(nlp["g"], nlp["x"])])
    g, a = (np.array(v, float) for v in fn(args["x0"], args["p"]))
    lin, w = g.ravel() + a @ d, args["x0"] + d
    return float(max(np.max(args["lbg"] - lin), np.max(lin - args["ubg"]),
                     np.max(args["lbx"] - w), np.max(w - args["ubx"]), 0.0))


def test_daqp_mis_solves_the_multiple_shooting_qp_with_slacks(form):
    """Why DAQP with NFZ slacks in multiple shooting is refused: near the NFZ heading off,
    its step leaves the QP's own constraints by metres while qpOASES's keeps them."""
    viol = {}
    for qpsol in ("daqp", "qpoases"):
        spec = form.planners["nmpc"]
        o = dataclasses.replace(spec.options, compile=False, solver="rti", qpsol=qpsol,
                                nfz_slack=SLACK, greedy_init=False)
        pl = make_planners(form, PlannerSpec("raw", "test-nmpc-unchecked", o), _streams(0, 1))
        pl = pl[0][0]
        calls: dict = {}
        inner = pl.solver

        def spy(inner=inner, calls=calls, **args):
            calls.update(args)
            return inner(**args)

        pl.solver = spy
        pl.solver.stats = inner.stats
        d, args = _cold_step(pl, calls, STATES[3])
        viol[qpsol] = _violation(pl, args, d)
    assert viol["qpoases"] < 1e-6 < 1.0 < viol["daqp"], viol


@pytest.mark.parametrize("o, field", [
    (dict(solver="rti", qpsol="hpipm", transcription="single-shooting"), "transcription"),
    (dict(solver="fatrop", transcription="single-shooting"), "transcription"),
    (dict(solver="rti", qpsol="daqp", nfz_slack=1.0), "nfz_slack"),
    (dict(solver="rti", qpsol="hpipm", nfz_slack=1.0, transcription="single-shooting"),
     "nfz_slack")])
def test_refused_combinations_name_their_field(form, o, field):
    spec = form.planners["nmpc"]
    bad = PlannerSpec("x", "nmpc", dataclasses.replace(spec.options, compile=False, **o))
    with pytest.raises(Exception, match=field) as err:
        make_planners(form, bad, _streams(0, 1))
    assert "\n" not in str(err.value)


def test_condensed_rti_flies_like_multiple_shooting(form):
    """The default (multiple shooting) is unchanged; the condensed transcription flies a
    closed loop with no failure and no incursion, with daqp and qpoases alike."""
    assert NMPCOptions().transcription == "multiple-shooting"
    from mpctrack import simulate

    for qpsol in ("daqp", "qpoases"):
        o = dataclasses.replace(form.planners["nmpc"].options, solver="rti", qpsol=qpsol,
                                transcription="single-shooting", compile=False)
        res = simulate(form, PlannerSpec("ss", "nmpc", o), seed=0, duration=20.0)
        m = res.metrics
        assert m["solver_failures"] == 0 and m["nfz_incursions"] == 0, m


def test_eigen_iterations_default_only_changes_the_condensed_solver(form):
    """Multiple shooting keeps CasADi's own eigen-decomposition limit (the shipped default,
    unchanged); condensed raises it (the dense Hessian: benchmarks/README.md), and
    ``eig_iter`` overrides both."""
    ms = _planner(form, compile=False, solver="rti")
    ss = _planner(form, compile=False, solver="rti", transcription="single-shooting")
    assert "max_iter_eig" not in ms._solver_opts(ms.opts)
    assert ss._solver_opts(ss.opts)["max_iter_eig"] == 20000
    o = dataclasses.replace(ms.opts, eig_iter=7)
    assert ms._solver_opts(o)["max_iter_eig"] == 7
