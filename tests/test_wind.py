"""Wind (issue 17): Dryden turbulence against its closed forms, the air-relative model in
numpy and CasADi, the ground-track wind estimate, and the NFZ guard under bounded gusts."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.dynamics.wind import (
    DrydenGusts,
    GroundTrackWind,
    dryden_parameters,
    w20_from_mean,
)
from mpctrack.dynamics.xp import CASADI
from mpctrack.planners.safety import NFZGuard
from mpctrack.problem.config import FormulationError
from mpctrack.problem.disturbances import WindConfig
from mpctrack.world.world import World


def test_dryden_parameters_follow_mil_hdbk_1797_at_80_m():
    h = 80.0 / 0.3048  # ft
    w20 = 15 * 0.514444  # light turbulence
    su, sv, lu, lv = dryden_parameters(w20, 80.0)
    assert math.isclose(lu, h / (0.177 + 0.000823 * h) ** 1.2 * 0.3048, rel_tol=1e-12)
    assert math.isclose(lv, lu / 2)
    assert math.isclose(su, 0.1 * w20 / (0.177 + 0.000823 * h) ** 0.4, rel_tol=1e-12)
    assert su == sv
    # 8785C log profile: the mean wind at 20 ft of a 7 m/s wind at 80 m
    assert math.isclose(w20_from_mean(7.0, 80.0),
                        7.0 * math.log(20 / 0.15) / math.log(h / 0.15), rel_tol=1e-12)


def test_dryden_gusts_have_the_closed_form_variance_and_correlation():
    """u: R(ξ) = σ² e^{−ξ/L_u}; v (MIL-HDBK-1797 form, L_v = L/2 of 8785C's
    R(ξ) = σ²(1 − ξ/2L) e^{−ξ/L}): R(ξ) = σ²(1 − ξ/(4L_v)) e^{−ξ/(2L_v)}."""
    su, sv, lu, lv = 1.2, 0.8, 60.0, 30.0
    v_air, dt, n, k = 10.0, 0.5, 400, 600
    g = DrydenGusts(n, su, sv, lu, lv, v_air, dt, gust_max=1e9, rng=np.random.default_rng(3))
    psi = np.zeros(n)  # body x = ground x: u is the x gust, v the y gust
    samples = np.array([g.sample(psi) for _ in range(k)])  # (k, n, 2)
    u, v = samples[..., 0], samples[..., 1]
    assert abs(u.std() / su - 1) < 0.05 and abs(v.std() / sv - 1) < 0.05
    lag = 8  # steps: ξ = V·lag·dt = 40 m
    xi = v_air * lag * dt
    ru = np.mean(u[lag:] * u[:-lag]) / su**2
    rv = np.mean(v[lag:] * v[:-lag]) / sv**2
    assert abs(ru - math.exp(-xi / lu)) < 0.05
    assert abs(rv - (1 - xi / (4 * lv)) * math.exp(-xi / (2 * lv))) < 0.05


def test_gusts_are_clipped_to_the_stated_bound():
    g = DrydenGusts(50, 3.0, 3.0, 50.0, 25.0, 10.0, 0.1, gust_max=2.0,
                    rng=np.random.default_rng(0))
    norms = [np.linalg.norm(g.sample(np.zeros(50)), axis=1).max() for _ in range(200)]
    assert max(norms) <= 2.0 + 1e-12


def test_air_relative_step_adds_the_drift_in_numpy_and_casadi():
    ac = DubinsAircraft(10.0, 80.0, math.radians(30))
    s0 = np.array([1.0, 2.0, 0.3, 0.0])
    w = np.array([3.0, -1.0])
    still = ac.step_array(s0, np.array(0.2), 1.5)
    windy = ac.step_array(s0, np.array(0.2), 1.5, w)
    assert np.allclose(windy[:2] - still[:2], 1.5 * w, atol=1e-12)
    assert np.array_equal(windy[2:], still[2:])  # heading and bank do not feel the wind
    # the model's own wind gives the same step as the override
    assert np.allclose(DubinsAircraft(10.0, 80.0, math.radians(30), wind=(3.0, -1.0))
                       .step_array(s0, np.array(0.2), 1.5), windy)
    wx, wy = ca.SX.sym("wx"), ca.SX.sym("wy")
    out = ac.step(s0[0], s0[1], s0[2], s0[3], 0.2, 1.5, CASADI, wind=(wx, wy))
    f = ca.Function("f", [wx, wy], [ca.vertcat(*out)])
    assert np.allclose(np.array(f(*w)).ravel(), windy, atol=1e-12)


def test_ground_track_estimate_recovers_a_constant_wind():
    ac = DubinsAircraft(12.0, 80.0, math.radians(35))
    wind = np.array([-4.0, 2.5])
    est = GroundTrackWind(ac, tau=5.0)
    s = np.array([0.0, 0.0, 0.0, 0.0])
    rng = np.random.default_rng(1)
    for k in range(200):
        est.update(k * 1.0, s)
        bank = float(rng.uniform(-0.5, 0.5))
        est.commanded(bank)
        s = ac.step_array(s, np.array(bank), 1.0, wind)
    assert np.allclose(est.update(200.0, s), wind, atol=1e-6)


def test_turbulence_without_a_gust_bound_is_refused():
    from mpctrack.problem.config import build

    try:
        build(WindConfig, {"speed": 5.0, "turbulence": True}, "f.toml", "wind")
    except FormulationError as err:
        assert err.field == "wind.gust_max"
    else:  # pragma: no cover - the test fails here
        raise AssertionError("accepted turbulence without a gust bound")


FRAC = np.linspace(0.1, 1.0, 10)


def _fly(world: World, guard: NFZGuard, ac: DubinsAircraft, mean: tuple[float, float],
         gust: float, rng: np.random.Generator, steps: int = 400) -> tuple[float, int]:
    """An adversary aiming at the nearest NFZ centre through ``guard``, in the mean wind
    plus gusts of norm ``gust`` in random directions held 1-5 s: (least clearance along
    the flown arcs, guard overrides)."""
    dt, every = guard.dt, guard.n_hold
    s = np.array([0.0, 0.0, float(rng.uniform(-math.pi, math.pi)), 0.0])
    g, worst, bank, overrides = np.zeros(2), np.inf, 0.0, 0
    for k in range(steps):
        if k % every == 0:
            c = world.nfz_centers[np.argmin(np.linalg.norm(world.nfz_centers - s[:2], axis=1))]
            err = math.remainder(math.atan2(c[1] - s[1], c[0] - s[0]) - s[2], 2 * math.pi)
            bank, over = guard.filter(s, -ac.bank_max * float(np.clip(2 * err, -1, 1)))
            overrides += int(over)
        if k % int(rng.integers(5, 26)) == 0:
            a = rng.uniform(-math.pi, math.pi)
            g = gust * np.array([math.cos(a), math.sin(a)])
        arc = ac.step_array(np.repeat(s[None], len(FRAC), 0), np.full(len(FRAC), bank),
                            dt * FRAC, np.array(mean) + g)  # the flown arc, not only ticks
        worst = min(worst, float(world.nfz_clearance(arc[:, :2]).min()))
        s = arc[-1]
    return worst, overrides


def _random_world(rng: np.random.Generator) -> World:
    centers = rng.uniform(-400, 400, size=(6, 2))
    radii = rng.uniform(20, 70, size=6)
    far = np.linalg.norm(centers, axis=1) - radii > 120  # the UAV starts at the origin
    centers = np.vstack([centers[far], [[200.0, 0.0]]])
    radii = np.concatenate([radii[far], [40.0]])
    return World(np.array([-3000.0, -3000, 3000, 3000]), 0.0, centers, radii)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), wind_speed=st.floats(0.0, 7.0),
       wind_dir=st.floats(-math.pi, math.pi), gust=st.floats(0.0, 3.0))
def test_guard_keeps_out_of_nfzs_under_gusts_up_to_its_bound(seed, wind_speed, wind_dir, gust):
    """Random NFZ fields, random mean wind, gusts of exactly the stated bound, a planner
    aiming at the nearest NFZ: 0 incursions, and the guard had to act."""
    rng = np.random.default_rng(seed)
    world = _random_world(rng)
    # the flight test's 12 m/s aircraft and the chapter-5 one (15 m/s, ρ_min 32.8 m), whose
    # escape circle drifts about 140 m in one loop at 7 + 3 m/s
    ac = DubinsAircraft(12.0 if seed % 2 else 15.0, 80.0, math.radians(35))
    mean = (wind_speed * math.cos(wind_dir), wind_speed * math.sin(wind_dir))
    guard = NFZGuard(world, ac, 1.0, 0.2, 2.0, wind=mean, gust_max=gust)
    worst, overrides = _fly(world, guard, ac, mean, gust, rng, steps=1000)
    assert worst >= 0.0
    assert overrides > 0


def test_guard_turns_into_the_wind_where_every_escape_circle_drifts_into_a_zone():
    """A found case (issue 17's full robustness run had one like it): a 15 m/s aircraft,
    7 m/s mean wind, 3 m/s gusts, an adversary aiming at zones. With escape circles only,
    the guard found no clear candidate near a zone downwind and entered it by 37 m; with
    the upwind escapes it stays out."""
    rng = np.random.default_rng(0)
    world = _random_world(rng)
    a = rng.uniform(-math.pi, math.pi)
    mean = (7 * math.cos(a), 7 * math.sin(a))
    ac = DubinsAircraft(15.0, 50.0, math.radians(35))
    guard = NFZGuard(world, ac, 1.0, 0.2, 2.0, wind=mean, gust_max=3.0)
    worst, overrides = _fly(world, guard, ac, mean, 3.0, rng, steps=2000)
    assert worst >= 0.0 and overrides > 0


def test_a_guard_assuming_still_air_is_blown_into_a_zone():
    """The control: the same adversary in 7 m/s wind and 3 m/s gusts, with a guard told
    nothing of the wind, does enter a zone (so the test above can fail)."""
    hits = 0
    for seed in range(3):
        rng = np.random.default_rng(seed)
        world = _random_world(rng)
        ac = DubinsAircraft(12.0, 80.0, math.radians(35))
        worst, _ = _fly(world, NFZGuard(world, ac, 1.0, 0.2, 2.0), ac, (7.0, 0.0), 3.0, rng)
        hits += worst < 0
    assert hits > 0


def test_search_rollouts_in_wind_agree_closed_form_and_stepped():
    """greedy's one-arc closed form and the stepped rollout give the same windy path."""
    import dataclasses

    from mpctrack.planners.search import constant_bank_rollout, rollout

    ac = dataclasses.replace(DubinsAircraft(15.0, 50.0, math.radians(35)), wind=(4.0, -2.0))
    banks = np.linspace(-0.6, 0.6, 7)
    s0 = np.array([10.0, -5.0, 1.0, 0.0])
    a = constant_bank_rollout(ac, s0, banks, 6, 2.0)
    b = rollout(ac, s0, np.repeat(banks[:, None], 6, axis=1), 2.0)
    assert np.allclose(a, b, atol=1e-9)
    still = constant_bank_rollout(dataclasses.replace(ac, wind=None), s0, banks, 6, 2.0)
    tau = 2.0 * np.arange(1, 7)
    assert np.allclose(a[..., 0] - still[..., 0], 4.0 * tau) and \
        np.allclose(a[..., 1] - still[..., 1], -2.0 * tau)


def test_wind_triangle_course_state():
    from mpctrack.planners.reactive.base import course_state

    steer, crab, vg = course_state(np.array([0.0, 0.0, 0.0, 0.1]), 10.0, (0.0, 10.0))
    assert math.isclose(steer[2], math.pi / 4) and math.isclose(crab, -math.pi / 4)
    assert math.isclose(vg, 10 * math.sqrt(2)) and steer[3] == 0.1


def test_mpc_refuses_an_estimated_wind():
    from mpctrack import find_formulation, load_formulation, simulate

    form = load_formulation(find_formulation("ch4-flight-test-w3"))
    bad = form.override({"planners.ltv.wind": "estimated"})
    try:
        simulate(bad, "ltv", duration=1.0)
    except FormulationError as err:
        assert err.field == "planners.ltv.wind"
    else:  # pragma: no cover
        raise AssertionError("LTV-MPC accepted an estimated wind")
