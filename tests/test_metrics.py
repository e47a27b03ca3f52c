"""Metrics of thesis 3.4.1 and 5.5.1 on hand-computed logs."""

from __future__ import annotations

import numpy as np
import pytest

from mpctrack.sim.metrics import compute_metrics, rising_edges


def test_hand_computed_log():
    # 10 steps of 0.5 s: seen, seen, lost×3, seen×4, lost
    vis = np.array([1, 1, 0, 0, 0, 1, 1, 1, 1, 0], bool)
    # one UAV; clearance dips below the 20 m flag margin twice and below 0 once
    clr = np.array([50, 30, 15, 12, 25, 40, 18, -2, 5, 30], float)[:, None]
    ms = np.array([1.0, 2.0, 3.0, 4.0, 100.0])
    m = compute_metrics(vis, clr, ms, dt=0.5, flag_margin=20.0, wall_s=0.25)
    assert m["visibility_ratio"] == pytest.approx(0.6)
    assert m["vis_loss_s"] == pytest.approx(2.0)
    assert m["flags"] == 2  # entries below 20 m at steps 2 and 6
    assert m["score"] == pytest.approx(100 * 2.0 / 5.0 + 2)
    assert m["nfz_incursions"] == 1
    assert m["min_nfz_clearance_m"] == pytest.approx(-2.0)
    assert m["decision_ms_median"] == pytest.approx(3.0)
    assert m["decision_ms_p95"] == pytest.approx(np.percentile(ms, 95))
    assert m["realtime_factor"] == pytest.approx(5.0 / 0.25)


def test_team_visibility_is_or_and_no_nfz():
    vis = np.array([[1, 0], [0, 0], [0, 1]], bool).any(axis=1)  # eq. 5.17
    m = compute_metrics(vis, np.full((3, 2), np.inf), np.zeros(0), 1.0, 10.0, 1.0)
    assert m["vis_loss_s"] == 1.0
    assert m["min_nfz_clearance_m"] is None
    assert m["nfz_incursions"] == 0 and m["flags"] == 0


def test_rising_edges_counts_per_uav():
    f = np.array([[1, 0], [1, 1], [0, 1], [1, 0]], bool)
    assert rising_edges(f) == 3  # UAV0: starts True, re-enters at 3; UAV1: enters at 1


def test_thesis_flags_count_every_close_pass_of_any_obstacle():
    """5.5.1: a flag "for every time the UAV comes too close to an obstacle"."""
    vis = np.array([1, 0, 0, 1, 1, 1, 1, 1, 1, 1], bool)
    nfz = np.array([50, 15, 30, 30, 30, 30, 30, 30, 30, 30], float)[:, None]  # one NFZ pass
    occ = np.array([40, 40, 10, 5, 40, 12, 40, 40, 19, 19], float)[:, None]  # three passes
    m = compute_metrics(vis, nfz, np.ones(3), dt=1.0, flag_margin=20.0, wall_s=1.0,
                        obstacle_clearance=occ)
    assert m["flags"] == 1 and m["thesis_flags"] == 4
    assert m["lost_pct"] == pytest.approx(20.0)
    assert m["score"] == pytest.approx(21.0)
    assert m["score_thesis_flags"] == pytest.approx(24.0)


def test_team_metrics_split_what_the_partner_adds():
    from mpctrack.sim.metrics import team_metrics

    vis = np.array([[1, 0], [0, 1], [0, 0], [0, 1]], bool)
    uav = np.array([[[0, 0], [50, 0]], [[0, 0], [5, 0]], [[0, 0], [3, 0]], [[9, 0], [50, 0]]],
                   float)
    tgt = np.array([[10, 0], [10, 0], [10, 0], [10, 0]], float)
    m = team_metrics(vis, uav, tgt, dt=0.5)
    assert m["leader_lost_s"] == pytest.approx(1.5)
    assert m["partner_only_s"] == pytest.approx(1.0)
    assert m["partner_nearest_pct"] == pytest.approx(50.0)  # ticks 1 and 2 (5, 7 m vs 10)
    assert team_metrics(vis[:, :1], uav[:, :1], tgt, 0.5) == {}
