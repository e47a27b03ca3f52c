"""Issue 25 item 6: the small walls a newcomer meets, each mended and tested.

Every test here failed on the code before the fix (the wall it names)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import mpctrack
from mpctrack import cli
from mpctrack.problem import registry

ROAD = mpctrack.find_formulation("ch5-road-simple")


def _write(tmp_path: Path, text: str, name: str = "f.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_bare_kind_resolves_to_the_formulations_one_tuned_variant():
    # one greedy variant, tuned (horizon 3): --planner greedy must fly it, not the defaults
    data = mpctrack.load_formulation(ROAD).to_dict()
    data["planner"] = "g3"
    data["planners"] = {"g3": {"kind": "greedy", "horizon": 3}, "a": {"kind": "astar"}}
    form = mpctrack.formulation_from_dict(data, name="one-greedy")
    spec = form.planner_spec("greedy")
    assert spec.name == "g3" and spec.options.horizon == 3
    # a kind with no variant here still runs with its defaults
    assert form.planner_spec("target-aim").name == "target-aim"


def test_a_bare_kind_with_several_variants_names_them_exit_2(capsys):
    assert cli.main(["run", "ch5-road-simple", "--planner", "greedy", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--planner" in err[0]
    for v in ("greedy-none", "greedy-path", "greedy-pred", "greedy-pred-thesis"):
        assert v in err[0]


def test_register_cost_term_and_predictor_are_exported():
    assert mpctrack.register_cost_term is registry.register_cost_term
    assert mpctrack.register_predictor is registry.register_predictor
    assert {"register_cost_term", "register_predictor"} <= set(mpctrack.__all__)


def test_python_override_errors_name_override_not_the_shipped_file():
    form = mpctrack.load_formulation(mpctrack.find_formulation("demo-roads"))
    with pytest.raises(mpctrack.FormulationError) as err:
        form.override({"uav.0.sped": 18.0})
    assert err.value.file == "<override>" and "sped" in err.value.field
    assert "demo-roads" not in str(err.value)
    with pytest.raises(mpctrack.FormulationError) as err:
        mpctrack.formulation_from_dict({"sim": {"dt": -1}})
    assert err.value.file == "<dict>"


def test_set_errors_name_the_command_line_option(capsys):
    assert cli.main(["run", "demo-roads", "--set", "uav.0.sped=18", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("mpctrack: error: <command line>: --set uav")
    assert "sped" in err[0] and "demo-roads" not in err[0]


def test_schema_of_an_unloaded_plugin_hints_at_plugin(capsys):
    assert cli.main(["schema", "proportional"]) == 2
    err = capsys.readouterr().err
    assert "--plugin" in err and len(err.strip().splitlines()) == 1


def test_a_misspelt_formulation_gets_did_you_mean(capsys):
    assert cli.main(["run", "ch5-road-simpel"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did you mean 'ch5-road-simple'" in err[0]


def test_results_load_of_a_missing_path_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such results"):
        mpctrack.results.load(tmp_path / "nonexistent")
    with pytest.raises(FileNotFoundError, match="holds no results.jsonl"):
        mpctrack.results.load(tmp_path)
    (tmp_path / "results.jsonl").write_text("")
    assert mpctrack.results.load(tmp_path).empty  # an empty store is not an error


NEAR_NEGATIVE = '''
from dataclasses import dataclass
from mpctrack import option, register_cost_term


@dataclass(frozen=True)
class Near:
    radius: float = option("where the term dips below zero, m", gt=0, default=40.0)


@register_cost_term("dips-near-target", Near)
def dips(xp, uav_xy, target_xy, scene, p):
    d2 = (uav_xy[0] - target_xy[0]) ** 2 + (uav_xy[1] - target_xy[1]) ** 2
    return d2 / p.radius ** 2 - 1.0 + 0.0 * uav_xy[0]  # < 0 only within radius of the target
'''


def test_a_user_term_negative_only_near_the_target_is_counted_under_astar(tmp_path):
    # It passes the load-time check (512 random points in a 4 km square miss a 40 m disc)
    # but A* evaluates nodes near the target: each such decision is a counted failure.
    plugin = _write(tmp_path, NEAR_NEGATIVE, "near.py")
    registry.load_plugins([str(plugin)])
    data = mpctrack.load_formulation(mpctrack.find_formulation("ch4-static")).to_dict()
    data.pop("extends", None)
    data["world"] = {"bounds": [-3000.0, -3000.0, 3000.0, 3000.0]}
    data["uav"][0].update(position=[0.0, 30.0], heading_deg=0.0, bank_deg=0.0)
    data["target"] = {"behaviour": "static", "position": [0.0, 0.0]}
    data["planners"] = {"a": {"kind": "astar", "horizon": 3,
                              "cost": {"terms": {"dips-near-target": {"weight": 1.0}}}},
                        "g": {"kind": "astar", "horizon": 3}}
    form = mpctrack.formulation_from_dict(data, name="near")
    res = mpctrack.simulate(form, "a", seed=0, duration=5.0)
    assert res.metrics["cost_term_negative"] > 0
    assert res.statuses.get("cost_term_negative", 0) == res.metrics["cost_term_negative"]
    clean = mpctrack.simulate(form, "g", seed=0, duration=5.0)
    assert clean.metrics["cost_term_negative"] == 0


def test_docs_formulation_lists_each_section_once():
    text = (Path(__file__).resolve().parents[1] / "docs" / "formulation.md").read_text()
    heads = re.findall(r"^#+ (.+)$", text, flags=re.M)
    assert len(heads) == len(set(heads)), [h for h in heads if heads.count(h) > 1]
    assert "### target behaviour 'circle'" in text and "### planner 'circle'" in text
