"""Chapter 4 guidance: the L1 law, the η* optimiser, the spiral strategy, NFZ laws,
sensor model and the literature baselines' characteristic paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.dynamics.camera import Camera, relative_geometry
from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.planners.reactive import guidance as gd
from mpctrack.problem import registry
from mpctrack.problem.schema import CameraConfig, PlannerSpec
from mpctrack.sim.loop import _streams, make_planners

G = 9.81


def spec(kind: str, **opts) -> PlannerSpec:
    return PlannerSpec(kind, kind, registry.planners()[kind].options(**opts))


# ------------------------------------------------------------------------- L1 law


@pytest.mark.parametrize("point, left", [((100.0, 100.0), True), ((100.0, -100.0), False),
                                         ((30.0, 5.0), True), ((-20.0, -80.0), False)])
def test_l1_law_is_the_autopilot_form_towards_the_point(point, left):
    """η* = 0: |u| = K·V²/L1·|sin η| with K = 2, towards the aim point (hand geometry)."""
    v = 10.0
    state = np.array([0.0, 0.0, 0.0, 0.0])  # heading +x
    l1 = math.hypot(*point)
    eta = math.atan2(point[1], point[0])  # heading 0: bearing = η
    a = 2 * v * v / l1 * math.sin(eta)  # autopilot form, positive to the LEFT
    u = gd.l1_acceleration(v, l1, eta, 0.0)  # eq. 4.1, positive to the RIGHT
    assert u == pytest.approx(-a, rel=1e-12)
    assert (u < 0) == left
    if abs(eta) <= math.pi / 2:
        bank = gd.l1_bank_to_point(state, v, np.array(point), G, math.radians(80))
        assert bank == pytest.approx(math.atan(u / G), rel=1e-12)


def test_l1_law_hand_numbers_and_setpoint():
    # (100, 100) from the origin heading +x: η = 45°, L1 = 100√2 → u = −2·100/(100√2)·√½ = −1
    assert gd.l1_acceleration(10.0, 100 * math.sqrt(2), math.pi / 4) == pytest.approx(-1.0)
    # a setpoint η* is the same law with the aim point rotated by −η*: sin(η* − η)
    assert gd.l1_acceleration(10.0, 50.0, 0.3, 0.5) == pytest.approx(2 * 100 / 50 * math.sin(0.2))
    # the bank turns the aircraft towards the point: ψ̇ = −(g/v) tan φ has the sign of η
    ac = DubinsAircraft(10.0, 80.0, math.radians(30))
    for point in ((50.0, 40.0), (50.0, -40.0)):
        state = np.zeros(4)
        bank = gd.l1_bank_to_point(state, 10.0, np.array(point), G, ac.bank_max)
        after = ac.step_array(state, np.array(bank), 0.5)
        assert np.sign(after[2]) == np.sign(point[1])


def test_l1_saturates_towards_an_aim_point_behind():
    bank_max = math.radians(30)
    left_behind = gd.l1_bank_to_point(np.zeros(4), 10.0, np.array([-100.0, 1.0]), G, bank_max)
    right_behind = gd.l1_bank_to_point(np.zeros(4), 10.0, np.array([-100.0, -1.0]), G, bank_max)
    assert left_behind == -bank_max and right_behind == bank_max


# ------------------------------------------------------------------- η* optimiser


def brute_force_eta(v, f, lam, alpha, half_fov, n=400_001):
    lo, hi = gd.fov_interval(alpha, half_fov)
    xs = np.linspace(lo, hi, n)
    j = gd.spiral_cost(xs, v, f, lam, alpha)
    return xs, j


@pytest.mark.parametrize("case", range(40))
def test_optimal_eta_matches_brute_force(case):
    rng = np.random.default_rng(case)
    v = rng.uniform(5, 30)
    f = rng.choice([1.0, rng.uniform(50, 800)])
    lam = rng.uniform(0.01, 3) * f * f / (v * v)  # λV²/f² spans both regimes
    alpha = rng.uniform(-1.2, 1.2)
    half = rng.uniform(0.1, math.pi / 2)
    eta = gd.optimal_eta(v, f, lam, alpha, half)
    xs, j = brute_force_eta(v, f, lam, alpha, half)
    lo, hi = gd.fov_interval(alpha, half)
    assert lo - 1e-12 <= eta <= hi + 1e-12
    j_opt = float(gd.spiral_cost(eta, v, f, lam, alpha))
    assert j_opt <= j.min() * (1 + 1e-9) + 1e-12
    # the grid's minimisers (up to a tie between the two sides) contain η*
    near = xs[j <= j.min() * (1 + 1e-6) + 1e-12]
    assert np.min(np.abs(near - eta)) < 1e-3


def test_optimal_eta_closed_form_and_sides():
    v, f = 10.0, 1.0
    for lam in (0.02, 0.05, 0.14, 1.0, 10.0):
        expect = gd.optimal_eta_closed_form(v, f, lam)
        assert gd.optimal_eta(v, f, lam, 0.0, math.pi / 2, side=1.0) == pytest.approx(
            expect, abs=1e-7)
        assert gd.optimal_eta(v, f, lam, 0.0, math.pi / 2, side=-1.0) == pytest.approx(
            -expect, abs=1e-7)
    # λ = 0.14: cos⁴η* = 1/14 → η* ≈ 58.9°, below the 60° where the L1 law's equilibrium
    # reaches the beam (tan η = 2 sin η*/(2 cos η* − 1))
    assert math.degrees(gd.optimal_eta_closed_form(v, f, 0.14)) == pytest.approx(58.9, abs=0.05)
    # an active FOV bound (4.8): a narrow camera on the nose caps η* at ‖FOV‖/2
    assert gd.optimal_eta(v, f, 10.0, 0.0, math.radians(20)) == pytest.approx(math.radians(20))


def test_spiral_modes_follow_4_3_3():
    m = gd.spiral_mode
    assert m(gd.SPIRAL, 200.0, 20.0, 100.0) == gd.MOVE_IN
    assert m(gd.MOVE_IN, 60.0, 20.0, 100.0) == gd.SPIRAL
    assert m(gd.SPIRAL, 15.0, 20.0, 100.0) == gd.MOVE_OUT
    assert m(gd.MOVE_OUT, 60.0, 20.0, 100.0) == gd.MOVE_OUT  # "while ρ ≤ D_max"
    assert m(gd.MOVE_OUT, 101.0, 20.0, 100.0) == gd.MOVE_IN


# ------------------------------------------------------------------- closed loops


@pytest.fixture(scope="module")
def static_form():
    return load_formulation(find_formulation("ch4-static"))


def rho_of(res):
    return np.hypot(*(res.log.uav[:, 0, :2] - res.log.target[:, :2]).T)


def test_spiral_settles_into_a_bounded_orbit(static_form):
    res = simulate(static_form, "spiral", duration=600)
    opts = static_form.planner_spec("spiral").options
    ac = DubinsAircraft(10.0, 80.0, static_form.uavs[0].bank_max)
    d_max = opts.d_max_frac * static_form.uavs[0].camera.range
    rho_min = opts.rho_min_factor * ac.rho_min
    rho = rho_of(res)[600:]  # after the first minute
    # the switch keeps ρ in [ρ_min, D_max] up to the turns it commands: the radial exit
    # from ρ_min (never overflying the target) and the turn back at D_max
    assert rho.min() >= 0.5 * rho_min
    assert rho.max() <= d_max + 2 * ac.rho_min + 1.0
    # it sweeps the whole band and comes back: an orbit, not a pass
    assert rho.min() < 1.2 * rho_min and rho.max() > 0.95 * d_max
    assert np.sum((rho[1:] > 0.5 * d_max) & (rho[:-1] <= 0.5 * d_max)) >= 1
    # "slow approaching - fast moving out" (4.4.3): inwards while the target is seen
    # (spiral), outwards faster while it is not (move out, target behind)
    vis = res.log.team_visible[600:-1]
    rate = np.diff(rho) / static_form.sim.dt
    assert -1.0 < rate[vis].mean() < 0 < 2 * abs(rate[vis].mean()) < rate[~vis].mean()
    assert res.statuses["spiral"] > 5 * (res.statuses["out"] + res.statuses["in"])
    assert res.metrics["visibility_ratio"] > 0.9


def nfz_form(tmp_path, nfz_center, nfz_radius, target=(0.0, 0.0)):
    text = f"""
