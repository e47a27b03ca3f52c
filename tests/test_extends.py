"""Formulation inheritance: ``extends`` merges tables (child wins, arrays replaced), is data
only, depth-limited and cycle-checked; errors name the chain of files."""

from __future__ import annotations

import json

import pytest

from mpctrack import FormulationError, load_formulation
from mpctrack.cli import main
from mpctrack.problem.load import MAX_EXTENDS, find_formulation, merge_tables, read_formulation

BASE = find_formulation("demo-arena")


def test_merge_tables_child_wins_and_arrays_are_replaced():
    parent = {"a": 1, "t": {"x": 1, "y": [1, 2, 3], "u": {"k": 1}}, "arr": [1, 2]}
    child = {"t": {"y": [9], "u": {"j": 2}}, "arr": [5], "b": 2}
    assert merge_tables(parent, child) == {"a": 1, "b": 2, "arr": [5],
                                           "t": {"x": 1, "y": [9], "u": {"k": 1, "j": 2}}}
    assert parent["t"]["u"] == {"k": 1}  # the parent is not modified


def test_a_child_holds_only_what_differs(tmp_path):
    child = tmp_path / "child.toml"
    child.write_text(f'extends = "{BASE}"\n[sim]\nduration = 12.0\n')
    parent, form = load_formulation(BASE), load_formulation(child)
    assert form.name == "child"  # a name is never inherited
    assert form.sim.duration == 12.0 and form.sim.dt == parent.sim.dt
    assert form.uavs == parent.uavs and form.world_cfg == parent.world_cfg
    assert form.content_hash != parent.content_hash


def test_shipped_names_and_relative_paths_both_resolve(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mid.toml").write_text('extends = "demo-arena"\nplanner = "target-aim"\n')
    leaf = tmp_path / "leaf.toml"
    leaf.write_text('extends = "sub/mid.toml"\n[sim]\nduration = 5.0\n')
    form = read_formulation(leaf)
    assert form.planner == "target-aim" and form.sim.duration == 5.0


def test_the_shipped_children_equal_their_flat_originals():
    """ch5-road-medium holds only what differs from ch5-road-simple, yet its merged content
    is the original flat file's: the same content hash as before the split."""
    simple, medium = read_formulation(find_formulation("ch5-road-simple")), \
        read_formulation(find_formulation("ch5-road-medium"))
    assert medium.content_hash == "1017d276e293bab8"  # the flat file's, before extends
    assert medium.world_cfg.generate.crossroads == 77
    assert medium.planners == simple.planners and medium.uavs == simple.uavs


def test_a_cycle_is_one_line_and_exit_2(tmp_path, capsys):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text('extends = "b.toml"\n')
    b.write_text('extends = "a.toml"\n')
    with pytest.raises(FormulationError) as err:
        read_formulation(a)
    assert "cycle" in err.value.reason and str(a) in err.value.file and str(b) in err.value.file
    assert main(["run", str(a)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mpctrack: error: ") and "cycle" in lines[0]


def test_depth_is_limited(tmp_path):
    for i in range(MAX_EXTENDS + 2):
        parent = f'extends = "f{i + 1}.toml"\n' if i <= MAX_EXTENDS else ""
        (tmp_path / f"f{i}.toml").write_text(parent or BASE.read_text())
    with pytest.raises(FormulationError, match="more than"):
        read_formulation(tmp_path / "f0.toml")


@pytest.mark.parametrize("value, reason", [('"nowhere-at-all"', "no formulation"),
                                           ("3", "expected the name")])
def test_bad_extends_names_the_chain(tmp_path, value, reason):
    mid = tmp_path / "mid.toml"
    mid.write_text(f"extends = {value}\n")
    top = tmp_path / "top.toml"
    top.write_text('extends = "mid.toml"\n')
    with pytest.raises(FormulationError) as err:
        read_formulation(top)
    assert reason in err.value.reason and err.value.field == "extends"
    assert err.value.file == f"{top} -> {mid}"


def test_a_bad_value_in_the_parent_is_reported(tmp_path):
    parent = tmp_path / "parent.toml"
    parent.write_text(BASE.read_text().replace("[sim]\n", "[sim]\nbogus = 1\n", 1))
    child = tmp_path / "child.toml"
    child.write_text('extends = "parent.toml"\n')
    with pytest.raises(FormulationError) as err:
        read_formulation(child)
    assert err.value.field == "sim.bogus"


def test_extends_is_data_only(tmp_path):
    """The reference is a file name looked up among formulations, never a module."""
    marker = tmp_path / "imported"
    (tmp_path / "evil.py").write_text(f"open({json.dumps(str(marker))}, 'w')\n")
    child = tmp_path / "child.toml"
    child.write_text('extends = "evil.py"\n')
    with pytest.raises(FormulationError):
        read_formulation(child)
    assert not marker.exists()
