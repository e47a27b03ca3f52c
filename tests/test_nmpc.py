"""NMPC (CasADi) and LTV-MPC (OSQP): feasibility, known answers, fallbacks, agreement.

The references are independent of the planners: the numpy model re-integrated step by
step, the world's exact NFZ clearance, the numpy cost module on the full scene, and the
geometry of a target far to one side.
"""

from __future__ import annotations

import dataclasses
import itertools
import textwrap

import casadi
import numpy as np
import pytest

from mpctrack import load_formulation, simulate
from mpctrack.costs.thesis import uav_stage_cost
from mpctrack.interfaces import Observation
from mpctrack.planners.mpc import codegen
from mpctrack.planners.mpc.core import assign_slots, shift_plan
from mpctrack.planners.mpc.ltv import LTVOptions
from mpctrack.planners.mpc.nmpc import NMPCOptions
from mpctrack.planners.search import bank_values
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim.loop import _streams, make_planners

COST = "cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }"


def _formulation(tmp_path, nfz=True, rate=None, occluders=True):
    """A small world: two NFZs and two domes near a target on a circle."""
    world = ""
    if nfz:
        world += textwrap.dedent("""
            [[world.nfz]]
            kind = "circle"
            center = [150.0, 0.0]
            radius = 50.0
            [[world.nfz]]
            kind = "circle"
            center = [-100.0, 200.0]
            radius = 40.0
            """)
    if occluders:
        world += textwrap.dedent("""
            [[world.occluders]]
            kind = "dome"
            center = [0.0, -120.0]
            radius = 15.0
            height = 15.0
            [[world.occluders]]
            kind = "dome"
            center = [80.0, 120.0]
            radius = 15.0
            height = 15.0
            """)
    rate_line = "" if rate is None else f"bank_rate_max_deg = {rate}"
    text = textwrap.dedent("""
        name = "nmpc-test"
        planner = "nmpc"
        [sim]
        dt = 0.2
        duration = 60.0
        decide_every = 5
        [world]
        bounds = [-1000.0, -1000.0, 1000.0, 1000.0]
        nfz_margin = 20.0
        """) + world + textwrap.dedent(f"""
        [[uav]]
        position = [-300.0, 0.0]
        speed = 15.0
        altitude = 60.0
        bank_max_deg = 35.0
        {rate_line}
        [uav.camera]
        kind = "disk"
        range = 200.0
        [target]
        behaviour = "circle"
        position = [0.0, -80.0]
        speed = 5.0
        [target.options]
        radius = 150.0
        [planners.nmpc]
        kind = "nmpc"
        horizon = 8
        step_s = 2.0
        compile = false
        {COST}
        [planners.ltv]
        kind = "ltv-mpc"
        horizon = 8
        step_s = 2.0
        compile = false
        {COST}
        """)
    path = tmp_path / "nmpc-test.toml"
    path.write_text(text)
    return load_formulation(path)


def _planner(form, variant="nmpc", **changes):
    spec = form.planners[variant]
    spec = PlannerSpec(spec.name, spec.kind, dataclasses.replace(spec.options, **changes))
    return make_planners(form, spec, _streams(0, 1))[0][0]


def _obs(state, target, t=0.0):
    return Observation(t, np.array([state], float), np.array([True]), True,
                       np.array(target, float), 0.0, 0.0, t)


# ------------------------------------------------------------------ pure helpers
def test_slot_assignment_is_stable_and_shift_holds_last():
    assert assign_slots([None, None, None], [7, 3]) == [7, 3, None]
    assert assign_slots([7, 3, None], [3, 9, 7]) == [7, 3, 9]  # kept where they were
    assert assign_slots([7, 3, 9], [9, 1]) == [1, None, 9]
    assert assign_slots([None], [4, 5]) == [4]
    u = np.array([1.0, 2.0, 3.0])
    assert np.array_equal(shift_plan(u, 0), u)
    assert np.array_equal(shift_plan(u, 2), [3.0, 3.0, 3.0])
    assert shift_plan(u, 3) is None


