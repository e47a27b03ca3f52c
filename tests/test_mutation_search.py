"""A*'s relaxed cost-to-go and the scene pruning, against plain loops written here
(issue 18, mutation testing).

``reach_heuristic`` (thesis 5.4.1) documents its bound term by term: a UAV at p, at depth
j ahead of d, is within r = v·(j − d + 1)·δT of p, and each criterion is bounded below over
that disc. The admissibility and A*-vs-enumeration tests (tests/test_search.py) catch a
bound that is too tight; a bound looser than documented keeps A* optimal but slower, so it
is pinned here by evaluating the documented formulas one node, one depth and one obstacle
at a time. ``Scene.near`` documents which obstacles cannot contribute; the sub-scene it
returns is checked against that criterion obstacle by obstacle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpctrack.costs.thesis import CostOptions, Scene, depth_weights
from mpctrack.planners.search import reach_heuristic


def relu(z: float) -> float:
    return max(z, 0.0)


def documented_bound(opts: CostOptions, scene: Scene, targets: np.ndarray, weights: np.ndarray,
                     step: float, partners: list[np.ndarray], w_ov: float, p: np.ndarray,
                     d: int) -> float:
    """h(p, d) as reach_heuristic's docstring states it, one term at a time."""
    r_cr = scene.nfz_margin if opts.r_cr is None else opts.r_cr
    total = 0.0
    for j in range(d, len(weights)):
        r = step * (j - d + 1)
        t = targets[j]
        dist = math.dist(p, t)
        lb = opts.w_e * (relu(opts.r_min - dist - r) + relu(dist - r - opts.r_max + opts.eps))
        if opts.w_track > 0:
            lb += opts.w_track * relu(abs(dist - opts.track_distance) - r)
        if opts.w_o > 0:
            lb += opts.w_o * sum(relu(r_cr + ri - math.dist(p, ci) - r) ** 2
                                 for ci, ri in zip(scene.nfz_centers, scene.nfz_radii,
                                                   strict=True))
        if opts.w_sh > 0:
            for ci in scene.occ_centers:
                s = (opts.c1 + 1) / opts.c1 * ci - p / opts.c1  # eq. 5.4
                lb += opts.w_sh * relu(opts.r_sh - math.dist(t, s) - r / opts.c1) ** 2
        if w_ov > 0:
            for q in partners:
                a, b = p - t, q[j] - t
                if r >= np.linalg.norm(a):
                    continue  # the disc holds the target: any bearing, J_ov ≥ 0
                cos = float(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
                gamma = min(math.acos(max(-1.0, min(1.0, cos)))
                            + math.asin(r / np.linalg.norm(a)), math.pi)
                lb += w_ov * relu((0.5 * (1 + math.cos(gamma))) ** 2 - 1e-9)
        total += weights[j] * lb
    return total


def check_problem(seed: int, low_weights: bool = False) -> None:
    """A random problem with every term active (range band, tracking, NFZs, shadows,
    overlap with a partner): h equals the documented bound at random nodes of every depth.
    ``low_weights``: every weight below 1 (a term must count at any positive weight)."""
    rng = np.random.default_rng([18, 5, seed])
    n = int(rng.integers(3, 6))
    scene = Scene(nfz_centers=rng.uniform(-120, 120, (3, 2)), nfz_radii=rng.uniform(10, 30, 3),
                  occ_centers=rng.uniform(-100, 100, (4, 2)), occ_radii=np.full(4, 10.0),
                  nfz_margin=float(rng.uniform(5, 25)))
    r_cr = None if seed % 2 else float(rng.uniform(5, 30))
    hi = 0.9 if low_weights else 5.0
    opts = CostOptions(r_min=20.0, r_max=70.0, eps=5.0, r_sh=float(rng.uniform(20, 60)),
                       w_e=float(rng.uniform(0.3, hi)), w_o=float(rng.uniform(0.3, hi)),
                       w_sh=float(rng.uniform(0.3, hi)), c1=float(rng.uniform(2, 4)),
                       w_track=0.0 if seed < 2 else float(rng.uniform(0.1, hi)), r_cr=r_cr,
                       alpha=float(rng.uniform(0.7, 1.0)))
    targets = rng.uniform(-60, 60, 2) + np.cumsum(rng.uniform(-12, 12, (n, 2)), axis=0)
    partners = [targets + rng.uniform(-60, 60, (n, 2))] if seed != 3 else []
    w_ov = 0.0 if seed == 3 else float(rng.uniform(0.3, 0.9) if low_weights
                                       else rng.uniform(10, 50))
    weights = depth_weights(n, opts.alpha)
    step = float(rng.uniform(5, 30))
    h = reach_heuristic(opts, scene, targets, weights, step, partners, w_ov)
    pos = rng.uniform(-150, 150, (40, 2))
    pos[:5] = targets[rng.integers(0, n, 5)] + rng.uniform(-3, 3, (5, 2))  # near the target
    depth = rng.integers(0, n + 1, 40)  # n: nothing left to go
    got = h(pos, depth)
    want = [documented_bound(opts, scene, targets, weights, step, partners, w_ov, p, int(d))
            for p, d in zip(pos, depth, strict=True)]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    assert np.all(got[depth == n] == 0.0) and np.count_nonzero(got) > 10


@pytest.mark.parametrize("seed", range(6))
def test_reach_heuristic_is_the_documented_bound(seed: int) -> None:
    check_problem(seed)
    if seed >= 4:
        check_problem(seed, low_weights=True)


def test_reach_heuristic_overlap_edge_cases() -> None:
    """The overlap bound where its guards matter: a partner without a weight adds
    nothing; a partner 1 mm from the target; bearings (anti)parallel, whose cosine rounds
    a few ulp outside [−1, 1]; the disc's edge exactly on the target (r = |p − t|: 0)."""
    opts = CostOptions(r_min=20.0, r_max=70.0, eps=5.0)
    weights = depth_weights(2, 1.0)
    zero = np.zeros((2, 2))
    a = np.array([-48.34723644714709, 31.327023920027244])  # with b = ±9.128…·a, the
    s = 9.171177984138357  # computed cosine is ∓1.0000000000000002 (found by search)
    cases = [  # (partner positions per depth, w_ov, UAV position, depth)
        ([zero + [40.0, 40.0]], None, np.array([80.0, 0.0]), 0),  # default weight: none
        ([zero + [1e-3, 0.0]], 30.0, np.array([60.0, 35.0]), 1),
        ([zero - s * a], 30.0, a, 1),  # opposite sides: J_ov = 0, not NaN
        ([zero + s * a], 30.0, a, 1),  # same bearing
        ([zero + [30.0, 30.0]], 30.0, np.array([30.0, 0.0]), 0),  # r = 2·15 = |p − t|
    ]
    for partners, w_ov, p, d in cases:
        args = () if w_ov is None else (w_ov,)
        h = reach_heuristic(opts, Scene(), zero, weights, 15.0, partners, *args)
        got = h(p[None], np.array([d]))
        want = documented_bound(opts, Scene(), zero, weights, 15.0, partners, w_ov or 0.0,
                                p, d)
        np.testing.assert_allclose(got, [want], rtol=1e-9, atol=1e-12)
    a3, b = a[None, None], s * a  # as the heuristic computes it: (B, N, 2) and (N, 2)
    cos = np.sum(a3 * b[None], axis=2) / (np.linalg.norm(a3, axis=2)
                                          * np.linalg.norm(b[None], axis=1)[None])
    assert float(cos[0, 0]) > 1.0  # the rounding the clip is there for


def test_reach_heuristic_without_obstacles_or_weights() -> None:
    """Terms whose weight is 0, or whose scene holds no obstacle, add nothing."""
    targets = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    weights = depth_weights(3, 1.0)
    pos = np.array([[200.0, 0.0], [5.0, 0.0], [0.0, 90.0]])
    d = np.array([0, 1, 2])
    bare = CostOptions(r_min=20.0, r_max=70.0, eps=5.0, w_o=0.0, w_sh=0.0)
    scene = Scene(nfz_centers=np.array([[0.0, 60.0]]), nfz_radii=np.array([30.0]),
                  occ_centers=np.array([[100.0, 0.0]]), occ_radii=np.array([10.0]),
                  nfz_margin=20.0)
    h0 = reach_heuristic(bare, scene, targets, weights, 15.0)(pos, d)
    h1 = reach_heuristic(bare, Scene(), targets, weights, 15.0)(pos, d)
    want = [documented_bound(bare, Scene(), targets, weights, 15.0, [], 0.0, p, int(k))
            for p, k in zip(pos, d, strict=True)]
    np.testing.assert_allclose(h0, want, atol=1e-12)
    np.testing.assert_allclose(h1, want, atol=1e-12)
    full = CostOptions(r_min=20.0, r_max=70.0, eps=5.0)
    h2 = reach_heuristic(full, Scene(), targets, weights, 15.0)(pos, d)
    np.testing.assert_allclose(h2, want, atol=1e-12)  # the scene is empty
    h3 = reach_heuristic(full, scene, targets, weights, 15.0)(pos, d)
    assert h3[2] > h0[2]  # (0, 90) lies in the NFZ's blanket


@pytest.mark.parametrize("seed", range(4))
def test_scene_near_keeps_exactly_the_obstacles_that_can_contribute(seed: int) -> None:
    """An NFZ is kept iff |c − p| < R_cr + R_i + reach (eq. 5.1 is 0 beyond); an occluder
    iff min over targets |o − t| − (|o − p| + reach)/c1 < R_sh (eq. 5.5 is 0 otherwise);
    everything else of the scene is unchanged."""
    rng = np.random.default_rng([18, 6, seed])
    big = Scene(nfz_centers=rng.uniform(-600, 600, (30, 2)), nfz_radii=rng.uniform(20, 60, 30),
                occ_centers=rng.uniform(-600, 600, (60, 2)), occ_radii=rng.uniform(5, 15, 60),
                bounds=np.array([-700.0, -700, 700, 700]), nfz_margin=12.0)
    kept_nfz = kept_occ = 0
    for _ in range(10):
        p = rng.uniform(-400, 400, 2)
        t = p + rng.uniform(-150, 150, (int(rng.integers(1, 5)), 2))
        reach, r_cr, r_sh, c1 = (float(rng.uniform(50, 250)), float(rng.uniform(5, 30)),
                                 float(rng.uniform(20, 60)), float(rng.uniform(2, 4)))
        sub = big.near(p, reach, t, r_cr, r_sh, c1)
        nfz = [k for k in range(30)
               if math.dist(big.nfz_centers[k], p) < r_cr + big.nfz_radii[k] + reach]
        occ = [k for k in range(60)
               if min(math.dist(big.occ_centers[k], tk) for tk in t)
               - (math.dist(big.occ_centers[k], p) + reach) / c1 < r_sh]
        np.testing.assert_array_equal(sub.nfz_centers, big.nfz_centers[nfz])
        np.testing.assert_array_equal(sub.nfz_radii, big.nfz_radii[nfz])
        np.testing.assert_array_equal(sub.occ_centers, big.occ_centers[occ])
        np.testing.assert_array_equal(sub.occ_radii, big.occ_radii[occ])
        assert sub.nfz_margin == big.nfz_margin
        np.testing.assert_array_equal(sub.bounds, big.bounds)
        kept_nfz += len(nfz)
        kept_occ += len(occ)
        assert len(nfz) < 30 and len(occ) < 60
    assert kept_nfz > 0 and kept_occ > 0
    empty = Scene(nfz_centers=big.nfz_centers, nfz_radii=big.nfz_radii).near(
        np.zeros(2), 100.0, np.zeros((1, 2)), 10.0, 30.0, 3.0)
    assert len(empty.occ_radii) == 0 and empty.occ_centers.shape == (0, 2)
    one_target = big.near(np.zeros(2), 100.0, np.array([5.0, 5.0]), 10.0, 30.0, 3.0)
    assert one_target.occ_centers.shape[1] == 2  # a single (2,) target position