name = "head-on-nfz"
planner = "spiral"
[sim]
dt = 0.1
duration = 300.0
guard = false   # these tests are about the planners' own avoidance, not the simulator's
[world]
bounds = [-1000.0, -1000.0, 1000.0, 1000.0]
nfz_margin = 5.0
[[world.nfz]]
kind = "circle"
center = [{nfz_center[0]}, {nfz_center[1]}]
radius = {nfz_radius}
[[uav]]
position = [-400.0, 0.0]
heading_deg = 0.0
speed = 10.0
altitude = 80.0
bank_max_deg = 30.0
[uav.camera]
kind = "poor-sideways"
range = 150.0
[target]
behaviour = "static"
position = [{target[0]}, {target[1]}]
"""
    path = tmp_path / "nfz.toml"
    path.write_text(text)
    return load_formulation(path)


@pytest.mark.parametrize("avoidance, guard", [("bearing", False), ("bearing", True),
                                              ("tangent", False), ("none", True)])
def test_head_on_nfz_is_avoided(tmp_path, avoidance, guard):
    """NFZ on the line to the target: the thesis bearing law alone, Ducard's tangent
    waypoints alone, and the guard alone each keep the UAV out."""
    form = nfz_form(tmp_path, (-200.0, 0.0), 40.0)
    res = simulate(form, spec("spiral", nfz_avoidance=avoidance, guard=guard))
    assert res.metrics["nfz_incursions"] == 0
    assert res.metrics["min_nfz_clearance_m"] > 0
    assert res.metrics["visibility_ratio"] > 0.5  # and still tracks behind the zone


def test_head_on_nfz_is_entered_without_any_avoidance(tmp_path):
    """The control case: no law, no guard → the UAV flies into the zone."""
    form = nfz_form(tmp_path, (-200.0, 0.0), 40.0)
    res = simulate(form, spec("spiral", nfz_avoidance="none", guard=False))
    assert res.metrics["nfz_incursions"] > 0


@pytest.mark.parametrize("avoidance, guard", [("bearing", False), ("tangent", False),
                                              ("none", True)])
def test_orbit_overlapping_an_nfz(tmp_path, avoidance, guard):
    """The target 30 m from a zone that the spiral's orbit crosses every cycle."""
    form = nfz_form(tmp_path, (-60.0, 0.0), 35.0)
    res = simulate(form, spec("spiral", nfz_avoidance=avoidance, guard=guard))
    assert res.metrics["nfz_incursions"] == 0
    assert res.statuses.get("nfz", 0) > 0 or res.metrics["safety_overrides"] > 0


