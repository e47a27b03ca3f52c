"""The seeded world generator: exact crossroad counts, connectivity, obstacles off roads."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from mpctrack import load_formulation
from mpctrack.problem.config import FormulationError
from mpctrack.world.geometry import point_segment_distance

TEMPLATE = """
thesis = "test"
[sim]
dt = 0.5
duration = 10.0
[world]
bounds = [0.0, 0.0, 3000.0, 3000.0]
[world.generate]
seed = {seed}
crossroads = {crossroads}
road_spacing = 300.0
occluders = {occluders}
occluder_offset = [4.0, 20.0]
nfz = {nfz}
nfz_gap = 40.0
[[uav]]
position = [1500.0, 1500.0]
speed = 15.0
altitude = 100.0
bank_max_deg = 30.0
[target]
behaviour = "road-random"
speed = 8.0
"""


def world(tmp_path, **kw):
    p = tmp_path / "g.toml"
    p.write_text(TEMPLATE.format(**{"seed": 1, "crossroads": 40, "occluders": 60, "nfz": 3,
                                    **kw}))
    return load_formulation(p).world


@pytest.mark.parametrize("crossroads", [5, 40, 61, 90])
def test_exact_crossroads_connected_no_dead_ends(tmp_path, crossroads):
    w = world(tmp_path, crossroads=crossroads)
    g = w.roads
    assert len(w.crossroads()) == crossroads
    assert nx.is_connected(g)
    assert min(d for _, d in g.degree()) >= 2


def test_occluders_beside_roads_not_on_them_and_nfz_clear(tmp_path):
    w = world(tmp_path)
    pos = w.road_positions()
    a = np.array([pos[u] for u, v in w.roads.edges()])
    b = np.array([pos[v] for u, v in w.roads.edges()])
    occ = w.domes
    assert len(occ) == 60
    for c, r in zip(occ.centers, occ.radii, strict=True):
        d = point_segment_distance(c, a, b).min()
        assert d >= r + 4.0 - 1e-9  # the obstacle edge stays off the road
    for c, r in zip(w.nfz_centers, w.nfz_radii, strict=True):
        assert point_segment_distance(c, a, b).min() >= r + 40.0 - 1e-9
        assert np.linalg.norm(c - [1500.0, 1500.0]) >= r + 40.0
    # pairwise non-overlap of occluders
    dd = np.linalg.norm(occ.centers[:, None] - occ.centers[None], axis=-1)
    rr = occ.radii[:, None] + occ.radii[None]
    np.fill_diagonal(dd, np.inf)
    assert (dd >= rr).all()


def test_same_seed_same_world_other_seed_other_world(tmp_path):
    a, b = world(tmp_path, seed=3), world(tmp_path, seed=3)
    c = world(tmp_path, seed=4)
    assert np.array_equal(a.road_positions(), b.road_positions())
    assert np.array_equal(a.domes.centers, b.domes.centers)
    assert not np.array_equal(a.domes.centers, c.domes.centers)


def test_impossible_requests_are_formulation_errors(tmp_path):
    with pytest.raises(FormulationError, match="world.generate.crossroads"):
        world(tmp_path, crossroads=5000)
    with pytest.raises(FormulationError, match="world.generate.nfz"):
        world(tmp_path, nfz=900)
