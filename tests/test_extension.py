"""The extension API of issue 13: plugins from files (every executor), CLI overrides and
grids, the schema reference, user cost terms and predictors, and safety by construction —
the simulator, not the planner, keeps every UAV out of no-fly zones."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mpctrack
from mpctrack.cli import main
from mpctrack.problem import registry
from mpctrack.problem.config import describe
from mpctrack.problem.reference import markdown
from mpctrack.sim.loop import simulate

ROOT = Path(mpctrack.__file__).parent.parent

# A plugin planner that flies straight at the circular NFZ of demo-arena, whatever happens.
KAMIKAZE = '''
from dataclasses import dataclass
import math
import numpy as np
from mpctrack import Decision, option, register_planner

@dataclass(frozen=True)
class KamikazeOptions:
    gain: float = option("bank per radian of bearing error", gt=0, default=2.0)

class Kamikaze:
    def __init__(self, ctx, gain):
        self.k, self.gain = ctx.uav, gain
        self.goal = np.array([180.0, 180.0])  # the centre of demo-arena's circular NFZ
        self.bank_max = ctx.aircraft[ctx.uav].bank_max

    def decide(self, obs):
        x, y, psi, _ = obs.uavs[self.k]
        err = math.remainder(math.atan2(self.goal[1] - y, self.goal[0] - x) - psi, math.tau)
        return Decision(float(np.clip(-self.gain * err, -self.bank_max, self.bank_max)))

@register_planner("kamikaze", KamikazeOptions)
def make(ctx, opts):
    """Steers into the no-fly zone."""
    return Kamikaze(ctx, opts.gain)
'''


@pytest.fixture(scope="module")
def kamikaze(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("plugin") / "kamikaze.py"
    path.write_text(KAMIKAZE)
    registry.load_plugins([str(path)])
    return path


def _arena(**changes):
    form = mpctrack.load_formulation(mpctrack.find_formulation("demo-arena"))
    return form.override(changes) if changes else form


def test_the_simulator_guards_a_plugin_that_steers_into_a_no_fly_zone(kamikaze):
    res = simulate(_arena(), "kamikaze", seed=0, duration=60)
    m = res.metrics
    assert m["nfz_incursions"] == 0 and m["min_nfz_clearance_m"] >= 0
    assert m["guard_overrides"] > 0
    assert res.record()["guard"] is True and "unsafe" not in res.record()


def test_without_the_guard_the_same_plugin_enters_and_the_run_is_marked_unsafe(kamikaze):
    """The control: the guard, not luck, kept the previous run out."""
    res = simulate(_arena(**{"sim.guard": False}), "kamikaze", seed=0, duration=60)
    assert res.metrics["nfz_incursions"] >= 1 and res.metrics["min_nfz_clearance_m"] < 0
    assert res.metrics["guard_overrides"] == 0
    assert res.record()["unsafe"] is True


def test_run_with_a_plugin_file_from_the_command_line(kamikaze, tmp_path, capsys):
    assert main(["run", "demo-arena", "--plugin", str(kamikaze), "--planner", "kamikaze",
                 "--duration", "60", "--out", str(tmp_path)]) == 0
    (rec,) = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert rec["planner"] == "kamikaze" and rec["metrics"]["nfz_incursions"] == 0


def test_bench_with_a_plugin_file_and_two_worker_processes(kamikaze, tmp_path):
    """Spawned workers import the plugin themselves (a fresh interpreter, no __main__ guard
    needed in the plugin)."""
    proc = subprocess.run([sys.executable, "-m", "mpctrack", "bench", "demo-arena",
                           "--plugin", str(kamikaze), "--planners", "kamikaze,target-aim",
                           "--seeds", "2", "--duration", "40", "--workers", "2",
                           "--executor", "processes", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    recs = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert sorted((r["planner"], r["seed"]) for r in recs) == [
        ("kamikaze", 0), ("kamikaze", 1), ("target-aim", 0), ("target-aim", 1)]
    assert all(r["metrics"]["nfz_incursions"] == 0 for r in recs)


def test_a_broken_plugin_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "broken.py"
    bad.write_text("raise RuntimeError('boom')\n")
    assert main(["list", "--plugin", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "boom" in err[0] and err[0].startswith("mpctrack: error: ")
    assert main(["list", "--plugin", str(tmp_path / "missing.py")]) == 2


def test_set_overrides_are_applied_and_recorded(tmp_path):
    assert main(["run", "demo-arena", "--planner", "target-aim", "--duration", "20",
                 "--set", "uav.0.speed=18", "--out", str(tmp_path)]) == 0
    (rec,) = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert rec["overrides"] == {"uav.0.speed": 18}
    base = _arena()
    assert rec["formulation_hash"] != base.content_hash


@pytest.mark.parametrize("arg", ["uav.0.speed=-3", "uav.7.speed=18", "nope", "sim.dt=[1,"])
def test_a_bad_set_is_exit_2_with_one_line(tmp_path, capsys, arg):
    assert main(["run", "demo-arena", "--duration", "5", "--set", arg,
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mpctrack: error: ")
    assert not (tmp_path / "o").exists()


def test_grid_makes_variants_recorded_with_their_overrides(tmp_path):
    assert main(["bench", "ch5-prelim", "--planners", "greedy", "--seeds", "1",
                 "--duration", "10", "--executor", "serial",
                 "--grid", "planners.greedy.horizon=2,3", "--grid", "uav.0.speed=16,18",
                 "--out", str(tmp_path)]) == 0
    recs = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    got = sorted((r["overrides"]["planners.greedy.horizon"], r["overrides"]["uav.0.speed"])
                 for r in recs)
    assert got == [(2, 16), (2, 18), (3, 16), (3, 18)]
    assert sorted(r["options"]["horizon"] for r in recs) == [2, 2, 3, 3]
    assert len({r["key"] for r in recs}) == 4


def test_an_unknown_planner_is_a_command_line_error_with_a_suggestion(capsys):
    assert main(["run", "ch5-prelim", "--planner", "a-star", "--duration", "5"]) == 2
    err = capsys.readouterr().err
    assert "<command line>: --planner:" in err and "did you mean 'astar'" in err


def test_unknown_keys_suggest_the_nearest(tmp_path):
    bad = tmp_path / "f.toml"
    bad.write_text('extends = "ch5-prelim"\n[planners.astar]\nhorizn = 4\n')
    with pytest.raises(mpctrack.FormulationError, match="did you mean 'horizon'"):
        mpctrack.load_formulation(bad)


def test_schema_lists_every_astar_option_with_default_and_doc(capsys):
    assert main(["schema", "astar"]) == 0
    out = capsys.readouterr().out
    rows = describe(registry.planners()["astar"].options, "planners.<variant>")
    assert len(rows) > 20
    for r in rows:
        line = next(x for x in out.splitlines() if x.strip().startswith(r.key + " "))
        assert r.doc in line and f"default {r.default}" in line


def test_docs_formulation_md_is_generated_from_the_schema():
    assert (ROOT / "docs" / "formulation.md").read_text() == markdown(), \
        "docs/formulation.md is stale: run `mpctrack schema --markdown > docs/formulation.md`"


def test_help_shows_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    assert "(default: 3)" in capsys.readouterr().out


# ------------------------------------------------------------------- user cost terms
TERMS = '''
from dataclasses import dataclass
from mpctrack import option
from mpctrack.problem.registry import register_cost_term

@dataclass(frozen=True)
class East:
    x_min: float = option("the UAV should be east of this x, m", default=1000.0)

@register_cost_term("go-east", East)
def go_east(xp, uav_xy, target_xy, scene, p):
    """max(x_min − x, 0)²: zero east of x_min."""
    z = p.x_min - uav_xy[0]
    return xp.fmax(z, 0.0) ** 2

@dataclass(frozen=True)
class Neg:
    pass

@register_cost_term("negative", Neg)
def negative(xp, uav_xy, target_xy, scene, p):
    return -1.0 + 0.0 * uav_xy[0]
'''


@pytest.fixture(scope="module")
def terms(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("terms") / "terms.py"
    path.write_text(TERMS)
    registry.load_plugins([str(path)])
    return path


def _first_bank(kind: str, with_term: bool) -> float:
    """The first command of ``kind`` for a UAV heading north at (0, 60) above a static
    target at the origin: every plan keeps J_e = J_o = J_sh = 0 there (the range band,
    no obstacles), so without a user term J_p is flat; "go-east" makes turning right
    (east, a positive bank) the one best first move."""
    changes = {"planners.p.horizon": 4, "planners.p.step_s": 2.0,
               "planners.p.cost.r_min": 10.0, "planners.p.cost.r_max": 400.0}
    if with_term:
        changes["planners.p.cost.terms.go-east"] = {"weight": 1.0, "x_min": 1000.0}
    data = mpctrack.load_formulation(mpctrack.find_formulation("ch4-static")).to_dict()
    data.pop("extends", None)
    data["world"] = {"bounds": [-3000.0, -3000.0, 3000.0, 3000.0]}
    data["uav"][0].update(position=[0.0, 60.0], heading_deg=90.0, bank_deg=0.0)
    data["uav"][0]["camera"] = {"kind": "disk", "range": 500.0}
    data["target"] = {"behaviour": "static", "position": [0.0, 0.0]}
    data["planners"] = {"p": {"kind": kind}}
    form = mpctrack.formulation_from_dict(data, name="east").override(changes)
    res = simulate(form, "p", seed=0, duration=form.sim.dt * form.sim.decide_every)
    return float(res.log.bank_cmd[0, 0]), form.uavs[0].bank_max


@pytest.mark.parametrize("kind", ["astar", "greedy", "nmpc"])
def test_a_user_cost_term_changes_the_plan_to_the_known_answer(terms, kind):
    bank, bank_max = _first_bank(kind, True)
    assert bank > 0.5 * bank_max, (kind, math.degrees(bank))  # hard right, towards the east
    without, _ = _first_bank(kind, False)
    assert without != pytest.approx(bank, abs=1e-3)


def test_a_negative_user_term_is_refused_at_load_time(terms, tmp_path):
    f = tmp_path / "neg.toml"
    f.write_text('extends = "ch5-prelim"\n[planners.astar.cost.terms.negative]\nweight = 1.0\n')
    with pytest.raises(mpctrack.FormulationError, match=">= 0") as err:
        mpctrack.load_formulation(f)
    assert err.value.field == "planners.astar.cost.terms.negative"


def test_user_terms_agree_in_numpy_and_casadi(terms):
    import casadi

    from mpctrack.costs.thesis import CostOptions, Scene, uav_stage_cost
    from mpctrack.costs.user import CostTerm, CostTerms
    from mpctrack.dynamics.xp import CASADI, NP

    opts = CostOptions(terms=CostTerms([CostTerm("go-east", 2.0,
                                                 registry.cost_terms()["go-east"].options())]))
    rng = np.random.default_rng(1)
    pts = rng.uniform(-2000, 2000, (50, 5))
    x, y, psi, tx, ty = casadi.SX.sym("x"), casadi.SX.sym("y"), casadi.SX.sym("p"), \
        casadi.SX.sym("tx"), casadi.SX.sym("ty")
    f = casadi.Function("f", [x, y, psi, tx, ty],
                        [uav_stage_cost(x, y, psi, tx, ty, Scene(), opts, xp=CASADI)])
    for row in pts:
        a = float(uav_stage_cost(*row, Scene(), opts, xp=NP))
        assert a == pytest.approx(float(f(*row)), rel=1e-9, abs=1e-9)
    assert np.min([float(uav_stage_cost(*r, Scene(), opts)) for r in pts]) >= 0


def test_a_run_with_an_incursion_is_never_ranked_above_one_without():
    from mpctrack.experiments.report import bench_report

    def rec(planner, score, incursions, unsafe=False):
        r = {"formulation": "f", "duration_s": 10.0, "formulation_hash": "h", "seed": 0,
             "planner": planner, "metrics": {"score": score, "nfz_incursions": incursions,
                                             "visibility_ratio": 0.5}}
        return {**r, "unsafe": True} if unsafe else r

    text = bench_report([rec("cheat", 1.0, 3, unsafe=True), rec("good", 10.0, 0),
                         rec("fair", 20.0, 0), rec("bold", 0.5, 1)])
    rows = [line.split("|")[1:3] for line in text.splitlines() if line.startswith("| ") and
            line[2].isdigit()]
    assert [(int(r), p.strip()) for r, p in rows] == [
        (1, "good"), (2, "fair"), (3, "bold"), (4, "cheat (unsafe: guard off)")]
    header = next(line for line in text.splitlines() if line.startswith("| rank"))
    assert header.index("NFZ incursions") < header.index("V_is score")


def test_a_reproduce_cell_with_an_incursion_or_the_guard_off_is_marked():
    from mpctrack.reproduce.spec import Cell, _safety_mark

    cell = Cell("f", "p")
    safe = {"formulation": "f", "planner": "p", "metrics": {"nfz_incursions": 0}}
    hit = {"formulation": "f", "planner": "p", "metrics": {"nfz_incursions": 2}, "unsafe": True}
    assert _safety_mark([safe], cell) == ""
    assert _safety_mark([safe, hit], cell) == " ⚠ 2 NFZ incursions, unsafe: guard off"
