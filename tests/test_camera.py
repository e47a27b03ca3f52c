"""Cameras of thesis 3.1.2 against hand-computed geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpctrack.dynamics.camera import Camera, relative_geometry
from mpctrack.problem.schema import CameraConfig

UAV = np.array([0.0, 0.0, 0.0, 0.0])  # at the origin, heading east, wings level


def test_relative_geometry_signs():
    eta, l1, delta = relative_geometry(UAV, 100.0, np.array([0.0, 100.0]))
    assert eta == pytest.approx(math.pi / 2)  # target on the left: η > 0 (counter-clockwise)
    assert l1 == pytest.approx(100.0)
    assert delta == pytest.approx(math.pi / 4)


def test_disk():
    cam = Camera(CameraConfig(kind="disk", range=150.0))
    pts = np.array([[149.0, 0.0], [-149.0, 0.0], [0.0, 151.0]])
    assert cam.sees(np.repeat(UAV[None], 3, 0), 80.0, pts).tolist() == [True, True, False]


def test_poor_sideways_front_half_only():
    cam = Camera(CameraConfig(kind="poor-sideways", range=500.0))
    pts = np.array([[50.0, 0.0], [1.0, 100.0], [-1.0, 100.0], [-50.0, 0.0], [1.0, -100.0]])
    got = cam.sees(np.repeat(UAV[None], 5, 0), 80.0, pts)
    assert got.tolist() == [True, True, False, False, True]


def test_limited_fov_pan_tilt():
    # camera looking left (pan 90°), 40° lateral aperture, tilt 45° ± 10°
    cam = Camera(CameraConfig(kind="fov", range=500.0, pan=math.radians(90),
                              aperture=math.radians(40), tilt=math.radians(45),
                              aperture_v=math.radians(20)))
    h = 100.0
    left_45 = np.array([0.0, 100.0])  # δ = 45°, η = 90°
    left_far = np.array([0.0, 300.0])  # δ = 18°: outside 45 ± 10
    ahead = np.array([100.0, 0.0])  # η = 0: outside 90 ± 20
    left_skew = np.array([100 * math.tan(math.radians(15)), 100.0])  # η = 75°
    pts = np.array([left_45, left_far, ahead, left_skew])
    got = cam.sees(np.repeat(UAV[None], 4, 0), h, pts)
    assert got.tolist() == [True, False, False, True]


def test_image_coordinates_invert_eq_4_3_4_4():
    cfg = CameraConfig(kind="fov", pan=math.radians(60), tilt=math.radians(30), focal_length=800.0)
    cam = Camera(cfg)
    state = np.array([10.0, -5.0, 0.3, math.radians(12)])
    tgt = np.array([80.0, 60.0])
    x_f, y_f = cam.image_coordinates(state, 90.0, tgt)
    eta, l1, delta = relative_geometry(state, 90.0, tgt)
    # eq. 4.4: η = α − atan(x_f / f);  eq. 4.3: δ = atan(y_f/f) + β + φ sin η; eq. 4.2
    assert cfg.pan - math.atan(x_f / 800.0) == pytest.approx(eta)
    d = math.atan(y_f / 800.0) + cfg.tilt + state[3] * math.sin(eta)
    assert d == pytest.approx(delta)
    assert 90.0 / math.tan(d) == pytest.approx(l1)
