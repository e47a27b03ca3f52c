"""The NFZ guard against an adversarial planner, sized by count (issue 18).

Claim (thesis 3.3.1; :mod:`mpctrack.planners.safety`): whatever bank a planner asks for,
a guarded aircraft whose escape circles start clear never enters a no-fly zone — with or
without a bank-rate limit (the roll-in to full bank is part of every escape).

Each world is drawn from a fixed seed (``numpy.random.default_rng([18, i])``), so the
same worlds run on every machine: ``MPCTRACK_GUARD_WORLDS`` of them (default 48 in CI;
the long profile, ``MPCTRACK_GUARD_WORLDS=1000``, is what README reports). Half the
worlds have a slow roll (10–30 °/s), where ignoring the roll-in matters most. The
clearance is checked independently of the guard: every flown arc is re-sampled with the
exact arc formula at 8 points per step.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.planners.reactive.guidance import l1_bank_to_point
from mpctrack.planners.safety import NFZGuard
from mpctrack.world.world import World

WORLDS = int(os.environ.get("MPCTRACK_GUARD_WORLDS", "48"))
MODES = ("nfz-seeker", "random", "hard-over")


def world_case(i: int) -> tuple[World, DubinsAircraft, np.ndarray, np.random.Generator, str]:
    """World ``i``: 1–6 circular zones, an aircraft, a start with clear escape circles."""
    rng = np.random.default_rng([18, i])
    k = int(rng.integers(1, 7))
    centers = rng.uniform(-400, 400, (k, 2))
    radii = rng.uniform(20, 90, k)
    world = World(np.array([-600.0, -600, 600, 600]), 0.0, centers, radii)
    speed = rng.uniform(10, 25)
    rate = None if i % 2 == 0 else math.radians(rng.uniform(10, 30))
    ac = DubinsAircraft(speed, 100.0, math.radians(rng.uniform(20, 45)), bank_rate_max=rate)
    start = np.zeros(2)
    for _ in range(1000):
        start = rng.uniform(-500, 500, 2)
        if world.nfz_clearance(start) > 2 * ac.rho_min + 3 * speed + 10:
            break
    heading = rng.uniform(-math.pi, math.pi)
    return world, ac, np.array([*start, heading, 0.0]), rng, MODES[i % 3]


def fly(world: World, ac: DubinsAircraft, state: np.ndarray, rng: np.random.Generator,
        mode: str, steps: int = 240, dt: float = 0.25) -> float:
    """Least clearance along the guarded flight (60 s), from 8 samples per arc."""
    guard = NFZGuard(world, ac, hold=0.5, dt=dt, buffer=1.0)
    worst, bank, side = math.inf, 0.0, 1.0
    frac = np.linspace(0.0, 1.0, 9)[1:]
    for k in range(steps):
        if k % 2 == 0:
            if mode == "nfz-seeker":  # steer at the nearest zone centre
                c = world.nfz_centers[np.argmin(np.linalg.norm(world.nfz_centers - state[:2],
                                                               axis=1))]
                cmd = l1_bank_to_point(state, ac.speed, c, 9.81, ac.bank_max)
            elif mode == "random":
                cmd = rng.uniform(-ac.bank_max, ac.bank_max)
            else:  # full bank one way, then the other: the roll-in at its longest
                if k % 40 == 0:
                    side = -side
                cmd = side * ac.bank_max
            bank, _ = guard.filter(state, cmd)
        samples = np.stack([ac.step_array(state, np.array(bank), dt * f) for f in frac])
        worst = min(worst, float(world.nfz_clearance(samples[:, :2]).min()))
        state = samples[-1]
    return worst


@pytest.mark.parametrize("part", range(4))
def test_guarded_flight_never_enters_a_zone(part: int) -> None:
    """``WORLDS`` fixed worlds (split in four parts), none entered."""
    bad = []
    for i in range(part, WORLDS, 4):
        world, ac, state, rng, mode = world_case(i)
        worst = fly(world, ac, state, rng, mode)
        if worst < 0.0:
            bad.append((i, mode, round(worst, 3)))
    assert not bad, f"worlds entered (index, mode, clearance m): {bad}"


def test_the_adversary_does_reach_the_zones() -> None:
    """Not vacuous: without the guard the NFZ seeker enters most of these worlds."""
    entered = 0
    for i in range(0, 12, 3):
        world, ac, state, _, _ = world_case(i)
        for _ in range(240):
            c = world.nfz_centers[np.argmin(np.linalg.norm(world.nfz_centers - state[:2],
                                                           axis=1))]
            state = ac.step_array(state, np.array(l1_bank_to_point(state, ac.speed, c, 9.81,
                                                                   ac.bank_max)), 0.25)
            if world.nfz_clearance(state[:2]) < 0:
                entered += 1
                break
    assert entered >= 3
