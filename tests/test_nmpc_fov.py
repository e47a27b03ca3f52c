"""The optimisers' smooth J_f (option ``fov_smooth_m``, issue 15) and the converged NMPC it
makes possible in the chapter-4 loop.

References: the bearing η from ``atan2`` (not the dot product the cost module uses), and
the solver's own KKT status on every decision of a closed loop.
"""

from __future__ import annotations

import dataclasses
import math

import casadi
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.costs import thesis as costs
from mpctrack.dynamics.xp import CASADI
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim.loop import _streams, make_planners

coord = st.floats(-300, 300, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


def _reference(x, y, psi, tx, ty, pan, form, delta):
    """J_f from the bearing η = atan2(Δy, Δx) − ψ: cos(η − α) scaled by d/√(d² + δ²)."""
    d = math.hypot(tx - x, ty - y)
    c = math.cos(math.atan2(ty - y, tx - x) - psi - pan) * d / math.sqrt(d * d + delta * delta)
    return 0.5 * (1 - c) if form == "one-sided" else 1 - c * c


@settings(max_examples=60, deadline=None)
@given(x=coord, y=coord, tx=coord, ty=coord, psi=angle, pan=angle,
       form=st.sampled_from(["thesis", "one-sided"]),
       delta=st.sampled_from([0.0, 1.0, 20.0, 60.0]))
def test_smooth_fov_matches_the_bearing_formula_in_both_namespaces(x, y, tx, ty, psi, pan,
                                                                   form, delta):
    if math.hypot(tx - x, ty - y) < 1e-2:
        return  # the exact J_f has no bearing at the target (the cost module floors d)
    ref = _reference(x, y, psi, tx, ty, pan, form, delta)
    num = float(costs.fov_cost(x, y, psi, tx, ty, pan, form, smooth_m=delta))
    s = casadi.SX.sym("s", 3)
    f = casadi.Function("f", [s], [costs.fov_cost(s[0], s[1], s[2], tx, ty, pan, form, CASADI,
                                                  delta)])
    assert num == pytest.approx(ref, abs=1e-9)
    assert float(f([x, y, psi])) == pytest.approx(ref, abs=1e-9)


def test_smooth_fov_fades_to_half_at_the_target_and_default_is_exact():
    """δ > 0: at the target cos(η − α) = 0, so one-sided J_f = ½ whatever the heading (no
    flip from 0 to 1 across the overflight); δ = 0 is the exact term, bit for bit."""
    for psi in (0.0, 1.0, 3.0):
        assert costs.fov_cost(0.0, 0.0, psi, 0.0, 0.0, 0.0, "one-sided", smooth_m=20.0) == 0.5
    before = costs.fov_cost(1.0, 2.0, 0.3, 40.0, -7.0, 0.0, "one-sided")
    assert costs.fov_cost(1.0, 2.0, 0.3, 40.0, -7.0, 0.0, "one-sided", smooth_m=0.0) == before
    ahead = [float(costs.fov_cost(-d, 0.0, 0.0, 0.0, 0.0, 0.0, "one-sided", smooth_m=20.0))
             for d in (200.0, 50.0, 10.0, 1.0)]
    assert ahead == sorted(ahead) and ahead[0] < 0.01 and ahead[-1] < 0.5  # monotone fade


def _ch4_planner(**changes):
    form = load_formulation(find_formulation("ch4-static"))
    spec = form.planners["nmpc"]
    spec = PlannerSpec(spec.name, spec.kind, dataclasses.replace(spec.options, **changes))
    return form, spec, make_planners(form, spec, _streams(0, 1))[0][0]


def test_nmpc_stage_cost_uses_the_smooth_fov_and_the_exact_rest():
    """The NLP's stage cost with δ = the cost module's J_i^d without J_f + w_f·J_f(δ)."""
    _, _, pl = _ch4_planner(fov_smooth_m=20.0, compile=False)
    o = pl.cost_opt
    s = casadi.SX.sym("s", 5)
    f = casadi.Function("j", [s], [pl.stage_cost(s[0], s[1], s[2], s[3], s[4],
                                                 casadi.SX(2, 0))])
    rng = np.random.default_rng(3)
    for x, y, psi, tx, ty in rng.uniform(-150, 150, (20, 5)):
        rest = costs.uav_stage_cost(x, y, psi, tx, ty, pl.nfz_only,
                                    dataclasses.replace(o, w_f=0.0), pl.pan)
        ref = rest + o.w_f * _reference(x, y, psi, tx, ty, pl.pan, o.fov_form, 20.0)
        assert float(f([x, y, psi, tx, ty])) == pytest.approx(ref, rel=1e-9)


def test_converged_nmpc_in_the_10hz_loop_reaches_kkt_on_every_step():
    """Table 4.1's NMPC row (ch4-static's nmpc block): a converged solver, every decision
    of 40 s at 10 Hz ends at the solver's KKT tolerance (no fallback), well inside its
    iteration limit (median); with the exact J_f the same solver stalls on some steps."""
    form, spec, _ = _ch4_planner()
    o = spec.options
    assert o.solver in ("fatrop", "ipopt") and o.fov_smooth_m > 0
    runs = {}
    for delta in (o.fov_smooth_m, 0.0):
        s = PlannerSpec(spec.name, spec.kind, dataclasses.replace(
            o, fov_smooth_m=delta, fov_smooth_moving_m=0.0, compile=False))  # δ fixed here
        res = simulate(form, s, seed=0, duration=40.0)
        runs[delta] = (res.metrics["solver_failures"], np.nanmedian(res.log.decision_iter))
    assert runs[o.fov_smooth_m][0] == 0 and runs[o.fov_smooth_m][1] <= o.max_iter / 4
    assert runs[0.0][0] > 0
