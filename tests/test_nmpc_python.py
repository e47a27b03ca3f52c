"""Issue 15 item 4: the Python around the NMPC solve, vectorised and cached, against plain
references — the plain CasADi call (DM in, DM out), the model's single step in a loop, the
cost module per path, and the per-node loops the cached index arrays replace. Equal means
bit for bit where the same arithmetic is done in another order of calls, 1e-12 where the
reference integrates step by step.
"""

from __future__ import annotations

import dataclasses

import casadi
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from test_nmpc import _formulation, _obs, _planner

from mpctrack.costs.thesis import uav_stage_cost
from mpctrack.planners.mpc.buffered import Buffered
from mpctrack.planners.mpc.core import FAR, assign_slots
from mpctrack.planners.search import constant_bank_rollout
from mpctrack.world.geometry import distances, nearest_distances


@pytest.fixture(scope="module")
def form(tmp_path_factory):
    return _formulation(tmp_path_factory.mktemp("py"), rate=15.0)


def _random_state(rng):
    return np.array([*rng.uniform(-300, 300, 2), rng.uniform(-np.pi, np.pi),
                     rng.uniform(-0.5, 0.5)])


class _Plain:
    """The plain CasADi call of a Function (numpy → DM in, DM → numpy out), as before the
    buffers."""

    def __init__(self, f):
        self.f = f

    def __call__(self, *args, **kwargs):
        if kwargs:
            return {k: np.asarray(v) for k, v in self.f(**kwargs).items()}
        out = self.f(*args)
        return [np.asarray(v) for v in (out if isinstance(out, tuple) else (out,))]

    def stats(self):
        return self.f.stats()


@pytest.mark.parametrize("o", [dict(solver="sqpmethod", nfz_slack=50.0), dict(solver="ipopt"),
                               dict(solver="sqpmethod", qpsol="qpoases",
                                    transcription="single-shooting"),
                               dict(solver="ipopt", step_s=1.0)])  # RTI: test_rti_step.py
def test_buffered_calls_equal_the_plain_casadi_calls(form, o):
    """Solver and rollouts through their FunctionBuffers plan as the plain calls do, bit for
    bit, along a closed loop (warm starts, shifted multipliers with step_s = 1 s at 1 s
    decisions, the greedy guess winning or not)."""
    fast, plain = (_planner(form, horizon=6, **o) for _ in range(2))
    assert all(isinstance(f, Buffered) for f in (fast.solver, fast._roll, fast._sub))
    plain.solver, plain._roll, plain._sub = (_Plain(f.f) for f in (
        plain.solver, plain._roll, plain._sub))
    inner, calls = fast.solver, []

    def spy(**args):
        calls.append(args)
        return inner(**args)

    fast.solver, spy.stats = spy, inner.stats
    state, target = np.array([-250.0, -40.0, 0.2, 0.0]), np.array([-60.0, -120.0])
    inits = set()
    for i in range(8):
        obs = _obs(state, target, t=1.0 * i)
        a, b = fast.plan(obs), plain.plan(obs)
        assert a.bank == b.bank and a.cost == b.cost and np.array_equal(a.path, b.path)
        for k in ("u", "lam_x", "lam_g"):
            assert np.array_equal(getattr(fast.stored, k), getattr(plain.stored, k)), k
        assert ({k: v for k, v in a.info.items() if not k.endswith("_ms")}
                == {k: v for k, v in b.info.items() if not k.endswith("_ms")})
        inits.add(a.info["init"])
        state = np.array(fast.ac.step(*state, a.bank, 1.0))
    assert a.info["solver_failures"] == 0 and "shift" in inits
    for _ in range(2):  # per-call counters, as the plain call's (the buffer adds them up)
        inner(**calls[-1])
        inner.f(**calls[-1])
        st, ref = inner.stats(), inner.f.stats()
        counts = {k for k in ref if k.startswith("n_call_")}
        assert counts and {k: st[k] for k in counts} == {k: ref[k] for k in counts}
        assert st["iter_count"] == ref["iter_count"] and st["success"] == ref["success"]
    rng = np.random.default_rng(5)
    for f, g in ((fast._roll, plain._roll), (fast._sub, plain._sub)):
        for _ in range(5):
            x0, u = _random_state(rng), rng.uniform(-1.2, 1.2, fast.N)
            for x, y in zip(f(x0, u), g(x0, u), strict=True):
                assert np.array_equal(x, y)


