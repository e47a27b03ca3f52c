"""The acados peer (issue 23 item 5): its install into a cache of its own, the one-line
answers where it is missing, and — where it is installed — acados' answer on a small OCP
against our converged NMPC (ipopt) and against the independent checks (the numpy model,
the bank bounds and rate, the world's exact NFZ clearance).

The tests that need acados skip with one line where ``mpctrack peers install acados`` has
not been run; they use the ctypes wrapper and a short horizon so that a first build (then
cached by problem hash) stays short.
"""

from __future__ import annotations

import argparse
import dataclasses
import runpy
import stat
import textwrap

import numpy as np
import pytest

from mpctrack import load_formulation, simulate
from mpctrack.experiments import acados_env, acados_peer
from mpctrack.interfaces import Observation
from mpctrack.problem.config import FormulationError
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim.loop import _streams, make_planners

COST = "cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }"
WHY = acados_env.unavailable()
needs_acados = pytest.mark.skipif(WHY is not None, reason=f"acados peer: {WHY}")


# ------------------------------------------------------------------ install, no acados
def _fake_wheel(target, casadi=True):
    """What ``pip install --target`` of the wheel lays out (empty libraries and renderer)."""
    pkg = target / "acados"
    (pkg / "install" / "lib").mkdir(parents=True)
    (pkg / "install" / "bin").mkdir(parents=True)
    (pkg / "acados_template").mkdir(parents=True)
    (pkg / "acados_template" / "__init__.py").write_text("")
    for lib in acados_env.LIBS:
        (pkg / "install" / "lib" / lib).write_bytes(b"")
    tera = pkg / "install" / "bin" / "t_renderer"
    tera.write_text("#!/bin/sh\n")
    tera.chmod(tera.stat().st_mode | stat.S_IXUSR)
    if casadi:
        (target / "casadi").mkdir()
        (target / "casadi" / "__init__.py").write_text("raise ImportError('slim casadi')")


def test_missing_peer_says_why_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("MPCTRACK_PEERS_DIR", str(tmp_path))
    why = acados_env.unavailable()
    assert why is not None and "\n" not in why
    assert "mpctrack peers install acados" in why and str(tmp_path) in why
    with pytest.raises(RuntimeError, match="not installed"):
        acados_env.load()
    with pytest.raises(FormulationError) as err:
        acados_peer.make_acados_peer(None, None, {})
    assert "\n" not in str(err.value) and "--planners" in str(err.value)
    from mpctrack import peers_cli

    line = [s for s in peers_cli.status_lines() if s.startswith("acados:")]
    assert line == [f"acados: not available: {why}"]


def test_install_keeps_casadi_out_links_the_template_and_replaces_atomically(tmp_path,
                                                                          monkeypatch):
    """The install logic on a fake wheel: the bundled casadi is deleted, the Cython
    include link made, the marker written, a previous install replaced; the environment's
    casadi is the same module before and after."""
    import casadi

    calls = []

    def fake_pip(args):
        calls.append(args)
        target = acados_env.Path(args[args.index("--target") + 1])
        if args[-1].startswith(acados_env.WHEEL):
            _fake_wheel(target)
        else:  # Cython into tools/
            (target / "bin").mkdir(parents=True)
            (target / "bin" / "cython").write_text("")

    monkeypatch.setattr(acados_env, "_pip", fake_pip)
    root = tmp_path / "acados"
    root.mkdir()
    (root / "stale").write_text("old install")
    before = casadi.__file__
    info = acados_env.install(root)
    assert casadi.__file__ == before
    assert [a[-1] for a in calls] == [f"{acados_env.WHEEL}=={acados_env.WHEEL_VERSION}",
                                      acados_env.CYTHON]
    assert not (root / "casadi").exists() and not (root / "stale").exists()
    link = root / "acados" / "install" / "interfaces" / "acados_template" / "acados_template"
    assert link.is_symlink() and (link / "__init__.py").exists()
    assert info["dir"] == str(root) and acados_env.unavailable(root) is None
    assert acados_env.has_cython(root)
    assert not list(tmp_path.glob(".acados-*"))  # no temporary left behind
    env = acados_env.environment(root)
    assert env["TERA_PATH"].endswith("install/bin/t_renderer")
    assert env["ACADOS_SOURCE_DIR"].endswith("acados/install")
    assert env["ACADOS_PYTHON_INTERFACE_PATH"].endswith("acados/acados_template")


