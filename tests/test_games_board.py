"""Board, payoffs, stealth map and board planners (thesis chapter 6) against plain loops,
brute force and a second implementation."""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import mpctrack
from mpctrack.dynamics.camera import Camera
from mpctrack.games import pure_nash_equilibria
from mpctrack.games.board import (
    Board,
    agent_map,
    distance_map,
    ground_map,
    local_world,
    shadow_map,
    strategy_shadow,
)
from mpctrack.games.payoffs import (
    EvaderWeights,
    PursuerWeights,
    build_game,
    evader_matrix,
    evader_utility,
    payoff_matrices,
    payoff_matrices_loop,
    pursuer_matrix,
    team_matrix,
    team_matrix_loop,
)
from mpctrack.games.routes import astar
from mpctrack.games.stealth import StealthMap, neighbour_count, shadow_length
from mpctrack.planners.board import least_regret_profile
from mpctrack.problem.config import ConfigValueError, FormulationError
from mpctrack.problem.load import find_formulation
from mpctrack.problem.schema import CameraConfig
from mpctrack.world.world import DiscOccluders, World


def scene(seed: int = 0, prisms: bool = False) -> World:
    """A small world: cylinders, domes, optionally a prism, and a NFZ."""
    rng = np.random.default_rng(seed)
    import shapely

    extra = {}
    if prisms:
        extra = dict(prisms=(shapely.Polygon([(8, -14), (16, -14), (16, -6), (8, -6)]),),
                     prism_heights=np.array([12.0]))
    return World(
        np.array([-40.0, -40.0, 40.0, 40.0]), nfz_margin=3.0,
        nfz_centers=np.array([[14.0, 14.0]]), nfz_radii=np.array([5.0]),
        cylinders=DiscOccluders(rng.uniform(-20, 20, (3, 2)), rng.uniform(2, 5, 3),
                                rng.uniform(6, 14, 3)),
        domes=DiscOccluders(rng.uniform(-20, 20, (2, 2)), rng.uniform(2, 5, 2),
                            rng.uniform(6, 14, 2)),
        **extra)


# ------------------------------------------------------------------ cell ↔ coordinates

@given(st.integers(-50, 50), st.integers(-50, 50), st.floats(0.5, 20.0),
       st.integers(1, 12), st.integers(1, 12), st.floats(0, 1), st.floats(0, 1))
def test_cell_coordinate_bijection(ox, oy, cell, nx_, ny_, fx, fy):
    board = Board(np.array([ox, oy]), cell, nx_, ny_)
    k = np.arange(board.m)
    # every cell ↔ its centre, both ways
    assert np.array_equal(board.cell_of(board.centres), k)
    r, c = board.row_col(k)
    assert np.array_equal(board.index(r, c), k)
    # every point of the board ↔ the cell containing it
    p = board.origin + np.array([fx, fy]) * board.size * (1 - 1e-9)
    j = board.cell_of(p)
    assert 0 <= j < board.m
    assert np.all(np.abs(board.centre_of(j) - p) <= cell / 2 + 1e-9)
    # off the board: −1, or the nearest cell when clipped
    outside = board.origin - 1e-3
    assert board.cell_of(outside) == -1 and board.cell_of(outside, clip=True) == 0


@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.sampled_from([1.0, 2.5, 5.0]),
       st.integers(2, 15))
def test_board_around_is_lattice_aligned_and_centred(x, y, cell, n):
    board = Board.around(np.array([x, y]), cell, n)
    assert board.cell_of(np.array([x, y])) == board.middle
    assert board.corner.dtype.kind == "i"
    assert np.array_equal(board.origin, board.corner * cell)


def test_neighbours_drop_impassable_but_keep_self():
    board = Board(np.zeros(2), 1.0, 3, 3)
    passable = np.ones(9, bool)
    passable[[0, 4]] = False
    assert board.neighbours(4, passable) == [1, 2, 3, 4, 5, 6, 7, 8]
    assert board.neighbours(0) == [0, 1, 3, 4]


# -------------------------------------------------------------------------- cell maps

