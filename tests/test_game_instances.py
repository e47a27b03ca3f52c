"""Frozen board games (issue 24 item 4): freezing from a ch. 6 flight, round trip,
determinism, and the loader's one-line refusals of malformed files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from mpctrack.experiments.game_instances import (
    ARRAYS,
    MANIFEST,
    freeze_games,
    is_game_set,
    load_games,
    write_games,
)
from mpctrack.games.solvers.strategic import zero_sum_equivalent
from mpctrack.problem.config import FormulationError

# a 3 × 3 board (9 strategies a side) over one 12 s flight: a real ch. 6 game, cheaply
SMALL = dict(planner="nash[cells=3]", flights=1, duration=12.0)


@pytest.fixture(scope="module")
def frozen(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return freeze_games("ch6-high", 4, tmp_path_factory.mktemp("games") / "set", seed=3,
                        **SMALL)


def test_round_trip_keeps_the_planners_games(frozen: Path) -> None:
    gs = load_games(frozen)
    assert is_game_set(frozen) and is_game_set(frozen / MANIFEST)
    assert gs.n == 4 and gs.shape == (9, 9)
    man = gs.manifest
    assert man["formulation"] == "ch6-high" and man["planner"] == "nash[cells=3]"
    assert man["planner_kind"] == "board-nash" and man["board"]["cells"] == 3
    assert man["made_with"] == {"count": 4, "seed": 3, "flights": 1, "duration": 12.0}
    a = gs.arrays
    assert np.all(a["seed"] == 3) and np.all(np.diff(a["t"]) > 0)
    assert np.all(a["t"] <= 12.0) and np.all((0 <= a["i_now"]) & (a["i_now"] < 9))
    assert np.all(a["j_now"] == 4)  # the evader's cell: the board's middle (6.3)
    for k in range(gs.n):
        A, B = gs.game(k)
        # the weights say c (zero_sum_factor); the matrices alone must agree
        zs = zero_sum_equivalent(A, B)
        assert zs is not None and zs[1] == pytest.approx(man["zero_sum_factor"], rel=1e-9)
    # the arrays as written are the arrays read back (bit for bit, via the stored hash)
    again = write_games(frozen.parent / "copy", dict(a), {k: v for k, v in man.items()
                                                          if k not in ("format",
                                                                       "arrays_hash")})
    assert load_games(again).manifest["arrays_hash"] == man["arrays_hash"]


def test_same_seed_same_games(frozen: Path, tmp_path: Path) -> None:
    again = freeze_games("ch6-high", 4, tmp_path / "again", seed=3, **SMALL)
    assert load_games(again).manifest == load_games(frozen).manifest


def test_not_a_board_planner_is_refused_before_any_flight(tmp_path: Path) -> None:
    with pytest.raises(FormulationError, match="--planner: 'random' is not a one-pursuer"):
        freeze_games("ch6-high", 2, tmp_path / "x", planner="random")
    with pytest.raises(FormulationError, match="--count"):
        freeze_games("ch6-high", 0, tmp_path / "x")
    assert not (tmp_path / "x").exists()


def _copy(frozen: Path, tmp_path: Path) -> Path:
    d = tmp_path / "bad"
    shutil.copytree(frozen, d)
    return d


def _rewrite_manifest(d: Path, **changes: object) -> None:
    man = json.loads((d / MANIFEST).read_text())
    for k, v in changes.items():
        if v is None and k != "zero_sum_factor":
            man.pop(k)
        else:
            man[k] = v
    (d / MANIFEST).write_text(json.dumps(man))


def _rewrite_array(d: Path, name: str, value: np.ndarray) -> None:
    with np.load(d / ARRAYS) as z:
        arrays = {k: z[k] for k in z.files}
    arrays[name] = value
    np.savez(d / ARRAYS, **arrays)


@pytest.mark.parametrize("change, field, reason", [
    ({"format": "mpctrack-instances/1"}, "format", "expected 'mpctrack-games/1'"),
    ({"planner": None}, "planner", "missing"),
    ({"planner": 3}, "planner", "expected str, got int"),
    ({"surprise": 1}, "surprise", "unknown manifest field"),
    ({"zero_sum_factor": -1.0}, "zero_sum_factor", "positive number or null"),
    ({"arrays_hash": "0" * 64}, "<file>", "arrays differ from the manifest"),
])
def test_malformed_manifest_is_one_line(frozen: Path, tmp_path: Path, change: dict,
                                        field: str, reason: str) -> None:
    d = _copy(frozen, tmp_path)
    _rewrite_manifest(d, **change)
    with pytest.raises(FormulationError) as err:
        load_games(d)
    assert err.value.field == field and reason in err.value.reason
    assert "\n" not in str(err.value)
    assert is_game_set(d) == ("format" not in change)


@pytest.mark.parametrize("name, make, reason", [
    ("A", lambda a: np.where(a > 0, np.nan, a), "non-finite values"),
    ("A", lambda a: a.astype(np.float32), "dtype float32"),
    ("B", lambda a: a[:, :, :5], "axis 2 should be 9"),
    ("i_now", lambda a: a + 9, "strategy index out of 0…8"),
    ("t", lambda a: np.array([object()] * len(a), dtype=object), "object arrays"),
    ("extra", None, "unknown array"),
])
def test_malformed_arrays_are_one_line(frozen: Path, tmp_path: Path, name: str,
                                       make: object, reason: str) -> None:
    d = _copy(frozen, tmp_path)
    with np.load(d / ARRAYS) as z:
        old = z[name] if name in z.files else np.zeros(1)
    _rewrite_array(d, name, np.zeros(1) if make is None else make(old))  # type: ignore[operator]
    with pytest.raises(FormulationError) as err:
        load_games(d)
    assert err.value.field == name and reason in err.value.reason
    assert "\n" not in str(err.value)


def test_not_a_set(tmp_path: Path) -> None:
    (tmp_path / MANIFEST).write_text("{not json")
    assert not is_game_set(tmp_path) and not is_game_set(tmp_path / "nowhere")
    with pytest.raises(FormulationError, match="not a JSON manifest"):
        load_games(tmp_path)
    with pytest.raises(FormulationError, match="no such file"):
        load_games(tmp_path / "nowhere")