def test_slot_costs_equal_the_cost_module_on_the_full_scene(tmp_path):
    """Occluder slots (translated eq. 5.5) + baked J_o reproduce costs.uav_stage_cost."""
    form = _formulation(tmp_path)
    pl = _planner(form)
    x, y, psi, tx, ty = (casadi.SX.sym(n) for n in ("x", "y", "psi", "tx", "ty"))
    occ = casadi.DM(pl.scene.occ_centers.T)
    f = casadi.Function("j", [x, y, psi, tx, ty], [pl.stage_cost(x, y, psi, tx, ty, occ)])
    rng = np.random.default_rng(1)
    for _ in range(50):
        p = rng.uniform(-250, 250, 5)
        p[2] = rng.uniform(-np.pi, np.pi)
        ref = uav_stage_cost(*p, pl.scene, pl.cost_opt, pl.pan)
        assert float(f(*p)) == pytest.approx(float(ref), rel=1e-6, abs=1e-4)  # 1 µm nudge


# ----------------------------------------------------------------- feasibility
@pytest.mark.parametrize("solver", [dict(solver="ipopt"), dict(solver="fatrop"),
                                    dict(solver="sqpmethod", qpsol="hpipm")])
def test_solution_satisfies_dynamics_bounds_and_nfz(tmp_path, solver):
    """At the solution: the numpy model re-integrated, bounds, rate and NFZ, to 1e-6.

    The start flies straight through the NFZ (infeasible); sqpmethod with qrqp or osqp
    does not recover from it (see benchmarks/README.md), hence hpipm here.
    """
    form = _formulation(tmp_path, rate=15.0)
    cost = dataclasses.replace(form.planners["nmpc"].options.cost, w_o=0.0, r_min=0.0,
                               r_max=40.0)
    pl = _planner(form, greedy_init=False, cost=cost, **solver)
    ac = pl.ac
    # a target at the centre of the NFZ at (150, 0): only the constraint holds the UAV off
    p = pl.plan(_obs([-10.0, 0.0, 0.0, 0.0], [150.0, 0.0]))
    assert p.info["solver_failures"] == 0, p.info
    sub, u = pl.unpack(pl.last["w"])
    m, h = pl.m, pl.dT / pl.m
    for k in range(pl.N):  # each interval: the model's step over δT, then its sub-arcs
        node = np.array(ac.step(*sub[k * m], u[k], pl.dT))
        assert np.max(np.abs(node - sub[(k + 1) * m])) < 1e-6
        held = ac.applied_bank(sub[k * m, 3], u[k], pl.dT)
        for j in range(k * m, (k + 1) * m):
            nxt = np.array(ac.step(*sub[j, :3], held, held, h))
            assert np.max(np.abs(nxt - sub[j + 1])) < 1e-6
    assert np.all(np.abs(u) <= ac.bank_max + 1e-6)
    phi = sub[::m, 3][:-1]
    assert np.all(np.abs(u - phi) <= np.radians(15.0) * pl.dT + 1e-6)
    clearance = form.world.nfz_clearance(sub[1:, :2])
    assert np.all(clearance >= pl.opts.nfz_margin - 1e-6)
    assert np.min(clearance) < pl.opts.nfz_margin + 1e-3  # the constraint is active


# ----------------------------------------------------------------- known answer
SOLVERS = [dict(solver="ipopt"), dict(solver="sqpmethod", qpsol="qrqp"),
           dict(solver="sqpmethod", qpsol="osqp"), dict(solver="sqpmethod", qpsol="hpipm"),
           dict(solver="fatrop"), dict(solver="rti", qpsol="qrqp"),
           dict(solver="rti"), dict(solver="rti", qpsol="osqp")]