def test_bearing_law_sign():
    k = 100.0
    assert gd.nfz_bearing_acceleration(20.0, 0.3, k) > 0  # ahead-left → turn right
    assert gd.nfz_bearing_acceleration(20.0, -0.3, k) < 0  # ahead-right → turn left
    assert gd.nfz_bearing_acceleration(20.0, 2.5, k) < 0  # behind-left → back towards it
    assert gd.nfz_bearing_acceleration(20.0, math.pi / 2, k) == pytest.approx(0.0, abs=1e-12)
    assert gd.nfz_bearing_acceleration(20.0, 0.0, k) == pytest.approx(k / 20.0)


def test_tangent_waypoint_geometry():
    p, goal = np.array([0.0, 0.0]), np.array([300.0, 0.0])
    c, r = np.array([[150.0, 10.0]]), np.array([40.0])
    wp = gd.tangent_waypoint(p, goal, c, r, heading=0.0)
    assert wp is not None
    # the line p → wp is tangent to the circle: distance from the centre equals r
    d = wp - p
    dist = abs(d[0] * (c[0, 1] - p[1]) - d[1] * (c[0, 0] - p[0])) / np.hypot(*d)
    assert dist == pytest.approx(40.0, rel=1e-9)
    assert wp[1] < 0  # the circle sits left of the line: pass on the right
    assert gd.tangent_waypoint(p, np.array([0.0, 300.0]), c, r, 0.0) is None


