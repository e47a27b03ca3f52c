"""Instance sets (issue 14): frozen decision points are data only, validated on loading."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from mpctrack.cli import main
from mpctrack.experiments.instances import (
    ARRAYS,
    MANIFEST,
    InstanceOptions,
    build_set,
    load_set,
)
from mpctrack.problem.config import FormulationError
from mpctrack.problem.load import find_formulation
from mpctrack.sim.build import load_formulation

TINY = InstanceOptions(count=4, sequences=2, duration=12.0)


@pytest.fixture(scope="module")
def sets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    form = load_formulation(find_formulation("ch5-road-simple"))
    out = tmp_path_factory.mktemp("iset")
    return {d.name: d for d in build_set(form, "astar-pred", out, TINY)}


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_round_trip_and_two_costs(sets: dict[str, Path]) -> None:
    thesis, nonflat = load_set(sets["thesis"]), load_set(sets["nonflat"])
    assert thesis.n == nonflat.n == 4
    assert thesis.arrays["targets"].shape == (4, 6, 2)
    assert thesis.cost.w_track == 0 and nonflat.cost.w_track == TINY.w_track
    assert thesis.key != nonflat.key  # same arrays, another problem
    for name, a in thesis.arrays.items():
        np.testing.assert_array_equal(a, nonflat.arrays[name])
    # two consecutive decisions per flight, one second apart (decide_every · dt)
    seq, t = thesis.arrays["sequence"], thesis.arrays["t"]
    assert list(seq) == [0, 0, 1, 1]
    assert np.allclose(t[1] - t[0], 1.0) and np.allclose(t[3] - t[2], 1.0)
    obs = thesis.observation(1)
    np.testing.assert_array_equal(obs.uavs[0], thesis.arrays["state"][1])


def test_building_is_deterministic(sets: dict[str, Path], tmp_path: Path) -> None:
    form = load_formulation(find_formulation("ch5-road-simple"))
    again = {d.name: d for d in build_set(form, "astar-pred", tmp_path, TINY)}
    a = json.loads((sets["thesis"] / MANIFEST).read_text())
    b = json.loads((again["thesis"] / MANIFEST).read_text())
    assert a["arrays_hash"] == b["arrays_hash"]


def _write_arrays(d: Path, **changes: np.ndarray) -> None:
    with np.load(d / ARRAYS) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    np.savez(d / ARRAYS, **arrays)


@pytest.mark.parametrize("change, field", [
    ({"state": np.zeros((4, 3))}, "state"),
    ({"targets": np.zeros((4, 5, 2))}, "targets"),
    ({"t": np.zeros(4, np.float32)}, "t"),
    ({"seen_t": np.array([0.0, np.nan, 0.0, 0.0])}, "seen_t"),
    ({"extra": np.zeros(1)}, "extra"),
])
def test_bad_arrays_name_the_field(sets: dict[str, Path], tmp_path: Path,
                                   change: dict[str, np.ndarray], field: str) -> None:
    d = _copy(sets["thesis"], tmp_path / "bad")
    _write_arrays(d, **change)
    with pytest.raises(FormulationError) as err:
        load_set(d)
    assert err.value.field == field


def test_tampered_arrays_fail_the_hash(sets: dict[str, Path], tmp_path: Path) -> None:
    d = _copy(sets["thesis"], tmp_path / "bad")
    with np.load(d / ARRAYS) as z:
        state = z["state"].copy()
    state[0, 0] += 1.0
    _write_arrays(d, state=state)
    with pytest.raises(FormulationError, match="arrays_hash"):
        load_set(d)


@pytest.mark.parametrize("key, value", [("horizon", "6"), ("cost", {"w_e": "x"}),
                                        ("cost", {"nope": 1}), ("format", "other/1"),
                                        ("formulation_hash", "0" * 16)])
def test_bad_manifest_fields(sets: dict[str, Path], tmp_path: Path, key: str, value: object
                             ) -> None:
    d = _copy(sets["thesis"], tmp_path / "bad")
    man = json.loads((d / MANIFEST).read_text())
    man[key] = value
    (d / MANIFEST).write_text(json.dumps(man))
    with pytest.raises(FormulationError):
        load_set(d)


class _Payload:
    """Unpickling this would create a marker file."""

    marker = ""

    def __reduce__(self):  # noqa: ANN204
        return (Path.touch, (Path(self.marker),))


def test_crafted_file_is_exit_2_one_line_never_executed(sets: dict[str, Path], tmp_path: Path,
                                                        capsys: pytest.CaptureFixture) -> None:
    d = _copy(sets["thesis"], tmp_path / "crafted")
    marker = tmp_path / "executed"
    payload = _Payload()
    payload.marker = str(marker)
    obj = np.empty(1, dtype=object)
    obj[0] = payload
    with np.load(d / ARRAYS) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["state"] = obj
    np.savez(d / ARRAYS, allow_pickle=True, **arrays)
    with np.load(d / ARRAYS, allow_pickle=True) as z:  # the payload is live: it would run
        z["state"]
    assert marker.exists()
    marker.unlink()
    rc = main(["compare", str(d), "--planners", "greedy-pred", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("mpctrack: error: ") and "state" in err[0]
    assert not marker.exists()


def test_not_an_archive_is_exit_2(sets: dict[str, Path], tmp_path: Path,
                                  capsys: pytest.CaptureFixture) -> None:
    d = _copy(sets["thesis"], tmp_path / "junk")
    (d / ARRAYS).write_text("import os; os.system('echo hi')")
    rc = main(["compare", str(d), "--planners", "greedy-pred", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "instances.npz: <file>" in err[0]