def test_greedy_guess_and_cost_equal_separate_calls_and_a_plain_loop(form):
    """One stage call over the D constant-bank paths and the shifted guess gives the numbers
    of greedy_guess and exact_cost called apart, bit for bit; and those of a plain loop:
    every bank held, the aircraft's single step N times (1e-12), each node costed by the
    cost module alone (1e-9)."""
    pl = _planner(form, solver="rti", fallback_bank_values=9)
    rng = np.random.default_rng(7)
    for _ in range(10):
        state = _random_state(rng)
        state[3] = 0.0
        targets = rng.uniform(-200, 200, (pl.N, 2))
        near = pl.scene.near(state[:2], pl.reach, targets, pl.r_cr, pl.opts.cost.r_sh,
                             pl.opts.cost.c1)
        stage = pl.fallback.stage_fn(targets, near)
        _, xs = pl.rollout(state, rng.uniform(-0.6, 0.6, pl.N))
        u, cost, guess_cost = pl.greedy_guess_and_cost(state, stage, xs)
        u_ref, cost_ref = pl.greedy_guess(state, stage)
        assert np.array_equal(u, u_ref) and cost == cost_ref
        assert guess_cost == pl.exact_cost(xs, stage)
        loop = []
        for b in pl.fallback.banks:
            s, j = state, 0.0
            for k in range(pl.N):
                s = np.array(pl.ac.step(*s, b, pl.dT))
                j += pl.weights[k] * float(uav_stage_cost(s[0], s[1], s[2], *targets[k], near,
                                                          pl.opts.cost, pl.pan))
            loop.append((j, s))
        k = int(np.argmin([j for j, _ in loop]))
        assert u[0] == pl.fallback.banks[k]
        assert cost == pytest.approx(loop[k][0], rel=1e-9, abs=1e-9)
        end = constant_bank_rollout(pl.ac, state, pl.fallback.banks, pl.N, pl.dT)[k, -1]
        assert np.max(np.abs(end[:2] - loop[k][1][:2])) < 1e-12 * (1 + np.abs(end[:2]).max())


def _select_reference(pl, ids, state, targets):
    """The slot filling written plainly: np.linalg.norm, per-slot loops."""
    p, sc, o = state[:2], pl.scene, pl.opts
    nfz = np.tile(np.array([[p[0] + FAR], [p[1] + FAR], [0.0]]), (1, pl.Kn))
    active = np.zeros(pl.Kn, bool)
    clear = np.linalg.norm(sc.nfz_centers - p, axis=1) - sc.nfz_radii
    want = np.flatnonzero(clear < pl.reach + max(o.nfz_margin, pl.r_cr))
    want = want[np.argsort(clear[want], kind="stable")]
    ids["nfz"] = assign_slots(ids["nfz"], list(want[:pl.Kn]))
    for s, i in enumerate(ids["nfz"]):
        if i is not None:
            nfz[:, s] = [*sc.nfz_centers[i], sc.nfz_radii[i]]
            active[s] = True
    occ = np.tile((p + FAR)[:, None], (1, pl.Ko))
    d_ot = np.linalg.norm(sc.occ_centers[:, None] - targets[None], axis=2).min(axis=1)
    d_op = np.linalg.norm(sc.occ_centers - p, axis=1)
    slackness = d_ot - (d_op + pl.reach) / o.cost.c1
    want = np.flatnonzero(slackness < o.cost.r_sh)
    want = want[np.argsort(slackness[want], kind="stable")]
    ids["occ"] = assign_slots(ids["occ"], list(want[:pl.Ko]))
    for s, i in enumerate(ids["occ"]):
        if i is not None:
            occ[:, s] = sc.occ_centers[i]
    return nfz, active, occ


@pytest.mark.parametrize("slots", [dict(), dict(nfz_slots=1, occ_slots=1)])
def test_select_equals_a_plain_loop_reference(form, slots):
    """Slot selection along a random walk (slots kept between calls), fewer slots than
    candidates too: the same slots and numbers as the plain loops, bit for bit."""
    pl = _planner(form, solver="rti", **slots)
    sc = pl.scene
    rng = np.random.default_rng(11)  # more obstacles than the world's two of each
    pl.scene = dataclasses.replace(sc, nfz_centers=rng.uniform(-400, 400, (7, 2)),
                                   nfz_radii=rng.uniform(20, 60, 7),
                                   occ_centers=rng.uniform(-400, 400, (40, 2)),
                                   occ_radii=rng.uniform(10, 20, 40))
    ids = {"nfz": [None] * pl.Kn, "occ": [None] * pl.Ko}
    state = np.array([0.0, 0.0, 0.0, 0.0])
    for _ in range(60):
        state[:2] += rng.uniform(-60, 60, 2)
        targets = state[:2] + rng.uniform(-150, 150, (pl.N, 2))
        nfz, active, occ, _ = pl.select(state, targets)
        ref = _select_reference(pl, ids, state, targets)
        assert pl.nfz_slot_ids == ids["nfz"] and pl.occ_slot_ids == ids["occ"]
        for a, b in zip((nfz, active, occ), ref, strict=True):
            assert a.shape == b.shape and np.array_equal(a, b)


