"""Issue 26: the board planners keep each board's game and what their rule derives from it
alone (planners.board_model.GAME_CACHE, BoardModel.memo), and the evader its cell maps
(targets.board_evader.GAME_CACHE): a run with the stores flies the same log, decision by
decision, as a run that rebuilds everything at every decision."""

from __future__ import annotations

import pytest
import scenarios as sc

import mpctrack
import mpctrack.planners.board_model as board_model
import mpctrack.targets.board_evader as board_evader
from mpctrack.sim.loop import simulate


@pytest.mark.parametrize("name,planner,duration", [
    ("ch6-medium", "nash", 30.0), ("ch6-medium-tall", "mixed-br", 30.0),
    ("ch6-high", "mixed", 20.0), ("ch6-high", "local-minimax", 20.0),
    ("ch6-high-guard", "guard", 20.0),
    ("ch6-four-occluders", "team-mixed", 12.0), ("ch6-four-occluders", "coop-nash", 12.0),
    ("ch6-four-occluders", "hierarchical", 12.0)])
def test_run_same_with_and_without_game_store(name: str, planner: str, duration: float,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    form = mpctrack.load_formulation(mpctrack.find_formulation(name)).with_duration(duration)
    runs = []
    for keep in (0, board_model.GAME_CACHE):
        monkeypatch.setattr(board_model, "GAME_CACHE", keep)
        monkeypatch.setattr(board_evader, "GAME_CACHE", keep)
        runs.append(simulate(form, planner, seed=2))
    sc.assert_same_runs(*runs)


def test_a_recurring_board_is_built_once(monkeypatch: pytest.MonkeyPatch) -> None:
    form = mpctrack.load_formulation(mpctrack.find_formulation("ch6-medium")).with_duration(20)
    built: list = []
    build = board_model.BoardModel._build

    def counting(self, board, uav_xy):  # noqa: ANN001, ANN202
        built.append(board.key)
        return build(self, board, uav_xy)

    monkeypatch.setattr(board_model.BoardModel, "_build", counting)
    res = simulate(form, "nash", seed=0)
    plays = sum(v for k, v in res.statuses.items() if k.startswith("nash"))
    assert plays >= 20
    assert len(built) == len(set(built))  # never built twice while kept
    assert 0 < len(built) < plays / 2