def test_shadow_map_equals_per_cell_line_of_sight():
    world = scene(1, prisms=True)
    board = Board.around(np.zeros(2), 4.0, 9)
    states = np.array([[-30.0, 5.0, 0.3, 0.0], [25.0, -28.0, 2.0, 0.1]])
    alt = np.array([30.0, 45.0])
    cams = (Camera(CameraConfig(kind="fov", aperture=math.radians(120), range=45.0)),
            Camera(CameraConfig(kind="disk", range=60.0)))
    for cameras in (None, cams):
        got = shadow_map(board, world, states, alt, cameras)
        for n, s in enumerate(states):
            for k, c in enumerate(board.centres):
                seen = bool(world.line_of_sight(np.array([*s[:2], alt[n]]), c))
                if cameras is not None:
                    seen &= bool(cameras[n].sees(s, alt[n], c))
                assert got[n, k] == (not seen)


def test_local_world_keeps_line_of_sight_exact():
    world = scene(2, prisms=True)
    board = Board.around(np.array([5.0, -3.0]), 3.0, 4)
    box = board.bbox(pad=2.0)
    near = local_world(world, box)
    assert 0 < near.n_occluders < world.n_occluders
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = box
    obs = np.column_stack([rng.uniform(x0, x1, 3000), rng.uniform(y0, y1, 3000),
                           rng.uniform(5, 40, 3000)])
    tgt = np.column_stack([rng.uniform(x0, x1, 3000), rng.uniform(y0, y1, 3000)])
    assert np.array_equal(near.line_of_sight(obs, tgt), world.line_of_sight(obs, tgt))


def test_strategy_shadow_orbit_equals_loop():
    world = scene(3)
    board = Board.around(np.zeros(2), 5.0, 5)
    radius, samples, alt = 9.0, 5, 30.0
    got = strategy_shadow(board, world, alt, None, radius, samples)
    for i, ci in enumerate(board.centres):
        for j, cj in enumerate(board.centres):
            hidden = 0
            for a in 2 * np.pi * np.arange(samples) / samples:
                o = np.array([ci[0] + radius * np.cos(a), ci[1] + radius * np.sin(a), alt])
                hidden += not world.line_of_sight(o, cj)
            assert got[i, j] == pytest.approx(hidden / samples)


def test_ground_and_distance_maps_by_hand():
    world = World(np.array([0.0, 0.0, 20.0, 10.0]),
                  cylinders=DiscOccluders(np.array([[5.0, 5.0]]), np.array([1.0]),
                                          np.array([5.0])))
    board = Board(np.array([0, 0]), 5.0, 5, 2)  # x from 0 to 25: last column outside
    g = ground_map(board, world).reshape(2, 5)
    # the disc at (5, 5) touches the four cells around that corner; column 4 leaves bounds
    assert g.tolist() == [[1, 1, 0, 0, 1], [1, 1, 0, 0, 1]]
    d = distance_map(board, board.centre_of(0))
    assert d[0] == 1.0 and np.all(np.diff(d[:5]) < 0)
    assert agent_map(board, np.array([7.0, 7.0])).tolist() == [0] * 6 + [1] + [0] * 3
    assert agent_map(board, np.array([-1.0, 7.0])).sum() == 0


# --------------------------------------------------------------------------- payoffs

@pytest.mark.parametrize("orbit,camera,anchor,stealth", [
    (0.0, None, "board", False),
    (0.0, "fov", "arena", True),
    (7.0, "disk", "arena", False),
])
def test_payoff_matrices_equal_per_cell_loop(orbit, camera, anchor, stealth):
    world = scene(4, prisms=True)
    board = Board.around(np.array([2.0, 1.0]), 5.0, 5)
    cam = None if camera is None else Camera(CameraConfig(kind=camera, range=30.0,
                                                          aperture=math.radians(150)))
    pw = PursuerWeights(w_shadow=7.0, w_nfz=9.0, w_prox=1.5, w_center=0.7)
    ew = EvaderWeights(e_shadow=8.0, e_prox=0.5, e_center=2.0, e_stealth=1.5, e_anchor=anchor)
    sm = StealthMap.build(world, 6.0) if stealth else None
    kw = dict(camera=cam, orbit_radius=orbit, samples=4, heading_from=np.array([-30.0, 9.0]),
              stealth=sm)
    A, B = payoff_matrices(board, world, 25.0, pw, ew, **kw)
    A2, B2 = payoff_matrices_loop(board, world, 25.0, pw, ew, **kw)
    assert np.allclose(A, A2, atol=1e-12) and np.allclose(B, B2, atol=1e-12)
    # the matrices are not trivial: shadows, NFZ cells and the stealth map all show up
    game = build_game(board, world, 25.0, stealth=sm, **{k: v for k, v in kw.items()
                                                         if k != "stealth"})
    assert game.shadow.max() > 0 and game.nfz.max() == 1
    assert (game.stealth.max() > 0) == stealth