# RTI with hpipm: its QP stops unconverged here, a counted failure (tests/test_rti_step.py)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_every_solver_turns_towards_a_far_static_target(tmp_path, side):
    """No obstacles, target 600 m to one side: the first move turns towards it (φ > 0 turns
    right, so a target on the right, y < 0, asks for φ > 0); the converged NLP solvers
    agree on the command to 0.5° and on J_p to 1e-6 relative, LTV-MPC iterated to 1e-3;
    one RTI step from a cold start gets the sign."""
    form = _formulation(tmp_path, nfz=False, occluders=False)
    obs = _obs([0.0, 0.0, 0.0, 0.0], [0.0, side * 600.0])
    converged = []
    for opts in SOLVERS:
        p = _planner(form, greedy_init=False, **opts).plan(obs)
        assert p.info["solver_failures"] == 0, (opts, p.info)
        assert np.sign(p.bank) == -side, opts
        if opts["solver"] != "rti":
            converged.append((p.bank, p.info["cost"]))
    banks, costs = np.array(converged).T
    assert np.ptp(np.degrees(banks)) < 0.5
    assert np.ptp(costs) < 1e-6 * np.min(costs)
    p = _planner(form, "ltv", greedy_init=False, qp_iterations=30).plan(obs)
    assert np.sign(p.bank) == -side
    assert abs(np.degrees(p.bank - banks[0])) < 0.5
    assert p.info["cost"] == pytest.approx(costs[0], rel=1e-3)


# ------------------------------------------------------------------- failures
def test_forced_failure_falls_back_and_is_counted(tmp_path):
    """max_iter = 0: every solve fails; the greedy fallback flies; all counted."""
    form = _formulation(tmp_path)
    spec = form.planners["nmpc"]
    spec = PlannerSpec("nmpc", "nmpc", dataclasses.replace(spec.options, max_iter=0))
    res = simulate(form, spec, seed=0, duration=20.0)
    n = len(res.log.decision_t)
    assert res.metrics["solver_failures"] == n
    assert res.metrics["fallbacks"] == n
    assert res.metrics["nfz_incursions"] == 0
    spec = form.planners["ltv"]
    spec = PlannerSpec("ltv", "ltv-mpc", dataclasses.replace(spec.options, osqp_max_iter=1))
    res = simulate(form, spec, seed=0, duration=20.0)
    assert res.metrics["solver_failures"] == len(res.log.decision_t)
    assert res.metrics["fallbacks"] == res.metrics["solver_failures"]


def test_infeasible_start_flies_the_shifted_plan_then_greedy(tmp_path):
    """Hard NFZ constraints that no command can meet: the NLP fails, the shifted previous
    plan is flown; with no previous plan, greedy."""
    form = _formulation(tmp_path)
    pl = _planner(form)
    ok = pl.plan(_obs([-300.0, 0.0, 0.0, 0.0], [0.0, -80.0]))
    assert ok.info["solver_failures"] == 0
    # 1 m outside the 5 m margin band of the NFZ at (150, 0), flying straight at it
    trapped = _obs([150.0 - 50.0 - 6.0, 0.0, 0.0, 0.0], [300.0, 0.0], t=1.0)
    bad = pl.plan(trapped)
    assert bad.info["solver_failures"] == 1 and bad.info["fallbacks"] == 1
    assert bad.info["fallback"] == "shifted"
    fresh = _planner(form).plan(trapped)
    assert fresh.info["fallback"] == "greedy"
    assert np.isfinite(fresh.bank)


# -------------------------------------------------------------------- agreement
def test_ltv_and_nmpc_optimal_costs_agree(tmp_path):
    """Mildly nonlinear case (target ahead-right, an occluder, no NFZ in reach): LTV-MPC
    iterated to convergence reaches the NMPC optimum within 0.5 % of J_p, and a single
    LTV QP about the NMPC solution stays at it (within 0.1 %)."""
    form = _formulation(tmp_path)
    obs = _obs([-300.0, -50.0, 0.3, 0.0], [-100.0, -150.0])
    nmpc = _planner(form, greedy_init=False)
    nm = nmpc.plan(obs)
    lt = _planner(form, "ltv", greedy_init=False, qp_iterations=30).plan(obs)
    assert lt.info["cost"] == pytest.approx(nm.info["cost"], rel=5e-3)
    one = _planner(form, "ltv", greedy_init=False)
    one.plan(obs)  # store a plan, then replace it by the NMPC solution
    one.stored.u = nmpc.stored.u.copy()
    again = one.plan(obs)
    assert again.info["cost"] == pytest.approx(nm.info["cost"], rel=1e-3)


