"""NFZGuard: whatever the planner asks, a guarded UAV never enters a no-fly zone."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.planners.reactive.guidance import l1_bank_to_point
from mpctrack.planners.safety import NFZGuard
from mpctrack.world.world import World


@st.composite
def nfz_world(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    k = int(rng.integers(1, 7))
    centers = rng.uniform(-400, 400, (k, 2))
    radii = rng.uniform(20, 90, k)
    world = World(np.array([-600.0, -600, 600, 600]), 0.0, centers, radii)
    speed = rng.uniform(10, 25)
    ac = DubinsAircraft(speed, 100.0, math.radians(rng.uniform(20, 45)),
                        bank_rate_max=None if rng.random() < 0.5 else math.radians(30))
    # a start whose escape circles are clear: far enough from every zone
    for _ in range(1000):
        start = rng.uniform(-500, 500, 2)
        if world.nfz_clearance(start) > 2 * ac.rho_min + 3 * speed + 10:
            break
    heading = rng.uniform(-math.pi, math.pi)
    return world, ac, np.array([*start, heading, 0.0]), rng


FRACS = np.linspace(0, 1, 5)[1:]


@given(nfz_world(), st.sampled_from(["nfz-seeker", "random"]))
def test_guard_keeps_adversarial_planner_out(case, mode):
    world, ac, state, rng = case
    dt = 0.25
    guard = NFZGuard(world, ac, hold=0.5, dt=dt, buffer=1.0)
    worst = np.inf
    for k in range(400):  # 100 s
        if k % 2 == 0:
            if mode == "nfz-seeker":  # steer at the nearest zone centre
                c = world.nfz_centers[np.argmin(np.linalg.norm(world.nfz_centers - state[:2],
                                                               axis=1))]
                cmd = l1_bank_to_point(state, ac.speed, c, 9.81, ac.bank_max)
            else:
                cmd = rng.uniform(-ac.bank_max, ac.bank_max)
            bank, _ = guard.filter(state, cmd)
        # exact-ish clearance along the arc: fine sampling, the 4 sub-steps in one call
        # (element by element, the numbers of one step_array per sub-step); the last one
        # is the next state
        mid = ac.step_array(np.repeat(state[None], 4, axis=0), np.full(4, bank), dt * FRACS)
        worst = min(worst, float(world.nfz_clearance(mid[:, :2]).min()))
        state = mid[-1]
    assert worst >= 0.0, f"entered a NFZ (clearance {worst:.2f} m)"


def test_guard_is_transparent_far_from_zones():
    world = World(np.array([-1e4, -1e4, 1e4, 1e4]), 0.0, np.array([[5000.0, 5000.0]]),
                  np.array([50.0]))
    ac = DubinsAircraft(15.0, 100.0, math.radians(30))
    guard = NFZGuard(world, ac, hold=0.5, dt=0.1)
    assert guard.filter(np.array([0.0, 0.0, 0.0, 0.0]), 0.2) == (0.2, False)