def test_team_matrix_equals_loop_and_reduces_to_individual():
    world = scene(5)
    board = Board.around(np.zeros(2), 6.0, 4)
    game = build_game(board, world, 30.0, orbit_radius=5.0, samples=4)
    w = PursuerWeights()
    T = team_matrix(game, w)
    assert np.allclose(T, team_matrix_loop(game, w))
    assert np.allclose(team_matrix(game, w, 7), T[:, :, 7])
    # both pursuers in one cell with a 0/1 shadow map: the team payoff is twice the
    # individual one, but the shadow is counted once (AND of a map with itself)
    point = build_game(board, world, 30.0)
    A = pursuer_matrix(point, w)
    Tp = team_matrix(point, w)
    idx = np.arange(board.m)
    shadow = w.w_shadow * w.w_evader * point.shadow
    assert np.allclose(Tp[idx, idx, :], 2 * A + shadow)


def test_evader_utility_is_the_matrix_row_of_the_pursuers_cell():
    world = scene(6)
    board = Board.around(np.zeros(2), 5.0, 6)
    ew = EvaderWeights()
    game = build_game(board, world, 30.0)
    B = evader_matrix(game, ew)
    for i in (0, 7, 20, 35):
        state = np.array([*board.centre_of(i), 0.0, 0.0])
        hidden = shadow_map(board, world, state[None], np.array([30.0]))[0]
        assert np.allclose(evader_utility(game, hidden, state[None, :2], ew), B[i])


def test_weight_rules():
    PursuerWeights(w_nfz=10.0, w_pursuer=1.0, w_shadow=10.0, w_evader=1.0)  # equality ok
    with pytest.raises(ConfigValueError, match="w_nfz·w_P ≥ w_sh·w_E"):
        PursuerWeights(w_nfz=4.0, w_pursuer=2.0, w_shadow=10.0, w_evader=1.0)
    with pytest.raises(ConfigValueError, match="e_ground"):
        EvaderWeights(e_ground=5.0)


def test_weight_rule_checked_when_the_formulation_loads(tmp_path):
    text = find_formulation("ch6-light").read_text()
    bad = text.replace('kind = "board-utility"       # 6.5.1',
                       'kind = "board-utility"\nw_nfz = 1.0')
    assert bad != text
    path = tmp_path / "bad.toml"
    path.write_text(bad)
    with pytest.raises(FormulationError) as err:
        mpctrack.load_formulation(path)
    assert err.value.field == "planners.utility.w_nfz"
    assert "w_nfz·w_P ≥ w_sh·w_E" in err.value.reason


# ---------------------------------------------------------------------- stealth map

def test_stealth_neighbour_count_equals_plain_loop():
    rng = np.random.default_rng(3)
    occ = rng.random((7, 9)) < 0.3
    got = neighbour_count(occ)
    for r, c in itertools.product(range(7), range(9)):
        want = sum(occ[rr, cc] for rr in range(r - 1, r + 2) for cc in range(c - 1, c + 2)
                   if 0 <= rr < 7 and 0 <= cc < 9)
        assert got[r, c] == want
    assert got.max() <= 9


def test_stealth_map_marks_obstacle_cells_and_reads_back():
    world = scene(7)
    sm = StealthMap.build(world, 8.0)
    b = sm.board
    for k, c in enumerate(b.centres):
        x, y = c
        h = b.cell / 2
        hit = any(math.hypot(ox - min(max(ox, x - h), x + h), oy - min(max(oy, y - h), y + h))
                  <= r for occ in (world.cylinders, world.domes)
                  for (ox, oy), r in zip(occ.centers, occ.radii, strict=True))
        assert sm.occupied.reshape(-1)[k] == hit
    assert np.array_equal(sm.at(b.centres), sm.values.reshape(-1))
    assert sm.at(np.array([1e4, 0.0])) == 0