@pytest.mark.parametrize("transcription", ["multiple-shooting", "single-shooting"])
def test_pack_and_dual_shift_equal_the_per_node_loops(form, transcription):
    """The cached index arrays place the guess, its slacks and the shifted multipliers where
    the per-node loops over the layout put them."""
    qp = "qrqp" if transcription == "multiple-shooting" else "qpoases"
    pl = _planner(form, solver="rti", qpsol=qp, nfz_slack=50.0, transcription=transcription)
    lay = pl.lay
    rng = np.random.default_rng(13)
    sub = rng.uniform(-200, 200, (lay.nodes, 4))
    u = rng.uniform(-0.6, 0.6, pl.N)
    nfz = np.vstack([sub[1::5, :2][:pl.Kn].T + 10.0, rng.uniform(20, 60, (1, pl.Kn))])
    w = pl.pack(sub, u, nfz)
    ref = np.zeros(lay.nw)
    for j, idx in enumerate(lay.x):
        ref[idx] = sub[j]
    for k, i in enumerate(lay.bank):
        ref[i] = u[k]
    for j, idx in enumerate(lay.slack):
        for s, i in enumerate(idx):
            d = np.linalg.norm(sub[j, :2] - nfz[:2, s])
            ref[i] = max(nfz[2, s] + pl.opts.nfz_margin - d, 0.0)
    assert np.array_equal(w, ref)
    assert sum(len(i) for i in lay.slack) > 0 and np.any(ref[pl._slack_all] > 0)
    lam = (rng.normal(size=lay.nw), rng.normal(size=lay.ng))
    for shift in (0, 1, 3):
        got = pl._shift_duals(lam, shift)
        new_x, new_g = np.array(lam[0]), np.array(lam[1])
        if shift:
            jm = shift * pl.m
            new_x, new_g = np.zeros(lay.nw), np.zeros(lay.ng)
            for j in range(1, lay.nodes):
                src = min(j + jm, lay.nodes - 1)
                new_x[lay.slack[j]] = lam[0][lay.slack[src]]
                new_g[lay.g_nfz[j]] = lam[1][lay.g_nfz[src]]
            for k in range(pl.N):
                new_x[lay.bank[k]] = lam[0][lay.bank[min(k + shift, pl.N - 1)]]
                if lay.g_rate:
                    new_g[lay.g_rate[k]] = lam[1][lay.g_rate[min(k + shift, pl.N - 1)]]
            for j, idx in enumerate(lay.g_gap):
                new_g[idx] = lam[1][lay.g_gap[min(j + jm, len(lay.g_gap) - 1)]]
        if lay.x:
            new_x[lay.x[0]] = 0.0
        assert np.array_equal(got[0], new_x) and np.array_equal(got[1], new_g)


def test_buffered_failures_raise_and_left_out_inputs_take_defaults():
    """A failed solve raises RuntimeError through the buffer as through the plain call
    (error_on_fail); inputs left out, by name or position, take the function's defaults
    whatever an earlier call put in the buffer."""
    x = casadi.SX.sym("x", 2)
    rosen = {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, "g": x[0]}
    solver = casadi.nlpsol("s", "ipopt", rosen, {"print_time": False, "error_on_fail": True,
                                                 "ipopt": {"print_level": 0, "sb": "yes",
                                                           "max_iter": 2}})
    with pytest.raises(RuntimeError):
        solver(x0=[-1.0, 1.0])
    with pytest.raises(RuntimeError):
        Buffered(solver)(x0=[-1.0, 1.0])
    a, b = casadi.SX.sym("a"), casadi.SX.sym("b")
    f = casadi.Function("f", [a, b], [a - 2 * b], ["a", "b"], ["r"], {"default_in": [0, 3]})
    fb = Buffered(f)
    assert fb(1.0, 5.0)[0].item() == -9.0
    assert fb(1.0)[0].item() == float(f(a=1.0)["r"]) == -5.0
    assert fb(a=1.0, b=5.0)["r"].item() == -9.0 and fb(a=1.0)["r"].item() == -5.0


_coords = st.floats(-1e4, 1e4, allow_nan=False, width=64)


@settings(max_examples=200, deadline=None)
@given(arrays(float, st.tuples(st.integers(0, 6), st.just(2)), elements=_coords),
       arrays(float, st.tuples(st.integers(1, 6), st.just(2)), elements=_coords))
def test_distance_helpers_give_np_linalg_norms_numbers_bit_for_bit(a, b) -> None:
    """Slot selection and Scene.near use these in place of np.linalg.norm: the same
    floats, not merely close ones (the plans must not move)."""
    assert np.array_equal(distances(a, b[0]), np.linalg.norm(a - b[0], axis=1))
    assert np.array_equal(nearest_distances(a, b),
                          np.linalg.norm(a[:, None] - b[None], axis=2).min(axis=1))
