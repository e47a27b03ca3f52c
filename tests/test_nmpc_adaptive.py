"""Issue 23 item 6: the δ of the smooth J_f chosen from the observed target speed (options
``fov_smooth_moving_m``, ``fov_smooth_speed``, ``fov_smooth_band``; planners/mpc/adaptive.py).

δ switches with the *observed* speed (with hysteresis), enters the NLP as a parameter (one
graph, no recompile for a new δ), and a plan with δ as a parameter equals the plan of the
planner built with that δ as a constant (the reference: the option off).
"""

from __future__ import annotations

import dataclasses
import math

import casadi
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack import find_formulation, load_formulation
from mpctrack.costs import thesis as costs
from mpctrack.dynamics.xp import CASADI
from mpctrack.interfaces import Observation
from mpctrack.planners.mpc import codegen
from mpctrack.planners.mpc.adaptive import FOV_DELTA, FovDeltaSwitch, smooth_fov_cost
from mpctrack.problem.config import FormulationError
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim.loop import _streams, make_planners

FORM = load_formulation(find_formulation("ch4-static"))
STATE = [-120.0, 0.0, 0.0, 0.0]
coord = st.floats(-300, 300, allow_nan=False)


def _planner(**changes):
    spec = FORM.planners["nmpc"]
    opts = dataclasses.replace(spec.options, **{"fov_smooth_m": 60.0,
                                                "fov_smooth_moving_m": 100.0, **changes})
    return make_planners(FORM, PlannerSpec(spec.name, spec.kind, opts), _streams(0, 1))[0][0]


def _obs(t: float, speed: float, state=STATE) -> Observation:
    return Observation(t, np.array([state], float), np.array([True]), True,
                       np.array([0.0, 0.0]), math.pi / 2, speed, t)


@settings(max_examples=40, deadline=None)
@given(x=coord, y=coord, tx=coord, ty=coord, psi=st.floats(-4, 4),
       form=st.sampled_from(["thesis", "one-sided"]), delta=st.sampled_from([1.0, 40.0, 100.0]))
def test_symbolic_delta_is_the_cost_modules_smooth_fov(x, y, tx, ty, psi, form, delta):
    s, d = casadi.SX.sym("s", 3), casadi.SX.sym("d")
    f = casadi.Function("f", [s, d], [smooth_fov_cost(s[0], s[1], s[2], tx, ty, 0.0, form, d)])
    ref = costs.fov_cost(x, y, psi, tx, ty, 0.0, form, CASADI, delta)
    assert float(f([x, y, psi], delta)) == pytest.approx(float(ref), abs=1e-12)


def test_switch_has_hysteresis():
    sw = FovDeltaSwitch(60.0, 100.0, speed=2.5, band=0.5)
    got = [sw(v) for v in (0.0, 2.5, 2.6, 2.2, 2.0, 1.9, 2.4, 2.6, 9.0)]
    assert got == [60, 60, 100, 100, 100, 60, 60, 100, 100]


def test_delta_follows_the_observed_speed_and_reaches_the_nlp():
    pl = _planner(compile=False, solver="ipopt")
    seen = []
    for t, v in ((0.0, 0.0), (0.1, 5.0), (0.2, 2.2), (0.3, 0.0)):
        p = pl.plan(_obs(t, v, [-120.0 + 10 * t, 0.0, 0.0, 0.0]))
        i = pl.weight_names.index(FOV_DELTA)
        seen.append((p.info["fov_smooth_m"], pl.weight_values[i]))
    assert seen == [(60.0, 60.0), (100.0, 100.0), (100.0, 100.0), (60.0, 60.0)]


def test_parameter_plan_equals_constant_plan():
    """Static then moving observations: each plan equals the one of a planner built with
    that δ as a constant (option off), and one NLP graph serves both δ."""
    pl = _planner(compile=False, solver="ipopt")
    for t, v, delta in ((0.0, 0.0, 60.0), (0.0, 9.0, 100.0)):
        pl.stored = None  # both decisions from the same cold start
        ref = _planner(compile=False, solver="ipopt", fov_smooth_m=delta,
                       fov_smooth_moving_m=0.0)
        assert FOV_DELTA not in ref.weight_names
        a, b = pl.plan(_obs(t, v)), ref.plan(_obs(t, v))
        assert a.info["status"] == b.info["status"] == "Solve_Succeeded"
        assert a.bank == b.bank and a.info["cost"] == b.info["cost"]  # bit for bit
        np.testing.assert_array_equal(a.path, b.path)
    bank60 = _planner(compile=False, solver="ipopt").plan(_obs(0.0, 0.0)).bank
    assert abs(bank60 - a.bank) > 1e-4  # δ changes the answer: the parameter is live


def test_changing_delta_does_not_recompile():
    if codegen.compiler() is None:
        pytest.skip("no C compiler: nothing is compiled")
    pl = _planner(horizon=4, prediction=dataclasses.replace(
        FORM.planners["nmpc"].options.prediction, steps=4))
    assert pl.compiled
    n0 = codegen.compile_count()
    deltas = [pl.plan(_obs(0.1 * k, v, [-120.0 + k, 0.0, 0.0, 0.0])).info["fov_smooth_m"]
              for k, v in enumerate((0.0, 9.0, 0.0, 5.0))]
    assert deltas == [60.0, 100.0, 60.0, 100.0]
    assert codegen.compile_count() == n0


@pytest.mark.parametrize("change, field", [
    ({"fov_smooth_m": 0.0}, "fov_smooth_moving_m"),
    ({"weights_as_params": False}, "fov_smooth_moving_m"),
    ({"fov_smooth_band": 3.0}, "fov_smooth_band")])
def test_bad_combinations_are_formulation_errors(change, field):
    with pytest.raises(FormulationError, match=f"planners.nmpc.{field}: "):
        _planner(compile=False, **change)