def test_shadow_length_similar_triangles():
    # eye 40 m up, 30 m from a 10 m wall: the ray over the top lands 10 m beyond it
    assert shadow_length(30.0, 10.0, 40.0) == pytest.approx(10.0)
    assert shadow_length(30.0, 50.0, 40.0) == math.inf


# -------------------------------------------------------------------------- realisation

def _grid_graph(board: Board, ok: np.ndarray) -> nx.Graph:
    g = nx.Graph()
    for k in range(board.m):
        if not ok[k]:
            continue
        r, c = divmod(k, board.nx)
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            rr, cc = r + dr, c + dc
            if not (0 <= rr < board.ny and 0 <= cc < board.nx):
                continue
            n = rr * board.nx + cc
            if not ok[n] or (dr and dc and not (ok[r * board.nx + cc] and ok[rr * board.nx + c])):
                continue
            g.add_edge(k, n, weight=math.sqrt(2) if dr and dc else 1.0)
    return g


@given(st.integers(0, 10_000))
def test_astar_matches_networkx_shortest_paths(seed):
    rng = np.random.default_rng(seed)
    board = Board(np.zeros(2), 1.0, int(rng.integers(2, 9)), int(rng.integers(2, 9)))
    ok = rng.random(board.m) > 0.3
    s, t = (int(v) for v in rng.integers(0, board.m, 2))
    ok[s] = ok[t] = True
    path = astar(board, ok, s, t)
    g = _grid_graph(board, ok)
    g.add_nodes_from([s, t])
    if not nx.has_path(g, s, t):
        assert path is None
        return
    want = nx.shortest_path_length(g, s, t, weight="weight")
    assert path[0] == s and path[-1] == t
    length = sum(g.edges[a, b]["weight"] for a, b in itertools.pairwise(path))
    assert length == pytest.approx(want)


@given(st.integers(0, 10_000))
def test_least_regret_profile_is_a_pure_nash_when_one_exists(seed):
    rng = np.random.default_rng(seed)
    A, B = rng.integers(0, 4, (2, 5, 6)).astype(float)
    i, j = least_regret_profile(A, B)
    ne = pure_nash_equilibria(A, B)
    assert ((i, j) in ne) == bool(ne)


# ------------------------------------------------------------------------ end to end

SINGLE = ("board-utility", "board-minimax", "board-local-minimax", "board-nash", "board-mixed")
TEAM = ("board-coop-nash", "board-pareto", "board-hierarchical", "board-team-utility",
        "board-team-mixed")


def _check_run(res, form) -> None:
    m = res.metrics
    assert m["nfz_incursions"] == 0
    assert m["min_nfz_clearance_m"] > 0
    assert 0.0 <= m["visibility_ratio"] <= 1.0
    # the evader stays in the closed arena and out of every building
    xy = res.log.target[:, :2]
    assert np.all(form.world.inside_bounds(xy))
    occ = form.world.cylinders
    gap = np.linalg.norm(xy[:, None] - occ.centers[None], axis=2) - occ.radii[None]
    assert gap.min() > 0


@pytest.mark.parametrize("planner", SINGLE)
def test_single_pursuer_planners_end_to_end(planner):
    form = mpctrack.load_formulation(find_formulation("ch6-high"))
    res = mpctrack.simulate(form, form.default_spec(planner), seed=1, duration=25.0)
    _check_run(res, form)
    assert res.metrics["n_decisions"] == 125
    assert sum(res.statuses.values()) == 25  # one game decision per second


@pytest.mark.parametrize("planner", TEAM)
def test_two_pursuer_planners_end_to_end(planner):
    form = mpctrack.load_formulation(find_formulation("ch6-four-occluders"))
    res = mpctrack.simulate(form, planner, seed=2, duration=25.0)
    _check_run(res, form)
    assert res.log.bank_cmd.shape[1] == 2


def test_team_planner_needs_two_uavs():
    form = mpctrack.load_formulation(find_formulation("ch6-light"))
    with pytest.raises(FormulationError, match="exactly two UAVs"):
        mpctrack.simulate(form, "board-coop-nash", duration=1.0)


