"""The NFZ guard's decisions against a reference written here (issue 18, mutation testing).

:class:`~mpctrack.planners.safety.NFZGuard` (thesis 3.3.1, Fig. 5.2) accepts a bank
command when, after holding it for one decision period, a full-bank escape circle (left or
right, entered through the roll-in) keeps a clearance of at least the buffer plus half the
sample spacing — less the worst gust drift owed at each sample; otherwise it flies the
admissible bank closest to it, or the least bad one. The reference below states that rule
as a plain loop over candidates and steps, the arcs integrated here in closed form, without
the guard's far-away shortcut; the tests compare the guard's choice with it in random
states near zones, in still air and in wind. A second part builds the guard the way
planners do (:func:`make_guard` from a formulation's context) and checks that it is the
guard of the formulation's aircraft, decision period, buffer and stated worst-case wind.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import mpctrack
from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.interfaces import Context
from mpctrack.planners.safety import GuardOptions, NFZGuard, guard_wind, guarded, make_guard
from mpctrack.problem.load import find_formulation
from mpctrack.sim.loop import aircraft_of
from mpctrack.world.world import World

N_LOOP = 24  # samples of the escape circle (planners/safety.py)


def reference_filter(world: World, ac: DubinsAircraft, hold: float, dt: float, buffer: float,
                     state: np.ndarray, cmd: float, wind: tuple[float, float] | None = None,
                     gust: float = 0.0, n_candidates: int = 9) -> tuple[float, bool, list]:
    """The guard's rule as a plain loop: ``(bank, overridden, slacks)``, the slacks being
    the clearance of each bank tried (the command first, then the grid by distance to it)
    less the margin. ``reference_filter.last`` keeps the banks and their clearances."""
    bm = ac.bank_max
    cmd = min(max(cmd, -bm), bm)
    if not world.has_nfz:
        return cmd, False, []
    n_hold = max(1, int(round(hold / dt)))
    t_roll = 0.0 if ac.bank_rate_max is None else 2 * bm / ac.bank_rate_max
    n_roll = math.ceil(t_roll / dt)
    loop_dt = 2 * math.pi / ac.omega_max / N_LOOP
    v = ac.speed
    if wind is not None or gust > 0:  # worst-case ground speed
        v += math.hypot(*(wind or (0.0, 0.0))) + gust
    margin = buffer + 0.5 * v * max(dt, loop_dt)  # half the sample spacing
    reference_filter.margin = margin

    wx, wy = wind or (0.0, 0.0)
    rate, g = ac.bank_rate_max, ac.g
    discs = list(zip(world.nfz_centers.tolist(), world.nfz_radii.tolist(), strict=True))

    def step(s: tuple, bank: float, h: float) -> tuple:
        """The exact arc under the (rate-limited) bank, plus the wind's drift (eq. 3.1)."""
        x, y, psi, phi = s
        bank = min(max(bank, -bm), bm)
        phi = bank if rate is None else phi + min(max(bank - phi, -rate * h), rate * h)
        w = -(g / ac.speed) * math.tan(phi)  # φ > 0 turns right
        if abs(w * h) < 1e-9:
            x, y = x + ac.speed * h * math.cos(psi), y + ac.speed * h * math.sin(psi)
        else:
            x += ac.speed / w * (math.sin(psi + w * h) - math.sin(psi))
            y -= ac.speed / w * (math.cos(psi + w * h) - math.cos(psi))
        return x + wx * h, y + wy * h, psi + w * h, phi

    def clearance(s: tuple, t: float) -> float:
        if world.nfz_polygons:
            d = float(world.nfz_clearance(np.array(s[:2])))
        else:
            d = min(math.hypot(s[0] - cx, s[1] - cy) - r for (cx, cy), r in discs)
        return d - gust * t

    def worst_of(bank: float) -> float:
        s, t, worst = tuple(float(x) for x in state), 0.0, math.inf
        for _ in range(n_hold):
            s, t = step(s, bank, dt), t + dt
            worst = min(worst, clearance(s, t))
        best = -math.inf
        for side in (-1.0, 1.0):
            e, te, w = s, t, math.inf
            for _ in range(n_roll):
                e, te = step(e, side * bm, dt), te + dt
                w = min(w, clearance(e, te))
            for _ in range(N_LOOP):
                e, te = step(e, side * bm, loop_dt), te + loop_dt
                w = min(w, clearance(e, te))
            best = max(best, w)
            if wx or wy:  # in a mean wind: turn this way into the wind, then hold it
                up = math.atan2(-wy, -wx)
                e, te, w, turning = s, t, math.inf, True
                for h in [dt] * n_roll + [loop_dt] * N_LOOP:
                    err = math.remainder(up - e[2], 2 * math.pi)
                    turning = turning and abs(err) > ac.omega_max * h
                    bank = side * bm if turning else math.atan(-ac.speed * err / (h * g))
                    e, te = step(e, bank, h), te + h
                    w = min(w, clearance(e, te))
                best = max(best, w)
        return min(worst, best)

    grid = np.linspace(-bm, bm, n_candidates)
    banks = [cmd] + sorted(grid.tolist(), key=lambda b: abs(b - cmd))  # stable: ties keep order
    clear = [worst_of(b) for b in banks]
    reference_filter.last = (banks, clear)
    for k, c in enumerate(clear):
        if c >= margin:
            return banks[k], k != 0, [c - margin for c in clear]
    k = int(np.argmax(clear))
    return banks[k], True, [c - margin for c in clear]


