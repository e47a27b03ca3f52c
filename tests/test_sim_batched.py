"""Issue 26: the simulator's batched and gated work gives the plain per-tick loop's numbers.

The loop takes the flown arcs' NFZ clearances and the occluder clearances after the last
tick, in batches, and evaluates the line of sight only for UAVs whose camera sees the
target. Each is checked here, bit for bit, against the per-tick computation it replaced,
recomputed from the log.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.dynamics.models import arc_step, turn_rate
from mpctrack.sim import loop
from mpctrack.sim.build import aircraft_of, cameras_of


def arc_clearance(world, state, bank, ac, dt, w) -> float:
    """One flown arc's least NFZ clearance, as the loop took it at each tick before."""
    speed = ac.speed if w is None else ac.speed + float(np.hypot(*w))
    m = max(1, math.ceil(speed * dt / loop.ARC_SAMPLE_M))
    frac = np.linspace(0.0, 1.0, m + 1)
    x, y, _ = arc_step(state[0], state[1], state[2], turn_rate(bank, ac.speed, ac.g), ac.speed,
                       dt * frac)
    if w is not None:
        x, y = x + w[0] * dt * frac, y + w[1] * dt * frac
    return float(np.min(world.nfz_clearance(np.stack([x, y], axis=-1))))


# demo-arena: polygon NFZs and prisms; ch5-wind-w3-noisy: gusts (sample counts vary per tick)
# and a Kalman estimate; ch5-team-2uav with a short-sighted second UAV: one camera sees (and
# its sight may be blocked) while the other does not
@pytest.mark.parametrize("name, planner, changes", [
    ("demo-arena", "random-arcs", {}),
    ("ch5-wind-w3-noisy", "greedy-pred", {}),
    ("ch5-team-2uav", None, {"uav.1.camera.range": 20.0})])
def test_batched_clearances_and_gated_sight_are_the_per_tick_numbers(monkeypatch, name,
                                                                      planner, changes) -> None:
    monkeypatch.setattr(loop, "ARC_CHUNK", 7)  # many batches, ragged ends
    form = load_formulation(find_formulation(name)).override(changes)
    res = simulate(form, planner, seed=3, duration=40.0)
    log, world, dt = res.log, res.formulation.world, res.formulation.sim.dt
    aircraft, cameras = aircraft_of(res.formulation), cameras_of(res.formulation)
    altitude = np.array([u.altitude for u in res.formulation.uavs])
    windy = res.formulation.wind is not None and res.formulation.wind.active
    k_steps, n = log.visible.shape
    assert k_steps == round(40.0 / dt)
    seen_any = blocked_any = mixed = False
    for k in range(k_steps):
        sees_k = []
        for i, ac in enumerate(aircraft):
            bank = ac.applied_bank(log.uav[k, i, 3], log.bank_cmd[k, i], dt)
            w = log.wind[k, i] if windy else None
            if world.has_nfz:
                assert log.clearance[k, i] == arc_clearance(world, log.uav[k, i], bank, ac,
                                                            dt, w), (k, i)
            sees = bool(cameras[i].sees(log.uav[k, i], altitude[i], log.target[k, :2]))
            los = bool(world.line_of_sight(np.array([*log.uav[k, i, :2], altitude[i]]),
                                           log.target[k, :2]))
            assert log.visible[k, i] == (sees and los), (k, i)
            seen_any |= sees and los
            blocked_any |= sees and not los
            sees_k.append((sees, los))
        # one UAV's camera sees the target, its sight blocked, while another's does not
        mixed |= any(s and not v for s, v in sees_k) and not all(s for s, _ in sees_k)
        if world.n_occluders:
            np.testing.assert_array_equal(log.obstacle_clearance[k],
                                          world.occluder_clearance(log.uav[k, :, :2]))
    assert log.team_visible.tolist() == log.visible.any(axis=1).tolist()
    assert seen_any  # the check met a visible target
    if name == "demo-arena":
        assert blocked_any  # and an occluded one
    if n > 1:
        assert mixed
    if windy:  # the gusts gave arcs of more than one sample count
        speed = aircraft[0].speed + np.hypot(log.wind[:, 0, 0], log.wind[:, 0, 1])
        assert len(np.unique(np.ceil(speed * dt / loop.ARC_SAMPLE_M))) > 1


def test_arc_clearances_of_no_tick_and_of_one_tick() -> None:
    form = load_formulation(find_formulation("demo-arena"))
    res = simulate(form, "random-arcs", seed=0, duration=1.0)
    ac = aircraft_of(res.formulation)
    world = res.formulation.world
    empty = loop._arc_clearances(world, np.zeros((0, 1, 4)), np.zeros((0, 1)), ac, 0.2)
    assert empty.shape == (0, 1)
    one = loop._arc_clearances(world, res.log.uav[:1], res.log.bank_cmd[:1], ac,
                               res.formulation.sim.dt)
    want = arc_clearance(world, res.log.uav[0, 0], res.log.bank_cmd[0, 0], ac[0],
                         res.formulation.sim.dt, None)
    assert one.shape == (1, 1) and one[0, 0] == want



def test_arc_clearances_of_a_sub_sample_tick_and_another_gravity() -> None:
    """Two cases the closed loops above never meet, against the per-tick reference: a tick
    shorter than one sample spacing (one sample: the arc's two ends, not its middle) and an
    aircraft with another g (the turn rate is g·tan φ / V)."""
    import dataclasses

    from mpctrack.world.world import World

    # a disc NFZ 10 m north of the middle of a 0.4 m eastward tick: closest mid-tick
    world = World(bounds=np.array([-100.0, -100.0, 100.0, 100.0]),
                  nfz_centers=np.array([[0.0, 10.0]]), nfz_radii=np.array([5.0]))
    form = load_formulation(find_formulation("demo-arena"))
    ac = aircraft_of(form)[0]
    dt = 0.8 * loop.ARC_SAMPLE_M / ac.speed  # 0.4 m of path: one sample
    start = np.array([-0.2, 0.0, 0.0, 0.0])
    ends = loop._arc_clearances(world, start[None, None], np.zeros((1, 1)), (ac,), dt)
    assert ends[0, 0] == arc_clearance(world, start, 0.0, ac, dt, None)
    assert ends[0, 0] == pytest.approx(math.hypot(0.2, 10.0) - 5.0, abs=1e-9)  # not 5.0
    for bank, g in ((0.6, ac.g), (0.6, 3.7)):  # turning, on Earth and on Mars
        a = dataclasses.replace(ac, g=g)
        for tick in (dt, 7.3 * dt):
            got = loop._arc_clearances(world, start[None, None], np.array([[bank]]), (a,),
                                       tick)
            assert got[0, 0] == arc_clearance(world, start, bank, a, tick, None), (g, tick)
    ahead = World(bounds=world.bounds, nfz_centers=np.array([[40.0, 0.0]]),
                  nfz_radii=np.array([5.0]))  # the arc's end is its closest point
    earth, mars = (loop._arc_clearances(ahead, start[None, None], np.array([[0.6]]),
                                        (dataclasses.replace(ac, g=g),), 40 * dt)[0, 0]
                   for g in (ac.g, 3.7))
    assert earth > mars + 0.1  # the weaker turn (g 3.7) ends nearer the zone ahead
