"""The mixed equilibrium of the board game (issue 16, item 5): the LP must use the
evader's own cell terms, A − v(j), not the pursuer's payoff A alone."""

from __future__ import annotations

import dataclasses

import nashpy
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mpctrack
from mpctrack.dynamics.camera import Camera
from mpctrack.games.payoffs import (
    EvaderWeights,
    PursuerWeights,
    board_equilibrium,
    evader_matrix,
    evader_utility,
    pursuer_matrix,
    team_evader_matrix,
    team_matrix,
    zero_sum_factor,
)
from mpctrack.games.solvers.strategic import (
    bimatrix_equilibrium,
    mixed_equilibrium,
    zero_sum_equivalent,
)
from mpctrack.interfaces import Context
from mpctrack.planners.board import BoardModel, BoardPlanner, TeamBoardPlanner
from mpctrack.problem.load import find_formulation
from mpctrack.sim.loop import aircraft_of


def _nash_gaps(A, B, x, y):
    """Each player's gain from its best unilateral deviation (both 0 at a Nash point)."""
    return float((A @ y).max() - x @ A @ y), float((x @ B).max() - x @ B @ y)


def _ctx(name, uavs=(0,)):
    form = mpctrack.load_formulation(find_formulation(name))
    cams = tuple(Camera(u.camera) for u in form.uavs)
    return form, Context(form, form.world, aircraft_of(form), cams, np.random.default_rng(0),
                         uavs)


def _game(name="ch6-high", cells=10, variant="mixed", **over):
    form, ctx = _ctx(name)
    opts = dataclasses.replace(form.planner_spec(variant).options, cells=cells, **over)
    planner = BoardPlanner(ctx, opts, "mixed")
    # an evader near the arena's corner, next to buildings: ground cells on the board
    game = planner.model.game(np.array([-62.0, 55.0]), np.array([0.0, 0.0]))
    return planner, opts, game


# ------------------------------------------------------------- strategic zero-sum form


def test_zero_sum_factor_from_the_weights():
    assert zero_sum_factor(PursuerWeights(), EvaderWeights()) == 1.0  # shared weights
    ew = EvaderWeights(e_shadow=20.0, e_prox=4.0, e_ground=200.0)
    assert zero_sum_factor(PursuerWeights(), ew) == pytest.approx(2.0)
    assert zero_sum_factor(PursuerWeights(), EvaderWeights(e_prox=3.0)) is None
    assert zero_sum_factor(PursuerWeights(w_prox=0.0), EvaderWeights()) is None


@pytest.mark.parametrize("ew", [{}, {"e_shadow": 20.0, "e_prox": 4.0, "e_ground": 200.0},
                                {"e_prox": 3.0}, {"e_center": 5.0, "e_anchor": "board"}])