def test_team_rules_choose_what_the_thesis_says():
    from mpctrack.interfaces import Context
    from mpctrack.planners.board import BoardModel, TeamBoardPlanner
    from mpctrack.sim.loop import aircraft_of

    form = mpctrack.load_formulation(find_formulation("ch6-four-occluders"))
    ctx = Context(form, form.world, aircraft_of(form), tuple(Camera(u.camera) for u in
                                                              form.uavs),
                  np.random.default_rng(0), (0, 1))
    opts = form.planner_spec("coop-nash").options
    model = BoardModel(ctx, opts, 18.0)
    game = model.game(np.array([-12.0, -18.0]), np.array([-60.0, -60.0]))
    j = game.board.middle
    T = team_matrix(game, opts, j)
    A = pursuer_matrix(game, opts)

    def pick(rule):
        return TeamBoardPlanner(ctx, opts, rule)._choose(game, (0, 1), j)[0]

    assert pick("coop-nash") in pure_nash_equilibria(T, T)  # 6.6.3, eq. 6.20-6.21
    k1, k2 = pick("pareto")  # 6.6.4: both maximise the same individual payoff
    assert k1 == k2 == int(np.argmax(A[:, j]))
    leader, follower = pick("hierarchical")  # 6.6.1-6.6.2
    assert leader == int(np.argmax(A[:, j])) and follower == int(np.argmax(T[leader]))
    assert T[pick("team-utility")] == T.max()  # eq. 6.19


def test_mixed_planner_is_seeded_and_seeds_differ():
    form = mpctrack.load_formulation(find_formulation("ch6-medium"))
    a = mpctrack.simulate(form, "mixed", seed=3, duration=15.0)
    b = mpctrack.simulate(form, "mixed", seed=3, duration=15.0)
    assert np.array_equal(a.log.uav, b.log.uav)
    # seeds move the evader's start (start_spread), so runs differ between seeds
    c = mpctrack.simulate(form, "mixed", seed=4, duration=15.0)
    assert not np.array_equal(a.log.target[0], c.log.target[0])


def test_evader_hides_from_a_still_observer():
    """Against a UAV hovering in place (a still observer), the utility-maximising evader
    drives from open ground into a building's shadow and stays there."""
    from mpctrack.interfaces import Context
    from mpctrack.sim.loop import aircraft_of
    from mpctrack.targets.board_evader import BoardEvader, BoardEvaderOptions

    form = mpctrack.load_formulation(find_formulation("ch6-four-occluders-solo"))
    world = form.world
    ctx = Context(form, world, aircraft_of(form), (), np.random.default_rng(0), (0,))
    ev = BoardEvader(ctx, BoardEvaderOptions())
    uav = np.array([[-70.0, -70.0, 0.0, 0.0]])
    eye = np.array([-70.0, -70.0, 40.0])
    ev.state[:2] = [-5.0, -40.0]
    assert world.line_of_sight(eye, ev.state[:2])
    for k in range(300):
        ev.act(k * 0.1, uav)
        ev.advance(0.1)
    assert not world.line_of_sight(eye, ev.state[:2])
    assert ev.decisions == 30


# ------------------------------------------------------------------------------ tables