def random_world(rng: np.random.Generator) -> World:
    k = int(rng.integers(1, 5))
    return World(np.array([-500.0, -500, 500, 500]), 0.0, rng.uniform(-250, 250, (k, 2)),
                 rng.uniform(20, 80, k))


def near_state(world: World, ac: DubinsAircraft, rng: np.random.Generator, reach: float):
    """A state whose clearance is spread over [−5 m, 1.1·reach]: inside the band the guard
    checks, and a little beyond."""
    goal = rng.uniform(-5.0, 1.1 * reach)
    i = int(rng.integers(len(world.nfz_radii)))
    ang = rng.uniform(-math.pi, math.pi)
    xy = world.nfz_centers[i] + (world.nfz_radii[i] + goal) * np.array([math.cos(ang),
                                                                        math.sin(ang)])
    return np.array([*xy, rng.uniform(-math.pi, math.pi),
                     rng.uniform(-ac.bank_max, ac.bank_max)])


CASES = [  # (bank rate °/s or None, hold s, dt s, buffer m, wind (x, y) m/s, gust m/s)
    (None, 1.0, 0.2, 2.0, None, 0.0),
    (20.0, 1.0, 0.2, 2.0, None, 0.0),
    (10.0, 0.5, 0.25, 1.0, None, 0.0),
    (None, 0.1, 0.25, 3.0, None, 0.0),  # hold shorter than a step: held for one step
    (25.0, 1.0, 0.2, 2.0, (5.0, -3.0), 0.0),
    (None, 1.0, 0.2, 2.0, (-4.0, 2.0), 2.5),
    (15.0, 1.0, 0.2, 0.0, None, 0.8),  # gusts (under 1 m/s) in still mean air
    (30.0, 0.6, 0.2, 1.0, (2.0, 2.0), 1.5),  # banks up to 70° (over 1 rad)
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_guard_decides_as_the_reference(case: int) -> None:
    """Over 24 random states near zones and commands (some beyond the bank limit), the
    guard flies the bank the reference rule picks and flags an override exactly when it
    differs from the (clipped) command, and the clearance it computes for each bank tried
    is the reference's. Near-ties (a clearance within 1 µm of the margin) are skipped;
    there must still be overrides and accepted commands among the cases."""
    rate, hold, dt, buffer, wind, gust = CASES[case]
    rng = np.random.default_rng([18, 7, case])
    accepted = overridden = 0
    banks_deg = (55, 70) if case == len(CASES) - 1 else (20, 45)
    for w in range(3):
        world = random_world(rng)
        ac = DubinsAircraft(rng.uniform(12, 25), 100.0, math.radians(rng.uniform(*banks_deg)),
                            bank_rate_max=None if rate is None else math.radians(rate))
        guard = NFZGuard(world, ac, hold, dt, buffer, wind=wind, gust_max=gust)
        # in a mean wind the reach includes the upwind leg: draw states from its nearer half
        band = guard.reach if guard.upwind is None else 0.5 * guard.reach
        for _ in range(16):
            state = near_state(world, ac, rng, band)
            cmd = float(rng.uniform(-1.3, 1.3) * ac.bank_max)
            bank, flag = guard.filter(state, cmd)
            ref_bank, ref_flag, slack = reference_filter(world, ac, hold, dt, buffer, state,
                                                         cmd, wind, gust)
            # the clearance of each bank tried: over the hold, then the better escape circle
            tried, clear = reference_filter.last
            assert guard.margin == pytest.approx(reference_filter.margin, rel=1e-12)
            np.testing.assert_allclose(guard._min_clearance(state, np.array(tried)), clear,
                                       rtol=0, atol=1e-6)
            if any(abs(s) < 1e-6 for s in slack):
                continue
            assert bank == pytest.approx(ref_bank, abs=1e-12), (w, state, cmd, slack)
            assert flag == ref_flag
            accepted += not flag
            overridden += flag
    assert accepted >= 3 and overridden >= 3, (accepted, overridden)


def test_guard_defaults_and_a_world_without_zones() -> None:
    """The documented defaults (buffer 2 m, 9 candidates, still air) and the clip to
    ±bank_max, with and without zones."""
    rng = np.random.default_rng(1818)
    ac = DubinsAircraft(18.0, 100.0, math.radians(35), bank_rate_max=math.radians(20))
    open_world = World(np.array([-500.0, -500, 500, 500]))
    free = NFZGuard(open_world, ac, 1.0, 0.2)
    loop_dt = 2 * math.pi / ac.omega_max / N_LOOP
    assert free.margin == pytest.approx(2.0 + 0.5 * ac.speed * max(0.2, loop_dt))  # 2 m
    assert free.filter(np.zeros(4), 2.0) == (ac.bank_max, False)
    assert free.filter(np.zeros(4), -2.0) == (-ac.bank_max, False)
    assert free.filter(np.zeros(4), 0.1) == (0.1, False)
    checked = 0
    for _ in range(4):
        world = random_world(rng)
        guard = NFZGuard(world, ac, 1.0, 0.2)
        for _ in range(6):
            state = near_state(world, ac, rng, guard.reach)
            cmd = float(rng.uniform(-1.2, 1.2) * ac.bank_max)
            ref_bank, ref_flag, slack = reference_filter(world, ac, 1.0, 0.2, 2.0, state, cmd)
            if any(abs(s) < 1e-6 for s in slack):
                continue
            assert guard.filter(state, cmd) == (pytest.approx(ref_bank, abs=1e-12), ref_flag)
            checked += 1
    assert checked >= 20


@pytest.mark.parametrize("case", range(len(CASES)))
def test_the_shortcut_reach_is_the_farthest_an_escape_can_go(case: int) -> None:
    """The guard skips its check beyond ``reach`` + margin, reach being what the code
    states: the hold and the roll-in (2·φmax over the roll rate) at the speed v, a loop of
    diameter 2ρ_min, the buffer and one step; in wind, plus the worst-case drift (mean
    + 2·gust) over hold, roll, one step and the loop. (A smaller reach would skip checks
    the guard needs; a larger one only costs time.)"""
    rate, hold, dt, buffer, wind, gust = CASES[case]
    ac = DubinsAircraft(18.0, 100.0, math.radians(35),
                        bank_rate_max=None if rate is None else math.radians(rate))
    world = World(np.array([-900.0, -900, 900, 900]), 0.0, np.array([[0.0, 0.0]]),
                  np.array([50.0]))
    guard = NFZGuard(world, ac, hold, dt, buffer, wind=wind, gust_max=gust)
    t_roll = 0.0 if rate is None else 2 * ac.bank_max / ac.bank_rate_max
    want = ac.speed * (hold + t_roll) + 2 * ac.rho_min + buffer + ac.speed * dt
    if wind is not None or gust > 0:
        w = math.hypot(*(wind or (0.0, 0.0))) + gust
        horizon = hold + t_roll + dt + 2 * math.pi / ac.omega_max
        want += (w + gust) * horizon
    if wind is not None and math.hypot(*wind) > 0:  # the upwind leg: a loop's time straight
        want += ac.speed * 2 * math.pi / ac.omega_max - 2 * ac.rho_min
    assert guard.reach == pytest.approx(want, rel=1e-12)


def test_far_from_every_zone_the_command_is_flown_unchecked() -> None:
    """Beyond the guard's reach no zone can matter: the clipped command is flown as is,
    also a hard-over one (the reference agrees there, checking everything)."""
    ac = DubinsAircraft(20.0, 100.0, math.radians(30), bank_rate_max=math.radians(15))
    world = World(np.array([-900.0, -900, 900, 900]), 0.0, np.array([[0.0, 0.0]]),
                  np.array([50.0]))
    guard = NFZGuard(world, ac, 1.0, 0.2, 2.0)
    for d in (guard.reach + guard.margin + 1.0, 700.0):
        state = np.array([50.0 + d, 0.0, math.pi, 0.0])  # facing the zone
        for cmd in (0.0, ac.bank_max, -3.0):
            expect = max(-ac.bank_max, min(ac.bank_max, cmd))
            assert guard.filter(state, cmd) == (expect, False)
            assert reference_filter(world, ac, 1.0, 0.2, 2.0, state, cmd)[:2] == (expect, False)


# ------------------------------------------------------------- the guard planners build
def _context(name: str, uav: int = 0) -> Context:
    form = mpctrack.load_formulation(find_formulation(name))
    return Context(form, form.world, aircraft_of(form), (), np.random.default_rng(0), (uav,))


@pytest.mark.parametrize("name", ["ch5-road-simple", "ch5-wind-w7", "ch5-team-2uav"])
def test_make_guard_is_the_guard_of_the_formulation(name: str) -> None:
    """make_guard(ctx) decides like a guard built by hand from the formulation: its world,
    the commanded UAV's aircraft, one decision period held, the option's buffer and the
    formulation's stated worst-case wind (mean, plus gust_max only with turbulence)."""
    form = mpctrack.load_formulation(find_formulation(name))
    uavs = range(len(form.uavs))
    wind = form.wind
    windy = wind is not None and wind.active
    mean = wind.mean if windy else None
    gust = wind.gust_max if windy and wind.turbulence else 0.0
    rng = np.random.default_rng(18)
    for k in uavs:
        ctx = _context(name, k)
        opts = GuardOptions(guard_buffer=3.5)
        ac = ctx.aircraft[k]
        hold = form.sim.dt * form.sim.decide_every
        guard = make_guard(ctx, opts)
        assert isinstance(guard, NFZGuard) and guard.world is ctx.world
        assert make_guard(ctx, dataclasses.replace(opts, guard=False)) is None
        other = make_guard(_context(name, 0), opts, uav=k)  # uav= overrides the context's
        checked = 0
        for _ in range(12):
            state = near_state(form.world, ac, rng, 0.8 * guard.reach)
            cmd = float(rng.uniform(-1.2, 1.2) * ac.bank_max)
            ref_bank, ref_flag, slack = reference_filter(form.world, ac, hold, form.sim.dt,
                                                         3.5, state, cmd, mean, gust)
            if any(abs(s) < 1e-6 for s in slack):
                continue
            for g in (guard, other):
                bank, flag = g.filter(state, cmd)
                assert (bank, flag) == (pytest.approx(ref_bank, abs=1e-12), ref_flag)
                assert guarded(g, state, cmd) == (pytest.approx(ref_bank, abs=1e-12),
                                                  int(ref_flag))
            checked += 1
        assert checked >= 9


def test_guard_wind_states_the_worst_case() -> None:
    """No [wind] or a calm one: still air; mean wind alone: no gusts assumed; turbulence:
    the gust bound too."""
    base = mpctrack.load_formulation(find_formulation("ch5-wind-w7")).wind
    assert base.turbulence and base.gust_max > 0
    assert guard_wind(None) == {}
    assert guard_wind(dataclasses.replace(base, speed=0.0, turbulence=False)) == {}
    calm = guard_wind(dataclasses.replace(base, turbulence=False))
    assert calm == {"wind": base.mean, "gust_max": 0.0}
    assert guard_wind(base) == {"wind": base.mean, "gust_max": base.gust_max}
    gusty = dataclasses.replace(base, speed=0.0)  # turbulence in a calm mean wind
    assert guard_wind(gusty) == {"wind": (0.0, 0.0), "gust_max": base.gust_max}


def test_guarded_without_a_guard_flies_the_command() -> None:
    """No guard: the command as a float and no override; a guard: its choice, counted."""
    bank, n = guarded(None, np.zeros(4), np.float32(0.25))
    assert (bank, n) == (pytest.approx(0.25), 0) and type(bank) is float
    ac = DubinsAircraft(20.0, 100.0, math.radians(30))
    world = World(np.array([-500.0, -500, 500, 500]), 0.0, np.array([[60.0, 0.0]]),
                  np.array([40.0]))
    guard = NFZGuard(world, ac, 1.0, 0.2)
    state = np.array([0.0, 0.0, 0.0, 0.0])  # 20 m from the zone, flying at it
    bank, n = guarded(guard, state, 0.0)
    assert n == 1 and bank != 0.0 and type(n) is int
    assert (bank, True) == guard.filter(state, 0.0)
    far = np.array([-400.0, 0.0, 0.0, 0.0])
    assert guarded(guard, far, 0.125) == (0.125, 0)


@pytest.mark.parametrize("wind", [(7.0, 0.0), (0.0, -7.0), (0.6, 0.5)])
def test_upwind_escapes_in_winds_along_an_axis_and_in_light_wind(wind) -> None:
    """The upwind escapes exist for any mean wind, along either axis or light (< 1 m/s),
    and follow the wind when its heading error wraps past ±π (wind along +x: upwind is
    π): the guard's clearances equal the plain-loop reference's for states near zones."""
    rng = np.random.default_rng([18, 17, int(100 + 10 * wind[0]), int(100 + 10 * wind[1])])
    ac = DubinsAircraft(15.0, 80.0, math.radians(35))
    for _ in range(3):
        world = random_world(rng)
        guard = NFZGuard(world, ac, 1.0, 0.2, 2.0, wind=wind, gust_max=1.0)
        assert guard.upwind == pytest.approx(math.atan2(-wind[1], -wind[0]))
        for _ in range(6):
            state = near_state(world, ac, rng, 0.5 * guard.reach)
            reference_filter(world, ac, 1.0, 0.2, 2.0, state, 0.0, wind, 1.0)
            tried, clear = reference_filter.last
            np.testing.assert_allclose(guard._min_clearance(state, np.array(tried)), clear,
                                       rtol=0, atol=1e-6)