# -------------------------------------------------------------------- sensor model


def test_image_coordinates_round_trip():
    cfg = CameraConfig(kind="fov", range=300.0, pan=math.radians(40), tilt=math.radians(35),
                       aperture=math.radians(80), focal_length=600.0)
    cam = Camera(cfg)
    rng = np.random.default_rng(0)
    for _ in range(50):
        state = np.array([*rng.uniform(-100, 100, 2), rng.uniform(-3, 3),
                          rng.uniform(-0.5, 0.5)])
        target = state[:2] + rng.uniform(30, 250) * np.array(
            [math.cos(state[2] + cfg.pan + rng.uniform(-0.6, 0.6)),
             math.sin(state[2] + cfg.pan + rng.uniform(-0.6, 0.6))])
        eta, l1, _ = relative_geometry(state, 80.0, target)
        xf, yf = cam.image_coordinates(state, 80.0, target)
        e2, l2 = gd.eta_l1_from_image(float(xf), float(yf), 600.0, cfg.pan, cfg.tilt,
                                      state[3], 80.0)
        assert e2 == pytest.approx(float(eta), abs=1e-9)
        assert l2 == pytest.approx(float(l1), rel=1e-9)


def test_noise_amplitude_matches_snr(static_form):
    """White noise on η with mean |n| = A_signal/√SNR (eq. 4.10)."""
    a_sig, snr = math.radians(60), 4.0
    assert gd.noise_amplitude(a_sig, snr) == pytest.approx(a_sig / 2)
    sp = spec("spiral", snr=snr, noise_signal_deg=60.0)
    (planner, _), = make_planners(static_form, sp, _streams(0, 1))
    state = np.array([-50.0, 0.0, 0.2, 0.0])
    target = np.zeros(2)
    true_eta = float(relative_geometry(state, 80.0, target)[0])
    errs = np.array([planner._measure(state, target)[0] - true_eta for _ in range(20000)])
    assert abs(errs.mean()) < 0.02
    assert np.abs(errs).mean() == pytest.approx(a_sig / 2, rel=0.03)


def test_noisy_runs_are_reproducible_and_worse(static_form):
    a = simulate(static_form, spec("spiral", snr=0.4), seed=3, duration=200)
    b = simulate(static_form, spec("spiral", snr=0.4), seed=3, duration=200)
    clean = simulate(static_form, "spiral", seed=3, duration=200)
    assert np.array_equal(a.log.uav, b.log.uav)
    assert a.metrics["visibility_ratio"] < clean.metrics["visibility_ratio"]


# --------------------------------------------------------------------- baselines


def test_circle_flies_its_radius(static_form):
    res = simulate(static_form, spec("circle", radius=60.0), duration=300)
    rho = rho_of(res)[-1000:]
    assert 0.95 * 60 <= rho.min() and rho.max() <= 1.05 * 60


def test_two_arcs_flies_both_radii(static_form):
    res = simulate(static_form, spec("two-arcs", r_near=30.0, r_far=100.0), duration=400)
    rho = rho_of(res)[-2000:]
    # the L1 follower (look-ahead 35 m) rounds the transitions: 15% on the radii
    assert rho.min() == pytest.approx(30.0, rel=0.15)
    assert rho.max() == pytest.approx(100.0, rel=0.15)
    assert np.mean(np.abs(rho - 30.0) < 3.0) > 0.1 and np.mean(np.abs(rho - 100.0) < 5.0) > 0.1
    # the far arc lies on the UAV's starting side (−x), the near arc opposite
    rel = res.log.uav[-2000:, 0, :2] - res.log.target[-2000:, :2]
    assert rel[np.argmax(rho), 0] < 0 < rel[np.argmin(rho), 0]