def test_weight_check_agrees_with_the_matrices(ew):
    """zero_sum_factor (weights) and zero_sum_equivalent (the two full matrices of a real
    board) agree on whether, and with which c, P_E = −c·P_P + u(i) + v(j)."""
    _, opts, game = _game(**ew)
    A, B = pursuer_matrix(game, opts), evader_matrix(game, opts)
    c = zero_sum_factor(opts, opts)
    eq = zero_sum_equivalent(A, B)
    assert (c is None) == (eq is None)
    if c is not None:
        assert eq[1] == pytest.approx(c)


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 5), st.integers(2, 5), st.floats(0.2, 5.0), st.integers(0, 2**31))
def test_zero_sum_equivalent_solves_the_bimatrix_game(m, n, c, seed):
    """For B = −c·A + u(i) + v(j), the LP on Z gives a Nash equilibrium of (A, B), with
    the row player's value that nashpy's vertex enumeration finds (a second solver; the
    random game has one equilibrium almost surely)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, n))
    B = -c * A + rng.normal(size=(m, 1)) * 3 + rng.normal(size=(1, n)) * 3
    Z, c_found = zero_sum_equivalent(A, B)
    assert c_found == pytest.approx(c)
    x, y, value, method = mixed_equilibrium(A, B, "lp")
    assert method == "zero-sum"
    assert max(_nash_gaps(A, B, x, y)) < 1e-6
    ref = [xr @ A @ yr for xr, yr in nashpy.Game(A, B).vertex_enumeration()]
    assert min(abs(value - r) for r in ref) < 1e-6
    # not zero-sum once B gets a term in neither form
    assert zero_sum_equivalent(A, B + np.outer(rng.normal(size=m), rng.normal(size=n))) is None


@settings(max_examples=20, deadline=None)
@given(st.integers(2, 4), st.integers(0, 2**31))
def test_bimatrix_equilibrium_is_a_nash_point(m, seed):
    rng = np.random.default_rng(seed)
    A, B = rng.normal(size=(m, m + 1)), rng.normal(size=(m, m + 1))
    x, y = bimatrix_equilibrium(A, B)
    assert max(_nash_gaps(A, B, x, y)) < 1e-6


# ------------------------------------------------------------- the planner, known answer


def test_mixed_planner_answers_a_board_with_one_free_evader_cell():
    """Known answer: every evader cell but one is a ground obstacle (e_ground dominates
    every other term, the weight rule), so the evader's only equilibrium strategy is that
    cell, and the pursuer's equilibrium mix is supported on its best responses to it.
    The LP on the pursuer's payoff alone ignores the ground and fails this (the planner
    of commit 1365c13 picks cell 45; the best response is 99)."""
    planner, opts, game = _game()
    m = game.board.m
    free = m - 1  # top-right corner, away from the evader's last seen cell
    ground = np.ones(m)
    ground[free] = 0.0
    game = dataclasses.replace(game, ground=ground)
    A = pursuer_matrix(game, opts)
    best = np.flatnonzero(A[:, free] >= A[:, free].max() - 1e-9)
    for _ in range(10):
        i, info = planner._choose(game, np.array([0.0, 0.0, 0.0, 0.0]), 0, game.board.middle)
        assert i in best
        assert info["cost"] == pytest.approx(A[best[0], free])
    x, y, _, _ = board_equilibrium(game, A, opts, opts, planner.zero_sum, opts.mixed_solver)
    assert x[best].sum() > 1 - 1e-6 and y[free] > 1 - 1e-6


def test_mixed_planner_plays_a_nash_equilibrium_of_the_real_board():
    """On a real board (buildings and the arena edge in it), the planner's (x, y) is a
    Nash equilibrium of the full bimatrix game (A, B = P_E of 6.16): neither player gains
    by deviating, and the evader's mix avoids the ground cells."""
    planner, opts, game = _game()
    A, B = pursuer_matrix(game, opts), evader_matrix(game, opts)
    assert game.ground.sum() >= 10  # the test board does hold obstacles
    for solver in ("double-oracle", "lp"):
        x, y, _, method = board_equilibrium(game, A, opts, opts, planner.zero_sum, solver)
        assert method == "zero-sum"
        assert max(_nash_gaps(A, B, x, y)) < 1e-5
        assert y[game.ground > 0].sum() < 1e-6


def test_best_response_play_maximises_against_the_evaders_mix():
    planner, opts, game = _game(variant="mixed-br")
    assert opts.mixed_play == "best-response"
    A = pursuer_matrix(game, opts)
    _, y, _, _ = board_equilibrium(game, A, opts, opts, planner.zero_sum, opts.mixed_solver)
    i, info = planner._choose(game, np.zeros(4), 0, game.board.middle)
    assert info["status"] == "mixed"
    assert (A @ y)[i] == pytest.approx((A @ y).max())


def test_weights_not_zero_sum_solve_the_bimatrix_game():
    planner, opts, game = _game(cells=4, e_prox=3.0)
    assert planner.zero_sum is None
    A, B = pursuer_matrix(game, opts), evader_matrix(game, opts)
    x, y, _, method = board_equilibrium(game, A, opts, opts, None)
    assert method == "bimatrix"
    assert max(_nash_gaps(A, B, x, y)) < 1e-6
    _, info = planner._choose(game, np.zeros(4), 0, game.board.middle)
    assert info["status"] == "mixed-bimatrix"


def test_team_mixed_is_a_nash_equilibrium_against_the_team_evader():
    form, ctx = _ctx("ch6-four-occluders", (0, 1))
    opts = dataclasses.replace(form.planner_spec("team-mixed").options, cells=4)
    planner = TeamBoardPlanner(ctx, opts, "team-mixed")
    game = BoardModel(ctx, opts, 18.0).game(np.array([-12.0, -18.0]), np.array([-60.0, -60.0]))
    m = game.board.m
    Bt = team_evader_matrix(game, opts)
    # the team evader matrix is P_E (6.16) against both pursuers at their cells
    for i1, i2 in ((0, 5), (3, 3), (7, 12)):
        hidden = game.shadow[i1] * game.shadow[i2]
        ref = evader_utility(game, hidden, game.board.centres[[i1, i2]], opts)
        assert np.allclose(Bt[i1, i2], ref)
    T = team_matrix(game, opts).reshape(m * m, m)
    B = Bt.reshape(m * m, m)
    x, y, _, method = board_equilibrium(game, T, opts, opts, planner.zero_sum, "lp", team=True)
    assert method == "zero-sum"
    assert max(_nash_gaps(T, B, x, y)) < 1e-5
    pair, info = planner._choose(game, (0, 1), game.board.middle)
    assert info["status"] == "team-mixed" and x[pair[0] * m + pair[1]] > 0
