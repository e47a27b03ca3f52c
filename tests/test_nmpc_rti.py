"""RTI's initial guess (option ``greedy_init_every``, issue 15) and the shortcuts of its
Python around the solve, against plain references: a count of greedy searches, the
rollout's own states, the solver's own timers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.interfaces import Decision
from mpctrack.planners.mpc.nmpc import NMPC, NMPCOptions
from mpctrack.problem import registry
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim.loop import _streams, make_planners

CALLS: list[int] = []  # decision index of every greedy initial guess
INFOS: list[dict] = []


def _spy(ctx, opts):
    pl = NMPC(ctx, opts)
    guess, guess_and_cost, decide = pl.greedy_guess, pl.greedy_guess_and_cost, pl.decide

    def greedy_guess(*a, **k):
        CALLS.append(pl.decisions - 1)  # prepare counts the decision before guessing
        return guess(*a, **k)

    def greedy_guess_and_cost(*a, **k):  # prepare's guess (with the shifted guess's J_p)
        CALLS.append(pl.decisions - 1)
        return guess_and_cost(*a, **k)

    def spied(obs) -> Decision:
        d = decide(obs)
        INFOS.append(d.info)
        return d

    pl.greedy_guess, pl.greedy_guess_and_cost = greedy_guess, greedy_guess_and_cost
    pl.decide = spied
    return pl


registry.register_planner("test-rti-spy", NMPCOptions)(_spy)


def _run(**changes):
    form = load_formulation(find_formulation("ch4-static"))
    o = dataclasses.replace(form.planners["nmpc"].options, solver="rti", compile=False,
                            **changes)
    CALLS.clear()
    INFOS.clear()
    simulate(form, PlannerSpec("spy", "test-rti-spy", o), seed=0, duration=3.0)
    return list(CALLS), list(INFOS)


@pytest.mark.parametrize("k", [1, 5, 1000])
def test_greedy_guess_runs_every_kth_decision_only(k):
    calls, infos = _run(greedy_init_every=k)
    assert len(infos) == 30
    assert calls == list(range(0, 30, k))  # the first decision has no plan to shift: due
    assert all(i["init"] != "greedy" for n, i in enumerate(infos) if n % k)


def test_no_greedy_guess_when_off():
    calls, infos = _run(greedy_init=False)
    assert calls == [] and {i["init"] for i in infos} <= {"hold", "shift"}


def test_single_substep_nodes_are_the_rollout_states():
    """nfz_substeps = 1: the NLP's initial shooting nodes are the rollout's states, which
    solve() reuses instead of a second rollout (the same arcs: exactly equal)."""
    form = load_formulation(find_formulation("ch4-static"))
    spec = form.planners["nmpc"]
    spec = PlannerSpec(spec.name, spec.kind, dataclasses.replace(
        spec.options, solver="rti", nfz_substeps=1, compile=False))
    pl = make_planners(form, spec, _streams(0, 1))[0][0]
    rng = np.random.default_rng(1)
    for _ in range(5):
        state = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-3, 3), rng.uniform(-.5, .5)])
        u, xs = pl.rollout(state, rng.uniform(-1, 1, pl.N))
        np.testing.assert_array_equal(pl.sub_states(state, u), xs)


def test_phase_times_are_reported_and_consistent():
    """Every decision reports the solver call's wall and CPU time and CasADi's own
    function-evaluation and QP CPU times, which lie inside the call."""
    _, infos = _run()
    for i in infos[1:]:
        assert i["call_ms"] <= i["solve_ms"] + 1e-9
        assert 0 < i["fun_cpu_ms"] and 0 < i["qp_cpu_ms"]
        assert i["fun_cpu_ms"] + i["qp_cpu_ms"] <= i["call_cpu_ms"] + 0.2  # one thread
