"""Formulations: every class of bad file gives one FormulationError (file, field, reason),
and through the CLI exit 2 with one line on stderr and no output files."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from mpctrack import load_formulation
from mpctrack.problem.config import FormulationError
from mpctrack.problem.load import formulation_dir

BASE = """
name = "t"
planner = "target-aim"
[sim]
dt = 0.5
duration = 60.0
[world]
bounds = [-1000.0, -1000.0, 1000.0, 1000.0]
nfz_margin = 10.0
[[world.nfz]]
kind = "circle"
center = [300.0, 0.0]
radius = 50.0
[[uav]]
position = [0.0, 0.0]
speed = 15.0
altitude = 100.0
bank_max_deg = 30.0
[target]
behaviour = "line"
position = [100.0, 100.0]
speed = 5.0
"""


def write(tmp_path: Path, text: str, name: str = "f.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_base_is_valid(tmp_path):
    form = load_formulation(write(tmp_path, BASE))
    assert form.uavs[0].bank_max == pytest.approx(math.radians(30))  # _deg → radians
    assert form.world.has_nfz and form.n_steps == 120


BAD = {
    # case: (old, new, field expected in the message)
    "missing field": ("speed = 15.0\n", "", "uav[0].speed"),
    "wrong type": ("speed = 15.0", 'speed = "fast"', "uav[0].speed"),
    "negative speed": ("speed = 15.0", "speed = -3.0", "uav[0].speed"),
    "zero speed": ("speed = 15.0", "speed = 0.0", "uav[0].speed"),
    "bank >= 90": ("bank_max_deg = 30.0", "bank_max_deg = 90.0", "uav[0].bank_max_deg"),
    "dt <= 0": ("dt = 0.5", "dt = 0.0", "sim.dt"),
    "dt negative": ("dt = 0.5", "dt = -1.0", "sim.dt"),
    "nan": ("duration = 60.0", "duration = nan", "sim.duration"),
    "inf": ("altitude = 100.0", "altitude = inf", "uav[0].altitude"),
    "unknown key": ("[sim]\n", "[sim]\nwarp = 9\n", "sim.warp"),
    "unknown top key": ('name = "t"', 'name = "t"\nfoo = 1', "foo"),
    "unknown planner": ('planner = "target-aim"', 'planner = "telepathy"', "planner"),
    "unknown behaviour": ('behaviour = "line"', 'behaviour = "teleport"', "target.behaviour"),
    "start in NFZ": ("position = [0.0, 0.0]", "position = [310.0, 0.0]", "uav[0].position"),
    "empty road network": ('behaviour = "line"', 'behaviour = "road-random"', "world.roads"),
    "bad bounds": ("bounds = [-1000.0, -1000.0, 1000.0, 1000.0]",
                   "bounds = [10.0, 0.0, -10.0, 5.0]", "world.bounds"),
    "huge number": ("duration = 60.0", "duration = 1e300", "sim.duration"),
    "huge integer": ("duration = 60.0", "duration = 99999999999999999999", "sim.duration"),
    "circle without radius": ("radius = 50.0\n", "", "world.nfz[0].radius"),
    "unknown planner option": ('planner = "target-aim"',
                               'planner = "target-aim"\n[planners.target-aim]\nwarp = 1',
                               "planners.target-aim.warp"),
    "unknown planner kind": ('planner = "target-aim"',
                             'planner = "x"\n[planners.x]\nkind = "nope"', "planners.x.kind"),
    "no uav": ("[[uav]]\nposition = [0.0, 0.0]\nspeed = 15.0\naltitude = 100.0\n"
               "bank_max_deg = 30.0\n", "", "uav"),
    "target outside": ("position = [100.0, 100.0]", "position = [5000.0, 0.0]",
                       "target.position"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_formulation_names_file_field_reason(tmp_path, case):
    old, new, field = BAD[case]
    assert old in BASE, case
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(FormulationError) as err:
        load_formulation(path)
    assert err.value.file == str(path)
    assert err.value.field == field, str(err.value)
    assert err.value.reason and "\n" not in str(err.value)


@pytest.mark.parametrize("content,field", [
    (b"\x00\xff\xfe binary", "<file>"),
    (BASE.encode()[:200], "<toml>"),  # truncated
    (b"[sim\ndt = 1", "<toml>"),
])
def test_unreadable_files(tmp_path, content, field):
    p = tmp_path / "bad.toml"
    p.write_bytes(content)
    with pytest.raises(FormulationError) as err:
        load_formulation(p)
    assert err.value.field == field


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FormulationError, match="no such file"):
        load_formulation(tmp_path / "nope.toml")
    with pytest.raises(FormulationError, match="directory"):
        load_formulation(tmp_path)


@pytest.mark.parametrize("case", ["negative speed", "unknown key", "start in NFZ", "nan"])
def test_cli_bad_input_exit_2_one_line_no_outputs(tmp_path, capsys, case):
    """``mpctrack run`` through ``cli.main`` in this process (what ``python -m mpctrack``
    runs; the subprocess entry point on bad files: test_fuzz_formulations)."""
    from mpctrack.cli import main

    old, new, field = BAD[case]
    path = write(tmp_path, BASE.replace(old, new, 1))
    out = tmp_path / "out"
    capsys.readouterr()
    rc = main(["run", str(path), "--out", str(out)])
    stderr = capsys.readouterr().err
    assert rc == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"mpctrack: error: {path}: {field}: ")
    assert "Traceback" not in stderr
    assert not out.exists()


def test_shipped_formulations_load_and_are_named_after_their_file():
    paths = sorted(formulation_dir().glob("*.toml"))
    assert paths
    for p in paths:
        form = load_formulation(p)
        assert form.name == p.stem
        assert form.thesis, f"{p.name} must cite the thesis section it reproduces"


def test_content_hash_ignores_formatting(tmp_path):
    a = load_formulation(write(tmp_path, BASE, "a.toml"))
    b = load_formulation(write(tmp_path, "# comment\n" + BASE.replace(" = ", "=  "), "b.toml"))
    c = load_formulation(write(tmp_path, BASE.replace("speed = 5.0", "speed = 6.0"), "c.toml"))
    assert a.content_hash == b.content_hash != c.content_hash
