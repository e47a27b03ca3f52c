"""Predictors (thesis 5.4.2) on hand-built road graphs; stealthy and evasive targets."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

import mpctrack
from mpctrack.costs.thesis import Scene, TargetCostOptions, target_stage_cost
from mpctrack.dynamics.models import DubinsCar, arc_step
from mpctrack.interfaces import Observation
from mpctrack.sim.loop import make_target
from mpctrack.targets.prediction import (
    LastSeen,
    OffroadGreedy,
    PredictionOptions,
    RoadMidpoint,
    RoadModel,
    RoadPath,
    stealthy_choice,
    target_greedy,
)

# A crossroads at the origin: west arm 1 (where the target comes from), east 2, north 3,
# south 4; the arms end in a square ring (5–8), so there is no dead end.
NODES = [(0, 0), (-200, 0), (200, 0), (0, 200), (0, -200),
         (-200, 200), (200, 200), (200, -200), (-200, -200)]
EDGES = [(0, 1), (0, 2), (0, 3), (0, 4), (1, 5), (5, 3), (3, 6), (6, 2), (2, 7), (7, 4),
         (4, 8), (8, 1)]


def graph() -> nx.Graph:
    g = nx.Graph()
    for i, p in enumerate(NODES):
        g.add_node(i, pos=p)
    g.add_edges_from(EDGES)
    return g


POS = np.array(NODES, float)


def obs(target_xy, heading=0.0, uav_xy=(0.0, 150.0), age=0.0, speed=8.0) -> Observation:
    uavs = np.array([[*uav_xy, 0.0, 0.0]])
    return Observation(10.0, uavs, np.array([age == 0]), age == 0, np.array(target_xy, float),
                       heading, speed, 10.0 - age)


def test_stealthy_choice_is_eq_5_13() -> None:
    """The onward road whose waypoint is farthest from the UAV (eq. 5.13)."""
    uav = np.array([[0.0, 150.0]])
    # distances from (0, 150): east 250, north 50, south 350
    assert stealthy_choice([2, 3, 4], POS[[2, 3, 4]], uav) == 4
    assert stealthy_choice([2, 3, 4], POS[[2, 3, 4]], np.array([[0.0, -150.0]])) == 3
    # two UAVs: the distance to the nearer one counts
    two = np.array([[0.0, 150.0], [0.0, -190.0]])
    assert stealthy_choice([2, 3, 4], POS[[2, 3, 4]], two) == 2


def test_midpoint_between_target_and_following_waypoint() -> None:
    road = RoadModel(graph(), POS)
    nodes_only = RoadMidpoint(road, margin=15.0, spacing=None)
    times = np.arange(1.0, 4.0)
    # on the west arm, heading east: the following waypoint is the crossroads
    np.testing.assert_allclose(nodes_only.predict(obs((-100.0, 0.0)), times),
                               np.tile([-50.0, 0.0], (3, 1)))
    # roads discretised every 50 m: the waypoint 50 m further on
    spaced = RoadMidpoint(RoadModel(graph(), POS), margin=15.0, spacing=50.0)
    np.testing.assert_allclose(spaced.aim_point(obs((-100.0, 0.0))), [-75.0, 0.0])


def test_waypoint_switching_at_a_decision_waypoint() -> None:
    """Within the margin of the crossroads, the next waypoint lies on the stealthy road."""
    road = RoadModel(graph(), POS)
    mid = RoadMidpoint(road, margin=15.0, spacing=50.0)
    # UAV north: the target is expected to go south; first waypoint 50 m down that road
    np.testing.assert_allclose(mid.aim_point(obs((-10.0, 0.0))), [-5.0, -25.0])
    # the guess is kept while the target stays on this edge, even if the UAV moves south
    np.testing.assert_allclose(mid.aim_point(obs((-8.0, 0.0), uav_xy=(0.0, -150.0))),
                               [-4.0, -25.0])
    # seen on another edge: guesses are forgotten
    mid.aim_point(obs((0.0, -60.0), heading=-math.pi / 2))
    np.testing.assert_allclose(mid.aim_point(obs((-10.0, 0.0), uav_xy=(0.0, -150.0))),
                               [-5.0, 25.0])


def test_simple_waypoint_switch() -> None:
    """At a node of degree 2 (node 5, the ring corner) the only onward road is taken."""
    road = RoadModel(graph(), POS)
    mid = RoadMidpoint(road, margin=15.0, spacing=None)
    # on edge 1 → 5 heading north, 5 m before node 5: next waypoint is node 3 at (0, 200)
    np.testing.assert_allclose(mid.aim_point(obs((-200.0, 195.0), heading=math.pi / 2)),
                               [-100.0, 197.5])
    # node 1 has degree 3 (0, 5, 8): a decision waypoint; from 0 the stealthy road is 8
    np.testing.assert_allclose(mid.aim_point(obs((-195.0, 0.0), heading=math.pi)),
                               [-197.5, -100.0])


def test_dead_reckoning_moves_a_stale_sighting_along_the_road() -> None:
    road = RoadModel(graph(), POS)
    mid = RoadMidpoint(road, margin=15.0, spacing=None, dead_reckon=True)
    # seen 5 s ago at (−100, 0) driving east at 8 m/s → now at (−60, 0); waypoint node 0
    np.testing.assert_allclose(mid.aim_point(obs((-100.0, 0.0), age=5.0)), [-30.0, 0.0])
    capped = RoadMidpoint(RoadModel(graph(), POS), 15.0, None, dead_reckon=True, max_age=2.0)
    np.testing.assert_allclose(capped.aim_point(obs((-100.0, 0.0), age=5.0)), [-42.0, 0.0])
    # the thesis's midpoint ignores the age
    plain = RoadMidpoint(RoadModel(graph(), POS), 15.0, None)
    np.testing.assert_allclose(plain.aim_point(obs((-100.0, 0.0), age=5.0)), [-50.0, 0.0])


def test_road_path_drives_through_the_crossroads() -> None:
    path = RoadPath(RoadModel(graph(), POS))
    # 20 m before the crossroads at 8 m/s, UAV north: after 5 s, 20 m down the south road
    out = path.predict(obs((-20.0, 0.0)), np.array([1.0, 2.5, 5.0]))
    np.testing.assert_allclose(out, [[-12.0, 0.0], [0.0, 0.0], [0.0, -20.0]], atol=1e-9)


def test_last_seen_and_its_dead_reckoning() -> None:
    times = np.arange(1.0, 5.0)
    o = obs((10.0, 20.0), heading=math.pi / 2, age=3.0, speed=4.0)
    np.testing.assert_allclose(LastSeen().predict(o, times), np.tile([10.0, 20.0], (4, 1)))
    np.testing.assert_allclose(LastSeen(True).predict(o, times)[0], [10.0, 32.0])
    bounded = LastSeen(True, np.array([-50.0, -50.0, 50.0, 25.0]))
    np.testing.assert_allclose(bounded.predict(o, times)[0], [10.0, 25.0])


SCENE = Scene(occ_centers=np.array([[60.0, 0.0], [-40.0, 70.0]]), occ_radii=np.array([12.0, 12.0]),
              bounds=np.array([-300.0, -300.0, 300.0, 300.0]))
CAR = DubinsCar(0.0, 7.0, math.radians(30.0))


def test_target_greedy_matches_a_loop() -> None:
    cost = TargetCostOptions()
    state = np.array([0.0, 0.0, 0.3, 7.0])
    uav = np.array([[-100.0, -20.0]])
    omega, path, best = target_greedy(state, uav, SCENE, cost, CAR, 8, 1.0, 7)
    ref = []
    for w in np.linspace(-CAR.turn_rate_max, CAR.turn_rate_max, 7):
        x, y, th, total = 0.0, 0.0, 0.3, 0.0
        for _ in range(8):
            x1, y1, th1 = arc_step(x, y, th, w, 7.0, 1.0)
            total += float(target_stage_cost(np.array(x1), np.array(y1), np.array(th1),
                                             np.array(th), uav, SCENE, cost))
            x, y, th = x1, y1, th1
        ref.append((total, abs(w), w))
    ref_total, _, ref_w = min(ref)
    assert best == pytest.approx(ref_total, rel=1e-9)
    assert omega == pytest.approx(ref_w)
    assert path.shape == (8, 2)


def test_offroad_prediction_follows_the_greedy_target_model() -> None:
    opts = PredictionOptions(steps=8, step_s=1.0, turn_values=7)
    pred = OffroadGreedy(SCENE, CAR, opts)
    o = Observation(5.0, np.array([[-100.0, -20.0, 0.0, 0.0]]), np.array([True]), True,
                    np.array([0.0, 0.0]), 0.3, 7.0, 5.0)
    out = pred.predict(o, np.array([1.0, 2.0, 4.0, 8.0, 12.0]))
    omega, path, _ = target_greedy(np.array([0.0, 0.0, 0.3, 7.0]), o.uavs[:, :2], SCENE,
                                   opts.target_cost, CAR, 8, 1.0, 7)
    np.testing.assert_allclose(out[:4], path[[0, 1, 3, 7]], atol=1e-9)
    np.testing.assert_allclose(out[4], path[7], atol=1e-9)  # held beyond M steps


# -------------------------------------------------------------------- behaviours
def crossroads_formulation(tmp_path, behaviour: str, extra: str = "") -> mpctrack.Formulation:
    nodes = ", ".join(f"[{x:.1f}, {y:.1f}]" for x, y in NODES)
    edges = ", ".join(f"[{a}, {b}]" for a, b in EDGES)
    text = f"""
