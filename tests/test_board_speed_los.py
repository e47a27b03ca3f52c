"""The prefiltered World.line_of_sight returns the booleans of the full (segment × occluder)
test it replaced (kept here verbatim as ``reference_line_of_sight``): random scenes,
near-tangent segments (a few ulps either side of a circle, a dome, a roof edge), segments
whose bounding box just meets or misses a disc grown by the prefilter's tolerance, and far
coordinates."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack.world.geometry import min_convex_quadratic
from mpctrack.world.world import DiscOccluders, World

BOUNDS = np.array([-1e5, -1e5, 1e5, 1e5])


def reference_line_of_sight(world: World, observers: np.ndarray, targets: np.ndarray
                            ) -> np.ndarray:
    """World.line_of_sight as of commit b99d2b5 (every segment against every disc)."""
    obs = np.asarray(observers, dtype=float)
    tgt = np.asarray(targets, dtype=float)
    shape = np.broadcast_shapes(obs.shape[:-1], tgt.shape[:-1])
    obs = np.broadcast_to(obs, shape + (3,)).reshape(-1, 3)
    tgt = np.broadcast_to(tgt, shape + (2,)).reshape(-1, 2)
    blocked = np.zeros(len(tgt), dtype=bool)
    d = obs[:, :2] - tgt
    h = obs[:, 2]
    dd = np.sum(d * d, axis=1)[:, None]
    for occ, dome in ((world.cylinders, False), (world.domes, True)):
        if not len(occ):
            continue
        rel = tgt[:, None, :] - occ.centers[None]
        b = 2.0 * np.einsum("nmk,nk->nm", rel, d)
        c = np.sum(rel * rel, axis=2)
        r2 = occ.radii[None] ** 2
        if dome:
            a = dd / r2 + (h[:, None] / occ.heights[None]) ** 2
            q = min_convex_quadratic(a, b / r2, c / r2 - 1.0, 0.0, 1.0)
        else:
            with np.errstate(divide="ignore"):
                s_top = np.minimum(1.0, occ.heights[None] / h[:, None])
            q = min_convex_quadratic(np.broadcast_to(dd, b.shape), b, c - r2, 0.0, s_top)
        blocked |= np.any(q <= 0.0, axis=1)
    for poly, height in zip(world.prisms, world.prism_heights, strict=True):
        todo = ~blocked
        if not todo.any():
            break
        with np.errstate(divide="ignore"):
            s_top = np.minimum(1.0, height / h[todo])
        start = tgt[todo]
        end = start + s_top[:, None] * d[todo]
        lines = shapely.linestrings(np.stack([start, end], axis=1))
        degenerate = np.all(np.isclose(start, end), axis=1)
        hit = np.where(degenerate, shapely.intersects_xy(poly, start[:, 0], start[:, 1]),
                       shapely.intersects(lines, poly))
        blocked[np.flatnonzero(todo)[hit]] = True
    return ~blocked.reshape(shape)


def same(world: World, obs: np.ndarray, tgt: np.ndarray) -> np.ndarray:
    new = world.line_of_sight(obs, tgt)
    ref = reference_line_of_sight(world, obs, tgt)
    assert new.shape == ref.shape
    assert np.array_equal(new, ref)
    return new


def ulps(x: np.ndarray, k: np.ndarray) -> np.ndarray:
    """``x`` moved by ``k`` ulps (k integer, either sign)."""
    x = np.asarray(x, dtype=float).copy()
    k = np.broadcast_to(np.asarray(k), x.shape)
    for step in range(int(np.abs(k).max(initial=0))):
        move = np.abs(k) > step
        x[move] = np.nextafter(x[move], np.where(k[move] > 0, np.inf, -np.inf))
    return x


@st.composite
def scene(draw):
    """A world of cylinders and domes, near the origin or some 10 km away."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    off = rng.uniform(-2e4, 2e4, 2) if draw(st.booleans()) else np.zeros(2)
    m = int(rng.integers(1, 8))
    world = World(BOUNDS,
                  cylinders=DiscOccluders(off + rng.uniform(-80, 80, (m, 2)),
                                          rng.uniform(1, 20, m), rng.uniform(5, 40, m)),
                  domes=DiscOccluders(off + rng.uniform(-80, 80, (m, 2)),
                                      rng.uniform(1, 20, m), rng.uniform(5, 40, m)))
    return world, rng, off


