"""Issue 27: the game-set loader (mpctrack.experiments.game_instances: load_games,
is_game_set, find_game_sets) and the readers it shares with the decision-point sets
(instances.load_manifest, load_npz), on a 2-game, 3 × 3 set written by hand (no flight):
every refusal is one FormulationError whose file, field and reason are checked whole."""

from __future__ import annotations

import contextlib
import json
import signal
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from mpctrack.experiments.game_instances import (
    ARRAYS,
    FORMAT,
    MANIFEST,
    find_game_sets,
    is_game_set,
    load_games,
    write_games,
)
from mpctrack.experiments.instances import load_manifest, load_npz
from mpctrack.problem.config import FormulationError

K, M = 2, 3


def arrays() -> dict[str, np.ndarray]:
    a = np.arange(K * M * M, dtype=float).reshape(K, M, M)
    return {"A": a, "B": -2.0 * a, "evader_now": np.ones((K, M)),
            "i_now": np.array([0, 2]), "j_now": np.array([1, 0]), "t": np.array([1.0, 2.0]),
            "seed": np.array([3, 3]), "play": np.array([0, 1]),
            "board_centre": np.zeros((K, 2)), "uav_state": np.zeros((K, 4))}


def manifest() -> dict:
    return {"name": "hand", "formulation": "ch6-high", "formulation_path": "ch6-high",
            "formulation_hash": "abc", "planner": "nash", "planner_kind": "board-nash",
            "planner_options": {}, "board": {"cells": 3, "strategies": M},
            "zero_sum_factor": 2.0, "made_with": {"count": K}}


@pytest.fixture
def good(tmp_path: Path) -> Path:
    return write_games(tmp_path / "set", arrays(), manifest())


def refused(path: Path | str) -> FormulationError:
    with pytest.raises(FormulationError) as err:
        load_games(path)
    return err.value


def edit_manifest(d: Path, **change) -> Path:  # noqa: ANN003
    data = json.loads((d / MANIFEST).read_text())
    for k, v in change.items():
        if v is ...:
            del data[k]
        else:
            data[k] = v
    (d / MANIFEST).write_text(json.dumps(data))
    return d / MANIFEST


def test_a_written_set_loads_whole_and_read_only(good: Path) -> None:
    for path in (good, good / MANIFEST, str(good)):
        gs = load_games(path)
        assert gs.path == good and gs.n == K and gs.shape == (M, M) and gs.name == "hand"
        assert gs.manifest["format"] == FORMAT and gs.manifest["zero_sum_factor"] == 2.0
        A, B = gs.game(1)
        assert np.array_equal(A, arrays()["A"][1]) and np.array_equal(B, arrays()["B"][1])
        assert all(not a.flags.writeable for a in gs.arrays.values())
        assert set(gs.arrays) == set(arrays())


@pytest.mark.parametrize("value", [None, 1, 0.5])
def test_zero_sum_factor_positive_or_null_is_accepted(tmp_path: Path, value: object) -> None:
    d = write_games(tmp_path / "s", arrays(), {**manifest(), "zero_sum_factor": value})
    assert load_games(d).manifest["zero_sum_factor"] == value


@pytest.mark.parametrize("value", [0, 0.0, -1.0, float("inf"), float("nan")])
def test_zero_sum_factor_not_positive_is_refused(good: Path, value: float) -> None:
    f = edit_manifest(good, zero_sum_factor=value)
    e = refused(good)
    assert (e.file, e.field, e.reason) == (str(f), "zero_sum_factor",
                                           "a positive number or null expected")


