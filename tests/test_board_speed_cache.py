"""The arena-wide strategy-shadow store (games.board.ShadowPairs) gives, for every board,
the bit-identical matrix strategy_shadow computes from scratch; a planner run with it gives
the same log as one without (planners.board_model.PAIR_CACHE)."""

from __future__ import annotations

import numpy as np
import pytest
import scenarios as sc
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import mpctrack
import mpctrack.planners.board_model as board_planners
from mpctrack.dynamics.camera import Camera
from mpctrack.games.board import Board, ShadowPairs, strategy_shadow
from mpctrack.sim.loop import simulate
from mpctrack.world.world import DiscOccluders, World


@pytest.fixture(scope="module")
def high():
    return mpctrack.load_formulation(mpctrack.find_formulation("ch6-high"))


def walk(rng: np.random.Generator, n: int, step: float) -> list[np.ndarray]:
    p, out = rng.uniform(-60, 60, 2), []
    for _ in range(n):
        p = p + rng.normal(size=2) * step
        out.append(p.copy())
    return out


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.0, 18.25]), st.booleans())
def test_store_matches_strategy_shadow(high, seed, orbit, camera):
    rng = np.random.default_rng(seed)
    cam = Camera(high.uavs[0].camera) if camera else None
    store = ShadowPairs(high.world, 40.0, cam, orbit, 4, 7, 7)
    for p in walk(rng, 12, 4.0) + walk(rng, 3, 60.0):  # small moves, then jumps
        b = Board.around(p, 5.0, 7)
        assert np.array_equal(store.shadow(b), strategy_shadow(b, high.world, 40.0, cam, orbit, 4))
    assert store.reused > 0 and store.computed > 0
    assert store.computed + store.reused == 15 * 49 * 49


def test_store_with_domes_prisms_and_razor_edge():
    """Domes and prisms too; an occluder a hair (1e-9 m) outside a board's box makes that
    board bypass the store, which still answers with strategy_shadow's matrix."""
    board = Board.around(np.array([2.0, 2.0]), 5.0, 6)
    x0, y0, x1, y1 = board.bbox(pad=10.0)
    sq = shapely.Polygon([(-40, 20), (-25, 20), (-25, 35), (-40, 35)])
    world = World(np.array([-200.0, -200, 200, 200]),
                  cylinders=DiscOccluders(np.array([[x1 + 6.0 + 1e-9, 0.0], [5.0, -8.0]]),
                                          np.array([6.0, 3.0]), np.array([30.0, 20.0])),
                  domes=DiscOccluders(np.array([[-12.0, 4.0]]), np.array([5.0]),
                                      np.array([25.0])),
                  prisms=(sq,), prism_heights=np.array([18.0]))
    store = ShadowPairs(world, 40.0, None, 10.0, 5, 6, 6)
    assert np.array_equal(store.shadow(board), strategy_shadow(board, world, 40.0, None, 10, 5))
    assert store.bypassed == 1 and store.computed == 0
    rng = np.random.default_rng(7)
    for p in walk(rng, 10, 5.0):
        b = Board.around(p, 5.0, 6)
        assert np.array_equal(store.shadow(b), strategy_shadow(b, world, 40.0, None, 10.0, 5))
    assert store.computed > 0 and store.reused > 0


@pytest.mark.parametrize("name,planner", [("ch6-high", "utility"),
                                          ("ch6-four-occluders", "team-utility")])
def test_run_same_with_and_without_store(name, planner, monkeypatch):
    form = mpctrack.load_formulation(mpctrack.find_formulation(name)).with_duration(25.0)
    runs = []
    for on in (False, True):
        monkeypatch.setattr(board_planners, "PAIR_CACHE", on)
        runs.append(simulate(form, planner, seed=3))
    sc.assert_same_runs(*runs)


def test_team_matrix_in_place_is_bit_identical(high):
    """team_matrix builds V_team (6.7–6.11) in place: the same floats as the expression it
    replaced, for the full (m, m, m) tensor and against one evader cell."""
    from mpctrack.games.payoffs import PursuerWeights, build_game, team_matrix

    def expression(game, w, evader_cell=None):  # noqa: ANN001, ANN202 - as of b99d2b5
        cols = slice(None) if evader_cell is None else evader_cell
        s = game.shadow[:, cols]
        near = game.proximity[:, cols] + game.same[:, cols]
        per = (-w.w_nfz * w.w_pursuer * game.nfz + w.w_center * game.centre)
        if evader_cell is None:
            per = per[:, None]
        both_hidden = s[:, None] * s[None, :]
        return (per[:, None] + per[None, :] - w.w_shadow * w.w_evader * both_hidden
                + w.w_prox * (near[:, None] + near[None, :]))

    board = Board.around(np.array([-20.0, 10.0]), 5.0, 8)
    game = build_game(board, high.world, 40.0, orbit_radius=18.25, samples=4)
    for w in (PursuerWeights(), PursuerWeights(w_shadow=3.7, w_prox=0.3, w_center=2.9)):
        for j in (None, 0, 27):
            np.testing.assert_array_equal(team_matrix(game, w, j), expression(game, w, j))