@settings(max_examples=60, deadline=None)
@given(scene(), st.booleans())
def test_random_segments_same_booleans(sc, far_obs):
    world, rng, off = sc
    obs = np.column_stack([off + rng.uniform(-150, 150, (200, 2)), rng.uniform(0, 120, 200)])
    if far_obs:
        obs[:, :2] += rng.uniform(-1e3, 1e3, 2)
    tgt = off + rng.uniform(-100, 100, (200, 2))
    same(world, obs, tgt)
    # broadcast (P, 1, 3) × (1, M, 2), as the board's visibility calls it
    same(world, obs[:20, None], tgt[None, :30])


@settings(max_examples=60, deadline=None)
@given(scene(), st.integers(-4, 4))
def test_near_tangent_segments_same_booleans(sc, k):
    """Ground segments tangent to a disc's circle, moved a few ulps either way, and
    observers on the cylinder's roof edge, and on the dome's surface."""
    world, rng, off = sc
    obs, tgt = [], []
    for occ in (world.cylinders, world.domes):
        for c, r, hgt in zip(occ.centers, occ.radii, occ.heights, strict=True):
            a = rng.uniform(0, 2 * np.pi, 8)
            normal = np.stack([np.cos(a), np.sin(a)], axis=1)
            touch = c + r * normal
            along = np.stack([-normal[:, 1], normal[:, 0]], axis=1)
            length = rng.uniform(5, 60, (8, 1))
            t = ulps(touch - length * along, k)
            p = ulps(touch + length * along, -k)
            # tangent in plan, low enough to be under the roof / the dome's top
            obs.append(np.column_stack([p, rng.uniform(0.0, hgt, 8)]))
            tgt.append(t)
            # roof edge: the segment's point over the rim at exactly the occluder height
            s = rng.uniform(0.2, 0.8, (8, 1))
            t2 = c + (r + rng.uniform(1, 30, (8, 1))) * normal
            rim = c + r * normal
            p2 = t2 + (rim - t2) / s
            obs.append(np.column_stack([ulps(p2, k), ulps(hgt / s[:, 0], -k)]))
            tgt.append(t2)
    same(world, np.concatenate(obs), np.concatenate(tgt))


@settings(max_examples=40, deadline=None)
@given(scene(), st.floats(-3.0, 3.0))
def test_prefilter_edge_same_booleans(sc, factor):
    """Segments whose bounding box sits at a disc's edge give or take the prefilter's
    tolerance (1e-6·(1 + X)), in x and in y, at ground level."""
    world, rng, off = sc
    occ = world.cylinders
    x = max(np.abs(occ.centers).max() + occ.radii.max(), np.abs(off).max() + 200.0)
    tol = 1e-6 * (1.0 + x)
    obs, tgt = [], []
    for c, r in zip(occ.centers, occ.radii, strict=True):
        gap = r + factor * tol
        y = c[1] + rng.uniform(-r, r, 4)
        t = np.column_stack([np.full(4, c[0] + gap), y])
        p = np.column_stack([np.full(4, c[0] + gap + rng.uniform(0, 50, 4)), y])
        obs.append(np.column_stack([p, np.zeros(4)]))
        tgt.append(t)
        obs.append(np.column_stack([p[:, ::-1], np.zeros(4)]))
        tgt.append(t[:, ::-1])
    same(world, np.concatenate(obs), np.concatenate(tgt))


def test_degenerate_and_mixed_worlds():
    rng = np.random.default_rng(3)
    sq = shapely.Polygon([(-10, -10), (10, -10), (10, 10), (-10, 10)])
    world = World(BOUNDS, cylinders=DiscOccluders(np.array([[30.0, 0.0]]), np.array([5.0]),
                                                  np.array([20.0])),
                  domes=DiscOccluders(np.array([[-30.0, 0.0]]), np.array([5.0]),
                                      np.array([20.0])),
                  prisms=(sq,), prism_heights=np.array([15.0]))
    pts = rng.uniform(-50, 50, (300, 2))
    # straight above the target (d = 0), on the ground (h = 0), and random
    obs = np.concatenate([np.column_stack([pts[:100], np.full(100, 40.0)]),
                          np.column_stack([pts[100:200], np.zeros(100)]),
                          np.column_stack([rng.uniform(-50, 50, (100, 2)),
                                           rng.uniform(0, 60, 100)])])
    tgt = np.concatenate([pts[:100], rng.uniform(-50, 50, (200, 2))])
    vis = same(world, obs, tgt)
    assert not vis.all() and vis.any()
    # empty inputs and a world without occluders
    assert same(world, obs[:0], tgt[:0]).shape == (0,)
    assert same(World(BOUNDS), obs, tgt).all()
