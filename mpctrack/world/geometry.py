"""Small vectorised geometry helpers shared by the world, the costs and the games."""

from __future__ import annotations

from typing import Any

import numpy as np

from mpctrack.dynamics.xp import NP, Namespace, wrap_angle

__all__ = [
    "distances",
    "min_convex_quadratic",
    "nearest_distances",
    "point_segment_distance",
    "rounding_tol",
    "shadow_centre",
    "wrap_angle",
]


def min_convex_quadratic(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float
) -> np.ndarray:
    """Minimum of ``a·s² + b·s + c`` over ``s ∈ [lo, hi]`` for ``a ≥ 0`` (elementwise).

    The minimiser of a convex parabola on an interval is the vertex clipped to it; with
    ``a = 0`` the parabola is a line and the minimum sits at an end.
    """
    # elementwise throughout: the arguments broadcast in each operation (no copies made)
    a, b, c = np.asarray(a, float), np.asarray(b, float), np.asarray(c, float)
    convex = a > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        if convex.all():  # (the line of sight's quadratics) the vertex everywhere
            vertex = -b / (2.0 * a)
        else:
            vertex = np.where(convex, -b / (2.0 * np.where(convex, a, 1.0)),
                              np.where(b > 0, lo, hi))
    s = np.clip(vertex, lo, hi)
    return (a * s + b) * s + c


def rounding_tol(x: float) -> float:
    """The distance, m, beyond which float rounding cannot decide a line-of-sight test of
    points with coordinates |·| ≤ ``x``: 1e-6·(1 + x), far above the ≲ 200·2⁻⁵³·x² rounding
    of its quadratics (the prefilter of :meth:`~mpctrack.world.world.World.line_of_sight`,
    the razor-edge test of :class:`~mpctrack.games.board.ShadowPairs`)."""
    return 1e-6 * (1.0 + x)


def distances(c: np.ndarray, p: np.ndarray) -> np.ndarray:
    """|c_i − p| for points ``c`` (n, 2) and one point ``p`` (2,): the numbers of
    ``np.linalg.norm(c − p, axis=1)`` (the same products and sum) without its overhead,
    for code that runs every decision."""
    dx, dy = c[:, 0] - p[0], c[:, 1] - p[1]
    return np.sqrt(dx * dx + dy * dy)


def nearest_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """min_j |a_i − b_j| for ``a`` (n, 2), ``b`` (k ≥ 1, 2): the numbers of
    ``np.linalg.norm(a[:, None] − b[None], axis=2).min(axis=1)`` (the same products and
    sum; √ is monotone) without its (n, k, 2) temporaries."""
    dx = a[:, 0, None] - b[None, :, 0]
    dy = a[:, 1, None] - b[None, :, 1]
    return np.sqrt((dx * dx + dy * dy).min(axis=1))


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` (..., 2) to segments ``a``→``b`` (..., 2), broadcast."""
    ab = b - a
    ap = p - a
    denom = np.sum(ab * ab, axis=-1)
    t = np.clip(np.sum(ap * ab, axis=-1) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


def shadow_centre(
    uav_x: Any, uav_y: Any, obs_x: Any, obs_y: Any, c1: float = 3.0, xp: Namespace = NP
) -> tuple[Any, Any]:
    """Approximate centre of an obstacle's shadow seen from the UAV (thesis eq. 5.3–5.4).

    The obstacle lies between the UAV and the shadow centre, ``c1`` times closer to the
    shadow: x_s = (c1+1)/c1·x_o − x_p/c1 (eq. 5.4a), likewise y. The thesis found
    c1 = 3 satisfactory "by trial and error". A *cost* approximation only: scoring uses
    the exact :meth:`mpctrack.world.world.World.line_of_sight`.
    """
    k = (c1 + 1.0) / c1
    return k * obs_x - uav_x / c1, k * obs_y - uav_y / c1


def angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Signed smallest difference ``a − b`` wrapped to (−π, π]."""
    return wrap_angle(np.asarray(a) - np.asarray(b))