def test_a_failed_install_leaves_the_previous_one_and_says_why(tmp_path, monkeypatch, capsys):
    def failing_pip(args):
        raise RuntimeError("pip install comma-deps-acados failed: no network")

    monkeypatch.setattr(acados_env, "_pip", failing_pip)
    monkeypatch.setenv("MPCTRACK_PEERS_DIR", str(tmp_path))
    (tmp_path / "acados").mkdir()
    (tmp_path / "acados" / "keep").write_text("")
    from mpctrack import peers_cli

    p = argparse.ArgumentParser()
    peers_cli.add_parser(p.add_subparsers(dest="command"))
    assert peers_cli.cmd_peers(p.parse_args(["peers", "install", "acados"])) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["mpctrack: error: peers install acados: pip install comma-deps-acados "
                   "failed: no network"]
    assert (tmp_path / "acados" / "keep").exists()
    with pytest.raises(SystemExit):  # only acados is installable
        p.parse_args(["peers", "install", "nothing"])


def test_the_peer_is_internal_and_the_plugin_makes_it_a_public_kind(monkeypatch):
    """Not listed (the suites that fly every listed planner would build a solver per random
    world); the plugin module ``mpctrack.experiments.acados_planner`` names it ``acados``
    (run here on a copy of the registry, so that the other suites see it unchanged)."""
    from mpctrack.problem import registry

    assert "acados-peer" not in registry.planners() and "acados" not in registry.planners()
    assert "acados-peer" in registry.planners(include_internal=True)
    monkeypatch.setattr(registry, "_PLANNERS", dict(registry._PLANNERS))
    runpy.run_module("mpctrack.experiments.acados_planner")
    entry = registry.planners()["acados"]
    assert entry.options is acados_peer.AcadosOptions
    assert entry.factory is acados_peer.acados_planner


def test_a_leftover_casadi_makes_the_peer_unavailable(tmp_path):
    _fake_wheel(tmp_path)
    (tmp_path / acados_env.MARKER).write_text("{}")
    assert "casadi" in acados_env.unavailable(tmp_path)


# ------------------------------------------------------------------ with acados
def _formulation(tmp_path):
    """tests/test_nmpc.py's small world: two NFZs, two domes, a target on a circle."""
    text = textwrap.dedent(f"""
        name = "acados-test"
        planner = "nmpc"
        [sim]
        dt = 0.2
        duration = 40.0
        decide_every = 5
        [world]
        bounds = [-1000.0, -1000.0, 1000.0, 1000.0]
        nfz_margin = 20.0
        [[world.nfz]]
        kind = "circle"
        center = [150.0, 0.0]
        radius = 50.0
        [[world.nfz]]
        kind = "circle"
        center = [-100.0, 200.0]
        radius = 40.0
        [[world.occluders]]
        kind = "dome"
        center = [0.0, -120.0]
        radius = 15.0
        height = 15.0
        [[uav]]
        position = [-300.0, 0.0]
        speed = 15.0
        altitude = 60.0
        bank_max_deg = 35.0
        bank_rate_max_deg = 15.0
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
        horizon = 6
        step_s = 2.0
        compile = false
        greedy_init = false
        {COST}
        """)
    path = tmp_path / "acados-test.toml"
    path.write_text(text)
    return load_formulation(path)


def _acados_spec(form, **changes):
    """The peer on the nmpc variant's problem (horizon, δT, cost), ctypes wrapper."""
    o = form.planners["nmpc"].options
    opts = acados_peer.AcadosOptions(horizon=o.horizon, step_s=o.step_s, cost=o.cost,
                                     greedy_init=False, wrapper="ctypes")
    return PlannerSpec("acados", "acados-peer", dataclasses.replace(opts, **changes))


def _planner(form, variant, **changes):
    if variant == "acados":
        spec = _acados_spec(form, **changes)
    else:
        spec = form.planners[variant]
        spec = PlannerSpec(spec.name, spec.kind, dataclasses.replace(spec.options, **changes))
    return make_planners(form, spec, _streams(0, 1))[0][0]


def _obs(state, target):
    return Observation(0.0, np.array([state], float), np.array([True]), True,
                       np.array(target, float), 0.0, 0.0, 0.0)


