"""Detections and estimators (issue 17): the detector's statistics, the Kalman filter
against a hand-written reference, the road particle filter on a graph, the estimation
metrics against a hand count, and both through the simulator."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.problem.disturbances import DetectionConfig
from mpctrack.sim.metrics import estimation_metrics
from mpctrack.targets.estimation import Detector, KalmanEstimator, RoadParticleFilter


def test_detection_rate_and_noise_match_the_declared_model():
    cfg = DetectionConfig(estimator="kalman", p_max=0.9, p_exponent=2.0, sigma=2.0,
                          sigma_slope=0.05)
    det = Detector(cfg, (150.0,), 0.1, np.random.default_rng(0))
    target = np.array([100.0, 0.0])  # L = 100 m: p = 0.9 (1 - (100/150)^2) = 0.5, σ = 7 m
    p, sigma = 0.9 * (1 - (100 / 150) ** 2), 2.0 + 0.05 * 100
    n = 20000
    hits = [det.detect(np.zeros((1, 2)), np.array([True]), target) for _ in range(n)]
    rate = sum(len(h) for h in hits) / n
    assert abs(rate - p) < 4 * math.sqrt(p * (1 - p) / n)
    z = np.array([h[0][1] for h in hits if h])
    assert abs(z[:, 0].std() / sigma - 1) < 0.05 and abs(z.mean(axis=0) - target).max() < 0.3
    assert all(not det.detect(np.zeros((1, 2)), np.array([False]), target) for _ in range(100))


def test_false_alarms_are_a_poisson_process_inside_the_disc():
    cfg = DetectionConfig(estimator="kalman", false_alarm_rate=2.0)
    det = Detector(cfg, (150.0,), 0.5, np.random.default_rng(1))
    counts, pts = [], []
    for _ in range(4000):
        d = det.detect(np.zeros((1, 2)), np.array([False]), np.zeros(2))
        counts.append(len(d))
        pts += [z for _, z, _ in d]
    assert abs(np.mean(counts) - 1.0) < 0.06  # rate·dt = 1
    r = np.linalg.norm(pts, axis=1)
    assert r.max() <= 150.0 and abs(np.median(r) - 150 / math.sqrt(2)) < 4  # uniform in area


def _reference_kf(zs: list[np.ndarray], times: list[float], q: float, r: float,
                  v0: float) -> np.ndarray:
    """The constant-velocity Kalman filter written out (independent of filterpy)."""
    x = np.array([*zs[0], 0.0, 0.0])
    p = np.diag([r, r, v0**2, v0**2])
    h = np.hstack([np.eye(2), np.zeros((2, 2))])
    for z, t0, t1 in zip(zs[1:], times, times[1:], strict=False):
        dt = t1 - t0
        f = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
        qm = q * np.block([[dt**4 / 4 * np.eye(2), dt**3 / 2 * np.eye(2)],
                           [dt**3 / 2 * np.eye(2), dt**2 * np.eye(2)]])
        x, p = f @ x, f @ p @ f.T + qm
        s = h @ p @ h.T + r * np.eye(2)
        k = p @ h.T @ np.linalg.inv(s)
        x, p = x + k @ (z - h @ x), (np.eye(4) - k @ h) @ p
    return x


def test_kalman_filter_matches_the_written_out_filter():
    cfg = DetectionConfig(estimator="kalman", accel_sigma=0.7, gate=1e9)
    rng = np.random.default_rng(2)
    times = list(np.cumsum(rng.uniform(0.1, 0.6, 40)))
    zs = [np.array([3.0 * t, -1.0 * t]) + rng.normal(0, 1.5, 2) for t in times]
    kf = KalmanEstimator(cfg, v_max=8.0)
    for t, z in zip(times, zs, strict=True):
        kf.step(t, [(0, z, 1.5)])
    xy, v = kf.estimate()
    ref = _reference_kf(zs, times, 0.7**2, 1.5**2, 8.0)
    assert np.allclose(np.r_[xy, v], ref, atol=1e-9)
    assert np.allclose(v, [3.0, -1.0], atol=0.5)


def test_kalman_gate_rejects_a_false_alarm_and_relocks_after_a_loss():
    cfg = DetectionConfig(estimator="kalman", loss_after=2.0)
    kf = KalmanEstimator(cfg, v_max=5.0)
    rng = np.random.default_rng(3)
    for k in range(50):
        kf.step(0.1 * k, [(0, rng.normal(0, 1.0, 2), 1.0)])
    assert not kf.step(5.0, [(0, np.array([120.0, 0.0]), 1.0)])  # a far false alarm
    assert np.linalg.norm(kf.estimate()[0]) < 1.5
    assert kf.step(8.0, [(0, np.array([120.0, 0.0]), 1.0)])  # 3 s later: relock
    assert np.allclose(kf.estimate()[0], [120.0, 0.0])


def _line_and_branch() -> tuple[np.ndarray, nx.Graph]:
    pos = np.array([[0.0, 0.0], [200.0, 0.0], [400.0, 0.0], [200.0, 200.0], [400.0, 200.0]])
    g = nx.Graph([(0, 1), (1, 2), (1, 3), (3, 4), (2, 4)])
    return pos, g


def test_road_particle_filter_tracks_a_road_target_and_keeps_particles_on_roads():
    pos, g = _line_and_branch()
    cfg = DetectionConfig(estimator="road-pf", particles=400, speed_sigma=0.3)
    pf = RoadParticleFilter(cfg, pos, g, v_max=10.0, rng=np.random.default_rng(4))
    rng = np.random.default_rng(5)
    for k in range(60):  # 6 m/s along the x axis, measured every 0.5 s with σ = 3 m
        t = 0.5 * k
        pf.step(t, [(0, np.array([6.0 * t, 0.0]) + rng.normal(0, 3.0, 2), 3.0)])
    xy, v = pf.estimate()
    assert np.linalg.norm(xy - [177.0, 0.0]) < 6.0 and abs(v[0] - 6.0) < 1.5
    pts = pf._xy()
    on_road = [min(_seg_dist(p, pos[a], pos[b]) for a, b in g.edges()) for p in pts]
    assert max(on_road) < 1e-6
    # hidden for 10 s past the crossroads at (200, 0): the particles split onto the roads
    # ahead; the estimate stays within the spread of those branches
    pf.step(39.5, [])
    ahead = pf._xy()
    assert max(min(_seg_dist(p, pos[a], pos[b]) for a, b in g.edges()) for p in ahead) < 1e-6
    assert (ahead[:, 0] > 150).mean() > 0.8


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    u = float(np.clip(np.dot(p - a, d) / np.dot(d, d), 0, 1))
    return float(np.linalg.norm(a + u * d - p))


def test_estimation_metrics_count_by_hand():
    seen = np.array([1, 1, 0, 0, 0, 1, 0, 1], bool)
    told = np.array([1, 0, 0, 0, 0, 1, 0, 0], bool)  # a gap of 4 ticks, then of 2 to the end
    est = np.array([[0, 0], [1, 0], [0, 2], [0, 2], [0, 2], [0, 0], [3, 0], [4, 0]], float)
    truth = np.zeros((8, 2))
    m = estimation_metrics(seen, told, est, truth, dt=1.0, loss_after=2.0)
    assert m["est_rmse_seen_m"] == pytest.approx(math.sqrt((0 + 1 + 0 + 16) / 4))
    assert m["est_rmse_hidden_m"] == pytest.approx(math.sqrt((4 + 4 + 4 + 9) / 4))
    assert m["track_loss_episodes"] == 2  # the 4-tick gap, re-acquired; the final 2 ticks
    assert m["reacquire_s_mean"] == pytest.approx(5.0)  # last detection t=0 → next t=5


def test_simulator_tells_planners_the_estimate_not_the_truth():
    full = load_formulation(find_formulation("ch4-flight-test"))
    noisy = load_formulation(find_formulation("ch4-flight-test-w0-noisy"))
    a = simulate(full, "target-aim", seed=0, duration=60)
    b = simulate(noisy, "target-aim", seed=0, duration=60)
    assert a.metrics["est_rmse_seen_m"] == 0.0
    assert 0.3 < b.metrics["est_rmse_seen_m"] < 6.0  # below the 2-5 m detection noise
    told = b.log.detected
    assert told.sum() < b.log.team_visible.sum()  # missed detections
    assert not np.allclose(b.log.seen_xy[told], b.log.target[told, :2])


def test_road_estimator_through_the_simulator():
    form = load_formulation(find_formulation("ch5-wind-w0-noisy"))
    res = simulate(form, "greedy-pred", seed=1, duration=60)
    m = res.metrics
    assert m["nfz_incursions"] == 0
    assert m["est_rmse_seen_m"] is not None and m["est_rmse_seen_m"] < 10.0


def test_road_estimator_without_roads_is_one_formulation_error():
    from mpctrack.problem.config import FormulationError

    form = load_formulation(find_formulation("ch4-static"))
    with pytest.raises(FormulationError) as err:
        form.override({"detection.estimator": "road-pf"})
    assert err.value.field == "detection.estimator"


def test_saved_log_keeps_detections_estimate_and_wind(tmp_path):
    """``save_log`` → ``StoredRun`` gives back every array of a noisy run in wind, as flown."""
    from mpctrack.experiments.results import StoredRun, save_log

    form = load_formulation(find_formulation("ch4-flight-test-w3-noisy"))
    res = simulate(form, "target-aim", seed=2, duration=20)
    back = StoredRun(save_log(res, tmp_path))
    for name in ("t", "uav", "seen_xy", "detected", "est_xy", "wind"):
        np.testing.assert_array_equal(getattr(back.log, name), getattr(res.log, name),
                                      err_msg=name)
    assert np.any(back.log.wind != 0.0)  # the run did fly through wind
    assert not back.stale and back.metrics == pytest.approx(res.metrics, nan_ok=True)


@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=60).filter(lambda w: sum(w) > 1e-3),
       st.integers(0, 2**31))
@settings(max_examples=200, deadline=None)
def test_systematic_resampling_draws_each_particle_floor_or_ceil_of_n_w(w, seed):
    """Systematic resampling's defining property: particle i appears ⌊N·wᵢ⌋ or ⌈N·wᵢ⌉
    times (a plain count, not the algorithm)."""
    from mpctrack.targets.estimation import systematic_resample

    w = np.asarray(w) / np.sum(w)
    idx = systematic_resample(w, np.random.default_rng(seed))
    counts = np.bincount(idx, minlength=len(w))
    assert len(idx) == len(w) and counts.sum() == len(w)
    nw = len(w) * w
    assert np.all(counts >= np.floor(nw - 1e-9)) and np.all(counts <= np.ceil(nw + 1e-9))


def test_a_seeded_noisy_run_in_wind_repeats_itself_exactly():
    """Same formulation and seed, same numbers: the road particle filter's resampling
    draws from the run's stream, not numpy's global state (which made these differ)."""
    form = load_formulation(find_formulation("ch5-wind-w7-noisy"))
    a = simulate(form, "greedy-pred", seed=0, duration=120)
    np.random.seed(12345)  # noqa: NPY002 (the global state must not matter)
    b = simulate(form, "greedy-pred", seed=0, duration=120)
    np.testing.assert_array_equal(a.log.est_xy, b.log.est_xy)
    np.testing.assert_array_equal(a.log.uav, b.log.uav)
