"""NFZ clearance, shadow centres and the clipped-parabola minimum against references
written here (issue 18, mutation testing): plain loops over zones and polygon edges, a
ray-casting inside test, eq. 5.4 as printed, and a candidate-set minimum."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from mpctrack.world.geometry import min_convex_quadratic, shadow_centre
from mpctrack.world.world import DiscOccluders, World, signed_distance

BOUNDS = np.array([-300.0, -300, 300, 300])


def seg_dist(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    ax, ay = a
    bx, by = b
    dx, dy = bx - ax, by - ay
    t = ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)
    t = min(1.0, max(0.0, t))
    return math.hypot(p[0] - ax - t * dx, p[1] - ay - t * dy)


def inside(p: tuple[float, float], ring: list[tuple[float, float]]) -> bool:
    """Even-odd ray casting."""
    x, y = p
    hit = False
    for (x1, y1), (x2, y2) in zip(ring, ring[1:] + ring[:1], strict=True):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            hit = not hit
    return hit


def clearance_by_loop(p, discs, polygons) -> float:
    """Signed distance to the nearest disc or polygon boundary, negative inside."""
    best = math.inf
    for centers, radii in discs:
        for c, r in zip(centers, radii, strict=True):
            best = min(best, math.dist(p, c) - r)
    for ring in polygons:
        d = min(seg_dist(p, a, b) for a, b in zip(ring, ring[1:] + ring[:1], strict=True))
        best = min(best, -d if inside(p, ring) else d)
    return best


def random_ring(rng: np.random.Generator) -> list[tuple[float, float]]:
    """A star-shaped simple polygon (angles sorted about a centre)."""
    c = rng.uniform(-150, 150, 2)
    ang = np.sort(rng.uniform(0, 2 * math.pi, int(rng.integers(3, 8))))
    rad = rng.uniform(20, 60, len(ang))
    return [(float(c[0] + r * math.cos(a)), float(c[1] + r * math.sin(a)))
            for a, r in zip(ang, rad, strict=True)]


@pytest.mark.parametrize("seed", range(4))
def test_nfz_clearance_matches_a_plain_loop(seed: int) -> None:
    """Discs and polygons, points inside and outside, any leading shape."""
    rng = np.random.default_rng([18, 8, seed])
    k = int(rng.integers(0 if seed else 1, 4))
    centers, radii = rng.uniform(-150, 150, (k, 2)), rng.uniform(10, 50, k)
    rings = [random_ring(rng) for _ in range(int(rng.integers(0 if seed != 1 else 1, 3)))]
    world = World(np.array([-300.0, -300, 300, 300]), 5.0, centers, radii,
                  tuple(shapely.Polygon(r) for r in rings))
    pts = rng.uniform(-200, 200, (3, 7, 2))
    for k, r in enumerate(rings):  # points inside each polygon too
        inner = shapely.Polygon(r).representative_point()
        pts[k, :3] = np.array([inner.x, inner.y]) + rng.uniform(-2, 2, (3, 2))
    got = world.nfz_clearance(pts)
    assert got.shape == (3, 7)
    for idx in np.ndindex(3, 7):
        want = clearance_by_loop(tuple(pts[idx]), [(centers, radii)], rings)
        assert got[idx] == pytest.approx(want, abs=1e-7), idx
    assert float(world.nfz_clearance(pts[0, 0])) == pytest.approx(got[0, 0])  # one point
    assert world.has_nfz == (k > 0 or len(rings) > 0)


def test_signed_distance_of_several_disc_sets_and_none() -> None:
    """The nearest over every disc set and polygon; +inf when there is nothing."""
    rng = np.random.default_rng(1808)
    a = (rng.uniform(-100, 100, (3, 2)), rng.uniform(5, 20, 3))
    b = (rng.uniform(-100, 100, (2, 2)), rng.uniform(5, 20, 2))
    empty = (np.zeros((0, 2)), np.zeros(0))
    ring = random_ring(rng)
    pts = rng.uniform(-150, 150, (50, 2))
    inner = shapely.Polygon(ring).representative_point()
    pts[:5] = np.array([inner.x, inner.y]) + rng.uniform(-1, 1, (5, 2))
    assert any(inside(tuple(q), ring) for q in pts[:5])
    got = signed_distance(pts, (a, empty, b), (shapely.Polygon(ring),))
    for p, g in zip(pts, got, strict=True):
        assert g == pytest.approx(clearance_by_loop(tuple(p), [a, b], [ring]), abs=1e-7)
    none = signed_distance(pts.tolist(), (empty,), ())  # lists are points too
    assert none.shape == (50,) and np.all(np.isposinf(none))
    open_world = World(np.array([-10.0, -10, 10, 10]))
    assert np.isposinf(open_world.nfz_clearance(np.zeros(2)))


def test_shadow_centres_are_eq_5_4() -> None:
    """x_s = (c1+1)/c1·x_o − x_p/c1 for every occluder (cylinders, domes, prisms by their
    bounding circle), any leading shape of UAV positions."""
    world = World(np.array([-300.0, -300, 300, 300]),
                  cylinders=DiscOccluders(np.array([[10.0, 20.0], [-50.0, 5.0]]),
                                          np.array([5.0, 8.0]), np.array([10.0, 20.0])),
                  domes=DiscOccluders(np.array([[70.0, -40.0]]), np.array([6.0]),
                                      np.array([9.0])),
                  prisms=(shapely.box(100.0, 100.0, 120.0, 140.0),),
                  prism_heights=np.array([15.0]))
    occ = [(10.0, 20.0), (-50.0, 5.0), (70.0, -40.0), (110.0, 120.0)]
    uav = np.array([[[0.0, 0.0], [30.0, -60.0]], [[-120.0, 40.0], [5.0, 5.0]]])
    for c1 in (3.0, 2.0):
        got = world.shadow_centres(uav, c1) if c1 != 3.0 else world.shadow_centres(uav)
        assert got.shape == (2, 2, 4, 2)
        for idx in np.ndindex(2, 2):
            px, py = uav[idx]
            for m, (ox, oy) in enumerate(occ):
                want = ((c1 + 1) / c1 * ox - px / c1, (c1 + 1) / c1 * oy - py / c1)
                np.testing.assert_allclose(got[idx][m], want, atol=1e-9)
    assert shadow_centre(3.0, -6.0, 1.0, 2.0) == pytest.approx((4 / 3 - 1.0, 8 / 3 + 2.0))


def parabola_min_by_candidates(a: float, b: float, c: float, lo: float, hi: float) -> float:
    """min of a s² + b s + c over [lo, hi]: the ends, and the vertex when inside."""
    f = lambda s: a * s * s + b * s + c  # noqa: E731
    cands = [f(lo), f(hi)]
    if a > 0 and lo <= -b / (2 * a) <= hi:
        cands.append(f(-b / (2 * a)))
    return min(cands)


def test_min_convex_quadratic_matches_candidates_and_a_grid() -> None:
    """Random convex parabolas (some lines, a = 0, of either slope) on random intervals,
    the interval bounds given as arrays or scalars."""
    rng = np.random.default_rng(18_18)
    n = 400
    a = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0, 5, n))
    b, c = rng.uniform(-10, 10, n), rng.uniform(-5, 5, n)
    lo = rng.uniform(-2, 1, n)
    hi = lo + rng.uniform(0, 3, n)
    got = min_convex_quadratic(a, b, c, lo, hi)
    grid = np.linspace(0, 1, 2001)
    for k in range(n):
        want = parabola_min_by_candidates(a[k], b[k], c[k], lo[k], hi[k])
        assert got[k] == pytest.approx(want, abs=1e-9), k
        s = lo[k] + grid * (hi[k] - lo[k])
        assert got[k] <= np.min(a[k] * s * s + b[k] * s + c[k]) + 1e-9
    scalar = min_convex_quadratic(a[:, None], b[:, None], c[:, None], 0.0, 1.0)
    assert scalar.shape == (n, 1)
    for k in range(n):
        assert scalar[k, 0] == pytest.approx(parabola_min_by_candidates(a[k], b[k], c[k],
                                                                        0.0, 1.0), abs=1e-9)
    line = min_convex_quadratic(np.zeros(2), np.array([2.0, -2.0]), np.zeros(2), 1.0, 3.0)
    np.testing.assert_allclose(line, [2.0, -6.0])  # a line: the lower end, then the upper
    flat = min_convex_quadratic(0, 0, 4, 0.0, 1.0)
    assert float(flat) == 4.0


def seen_by_sampling(world: World, obs: np.ndarray, tgt: np.ndarray, n: int = 4001) -> bool:
    """The segment from the ground target to the observer, sampled (domes only)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    pts = tgt[None] + s * (obs[None, :2] - tgt[None])
    z = s[:, 0] * obs[2]
    d = world.domes
    return not any(np.any(np.sum((pts - c) ** 2, axis=1) / r**2 + (z / h) ** 2 <= 1.0)
                   for c, r, h in zip(d.centers, d.radii, d.heights, strict=True))