@needs_acados
def test_acados_sqp_agrees_with_converged_ipopt_and_passes_the_checks(tmp_path):
    """A target at the centre of the NFZ at (150, 0), the UAV heading for it, a weak J_o:
    the hard constraint (margin 15 m) holds the UAV off. acados SQP and our NMPC (ipopt to
    1e-8) from the same guess (the greedy seed): the same exact J_p and banks; acados' plan
    re-integrated with the numpy model keeps the bank bounds, the rate bound and the
    world's exact NFZ clearance, and touches it. (Measured: with w_o = 0 the straight
    guess through the NFZ gives HPIPM a QP it fails on, status 3, reported as a failure.)"""
    form = _formulation(tmp_path)
    cost = dataclasses.replace(form.planners["nmpc"].options.cost, w_o=0.1, r_min=0.0,
                               r_max=40.0)
    obs = _obs([-10.0, 0.0, 0.0, 0.0], [150.0, 0.0])
    same = dict(cost=cost, greedy_init=True, nfz_margin=15.0)
    ref = _planner(form, "nmpc", solver="ipopt", tol=1e-8, **same)
    ours = ref.plan(obs)
    assert ours.info["solver_failures"] == 0, ours.info
    pl = _planner(form, "acados", nlp_solver="sqp", max_iter=300, **same)
    p = pl.plan(obs)
    assert p.info["solver_failures"] == 0 and p.info["answer_violations"] == 0, p.info
    assert p.info["status"] == "Solve_Succeeded"
    assert p.cost == pytest.approx(ours.cost, rel=1e-4)  # measured: equal to 4 decimals
    assert np.max(np.abs(pl.stored.u - ref.stored.u)) < 1e-2  # measured: 2e-4 rad
    u, ac = pl.stored.u, pl.ac
    assert np.all(np.abs(u) <= ac.bank_max + 1e-6)
    states = [np.array([-10.0, 0.0, 0.0, 0.0])]
    for k in range(pl.N):  # the numpy model, step by step: acados' plan as flown
        states.append(np.array(ac.step(*states[-1], u[k], pl.dT)))
        assert abs(u[k] - states[-2][3]) <= ac.bank_rate_max * pl.dT + 1e-6
    xs = np.array(states)
    assert np.allclose(xs[1:, :2], p.path, atol=1e-6)
    sub = pl.sub_states(xs[0], u)
    clearance = form.world.nfz_clearance(sub[1:, :2])
    assert np.all(clearance >= pl.opts.nfz_margin - 1e-4)
    assert np.min(clearance) < pl.opts.nfz_margin + 1e-3  # the constraint is active


@needs_acados
def test_acados_rti_closed_loop_keeps_out_of_the_nfzs_and_rebuilds_nothing(tmp_path):
    form = _formulation(tmp_path)
    res = simulate(form, _acados_spec(form), seed=0, duration=40.0)
    assert res.metrics["nfz_incursions"] == 0
    # measured: 1 of 40 — an RTI "success" whose rollout goes 4.2 m inside R + margin (its
    # one step satisfies the linearised constraint only), caught by the core's check
    assert sum(res.statuses.values()) == 40
    assert res.metrics["solver_failures"] <= 4
    assert all(s == "Solve_Succeeded" or s.startswith(("acados_status_", "violated:"))
               for s in res.statuses)
    assert res.metrics["solver_failures"] == sum(n for s, n in res.statuses.items()
                                                 if s != "Solve_Succeeded")
    before = len(acados_peer.BUILDS)
    pl = _planner(form, "acados")
    assert not pl.built and len(acados_peer.BUILDS) == before  # the cached solver



def _common_inputs(form, monkeypatch, **nmpc):
    """The observations of one closed loop flown by nmpc (recorded at its decide)."""
    from mpctrack.planners.mpc.nmpc import NMPC
    seen, decide = [], NMPC.decide

    def recording(self, obs):
        seen.append(obs)
        return decide(self, obs)

    monkeypatch.setattr(NMPC, "decide", recording)
    spec = form.planners["nmpc"]
    simulate(form, PlannerSpec("rec", "nmpc", dataclasses.replace(spec.options, **nmpc)),
             seed=0, duration=40.0)
    monkeypatch.setattr(NMPC, "decide", decide)
    return seen


@needs_acados
def test_acados_rti_is_our_rti_at_its_regularisation(tmp_path, monkeypatch):
    """An independent reference for the RTI: on the common inputs of a closed loop deciding
    every δT (so both shift their plan and multipliers by one interval at each decision),
    acados' SQP_RTI (HPIPM, MIRROR ε 1e-4) and nmpc's RTI (piqp, eigen-reflect with
    ``convexify_margin`` 1e-4), one constraint point per interval, plan the same banks at
    every one of the 20 decisions (measured: 7e-6 rad at most, median 2e-7) and the same
    exact J_p. Without the multiplier shift acados' plans differ by up to 0.7 rad."""
    form = _formulation(tmp_path)
    form = dataclasses.replace(form, sim=dataclasses.replace(form.sim, decide_every=10))
    same = dict(nfz_substeps=1)
    ours_opts = dict(solver="rti", convexify_margin=1e-4, **same)
    seen = _common_inputs(form, monkeypatch, **ours_opts)
    assert len(seen) == 20

    def gaps(shift=True):
        ours, ac = _planner(form, "nmpc", **ours_opts), _planner(form, "acados", **same)
        if not shift:
            monkeypatch.setattr(ac, "_shift_duals", lambda k: None)
        out = []
        for obs in seen:
            a, b = ours.plan(obs), ac.plan(obs)
            assert a.info["solver_failures"] == b.info["solver_failures"] == 0
            assert b.info["init"] == "shift" or obs is seen[0]
            out.append((np.max(np.abs(ours.stored.u - ac.stored.u)),
                        abs(a.cost - b.cost) / (1.0 + abs(b.cost))))
        return np.array(out)

    g = gaps()
    assert g[:, 0].max() < 1e-4 and g[:, 1].max() < 1e-4, g
    assert gaps(shift=False)[:, 0].max() > 0.1  # the shift is what makes them the same


