"""Chapter-5 cost terms: numpy and CasADi agree; closed-form references; Scene.near is exact."""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack.costs import thesis as costs
from mpctrack.costs.thesis import CostOptions, Scene, TargetCostOptions
from mpctrack.dynamics.xp import CASADI, NP
from mpctrack.world.geometry import shadow_centre

coord = st.floats(-300, 300, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
SCENE = Scene(
    nfz_centers=np.array([[50.0, 40.0], [-120.0, 10.0], [0.0, -200.0]]),
    nfz_radii=np.array([30.0, 45.0, 20.0]),
    occ_centers=np.array([[10.0, 10.0], [80.0, -60.0], [-40.0, 90.0], [150.0, 150.0]]),
    occ_radii=np.array([10.0, 15.0, 12.0, 8.0]),
    bounds=np.array([-250.0, -250.0, 250.0, 250.0]),
    nfz_margin=25.0,
)


def casadi_eval(fn, n_args: int, values: list[float]) -> float:
    """Build ``fn`` on CasADi SX scalars, then evaluate it at ``values``."""
    syms = [casadi.SX.sym(f"a{i}") for i in range(n_args)]
    f = casadi.Function("f", syms, [fn(*syms)])
    return float(f(*values))


TERMS = {
    "J_o": (2, lambda x, y, xp, mu: costs.nfz_cost(x, y, SCENE.nfz_centers, SCENE.nfz_radii,
                                                   25.0, mu, xp)),
    "J_e": (4, lambda x, y, tx, ty, xp, mu: costs.range_cost(x, y, tx, ty, 30.0, 150.0, 10.0,
                                                             mu, xp)),
    "J_sh^d": (4, lambda x, y, tx, ty, xp, mu: costs.shadow_cost(
        x, y, tx, ty, SCENE.occ_centers, 30.0, 3.0, mu, xp)),
    "J_f": (5, lambda x, y, p, tx, ty, xp, mu: costs.fov_cost(x, y, p, tx, ty, 0.7, "thesis",
                                                              xp)),
    "J_f one-sided": (5, lambda x, y, p, tx, ty, xp, mu: costs.fov_cost(
        x, y, p, tx, ty, -1.2, "one-sided", xp)),
    "J_i^d": (5, lambda x, y, p, tx, ty, xp, mu: costs.uav_stage_cost(
        x, y, p, tx, ty, SCENE, CostOptions(w_f=2.0, smooth_m=mu), 0.3, xp)),
    "J_ov": (6, lambda x, y, px, py, tx, ty, xp, mu: costs.overlap_cost(x, y, px, py, tx, ty,
                                                                        xp)),
    "J_go": (2, lambda tx, ty, xp, mu: costs.ground_obstacle_cost(
        tx, ty, SCENE.occ_centers, SCENE.occ_radii, 3.0, mu, xp)),
    "J_sh^t": (4, lambda tx, ty, ux, uy, xp, mu: costs.shadow_attraction_cost(
        tx, ty, ux, uy, SCENE.occ_centers, 10.0, 3.0, mu, xp)),
    "J_in": (2, lambda a, b, xp, mu: costs.inertia_cost(a, b, xp)),
    "bounds": (2, lambda tx, ty, xp, mu: costs.bounds_cost(tx, ty, SCENE.bounds, 50.0, mu, xp)),
    "J_i^t": (4, lambda tx, ty, th, th0, xp, mu: costs.target_stage_cost(
        tx, ty, th, th0, np.array([[20.0, -30.0], [-100.0, 60.0]]), SCENE,
        TargetCostOptions(smooth_m=mu), xp)),
}


@pytest.mark.parametrize("mu", [0.0, 2.0])
@pytest.mark.parametrize("name", sorted(TERMS))
@settings(max_examples=40, deadline=None)
@given(vals=st.lists(coord, min_size=6, max_size=6), angles=st.lists(angle, min_size=2,
                                                                      max_size=2))
def test_numpy_and_casadi_agree(name: str, mu: float, vals: list[float],
                                angles: list[float]) -> None:
    n, fn = TERMS[name]
    args = vals[:n]
    # angle-valued arguments: ψ is the 3rd of J_f / J_i^d, θ's are the 3rd, 4th of J_i^t
    if name in ("J_f", "J_f one-sided", "J_i^d"):
        args[2] = angles[0]
    if name == "J_in":
        args = angles
    if name == "J_i^t":
        args[2], args[3] = angles
    ref = float(fn(*[np.float64(a) for a in args], NP, mu))
    sym = casadi_eval(lambda *s: fn(*s, CASADI, mu), n, args)
    assert sym == pytest.approx(ref, rel=1e-9, abs=1e-9)


def test_casadi_column_vectors_match_numpy_arrays() -> None:
    """The NMPC evaluates a whole horizon at once: (N × 1) symbols, one value per row."""
    rng = np.random.default_rng(3)
    pts = rng.uniform(-200, 200, size=(7, 4))
    x, y, tx, ty = (casadi.SX.sym(k, 7) for k in "x y tx ty".split())
    opts = CostOptions()
    expr = costs.uav_stage_cost(x, y, 0 * x, tx, ty, SCENE, opts, xp=CASADI)
    f = casadi.Function("f", [x, y, tx, ty], [costs.path_cost(expr, 0.9, CASADI)])
    ref = costs.path_cost(costs.uav_stage_cost(pts[:, 0], pts[:, 1], 0.0, pts[:, 2],
                                               pts[:, 3], SCENE, opts), 0.9)
    assert float(f(*pts.T)) == pytest.approx(float(ref), rel=1e-10)
    sh = costs.shadow_attraction_cost(tx, ty, 5.0, -3.0, SCENE.occ_centers, 10.0, xp=CASADI)
    g = casadi.Function("g", [tx, ty], [sh])
    np.testing.assert_allclose(np.array(g(pts[:, 2], pts[:, 3])).ravel(),
                               costs.shadow_attraction_cost(pts[:, 2], pts[:, 3], 5.0, -3.0,
                                                            SCENE.occ_centers, 10.0))


def test_closed_forms() -> None:
    # J_o: one NFZ of radius 30 at the origin, R_cr = 25, UAV at distance 40 → (55−40)² = 225
    sc = Scene(nfz_centers=np.zeros((1, 2)), nfz_radii=np.array([30.0]))
    assert costs.nfz_cost(40.0, 0.0, sc.nfz_centers, sc.nfz_radii, 25.0) == pytest.approx(225)
    assert costs.nfz_cost(60.0, 0.0, sc.nfz_centers, sc.nfz_radii, 25.0) == 0.0
    # J_e: band [R_min, R_max − ε] = [30, 140] costs nothing; linear outside
    e = lambda d: float(costs.range_cost(0.0, 0.0, d, 0.0, 30.0, 150.0, 10.0))  # noqa: E731
    # (distances carry the 1 µm floor of costs.DIST_FLOOR: equal to 1e-9 m)
    assert (e(10.0), e(30.0), e(100.0), e(140.0), e(200.0)) == pytest.approx(
        (20.0, 0.0, 0.0, 0.0, 60.0), abs=1e-9)
    # J_f: on the camera axis 0, perpendicular 1 (thesis form); opposite: 0 vs 1 (one-sided)
    f = lambda tx, ty, form: float(costs.fov_cost(0.0, 0.0, 0.0, tx, ty, 0.0, form))  # noqa: E731
    assert f(10, 0, "thesis") == pytest.approx(0, abs=1e-9)
    assert f(0, 10, "thesis") == pytest.approx(1)
    assert f(-10, 0, "thesis") == pytest.approx(0, abs=1e-9)
    assert f(-10, 0, "one-sided") == pytest.approx(1)
    # J_in wraps: from 179° to −179° is a 2° turn
    assert costs.inertia_cost(math.radians(-179), math.radians(179)) == pytest.approx(
        math.radians(2) ** 2)
    # depth discount w_i = α w_{i−1}
    np.testing.assert_allclose(costs.depth_weights(4, 0.5), [1, 0.5, 0.25, 0.125])
    assert costs.path_cost(np.array([[1.0, 2.0, 4.0]]), 0.5)[0] == pytest.approx(3.0)


@settings(max_examples=50, deadline=None)
@given(vals=st.lists(coord, min_size=4, max_size=4))
def test_shadow_terms_match_a_plain_loop(vals: list[float]) -> None:
    """Eq. (5.5) and (5.15) against a plain loop whose shadow centre is written here from
    eqs. (5.3)–(5.4), not taken from the code under test: the obstacle O lies on the
    segment from the UAV P to the shadow centre S with |PO| = c1·|OS| (c1 = 3), i.e.
    S = O + (O − P)/c1."""
    x, y, tx, ty = vals
    total, closest = 0.0, math.inf
    for ox, oy in SCENE.occ_centers:
        sx, sy = ox + (ox - x) / 3.0, oy + (oy - y) / 3.0
        d = math.hypot(tx - sx, ty - sy)
        total += max(30.0 - d, 0.0) ** 2
        closest = min(closest, d)
    assert costs.shadow_cost(x, y, tx, ty, SCENE.occ_centers, 30.0) == pytest.approx(total)
    assert costs.shadow_attraction_cost(tx, ty, x, y, SCENE.occ_centers, 10.0) == \
        pytest.approx(max(closest - 10.0, 0.0) ** 2)


@settings(max_examples=30, deadline=None)
@given(vals=st.lists(coord, min_size=4, max_size=4), c1=st.floats(0.5, 10.0))
def test_shadow_centre_is_eq_5_4(vals: list[float], c1: float) -> None:
    """Eq. (5.3): O divides P→S in the ratio c1 : 1 (collinear, |PO| = c1·|OS|)."""
    x, y, ox, oy = vals
    sx, sy = shadow_centre(x, y, ox, oy, c1)
    assert sx == pytest.approx(ox + (ox - x) / c1, abs=1e-9)
    assert sy == pytest.approx(oy + (oy - y) / c1, abs=1e-9)
    assert math.hypot(ox - x, oy - y) == pytest.approx(c1 * math.hypot(sx - ox, sy - oy),
                                                       abs=1e-6)


def test_smooth_hinge_is_close_and_smooth() -> None:
    z = np.linspace(-5, 5, 101)
    h = costs.hinge(z, 0.5)
    assert np.all(h >= np.maximum(z, 0)) and np.all(h - np.maximum(z, 0) <= 0.25 + 1e-12)
    zs = casadi.SX.sym("z")
    grad = casadi.Function("g", [zs], [casadi.gradient(costs.hinge(zs, 0.5, CASADI), zs)])
    assert float(grad(0.0)) == pytest.approx(0.5)


def test_scene_near_keeps_every_cost() -> None:
    """Dropping the obstacles that :meth:`Scene.near` drops leaves every cost unchanged."""
    rng = np.random.default_rng(0)
    big = Scene(nfz_centers=rng.uniform(-2000, 2000, (40, 2)), nfz_radii=rng.uniform(20, 60, 40),
                occ_centers=rng.uniform(-2000, 2000, (300, 2)), occ_radii=np.full(300, 10.0),
                nfz_margin=25.0)
    opts = CostOptions(r_sh=30.0)
    for _ in range(20):
        p = rng.uniform(-1500, 1500, 2)
        t = p + rng.uniform(-150, 150, (6, 2))
        reach = 200.0
        sub = big.near(p, reach, t, 25.0, opts.r_sh, opts.c1)
        assert len(sub.occ_radii) < 300
        q = p + rng.uniform(-reach, reach, (500, 2)) / math.sqrt(2)
        for tk in t:
            full = costs.uav_stage_cost(q[:, 0], q[:, 1], 0.0, tk[0], tk[1], big, opts)
            near = costs.uav_stage_cost(q[:, 0], q[:, 1], 0.0, tk[0], tk[1], sub, opts)
            np.testing.assert_allclose(near, full, rtol=0, atol=1e-9)


def test_options_reject_an_empty_band() -> None:
    from mpctrack.problem.config import ConfigValueError

    with pytest.raises(ConfigValueError):
        CostOptions(r_min=100.0, r_max=105.0, eps=10.0)
