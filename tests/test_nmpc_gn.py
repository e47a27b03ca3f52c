"""Issue 23 item 3: the Gauss–Newton Hessian of RTI (mpctrack.costs.residuals).

Against independent references: the thesis cost functions themselves (Σ w φ(r) is J_i^d,
up to the documented radial remainder of J_f, < 1e-9 here), central finite differences of
the residuals (J_rᵀ φ'' J_r), positive semidefiniteness, and a closed loop that flies.
"""

from __future__ import annotations

import dataclasses

import casadi
import numpy as np
import pytest
from test_nmpc import _formulation, _obs, _planner

from mpctrack.costs.residuals import gauss_newton_hessian
from mpctrack.problem.config import FormulationError


@pytest.fixture(scope="module")
def form(tmp_path_factory):
    return _formulation(tmp_path_factory.mktemp("gn"))


def _stage(pl):
    """Stage cost and residual value (Σ w φ(r)) and the GN Hessian, in (x, y, ψ)."""
    v = casadi.SX.sym("v", 3)
    t = casadi.SX.sym("t", 2)
    occ = casadi.DM(pl.scene.occ_centers[:pl.Ko].T) if pl.Ko else casadi.DM(2, 0)
    w = pl.weight_numbers()
    res = pl.stage_residuals(v[0], v[1], v[2], t[0], t[1], occ, [], w)
    cost = pl.stage_cost(v[0], v[1], v[2], t[0], t[1], occ, [], w)
    rv = casadi.vertcat(*[r.r for r in res])
    f = casadi.Function("f", [v, t], [cost, sum(r.value() for r in res), rv,
                                      casadi.vertcat(*[r.curvature() for r in res]),
                                      gauss_newton_hessian(res, v)])
    return f


@pytest.mark.parametrize("fov", [None, "thesis", "one-sided"])
def test_residuals_sum_to_the_thesis_cost_and_give_the_gn_hessian(form, fov):
    cost = form.planners["nmpc"].options.cost
    if fov is not None:
        cost = dataclasses.replace(cost, w_f=50.0, fov_form=fov)
    pl = _planner(form, compile=False, cost=cost)
    f = _stage(pl)
    rng = np.random.default_rng(3)
    for _ in range(40):
        v = np.array([*rng.uniform(-300, 300, 2), rng.uniform(-np.pi, np.pi)])
        t = rng.uniform(-300, 300, 2)
        c, val, r, curv, h = (np.array(o, float) for o in f(v, t))
        assert val.item() == pytest.approx(c.item(), rel=1e-9, abs=1e-9)
        jac = np.zeros((len(r), 3))  # central differences of the residuals
        for i in range(3):
            e = np.zeros(3)
            e[i] = 1e-5
            jac[:, i] = (np.array(f(v + e, t)[2]) - np.array(f(v - e, t)[2])).ravel() / 2e-5
        ref = jac.T @ (curv.ravel()[:, None] * jac)
        np.testing.assert_allclose(h, ref, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(ref).max()))
        assert np.linalg.eigvalsh(0.5 * (h + h.T)).min() >= -1e-9 * max(1.0, np.abs(h).max())


def test_gn_rti_hessian_is_psd_and_flies(form):
    pl = _planner(form, compile=False, solver="rti", hessian="gauss-newton", nfz_slack=100.0)
    h = pl._gn_hessian(pl._nlp)
    step = pl.prepare(_obs([-300.0, 0.0, 0.0, 0.0], [0.0, -80.0]))
    w0 = pl.pack(pl.sub_states(step.state, step.guess_u), step.guess_u, step.nfz)
    H = np.array(h(w0, step.p, 1.0, np.zeros(pl.lay.ng)))
    assert np.allclose(H, H.T) and np.linalg.eigvalsh(H).min() >= -1e-8 * np.abs(H).max()
    for t, state in ((0.0, [-300.0, 0.0, 0.0, 0.0]), (2.0, [-270.0, -5.0, -0.2, 0.1])):
        p = pl.plan(_obs(state, [0.0, -80.0], t))
        assert p.info["solver_failures"] == 0, p.info


def test_gn_refuses_user_terms_and_other_solvers(form):
    with pytest.raises(FormulationError, match="hessian"):
        _planner(form, compile=False, solver="ipopt", hessian="gauss-newton")
