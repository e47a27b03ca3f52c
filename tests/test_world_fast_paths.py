"""Issue 26: the world's cheaper forms give the numbers of the plain ones, bit for bit.

* NFZ / occluder distances: √(dx² + dy²) instead of ``np.linalg.norm``, polygon boundaries
  built once;
* the line of sight of one segment (scalars instead of gathered copies) and of a batch;
* ``min_convex_quadratic`` of all-convex parabolas (the vertex without ``np.where``).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from mpctrack import find_formulation, load_formulation
from mpctrack.world.geometry import min_convex_quadratic
from mpctrack.world.world import signed_distance


def plain_signed_distance(xy, discs, polygons):
    """The definition, with np.linalg.norm and a fresh boundary per polygon."""
    out = np.full(xy.shape[:-1], np.inf)
    for centers, radii in discs:
        if len(radii):
            d = np.linalg.norm(xy[..., None, :] - centers, axis=-1) - radii
            out = np.minimum(out, d.min(axis=-1))
    flat = xy.reshape(-1, 2)
    for poly in polygons:
        d = shapely.distance(shapely.points(flat), poly.boundary)
        inside = shapely.contains_xy(poly, flat[:, 0], flat[:, 1])
        out = np.minimum(out, np.where(inside, -d, d).reshape(out.shape))
    return out


def test_distances_are_the_norms_bit_for_bit() -> None:
    world = load_formulation(find_formulation("demo-arena")).world
    rng = np.random.default_rng(26)
    b = world.bounds
    pts = rng.uniform(b[:2] - 60, b[2:] + 60, (300, 2))
    assert world.nfz_polygons and world.prisms and len(world.nfz_radii)
    nfz = plain_signed_distance(pts, ((world.nfz_centers, world.nfz_radii),),
                                world.nfz_polygons)
    assert np.array_equal(world.nfz_clearance(pts), nfz)
    assert np.array_equal(world.nfz_clearance(pts.reshape(30, 10, 2)), nfz.reshape(30, 10))
    assert world.nfz_clearance(pts[7]) == nfz[7]
    occ = plain_signed_distance(pts, ((world.cylinders.centers, world.cylinders.radii),
                                      (world.domes.centers, world.domes.radii)), world.prisms)
    assert np.array_equal(world.occluder_clearance(pts), occ)
    assert (nfz < 0).any() and (occ < 0).any()  # points inside zones and footprints too
    discs = (rng.uniform(-50, 50, (4, 2)), rng.uniform(1, 9, 4))
    assert np.array_equal(signed_distance(pts, (discs,), world.nfz_polygons),
                          plain_signed_distance(pts, (discs,), world.nfz_polygons))


def test_one_segment_is_the_batch_and_all_convex_is_the_general_form() -> None:
    world = load_formulation(find_formulation("demo-arena")).world
    rng = np.random.default_rng(2026)
    b = world.bounds
    n = 400
    obs = np.column_stack([rng.uniform(b[:2], b[2:], (n, 2)), rng.uniform(5, 120, n)])
    tgt = obs[:, :2] + rng.normal(0, 60, (n, 2))
    batch = world.line_of_sight(obs, tgt)
    one = np.array([world.line_of_sight(obs[i:i + 1], tgt[i:i + 1])[0] for i in range(n)])
    assert np.array_equal(one, batch) and batch.any() and not batch.all()
    assert np.array_equal(world.line_of_sight(obs[:, None], tgt[None, :5])[:, 3],
                          world.line_of_sight(obs, np.broadcast_to(tgt[3], (n, 2))))
    a = rng.uniform(0.0, 4.0, 200)
    a[::5] = 0.0  # lines among them: the general form
    bq, cq = rng.uniform(-9, 9, 200), rng.uniform(-3, 3, 200)
    lo, hi = rng.uniform(-1, 0.5, 200), rng.uniform(0.5, 2, 200)
    mixed = min_convex_quadratic(a, bq, cq, lo, hi)
    convex = a > 0
    alone = min_convex_quadratic(a[convex], bq[convex], cq[convex], lo[convex], hi[convex])
    assert np.array_equal(alone, mixed[convex])


def test_points_must_be_pairs() -> None:
    """A state (x, y, ψ, …) is not a point: the distances would read its first two numbers
    for discs and misread a polygon's (reshape), so any other last axis is refused."""
    world = load_formulation(find_formulation("demo-arena")).world
    for bad in (np.zeros(3), np.zeros((5, 4)), np.zeros((2, 3, 1))):
        with pytest.raises(ValueError, match="shape"):
            world.nfz_clearance(bad)
        with pytest.raises(ValueError, match="shape"):
            signed_distance(bad, (), ())