# -------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("variant,opts", [("nmpc", {}), ("nmpc", {"solver": "rti"}),
                                          ("ltv", {})])
def test_closed_loop_near_nfzs_never_enters(tmp_path, variant, opts):
    """The target circles 30 m from an NFZ; with the repulsive J_o switched off and a tight
    range band only the hard constraints (and, last, the guard) keep the UAV out."""
    form = _formulation(tmp_path)
    spec = form.planners[variant]
    cost = dataclasses.replace(spec.options.cost, w_o=0.0, r_max=60.0)
    spec = PlannerSpec(variant, spec.kind, dataclasses.replace(spec.options, cost=cost, **opts))
    res = simulate(form, spec, seed=0, duration=60.0)
    assert res.metrics["nfz_incursions"] == 0
    # hugged it: within the world's 20 m flag margin; RTI within 30 m (the target's own
    # distance): its QPs near the NFZ are infeasible and their answers fail the check
    # (measured with piqp, hpipm, qpOASES, proxqp: 24.2-26.5 m, 19 of 60 decisions
    # fallen back from; the 6.3 m that qrqp reached came from flying 21 answers outside
    # the bank bounds and 12 inside the NFZ margin, issue 23)
    hug = form.world.nfz_margin + (10.0 if opts.get("solver") == "rti" else 0.0)
    assert 0.0 < res.metrics["min_nfz_clearance_m"] < hug
    assert res.metrics["visibility_ratio"] > 0.5
    assert np.isfinite(res.log.decision_cost).all()


def test_options_validate():
    with pytest.raises(TypeError):
        NMPCOptions(solver="ipopt", bogus=1)  # type: ignore[call-arg]
    assert LTVOptions().qp_iterations == 1


def test_slack_makes_the_trapped_start_feasible_and_hpipm_refuses_it(tmp_path):
    """With the optional slack the NLP that was infeasible solves, and the exact penalty
    makes the slack the least violation the aircraft can achieve: a full-bank turn away,
    whose circle (radius ρ_min, centre beside the start) passes d_c − ρ_min from the NFZ
    centre (the nodes sample that circle, so the slack is at most this, and close)."""
    form = _formulation(tmp_path)
    x0 = 150.0 - 50.0 - 6.0
    trapped = _obs([x0, 0.0, 0.0, 0.0], [300.0, 0.0])
    pl = _planner(form, nfz_slack=1e4)
    p = pl.plan(trapped)
    assert p.info["solver_failures"] == 0, p.info
    rho = pl.ac.rho_min
    least = 50.0 + pl.opts.nfz_margin - (np.hypot(150.0 - x0, rho) - rho)
    assert 0.9 * least < p.info["slack_max_m"] <= least + 1e-3
    spec = form.planners["nmpc"]
    bad = PlannerSpec("x", "nmpc", dataclasses.replace(spec.options, solver="sqpmethod",
                                                       qpsol="hpipm", nfz_slack=1.0))
    with pytest.raises(Exception, match="nfz_slack"):
        make_planners(form, bad, _streams(0, 1))