@pytest.mark.parametrize("change, field, reason", [
    ({"format": "mpctrack-instances/1"}, "format",
     "expected 'mpctrack-games/1', got 'mpctrack-instances/1'"),
    ({"format": ...}, "format", "expected 'mpctrack-games/1', got None"),
    ({"name": ...}, "name", "missing"),
    ({"arrays_hash": ...}, "arrays_hash", "missing"),
    ({"board": "3x3"}, "board", "expected dict, got str"),
    ({"planner": 3}, "planner", "expected str, got int"),
    ({"zero_sum_factor": True}, "zero_sum_factor", "expected a number, got bool"),
    ({"zero_sum_factor": "2"}, "zero_sum_factor", "expected a number, got str"),
    ({"zz": 1, "extra": 2}, "extra", "unknown manifest field"),
])
def test_malformed_manifest_fields(good: Path, change: dict, field: str, reason: str) -> None:
    f = edit_manifest(good, **change)
    e = refused(good / MANIFEST)
    assert (e.file, e.field, e.reason) == (str(f), field, reason)
    assert str(e) == f"{f}: {field}: {reason}"


def test_manifest_missing_or_not_an_object(tmp_path: Path) -> None:
    e = refused(tmp_path)
    assert (e.field, e.reason) == ("<file>", "no such file (not a game set)")
    assert e.file == str(tmp_path / MANIFEST)
    (tmp_path / MANIFEST).write_text("[1, 2]")
    e = refused(tmp_path)
    assert (e.file, e.field, e.reason) == (str(tmp_path / MANIFEST), "<top level>",
                                           "expected a JSON object")
    (tmp_path / MANIFEST).write_text("{no json")
    e = refused(tmp_path)
    assert e.field == "<file>" and e.reason.startswith("not a JSON manifest (")
    assert e.file == str(tmp_path / MANIFEST)
    (tmp_path / MANIFEST).write_bytes(b"\xff\xfe{")
    assert refused(tmp_path).reason.startswith("not a JSON manifest (")


def save(d: Path, a: dict) -> Path:
    np.savez(d / ARRAYS, **a)
    return d / ARRAYS


@pytest.mark.parametrize("edit, field, reason", [
    (lambda a: a.update(extra=np.zeros(2)), "extra", "unknown array"),
    (lambda a: a.pop("play"), "play", "missing array"),
    (lambda a: a.update(t=a["t"].astype(np.float32)), "t", "dtype float32, expected float64"),
    (lambda a: a.update(i_now=a["i_now"].astype(np.int32)), "i_now",
     "dtype int32, expected int64"),
    (lambda a: a.update(A=a["A"][0]), "A", "shape (3, 3), expected 3 axes"),
    (lambda a: a.update(B=a["B"][:, :2]), "B", "shape (2, 2, 3): axis 1 should be 3"),
    (lambda a: a.update(evader_now=np.ones((K, 4))), "evader_now",
     "shape (2, 4): axis 1 should be 3"),
    (lambda a: a.update(t=np.ones(3)), "t", "shape (3,): axis 0 should be 2"),
    (lambda a: a.update(uav_state=np.zeros((K, 3))), "uav_state",
     "shape (2, 3): axis 1 should be 4"),
    (lambda a: a["A"].__setitem__((1, 2, 2), np.nan), "A", "non-finite values"),
    (lambda a: a["evader_now"].__setitem__((0, 0), -np.inf), "evader_now", "non-finite values"),
    (lambda a: a["i_now"].__setitem__(1, 3), "i_now", "game 1: strategy index out of 0…2"),
    (lambda a: a["i_now"].__setitem__(0, -1), "i_now", "game 0: strategy index out of 0…2"),
    (lambda a: a["j_now"].__setitem__(1, 3), "j_now", "game 1: strategy index out of 0…2"),
])
def test_malformed_arrays(good: Path, edit, field: str, reason: str) -> None:  # noqa: ANN001
    a = dict(np.load(good / ARRAYS))
    edit(a)
    f = save(good, a)
    e = refused(good)
    assert (e.file, e.field, e.reason) == (str(f), field, reason)


def test_a_valid_extreme_index_is_accepted(tmp_path: Path) -> None:
    a = arrays()
    a["i_now"], a["j_now"] = np.array([2, 0]), np.array([0, 2])
    assert load_games(write_games(tmp_path / "s", a, manifest())).n == K


@pytest.mark.parametrize("shape, dims", [((0, M, M), "(0, 3, 3)"), ((K, 0, M), "(2, 0, 3)"),
                                         ((K, M, 0), "(2, 3, 0)")])