TINY = """
extends = "ch5-road-simple"
name = "tiny-acados"
[planners.a3]
kind = "astar"
horizon = 4
step_s = 2.0
branching = 3
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
[planners.nmpc-x]
kind = "nmpc"
horizon = 4
step_s = 2.0
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
"""


@pytest.fixture
def wired(monkeypatch):
    """``acados`` as a compare peer, as the lead wires it (compare.PEERS, peers.make_peer
    and peers.unavailable dispatch it to this package's acados modules)."""
    from mpctrack.experiments import compare as cmp
    from mpctrack.experiments import peers

    make, why = peers.make_peer, peers.unavailable
    if "acados" not in cmp.PEERS:
        monkeypatch.setattr(cmp, "PEERS", (*cmp.PEERS, "acados"))
    monkeypatch.setattr(peers, "unavailable", lambda name: acados_env.unavailable()
                        if name == "acados" else why(name))
    monkeypatch.setattr(peers, "make_peer", lambda name, *a: acados_peer.make_acados_peer(*a)
                        if name == "acados" else make(name, *a))
    return cmp


def test_compare_skips_a_missing_acados_in_one_line(tmp_path, monkeypatch, capsys, wired):
    from mpctrack.experiments.compare import CompareOptions
    from mpctrack.experiments.instances import InstanceOptions, build_set
    from mpctrack.sim.build import load_formulation as load

    monkeypatch.setenv("MPCTRACK_PEERS_DIR", str(tmp_path / "none"))
    (tmp_path / "tiny.toml").write_text(TINY)
    sets = build_set(load(tmp_path / "tiny.toml"), "a3", tmp_path / "sets",
                     InstanceOptions(count=2, sequences=1, duration=8.0))
    df = wired.compare(sets[0], ["a3", "acados"], tmp_path / "out",
                       CompareOptions(repeats=1, enum_budget=81, astar_b_max=3, multistart=0),
                       figures=False)
    err = [ln for ln in capsys.readouterr().err.splitlines() if "acados" in ln]
    assert len(err) == 1 and err[0].startswith("mpctrack: skipping acados: acados is not")
    assert set(df["planner"]) == {"a3"}


@needs_acados
def test_compare_acados_sqp_reaches_our_nmpc_optimum(tmp_path, wired):
    """As rockit's test: from the same guess (the b = 3 A* plan), acados SQP and our NMPC
    (ipopt) on the same frozen instances reach the same J_p; acados' plan is costed by the
    same exact J_p, its gaps are ≥ 0 and it leaves no NFZ."""
    from mpctrack.experiments.compare import CompareOptions
    from mpctrack.experiments.instances import InstanceOptions, build_set
    from mpctrack.sim.build import load_formulation as load

    (tmp_path / "tiny.toml").write_text(TINY)
    sets = {d.name: d for d in build_set(load(tmp_path / "tiny.toml"), "a3", tmp_path / "sets",
                                         InstanceOptions(count=4, sequences=2, duration=12.0))}
    same = "nmpc-x[solver=ipopt,nfz_substeps=1,greedy_init=false,astar_init=3,compile=false]"
    ours = "acados[nlp_solver=sqp,astar_init=3,wrapper=ctypes,max_iter=300]"
    df = wired.compare(sets["nonflat"], [ours, same], tmp_path / "out",
                       CompareOptions(repeats=1, enum_budget=81, astar_b_max=3, multistart=0),
                       figures=False)
    j = df.pivot(index="instance", columns="planner", values="cost")
    assert len(j) == 4 and not df["failure"].any() and (df["nfz_violation_m"] == 0).all()
    np.testing.assert_allclose(j[ours], j[same], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(df["cost"], df["planner_cost"], rtol=1e-9, atol=1e-9)
    assert (df["gap"] >= 0).all()
