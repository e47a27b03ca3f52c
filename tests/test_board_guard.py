"""board-guard (the escape-guarding maximin board rule, issue 16 item 9) against brute
force, and end to end in the simulator on the high-density board."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack.games.board import Board
from mpctrack.planners.board_guard import BoardGuardOptions, escape_set, guarded_values
from mpctrack.problem.config import FormulationError, build


def _reachable_brute(board: Board, free: np.ndarray, start: int, radius: int) -> set[int]:
    """Every cell joined to ``start`` by a walk of ≤ ``radius`` king moves over free
    cells (enumerating all walks: an independent reference to the breadth-first search)."""
    moves = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)]
    out = {start}
    for n in range(1, radius + 1):
        for walk in itertools.product(moves, repeat=n):
            r, c = divmod(start, board.nx)
            ok = True
            for dr, dc in walk:
                r, c = r + dr, c + dc
                if not (0 <= r < board.ny and 0 <= c < board.nx) or not free[r * board.nx + c]:
                    ok = False
                    break
            if ok:
                out.add(r * board.nx + c)
    return out


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 6), st.integers(0, 2), st.data())
def test_escape_set_is_the_king_move_reach(n: int, radius: int, data: st.DataObject) -> None:
    board = Board(np.array([0, 0]), 5.0, n, n)
    free = np.array(data.draw(st.lists(st.booleans(), min_size=n * n, max_size=n * n)))
    start = data.draw(st.integers(0, n * n - 1))
    got = escape_set(board, free, start, radius)
    assert set(got.tolist()) == _reachable_brute(board, free, start, radius)
    assert start in got and list(got) == sorted(got)


def test_escape_set_on_open_ground_is_the_chebyshev_square() -> None:
    board = Board(np.array([0, 0]), 5.0, 9, 9)
    got = escape_set(board, np.ones(81, bool), board.middle, 2)
    rows, cols = board.row_col(got)
    assert len(got) == 25 and np.all(np.abs(rows - 4) <= 2) and np.all(np.abs(cols - 4) <= 2)


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 7), st.data())
def test_guarded_values_against_a_loop(m: int, data: st.DataObject) -> None:
    Z = np.array(data.draw(st.lists(st.floats(-50, 50), min_size=m * m, max_size=m * m))
                 ).reshape(m, m)
    escape = np.array(sorted(data.draw(st.sets(st.integers(0, m - 1), min_size=1))))
    nfz = np.array(data.draw(st.lists(st.integers(0, 1), min_size=m, max_size=m)))
    got = guarded_values(Z, escape, nfz)
    for i in range(m):
        want = -np.inf if nfz[i] else min(Z[i, j] for j in escape)
        assert got[i] == want


def test_the_guard_prefers_the_cell_that_sees_the_step_aside() -> None:
    """Cell 0 sees the evader's cell but not its neighbour; cell 1 sees both but is a
    little less close: utility max (against the current cell) picks 0, the guard 1."""
    Z = np.array([[5.0, -5.0, 0.0], [4.0, 4.0, 0.0], [9.0, 9.0, 9.0]])
    nfz = np.array([0, 0, 1])  # the best cell of all is over a no-fly zone
    v = guarded_values(Z, np.array([0, 1]), nfz)
    assert int(np.argmax(Z[:2, 0])) == 0 and int(np.argmax(v)) == 1 and v[2] == -np.inf


@pytest.mark.parametrize("key, value", [("escape_cells", -1), ("keep_margin", -0.5),
                                        ("w_move", -1.0)])
def test_options_out_of_range_are_one_line_errors(key: str, value: float) -> None:
    with pytest.raises(FormulationError, match=f"f.toml: {key}: "):
        build(BoardGuardOptions, {key: value}, "f.toml")
    assert build(BoardGuardOptions, {}, "f.toml").escape_cells == 1


def test_board_guard_flies_the_high_density_board_safely_and_deterministically() -> None:
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation
    from mpctrack.sim.loop import simulate

    form = load_formulation(find_formulation("ch6-high-guard"))
    assert form.planner_spec("guard").kind == "board-guard"
    runs = [simulate(form, "guard", seed=1, duration=10.0) for _ in range(2)]
    a, b = (r.metrics for r in runs)
    assert a["nfz_incursions"] == 0 and a["visibility_ratio"] > 0
    assert a["visibility_ratio"] == b["visibility_ratio"]
    assert np.array_equal(runs[0].log.uav, runs[1].log.uav)
    assert runs[0].statuses.get("guard", 0) > 0


@pytest.mark.parametrize("level, expected", [(0.99, "✔"), (0.95, "✘"), (0.98, "≈")])
def test_table_6_2_decides_the_guard_against_the_thesis_figure(level: float,
                                                               expected: str) -> None:
    """The Table 6.2 finding "the guard sees more than the thesis's 98 %": every seed
    near ``level`` (spread ±0.5 point), so above, below or straddling 98 %."""
    from mpctrack.reproduce.spec import Samples, tables

    spec = tables()["table-6.2"]
    cell = spec.cells[("high density", "Escape guard (ours)")]
    assert (cell.formulation, cell.planner) == ("ch6-high-guard", "guard")
    spread = [0.004, -0.005, 0.002, -0.001, 0.0, 0.003]
    records = [{"formulation": cell.formulation, "planner": cell.planner, "seed": s,
                "metrics": {"visibility_ratio": level + d}} for s, d in enumerate(spread)]
    check = next(c for c in spec.checks if "vs_thesis" in c.__qualname__)
    text, verdict = check(Samples(spec, records))
    assert verdict.symbol == expected and verdict.n == 6 and "98%" in text


def _guard_planner(**changes: object):
    import dataclasses

    from mpctrack.dynamics.camera import Camera
    from mpctrack.interfaces import Context
    from mpctrack.planners.board_guard import BoardGuardPlanner
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation
    from mpctrack.sim.loop import aircraft_of

    form = load_formulation(find_formulation("ch6-high-guard"))
    opts = dataclasses.replace(form.planner_spec("guard").options, **changes)
    ctx = Context(form, form.world, aircraft_of(form),
                  tuple(Camera(u.camera) for u in form.uavs), np.random.default_rng(0), (0,))
    return BoardGuardPlanner(ctx, opts)


def test_the_route_keeps_the_evader_in_view_where_it_can() -> None:
    """A wall of hidden cells across the board with one gap: the route goes through the
    gap (every cell in view but its two ends); with no gap, the plain NFZ-clear route."""
    from mpctrack.games.routes import astar
    from mpctrack.planners.board_guard import InViewRealiser

    real = _guard_planner().real
    assert isinstance(real, InViewRealiser)
    assert not isinstance(_guard_planner(route_in_view=False).real, InViewRealiser)
    board = Board(np.array([0, 0]), 5.0, 10, 10)
    free = np.ones(board.m, bool)
    start, goal = board.index(0, 0), board.index(0, 9)
    in_view = np.ones(board.m, bool)
    in_view[board.index(np.arange(10), 5)] = False
    in_view[board.index(9, 5)] = True  # the gap, far from the straight line
    real.set_goal(board, goal, free)
    real.in_view = in_view
    route = real._route_from(start)
    assert route[0] == start and route[-1] == goal and board.index(9, 5) in route
    assert in_view[route[1:-1]].all()
    in_view[board.index(9, 5)] = False  # no route in view: the plain one
    real.set_goal(board, goal, free)
    real.in_view = in_view
    assert real._route_from(start) == astar(board, free, start, goal)
    assert real.fallbacks == 0