def test_no_games_is_refused(good: Path, shape: tuple, dims: str) -> None:
    a = dict(np.load(good / ARRAYS))
    k, m, n = shape
    a.update(A=np.zeros(shape), B=np.zeros(shape), evader_now=np.zeros((k, n)),
             i_now=np.zeros(k, np.int64), j_now=np.zeros(k, np.int64), t=np.zeros(k),
             seed=np.zeros(k, np.int64), play=np.zeros(k, np.int64),
             board_centre=np.zeros((k, 2)), uav_state=np.zeros((k, 4)))
    f = save(good, a)
    e = refused(good)
    assert (e.file, e.field, e.reason) == (str(f), "A", f"no games (shape {dims})")


def test_arrays_must_match_the_manifests_hash(good: Path) -> None:
    a = dict(np.load(good / ARRAYS))
    a["t"] = a["t"] + 1.0
    f = save(good, a)
    e = refused(good)
    assert (e.file, e.field, e.reason) == (str(f), "<file>",
                                           "arrays differ from the manifest's arrays_hash")


@pytest.mark.parametrize("m, n, strategies", [(3, 3, 4), (3, 3, None), (2, 3, 2), (3, 2, 3),
                                               (2, 3, 3)])
def test_board_strategies_must_match_the_matrices(tmp_path: Path, m: int, n: int,
                                                  strategies: int | None) -> None:
    a = arrays()
    a.update(A=np.zeros((K, m, n)), B=np.zeros((K, m, n)), evader_now=np.zeros((K, n)),
             i_now=np.zeros(K, np.int64), j_now=np.zeros(K, np.int64))
    board = {"cells": 3} if strategies is None else {"cells": 3, "strategies": strategies}
    with pytest.raises(FormulationError) as err:
        write_games(tmp_path / "s", a, {**manifest(), "board": board})
    e = err.value
    assert e.file == str(tmp_path / "s" / MANIFEST) and e.field == "board.strategies"
    assert e.reason == f"the matrices are {(m, n)}, the board says {strategies}"


def test_npz_reader_refuses_missing_broken_and_object_arrays(tmp_path: Path) -> None:
    for path, reason in [(tmp_path / "none.npz", "no such file")]:
        with pytest.raises(FormulationError) as err:
            load_npz(path)
        assert (err.value.file, err.value.field, err.value.reason) == (str(path), "<file>",
                                                                       reason)
    bad = tmp_path / "bad.npz"
    bad.write_text("not a zip")
    with pytest.raises(FormulationError) as err:
        load_npz(bad)
    assert err.value.field == "<file>" and err.value.file == str(bad)
    assert err.value.reason.startswith("not an .npz archive of arrays (")
    obj = tmp_path / "obj.npz"
    np.savez(obj, good=np.zeros(2), bad=np.array([{"x": 1}], dtype=object))
    with pytest.raises(FormulationError) as err:
        load_npz(obj)
    assert (err.value.file, err.value.field, err.value.reason) == (
        str(obj), "bad", "object arrays are not allowed (data only)")
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    with pytest.raises(FormulationError) as err:
        load_npz(empty)
    assert err.value.reason.startswith("not an .npz archive of arrays (")
    zdir = tmp_path / "dir.npz"
    zdir.mkdir()
    with pytest.raises(FormulationError) as err:
        load_npz(zdir)
    assert err.value.reason.startswith("not an .npz archive of arrays (")
    ok = tmp_path / "ok.npz"
    np.savez(ok, a=np.arange(3), b=np.ones((2, 2)))
    got = load_npz(ok)
    assert sorted(got) == ["a", "b"] and np.array_equal(got["a"], np.arange(3))


