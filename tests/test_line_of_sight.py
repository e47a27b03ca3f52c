"""Exact line of sight (World.line_of_sight) against hand computations and brute force."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given
from hypothesis import strategies as st

from mpctrack.world.world import DiscOccluders, World

BOUNDS = np.array([-500.0, -500.0, 500.0, 500.0])


def disc_world(kind: str, centers, radii, heights) -> World:
    occ = DiscOccluders(np.array(centers, float).reshape(-1, 2), np.array(radii, float),
                        np.array(heights, float))
    return World(BOUNDS, **{"cylinders" if kind == "cylinder" else "domes": occ})


def test_cylinder_hand_computed():
    # cylinder R = 10, H = 20 at the origin; target at (-20, 0) on the ground.
    w = disc_world("cylinder", [[0, 0]], [10], [20])
    tgt = np.array([[-20.0, 0.0]])
    # UAV at (20, 0, h): the segment crosses the footprint x ∈ [-10, 10]; its height over
    # the near edge x = -10 is h·(10/40) = h/4 → blocked iff h/4 ≤ 20 ⇔ h ≤ 80.
    for h, visible in ((79.0, False), (80.5, True), (200.0, True), (10.0, False)):
        assert w.line_of_sight(np.array([[20.0, 0.0, h]]), tgt)[0] == visible
    # a segment passing beside the footprint (y = 10.5) is clear at any height
    assert w.line_of_sight(np.array([[20.0, 10.5, 5.0]]), np.array([[-20.0, 10.5]]))[0]
    # observer straight above a target inside the footprint: blocked (it is under the roof)
    assert not w.line_of_sight(np.array([[1.0, 1.0, 100.0]]), np.array([[1.0, 1.0]]))[0]


def test_dome_hand_computed():
    # dome R = 10, H = 10 (a hemisphere) at the origin; target at (-20, 0).
    w = disc_world("dome", [[0, 0]], [10], [10])
    tgt = np.array([[-20.0, 0.0]])
    # segment from (-20,0,0) to (x_p, 0, h): tangent to the sphere x²+z² = 100 when the
    # line z = k(x + 20) has distance 10 from the origin: 20k/√(1+k²) = 10 → k = 1/√3.
    # Observer at x_p = 40 ⇒ tangent height h* = 60/√3 ≈ 34.64.
    hstar = 60.0 / np.sqrt(3.0)
    assert not w.line_of_sight(np.array([[40.0, 0.0, hstar - 0.5]]), tgt)[0]
    assert w.line_of_sight(np.array([[40.0, 0.0, hstar + 0.5]]), tgt)[0]
    # a cylinder of the same R, H blocks where the dome does not (the corner is cut)
    c = disc_world("cylinder", [[0, 0]], [10], [10])
    assert not c.line_of_sight(np.array([[40.0, 0.0, hstar + 0.5]]), tgt)[0]


def test_prism_hand_computed():
    sq = shapely.Polygon([(-10, -10), (10, -10), (10, 10), (-10, 10)])
    w = World(BOUNDS, prisms=(sq,), prism_heights=np.array([20.0]))
    tgt = np.array([[-20.0, 0.0]])
    # same geometry as the cylinder case: near face at x = -10, height h/4 there
    assert not w.line_of_sight(np.array([[20.0, 0.0, 79.0]]), tgt)[0]
    assert w.line_of_sight(np.array([[20.0, 0.0, 81.0]]), tgt)[0]
    assert w.line_of_sight(np.array([[20.0, 12.0, 10.0]]), np.array([[-20.0, 12.0]]))[0]
    assert not w.line_of_sight(np.array([[0.0, 0.0, 100.0]]), np.array([[0.0, 0.0]]))[0]


def test_broadcasting_shapes():
    w = disc_world("dome", [[0, 0], [50, 50]], [10, 5], [10, 30])
    obs = np.array([[100.0, 0.0, 80.0]])
    cells = np.stack(np.meshgrid(np.linspace(-60, 60, 7), np.linspace(-60, 60, 5)), -1)
    out = w.line_of_sight(obs[0][None, None], cells)  # (1,1,3) with (5,7,2)
    assert out.shape == (5, 7)
    flat = w.line_of_sight(np.repeat(obs, 35, 0), cells.reshape(-1, 2))
    assert np.array_equal(out.reshape(-1), flat)


def brute_force_visible(world: World, obs: np.ndarray, tgt: np.ndarray, n: int = 4001) -> bool:
    """Sample the segment densely and test every sample against every occluder."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    pts = tgt[None, :] + s * (obs[None, :2] - tgt[None, :])
    z = s[:, 0] * obs[2]
    for c, r, h in zip(world.cylinders.centers, world.cylinders.radii, world.cylinders.heights,
                       strict=True):
        inside = (np.linalg.norm(pts - c, axis=1) <= r) & (z <= h)
        if inside.any():
            return False
    for c, r, h in zip(world.domes.centers, world.domes.radii, world.domes.heights, strict=True):
        inside = np.sum((pts - c) ** 2, axis=1) / r**2 + (z / h) ** 2 <= 1.0
        if inside.any():
            return False
    for poly, h in zip(world.prisms, world.prism_heights, strict=True):
        inside = shapely.contains_xy(poly, pts[:, 0], pts[:, 1]) & (z <= h)
        if inside.any():
            return False
    return True


@st.composite
def random_scene(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    m = int(rng.integers(1, 6))
    cyl = DiscOccluders(rng.uniform(-80, 80, (m, 2)), rng.uniform(3, 20, m), rng.uniform(5, 40, m))
    dom = DiscOccluders(rng.uniform(-80, 80, (m, 2)), rng.uniform(3, 20, m), rng.uniform(5, 40, m))
    prisms = []
    for _ in range(int(rng.integers(0, 3))):
        c = rng.uniform(-80, 80, 2)
        prisms.append(shapely.Polygon(c + rng.uniform(-15, 15, (5, 2))).convex_hull)
    world = World(BOUNDS, cylinders=cyl, domes=dom, prisms=tuple(prisms),
                  prism_heights=rng.uniform(5, 40, len(prisms)))
    obs = np.column_stack([rng.uniform(-150, 150, (30, 2)), rng.uniform(10, 120, 30)])
    tgt = rng.uniform(-100, 100, (30, 2))
    return world, obs, tgt


@given(random_scene())
def test_matches_brute_force_sampling(scene):
    world, obs, tgt = scene
    exact = world.line_of_sight(obs, tgt)
    for o, t, e in zip(obs, tgt, exact, strict=True):
        ref = brute_force_visible(world, o, t)
        if e != ref:
            # sampling can only miss a grazing contact, never invent one
            assert not e and ref, "sampled segment hits an occluder the exact test missed"
            # confirm it is grazing: a slightly thinner occluder set lets it through
            thin = World(BOUNDS,
                         cylinders=DiscOccluders(world.cylinders.centers,
                                                 world.cylinders.radii * 0.98,
                                                 world.cylinders.heights * 0.98),
                         domes=DiscOccluders(world.domes.centers, world.domes.radii * 0.98,
                                             world.domes.heights * 0.98),
                         prisms=tuple(p.buffer(-0.3) for p in world.prisms),
                         prism_heights=world.prism_heights * 0.98)
            assert thin.line_of_sight(o[None], t[None])[0]