[sim]
dt = 0.5
duration = 60.0
[world]
bounds = [-300.0, -300.0, 300.0, 300.0]
[world.roads]
nodes = [{nodes}]
edges = [{edges}]
[[uav]]
position = [0.0, 150.0]
speed = 15.0
altitude = 50.0
bank_max_deg = 35.0
[target]
behaviour = "{behaviour}"
position = [-200.0, 0.0]
speed = 8.0
{extra}
"""
    path = tmp_path / "cross.toml"
    path.write_text(text)
    return mpctrack.load_formulation(path)


def test_road_stealthy_takes_the_road_farthest_from_the_uav(tmp_path) -> None:
    form = crossroads_formulation(tmp_path, "road-stealthy")
    target = make_target(form, np.random.default_rng(0))
    target.uavs = np.array([[0.0, 150.0, 0.0, 0.0]])
    assert target.choose(0, 1) == 4
    target.uavs = np.array([[0.0, -150.0, 0.0, 0.0]])
    assert target.choose(0, 1) == 3
    assert target.choose(1, 0) == 5  # node 1 (degree 3): 5 is farther from (0, −150)
    assert target.choose(5, 1) == 3  # node 5 (degree 2): not a decision
    assert target.decisions == 3


def test_road_stealthy_drives_past_the_crossroads_away_from_the_uav(tmp_path) -> None:
    form = crossroads_formulation(tmp_path, "road-stealthy", "[target.options]\nstart_node = 1")
    target = make_target(form, np.random.default_rng(0))
    target.vehicle.node_from, target.vehicle.node_to, target.vehicle.s = 1, 0, 0.0
    uav = np.array([[0.0, 150.0, 0.0, 0.0]])
    for _ in range(60):  # 30 s at 8 m/s: 240 m, through the crossroads
        target.act(0.0, uav)
        target.advance(0.5)
    assert target.state[1] < -30.0 and abs(target.state[0]) < 1e-6


def test_offroad_evasive_hides_and_stays_in_bounds() -> None:
    form = mpctrack.load_formulation(mpctrack.find_formulation("ch5-offroad"))
    res = mpctrack.simulate(form, "greedy-none", seed=0, duration=240.0)
    x0, y0, x1, y1 = form.world.bounds
    t = res.log.target
    assert np.all((t[:, 0] >= x0) & (t[:, 0] <= x1) & (t[:, 1] >= y0) & (t[:, 1] <= y1))
    assert res.metrics["nfz_incursions"] == 0
    # it does evade: the single UAV loses it some of the time
    assert res.metrics["visibility_ratio"] < 1.0


def test_offroad_evasive_turns_towards_a_shadow() -> None:
    """One dome between UAV and target side: the greedy target steers into its shadow."""
    scene = Scene(occ_centers=np.array([[0.0, 50.0]]), occ_radii=np.array([15.0]),
                  bounds=np.array([-500.0, -500.0, 500.0, 500.0]))
    cost = TargetCostOptions(w_in=1.0)
    # UAV south of the dome: the shadow centre is north of it, at (0, 50 + 150/3) = (0, 100)
    uav = np.array([[0.0, -100.0]])
    omega, path, _ = target_greedy(np.array([50.0, 100.0, math.pi, 5.0]), uav, scene, cost,
                                   CAR, 10, 1.0, 9)
    d_end = np.linalg.norm(path[-1] - [0.0, 100.0])
    straight = np.array([50.0 - 50.0, 100.0])
    assert d_end <= np.linalg.norm(straight - [0.0, 100.0]) + 1e-9