def test_astar_seed_is_the_best_of_the_tree_by_enumeration(tmp_path):
    """``astar_init = b``: the initial guess is the cheapest of the held bank, the greedy
    path and the A* plan — the latter equal to enumerating all b^N bank sequences of the
    tree (an independent brute force on the exact J_p); the solver then starts there."""
    form = _formulation(tmp_path)
    b, n = 4, 4
    obs = _obs([-300.0, -50.0, 0.3, 0.0], [-100.0, -150.0])
    pl = _planner(form, horizon=n, astar_init=b)
    step = pl.prepare(obs)
    banks = bank_values(pl.ac.bank_max, b)
    costs = [pl.exact_cost(pl.rollout(step.state, np.array(seq))[1], step.stage)
             for seq in itertools.product(banks, repeat=n)]
    hold = pl.exact_cost(pl.rollout(step.state, np.full(n, step.state[3]))[1], step.stage)
    _, greedy = pl.greedy_guess(step.state, step.stage)
    guess = pl.exact_cost(step.guess_x, step.stage)
    assert guess == pytest.approx(min(min(costs), greedy, hold), rel=1e-9, abs=1e-12)
    assert min(costs) < min(greedy, hold) and step.init == "astar"  # the case tests the seed
    p = pl.plan(obs)
    assert p.info["solver_failures"] == 0 and p.info["init"] == step.init


# ------------------------------------------------------------------ compiled code
def test_compiled_plans_equal_interpreted_and_compile_once(tmp_path, monkeypatch, capsys):
    """compile = true: the C-generated NLP functions give the interpreted plan to 1e-8 along
    a closed loop (every decision re-planned by both from the same observation); a second
    planner of the same structure loads the cached library (no compiler run); with no C
    compiler, one warning line and the interpreted path."""
    if codegen.compiler() is None:
        pytest.skip("no C compiler on this machine")
    monkeypatch.setenv("MPCTRACK_CACHE", str(tmp_path / "cache"))
    form = _formulation(tmp_path)
    before = len(codegen.COMPILES)
    fast = _planner(form, horizon=4, solver="fatrop", compile=True)
    compiled = len(codegen.COMPILES)
    assert fast.compiled and compiled == before + 2  # the NLP, the rollouts
    again = _planner(form, horizon=4, solver="fatrop", compile=True)
    assert again.compiled and len(codegen.COMPILES) == compiled  # from the cache
    slow = _planner(form, horizon=4, solver="fatrop", compile=False)
    assert not slow.compiled
    state, target = np.array([-300.0, -50.0, 0.3, 0.0]), np.array([-100.0, -150.0])
    for i in range(6):
        obs = _obs(state, target, t=2.0 * i)
        a, b = fast.plan(obs), slow.plan(obs)
        assert a.info["solver_failures"] == b.info["solver_failures"] == 0
        assert np.max(np.abs(fast.stored.u - slow.stored.u)) < 1e-8
        assert abs(a.info["cost"] - b.info["cost"]) <= 1e-8 * (1 + abs(b.info["cost"]))
        state = np.array(fast.ac.step(*state, a.bank, 2.0))
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(codegen, "_WARNED", [])
    capsys.readouterr()
    plain = _planner(form, horizon=5, solver="fatrop", compile=True)
    plain2 = _planner(form, horizon=5, solver="ipopt", compile=True)
    assert not plain.compiled and not plain2.compiled
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no C compiler" in err[0]


def test_rollout_functions_equal_the_numpy_model_step_by_step(tmp_path):
    """The SX rollout (bounds, rate limit, exact arcs) and sub-node states equal the numpy
    model stepped one command at a time (the aircraft's own step, rate-limited)."""
    form = _formulation(tmp_path, rate=15.0)
    pl = _planner(form)
    rng = np.random.default_rng(3)
    for _ in range(20):
        state = np.array([*rng.uniform(-300, 300, 2), rng.uniform(-np.pi, np.pi),
                          rng.uniform(-0.5, 0.5)])
        u = rng.uniform(-1.2, 1.2, pl.N)  # beyond the bank limit too
        banks, xs = pl.rollout(state, u)
        ref = [state]
        for k in range(pl.N):
            ref.append(np.array(pl.ac.step(*ref[-1], u[k], pl.dT)))
        ref = np.array(ref)
        ref[:, 2] = np.unwrap(ref[:, 2])
        assert np.max(np.abs(xs - ref)) < 1e-9
        assert np.allclose(banks, ref[1:, 3], atol=1e-12)
        sub = pl.sub_states(state, banks)
        assert np.max(np.abs(sub[::pl.m] - xs)) < 1e-9
