"""Cameras of thesis 3.1.2: full-FOV disk, limited FOV, poor sideways visibility.

Geometry (thesis Fig. 4.1): for a UAV at (x, y, ψ) and altitude h and a ground target,
L1 is the ground distance, η the bearing of the target from the velocity vector
(counter-clockwise positive, wrapped to (−π, π]) and δ = atan(h / L1) its depression
angle below the horizon. The camera is roll-compensated (thesis 5.3.1), so visibility
depends on (η, δ, L1) only; the image coordinates of eq. 4.2–4.4 are available for a
camera with a focal length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpctrack.dynamics.xp import wrap_angle
from mpctrack.problem.schema import CameraConfig


def relative_geometry(
    uav_states: np.ndarray, altitude: np.ndarray | float, target_xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(η, L1, δ)`` of ground targets seen from UAVs; shapes broadcast over (...)."""
    s = np.asarray(uav_states, dtype=float)
    t = np.asarray(target_xy, dtype=float)
    dx = t[..., 0] - s[..., 0]
    dy = t[..., 1] - s[..., 1]
    l1 = np.hypot(dx, dy)
    eta = wrap_angle(np.arctan2(dy, dx) - s[..., 2])
    delta = np.arctan2(np.asarray(altitude, dtype=float), l1)
    return eta, l1, delta


@dataclass(frozen=True)
class Camera:
    """A camera with the capture zone of thesis Fig. 3.3."""

    cfg: CameraConfig

    @property
    def d_max(self) -> float:
        return self.cfg.range

    @property
    def half_aperture(self) -> float:
        """Half the lateral aperture about the pan axis; π/2 for ``poor-sideways``."""
        if self.cfg.kind == "poor-sideways":
            return math.pi / 2
        return self.cfg.aperture / 2

    def sees(
        self, uav_states: np.ndarray, altitude: np.ndarray | float, target_xy: np.ndarray
    ) -> np.ndarray:
        """True where the target is in the capture zone (line of sight not included)."""
        eta, l1, delta = relative_geometry(uav_states, altitude, target_xy)
        ok = l1 <= self.cfg.range
        if self.cfg.kind == "disk":
            return ok
        pan = 0.0 if self.cfg.kind == "poor-sideways" else self.cfg.pan
        ok &= np.abs(wrap_angle(eta - pan)) <= self.half_aperture + 1e-12
        if self.cfg.kind == "fov":
            ok &= np.abs(delta - self.cfg.tilt) <= self.cfg.aperture_v / 2 + 1e-12
        return ok

    def image_coordinates(
        self, uav_states: np.ndarray, altitude: np.ndarray | float, target_xy: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Image coordinates ``(x_f, y_f)`` of the target (inverse of thesis eq. 4.3–4.4).

        x_f = f·tan(α − η) (eq. 4.6); y_f = f·tan(δ − β − φ·sin η) from eq. 4.3 with the
        current bank φ (the state's 4th column).
        """
        if self.cfg.focal_length is None:
            raise ValueError("camera has no focal_length: image coordinates undefined")
        f = self.cfg.focal_length
        eta, _, delta = relative_geometry(uav_states, altitude, target_xy)
        bank = np.asarray(uav_states, dtype=float)[..., 3]
        x_f = f * np.tan(self.cfg.pan - eta)
        y_f = f * np.tan(delta - self.cfg.tilt - bank * np.sin(eta))
        return x_f, y_f
