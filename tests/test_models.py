"""Dynamics of thesis 3.1–3.2: exact arcs, ρ_min, bank limits, numpy ≡ CasADi."""

from __future__ import annotations

import math

import casadi
import networkx as nx
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from mpctrack.dynamics.models import DubinsAircraft, DubinsCar, RoadVehicle, arc_step
from mpctrack.dynamics.xp import CASADI


def test_full_turn_at_bank_max_closes_on_rho_min_circle():
    ac = DubinsAircraft(speed=15.0, altitude=100.0, bank_max=math.radians(30))
    rho = ac.rho_min
    assert rho == pytest_approx(15.0**2 / (9.81 * math.tan(math.radians(30))))
    period = 2 * math.pi / ac.omega_max
    n = 400
    s = np.array([0.0, 0.0, 0.0, 0.0])
    pts = [s[:2].copy()]
    for _ in range(n):
        s = ac.step_array(s, np.array(ac.bank_max), period / n)
        pts.append(s[:2].copy())
    pts = np.array(pts)
    # φ > 0 turns right: heading 0 (east) ⇒ centre at (0, −ρ)
    r = np.linalg.norm(pts - np.array([0.0, -rho]), axis=1)
    assert np.allclose(r, rho, atol=1e-9)
    assert np.allclose(pts[-1], pts[0], atol=1e-8)  # closes on itself


def pytest_approx(x):
    import pytest

    return pytest.approx(x, rel=1e-12)


@given(st.floats(-1.5, 1.5), st.floats(-0.5, 0.5), st.floats(0.01, 3.0), st.floats(1, 40))
def test_arc_step_matches_fine_integration(psi, omega, dt, v):
    x, y, p = arc_step(0.0, 0.0, psi, omega, v, dt)
    # reference: RK4 on the ODE with many small steps
    state = np.array([0.0, 0.0, psi])
    h = dt / 2000

    def f(s):
        return np.array([v * np.cos(s[2]), v * np.sin(s[2]), omega])

    for _ in range(2000):
        k1 = f(state)
        k2 = f(state + h / 2 * k1)
        k3 = f(state + h / 2 * k2)
        k4 = f(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose([x, y, p], state, atol=1e-7)


@given(st.floats(-3, 3), st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(0.05, 2.0))
def test_numpy_and_casadi_models_agree(psi, bank_now, bank_cmd, dt):
    ac = DubinsAircraft(12.0, 80.0, math.radians(35), bank_rate_max=math.radians(20))
    ref = ac.step(1.0, 2.0, psi, bank_now, bank_cmd, dt)
    sx = casadi.SX.sym("s", 5)
    expr = ac.step(sx[0], sx[1], sx[2], sx[3], sx[4], dt, xp=CASADI)
    fn = casadi.Function("f", [sx], [casadi.vertcat(*expr)])
    got = np.array(fn([1.0, 2.0, psi, bank_now, bank_cmd])).ravel()
    assert np.allclose(got, ref, atol=1e-12)


def test_bank_limits_and_rate():
    ac = DubinsAircraft(10.0, 80.0, math.radians(30), bank_rate_max=math.radians(10))
    # command beyond the bound is clipped; rate limit moves at most 10°/s
    assert ac.applied_bank(0.0, math.radians(80), 1.0) == pytest_approx(math.radians(10))
    assert ac.applied_bank(math.radians(25), math.radians(80), 1.0) == pytest_approx(
        math.radians(30))
    free = DubinsAircraft(10.0, 80.0, math.radians(30))
    assert free.applied_bank(0.0, -2.0, 0.1) == pytest_approx(-math.radians(30))


def test_positive_bank_turns_right():
    ac = DubinsAircraft(10.0, 80.0, math.radians(30))
    s = ac.step_array(np.zeros(4), np.array(0.3), 1.0)
    assert s[2] < 0 and s[1] < 0  # heading decreases (clockwise), drifts to −y


def test_dubins_car_clips_controls():
    car = DubinsCar(speed_min=1.0, speed_max=5.0, turn_rate_max=0.2)
    x, y, th, v = car.step(0.0, 0.0, 0.0, 10.0, 1.0, 1.0)
    assert v == 5.0 and th == pytest_approx(0.2)


def test_road_vehicle_follows_edges_and_turns_at_nodes():
    pos = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 50.0]])
    g = nx.Graph([(0, 1), (1, 2)])
    rv = RoadVehicle(pos, 0, 1)
    calls = []

    def choose(node, prev):
        calls.append((node, prev))
        return [n for n in g.neighbors(node) if n != prev][0] if g.degree(node) > 1 else prev

    rv.advance(120.0, choose)
    assert calls == [(1, 0)]
    assert np.allclose(rv.xy, [100.0, 20.0])
    assert rv.heading == pytest_approx(math.pi / 2)
    rv.advance(40.0, choose)  # reaches the dead end at node 2, U-turns
    assert np.allclose(rv.xy, [100.0, 40.0])