def test_rose_flies_petals_through_the_target(static_form):
    res = simulate(static_form, spec("rose", petals_k=2, petal_length=100.0), duration=400)
    rho = rho_of(res)[-2500:]
    rel = res.log.uav[-2500:, 0, :2] - res.log.target[-2500:, :2]
    assert rho.min() < 10.0  # the petals meet at the target
    assert rho.max() == pytest.approx(100.0, rel=0.1)
    # the petal tips (local maxima of ρ) point along the four axis directions of
    # r = a cos 2θ, the axis being the start bearing from the target (π)
    peak = (rho[1:-1] > 90) & (rho[1:-1] >= rho[:-2]) & (rho[1:-1] >= rho[2:])
    tips = np.arctan2(rel[1:-1][peak, 1], rel[1:-1][peak, 0])
    quarter = np.abs(((tips - math.pi) + math.pi / 4) % (math.pi / 2) - math.pi / 4)
    assert len(tips) >= 4 and np.all(quarter < math.radians(8))
    assert len(np.unique(np.round(((tips - math.pi) % (2 * math.pi)) / (math.pi / 2)) % 4)) == 4


def test_rose_sinusoidal_mode_for_a_fast_target():
    form = load_formulation(find_formulation("ch4-line-90"))
    res = simulate(form, spec("rose"), duration=300)
    assert set(res.statuses) == {"sine", "approach"} and res.statuses["sine"] > 2000
    opts = registry.planners()["rose"].options()
    amp, lam = gd.sinusoid_parameters(0.9, opts.sine_curvature / DubinsAircraft(
        10.0, 80.0, form.uavs[0].bank_max).rho_min)
    lateral = (res.log.uav[-1500:, 0, 0] - res.log.target[-1500:, 0])  # target runs along +y
    assert np.ptp(lateral) / 2 == pytest.approx(amp, rel=0.25)
    along = res.log.uav[-1500:, 0, 1] - res.log.target[-1500:, 1]
    assert abs(along.mean()) < lam / 2  # centred on the target, as Lee et al. fly it


def test_sinusoid_parameters_against_arc_length():
    kappa = 1 / 25.0
    for ratio in (0.3, 0.6, 0.9):
        amp, lam = gd.sinusoid_parameters(ratio, kappa)
        x = np.linspace(0, lam, 200_001)
        y = amp * np.sin(2 * np.pi * x / lam)
        length = np.sum(np.hypot(np.diff(x), np.diff(y)))
        assert lam / length == pytest.approx(ratio, rel=1e-6)
        assert amp * (2 * np.pi / lam) ** 2 == pytest.approx(kappa, rel=1e-9)


def test_spiral_in_holds_its_clock_angle(static_form):
    opts = registry.planners()["spiral-in"].options()
    res = simulate(static_form, spec("spiral-in"), duration=300)
    eps = math.pi / 2 - math.radians(opts.clock_margin_deg)
    eta, rho, _ = relative_geometry(res.log.uav[:, 0], 80.0, res.log.target[:, :2])
    band = (rho > 30) & (rho < 0.8 * 150 * opts.d_max_frac)
    near = np.abs(np.abs(eta[band]) - eps) < math.radians(3)
    assert near.mean() > 0.7


@pytest.mark.parametrize("kind", ["spiral", "spiral-in", "circle", "two-arcs", "rose"])
def test_every_planner_runs_guarded_on_every_table_formulation(kind):
    for name in ("ch4-static", "ch4-line-50", "ch4-line-90"):
        form = load_formulation(find_formulation(name))
        res = simulate(form, kind, duration=60)
        assert res.metrics["nfz_incursions"] == 0
        assert 0.0 < res.metrics["visibility_ratio"] <= 1.0