def test_a_dome_taller_than_the_observer_only_blocks_the_segment() -> None:
    """Beside a dome taller than the UAV, the line from the target through the UAV enters
    the dome only beyond the UAV (s > 1): the target is seen."""
    world = World(BOUNDS, domes=DiscOccluders(np.array([[0.0, 0.0]]), np.array([30.0]),
                                              np.array([100.0])))
    obs, tgt = np.array([40.0, 0.0, 10.0]), np.array([80.0, 0.0])
    assert seen_by_sampling(world, obs, tgt)
    assert bool(world.line_of_sight(obs, tgt))
    behind = np.array([-80.0, 0.0])  # through the dome: hidden
    assert not seen_by_sampling(world, obs, behind)
    assert not bool(world.line_of_sight(obs, behind))
    # a cylinder taller than the UAV: only the part of the line below the UAV counts
    tall = World(BOUNDS, cylinders=DiscOccluders(np.array([[0.0, 0.0]]), np.array([20.0]),
                                                 np.array([100.0])))
    assert bool(tall.line_of_sight(obs, tgt))  # enters the cylinder at s = 1.5 only
    assert not bool(tall.line_of_sight(obs, behind))
    block = World(BOUNDS, prisms=(shapely.box(-20.0, -20.0, 20.0, 20.0),),
                  prism_heights=np.array([100.0]))  # and a prism taller than the UAV
    assert bool(block.line_of_sight(obs, tgt))
    assert not bool(block.line_of_sight(obs, behind))


