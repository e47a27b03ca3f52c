"""Issue 26: LTV-MPC's linearisation functions called through their FunctionBuffer give the
numbers of the plain CasADi call, structural zeros included."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from mpctrack import find_formulation, load_formulation
from mpctrack.planners.mpc.ltv import _Dense


def test_dense_outputs_equal_the_plain_call_bit_for_bit() -> None:
    x, u = casadi.SX.sym("x", 3), casadi.SX.sym("u")
    f = casadi.vertcat(x[0] * casadi.cos(x[2]) + u, x[1] * casadi.sin(u), x[2] + u * u)
    jac = casadi.jacobian(f, x)  # sparse: some entries structurally zero
    fn = casadi.Function("lin", [x, u], [f, jac, casadi.jacobian(f, u)]).map(4)
    assert not fn.sparsity_out(1).is_dense()
    rng = np.random.default_rng(26)
    dense = _Dense(fn)
    for _ in range(3):  # the buffers are reused from call to call
        xs, us = rng.normal(size=(3, 4)), rng.normal(size=(1, 4))
        got = dense(xs, us)
        want = [np.asarray(v) for v in fn(xs, us)]
        for g, w in zip(got, want, strict=True):
            assert g.shape == w.shape and g.dtype == w.dtype
            assert np.array_equal(g, w)


def test_dense_reports_a_failed_evaluation(monkeypatch) -> None:
    x = casadi.SX.sym("x")
    dense = _Dense(casadi.Function("root", [x], [casadi.sqrt(x)]))
    assert dense(np.array([4.0]))[0][0, 0] == 2.0

    class Failed:  # the buffer's return flag of a failed evaluation
        def ret(self) -> int:
            return 1

    monkeypatch.setattr(dense, "_buf", Failed())
    with pytest.raises(RuntimeError, match="root: evaluation failed"):
        dense(np.array([4.0]))


def test_the_planners_functions_go_through_the_buffer() -> None:
    from mpctrack.sim.build import built, make_planners
    form = built(load_formulation(find_formulation("ch5-road-simple")))
    rngs = [np.random.default_rng(s) for s in range(3)]
    (planner, _), = make_planners(form, form.planner_spec("ltv-pred"), rngs)
    assert all(isinstance(f, _Dense) for f in (planner.dyn, planner.sub, planner.quad))