def test_manifest_reader_names_what_the_file_is_not(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    with pytest.raises(FormulationError) as err:
        load_manifest(path)
    assert str(err.value) == f"{path}: <file>: no such file (not an instance set)"
    with pytest.raises(FormulationError) as err:
        load_manifest(path, "a game set")
    assert err.value.reason == "no such file (not a game set)"
    path.write_text('{"a": 1}')
    assert load_manifest(path) == {"a": 1}
    path.write_text('"text"')
    with pytest.raises(FormulationError) as err:
        load_manifest(path)
    assert (err.value.field, err.value.reason) == ("<top level>", "expected a JSON object")
    path.write_text("{")
    with pytest.raises(FormulationError) as err:
        load_manifest(path)
    assert err.value.reason.startswith("not a JSON manifest (Expecting")
    d = tmp_path / "dir.json"
    d.mkdir()
    with pytest.raises(FormulationError) as err:
        load_manifest(d)
    assert err.value.reason.startswith("not a JSON manifest (")


class TooSlow(Exception):  # noqa: N818  (not an OSError, which is_game_set swallows)
    pass


@contextlib.contextmanager
def within(seconds: int) -> Iterator[None]:
    """Fail (TooSlow) if the block takes longer than ``seconds`` of wall time."""
    def alarm(*_: object) -> None:
        raise TooSlow(f"took over {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def test_is_game_set_looks_only_below_its_path(tmp_path: Path) -> None:
    # a few files: milliseconds; scanning anything above tmp_path would take far longer
    (tmp_path / "a" / "b").mkdir(parents=True)
    (tmp_path / "a" / "b" / "x.txt").write_text("x")
    with within(5):
        assert not is_game_set(tmp_path) and not is_game_set(tmp_path / "a")


def test_is_game_set_never_raises_and_says_which(good: Path, tmp_path: Path) -> None:
    assert is_game_set(good) and is_game_set(good / MANIFEST) and is_game_set(str(good))
    assert is_game_set(tmp_path)  # a directory whose only set below is a game set
    assert not is_game_set(tmp_path / "none")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert not is_game_set(empty)
    other = tmp_path / "other" / "inst"
    other.mkdir(parents=True)
    (other / MANIFEST).write_text(json.dumps({"format": "mpctrack-instances/1"}))
    assert not is_game_set(other) and not is_game_set(other / MANIFEST)
    assert not is_game_set(tmp_path)  # a game set and an instance set below it
    (other / MANIFEST).write_text("[1]")
    assert not is_game_set(other)
    (other / MANIFEST).write_text("{broken")
    assert not is_game_set(other) and not is_game_set(tmp_path)
    (other / MANIFEST).write_bytes(b"\xff\xfe")
    assert not is_game_set(other)
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert not is_game_set(plain)
    fake = tmp_path / "x" / MANIFEST
    fake.mkdir(parents=True)  # a directory named manifest.json
    assert not is_game_set(fake)


def test_find_game_sets(good: Path, tmp_path: Path) -> None:
    second = write_games(tmp_path / "a" / "second", arrays(), manifest())
    assert find_game_sets([good]) == [good]
    assert find_game_sets([good / MANIFEST, str(good)]) == [good]
    assert find_game_sets([tmp_path]) == [second, good]  # sorted, below the directory
    assert find_game_sets([good, tmp_path]) == [good, second]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FormulationError) as err:
        find_game_sets([empty])
    assert str(err.value) == f"{empty}: <file>: holds no game set (manifest.json)"
    with pytest.raises(FormulationError) as err:
        find_game_sets([good, tmp_path / "none"])
    assert str(err.value) == f"{tmp_path / 'none'}: <file>: no such game set"
    assert find_game_sets([]) == []


def test_a_member_that_is_not_an_npy_array_is_one_line(good: Path) -> None:
    import io
    import zipfile

    a = dict(np.load(good / ARRAYS))
    with zipfile.ZipFile(good / ARRAYS, "w") as z:
        for name, v in a.items():
            buf = io.BytesIO()
            np.save(buf, v)
            z.writestr(f"{name}.npy", b"raw bytes, no header" if name == "t" else buf.getvalue())
    e = refused(good)
    assert (e.file, e.field, e.reason) == (str(good / ARRAYS), "t", "not an .npy array (data only)")