def test_a_target_under_a_roof_seen_from_straight_above() -> None:
    """Observer right above the target (a sight line of zero ground length): hidden iff
    the target stands inside the prism's footprint."""
    world = World(BOUNDS, prisms=(shapely.box(0.0, 0.0, 10.0, 100.0),),
                  prism_heights=np.array([20.0]))
    under, beside = np.array([5.0, 50.0]), np.array([50.0, 5.0])
    assert not bool(world.line_of_sight(np.array([*under, 60.0]), under))
    assert bool(world.line_of_sight(np.array([*beside, 60.0]), beside))


def test_prisms_after_every_target_is_hidden_and_mismatched_heights() -> None:
    """A prism behind occluders that already hide every target changes nothing (an array
    of False is returned); a prism without its height is an error."""
    ring = shapely.box(200.0, 200.0, 220.0, 230.0)
    cyl = DiscOccluders(np.array([[0.0, 0.0]]), np.array([50.0]), np.array([60.0]))
    world = World(BOUNDS, cylinders=cyl, prisms=(ring,), prism_heights=np.array([30.0]))
    out = world.line_of_sight(np.array([[0.0, 0.0, 50.0]]), np.array([[10.0, 0.0],
                                                                      [0.0, -20.0]]))
    assert isinstance(out, np.ndarray) and out.shape == (2,) and not out.any()
    bad = World(BOUNDS, prisms=(ring, shapely.box(-50.0, -50.0, -40.0, -40.0)),
                prism_heights=np.array([30.0]))
    with pytest.raises(ValueError):
        bad.line_of_sight(np.array([0.0, 0.0, 50.0]), np.array([100.0, 0.0]))


def test_line_of_sight_broadcasts_either_side() -> None:
    """One observer and many targets, many observers and one target, and stacked leading
    shapes: the result has the broadcast shape and equals the element-wise answer."""
    world = World(BOUNDS, cylinders=DiscOccluders(np.array([[0.0, 0.0]]), np.array([20.0]),
                                                  np.array([40.0])))
    rng = np.random.default_rng(18)
    tgts = rng.uniform(-100, 100, (5, 2))
    obs = np.column_stack([rng.uniform(-100, 100, (4, 2)), rng.uniform(20, 80, 4)])
    tgts[1] = -0.3 * obs[0, :2]  # behind the cylinder, seen from obs[0]: hidden
    one = world.line_of_sight(obs[0], tgts)  # (3,) with (5, 2)
    assert one.shape == (5,) and one.any() and not one.all()  # some hidden, some seen
    assert [bool(world.line_of_sight(obs[0][None], t[None])[0]) for t in tgts] == one.tolist()
    many = world.line_of_sight(obs, tgts[0])  # (4, 3) with (2,)
    assert many.shape == (4,)
    assert [bool(world.line_of_sight(o[None], tgts[0][None])[0]) for o in obs] == many.tolist()
    grid = world.line_of_sight(obs[:, None, :][None].repeat(2, 0), tgts[:4][None, None])
    assert grid.shape == (2, 4, 4)  # (2, 4, 1, 3) with (1, 1, 4, 2)
    for i, j in np.ndindex(4, 4):
        assert grid[0, i, j] == world.line_of_sight(obs[i], tgts[j])