def test_ch6_tables_name_real_cells_and_checks_decide_by_paired_seeds(monkeypatch):
    """The cells, checks and derived text of tables 6.1–6.4. The solvers-on-identical-games
    section inside ``derive`` (~30 s of CPU per table over every shipped game) is
    recorded, not run: what it prints on the shipped games is
    ``test_the_games_section_on_the_shipped_ch6_high_sets`` below."""
    from mpctrack.reproduce import game_solvers
    from mpctrack.reproduce.ch6 import VARIANT, fallback_shares
    from mpctrack.reproduce.spec import Samples, tables

    asked: list[tuple[str, bool]] = []
    monkeypatch.setattr(game_solvers, "section",
                        lambda formulation, quick: asked.append((formulation, quick)) or "")

    specs = {n: s for n, s in tables().items() if n in
             ("table-6.1", "table-6.2", "table-6.3", "table-6.4")}
    assert len(specs) == 4
    for spec in specs.values():
        records = []
        for n, cell in enumerate(spec.cells.values()):
            form = mpctrack.load_formulation(find_formulation(cell.formulation))
            assert form.name == cell.formulation
            form.planner_spec(cell.planner)  # the variant exists
            for metric, value in cell.thesis.items():
                assert metric in spec.metrics
                assert 0 <= value <= (1 if metric == "visibility_ratio" else 450)
            for seed in range(4):  # cell n better than cell n-1 by 1 point on every seed
                records.append({"formulation": cell.formulation, "planner": cell.planner,
                                "seed": seed, "statuses": {"nash": 3, "nash-fallback-x": 1},
                                "metrics": {"visibility_ratio": 0.5 + 0.01 * n + 0.001 * seed,
                                            "vis_loss_s": 10.0 - n}})
        samples = Samples(spec, records)
        for check in spec.checks:
            statement, verdict = check(samples)
            assert isinstance(statement, str) and verdict.symbol in "✔✘"
            # equal paired differences, except against a thesis figure (one number: the
            # per-seed differences vary, so the t-test decides; ch6._beats)
            assert verdict.method.startswith("exact") or "thesis's best" in statement
        if spec.derive is not None:
            asked.clear()
            assert "Ranking" in spec.derive(samples)
            # these records are not quick runs (no duration_s): the full section is asked for,
            # of the table's own formulation
            assert asked == [(next(iter(spec.cells.values())).formulation, False)], asked
        if "table-6.4" != spec.name:
            assert (VARIANT, "Nash") in spec.cells
            assert "25% of 16" in fallback_shares(spec, samples.statuses)
    t61 = specs["table-6.1"]
    assert t61.cells[("low density", "Nash")].thesis == {"visibility_ratio": 0.96,
                                                        "vis_loss_s": 15}
    # Nash 10 points above every other column, with seed noise: the paired t-test decides
    rng = np.random.default_rng(0)
    records = [{"formulation": c.formulation, "planner": c.planner, "seed": seed,
                "metrics": {"visibility_ratio": (0.9 if key[1] == "Nash" else 0.8)
                            + 0.02 * rng.standard_normal()}}
               for key, c in t61.cells.items() for seed in range(6)]
    verdicts = [check(Samples(t61, records))[1] for check in t61.checks]
    assert all(v.symbol == "✔" and v.method == "paired t" for v in verdicts[:1] + verdicts[-2:])


def test_the_games_section_on_the_shipped_ch6_high_sets(monkeypatch):
    """The section of the ch. 6 tables on real shipped games: both of ch6-high's sets (9 × 9
    and 100 × 100 strategies), the first two games of each, every answer checked."""
    from mpctrack.experiments.game_gambit import gambit_missing
    from mpctrack.reproduce import game_solvers

    assert len(game_solvers.game_sets("ch6-high")) == 2
    monkeypatch.setattr(game_solvers, "QUICK_GAMES", 2)
    text = game_solvers.section("ch6-high", quick=True)
    assert text.startswith("### Solvers on identical games")
    assert "(2 of 9 × 9, 2 of 100 × 100 strategies" in text
    assert "| tabu-nash | 4 | 4 | 0 |" in text and "| zero-sum-lp | 4 | 4 | 0 |" in text
    if gambit_missing() is None:
        assert "✔ every pure equilibrium the package reports is one of Gambit's" in text
        assert "✔ every zero-sum value equals Gambit's lp to 1e-6" in text
    else:
        assert "not measured (pygambit is not installed)" in text


def test_landscape_figure_writes_a_png(tmp_path):
    from mpctrack.reproduce.ch6 import landscape_figure

    path = landscape_figure("ch6-medium", tmp_path / "f.png", quick=True)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_evader_with_stealth_attraction_runs(tmp_path):
    """The indicator of stealthiness (6.8) as the evader's attraction term, end to end:
    L_sh from eq. 6.22 at the default distance, the map built once."""
    text = find_formulation("ch6-medium").read_text()
    path = tmp_path / "stealthy.toml"
    path.write_text(text + "\n[target.options]\ne_stealth = 2.0\n")  # merged over ch6-light's
    form = mpctrack.load_formulation(path)
    assert form.target_options.e_stealth == 2.0
    res = mpctrack.simulate(form, "utility", seed=0, duration=10.0)
    _check_run(res, form)
    from mpctrack.targets.board_evader import BoardEvader

    ev = mpctrack.sim.loop.make_target(form, np.random.default_rng(0))
    assert isinstance(ev, BoardEvader) and ev.stealth is not None
    h = form.world.cylinders.heights.mean()
    assert ev.stealth.board.cell == pytest.approx(shadow_length(50.0, h, 40.0))
