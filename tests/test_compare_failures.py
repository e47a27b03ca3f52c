"""``mpctrack compare`` loses nothing (issue 24, item 1).

A planner compare cannot solve with is refused before any work (one line, exit 2, naming
the planners it can solve with, plugins with ``plan()`` included); a planner that raises
inside ``plan()`` is that planner's counted failure on every instance, on the process pool
and on Dask alike; a worker that dies is its task's failure only; every other solver's
rows are kept and the run's exit status is 1.
"""

from __future__ import annotations

import dataclasses
import functools
import textwrap
from pathlib import Path

import pytest

from mpctrack.cli import main
from mpctrack.experiments import compare as compare_mod
from mpctrack.experiments.compare import CompareOptions, compare
from mpctrack.experiments.instances import InstanceOptions, build_set
from mpctrack.problem.config import FormulationError
from mpctrack.problem.registry import load_plugins
from mpctrack.sim.build import load_formulation

TOML = """
extends = "ch5-road-simple"
name = "tiny-failures"
[planners.a3]
kind = "astar"
horizon = 4
step_s = 2.0
branching = 3
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
"""
# the reference: enumeration at b = 3 only (fast), as in tests/test_compare.py
EXACT = CompareOptions(repeats=1, enum_budget=81, astar_b_max=3, multistart=0)

PLUGIN = textwrap.dedent('''
    """Plugin planners for tests/test_compare_failures.py."""
    import os
    from dataclasses import dataclass

    from mpctrack import Decision, register_planner


    @dataclass(frozen=True)
    class NoOptions:
        pass


    class Raising:
        def plan(self, obs):
            raise ValueError("t24 planner gave up")

        def decide(self, obs):
            return Decision(0.0)


    class Dying:
        def plan(self, obs):
            os._exit(5)


    class DecideOnly:
        def decide(self, obs):
            return Decision(0.0)


    @register_planner("t24-raising", NoOptions)
    def make_raising(ctx, opts):
        return Raising()


    @register_planner("t24-dying", NoOptions)
    def make_dying(ctx, opts):
        return Dying()


    @register_planner("t24-decide-only", NoOptions)
    def make_decide_only(ctx, opts):
        return DecideOnly()
''')


@pytest.fixture(scope="module")
def thesis_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("cmpfail")
    plugin = root / "t24_compare_plugin.py"
    plugin.write_text(PLUGIN)
    load_plugins([str(plugin)])
    (root / "tiny.toml").write_text(TOML)
    form = load_formulation(root / "tiny.toml")
    sets = build_set(form, "a3", root / "sets", InstanceOptions(count=3, sequences=1,
                                                                 duration=8.0))
    return next(d for d in sets if d.name == "thesis")


def _assert_kept_and_counted(df, failing: str, n: int) -> None:
    a3 = df[df["planner"] == "a3"]
    assert len(a3) == n and not a3["failure"].any() and (a3["gap"] >= 0).all()
    bad = df[df["planner"] == failing]
    assert len(bad) == n and bad["failure"].all() and bad["cost"].isna().all()


def test_unsolvable_planner_refused_before_any_work(thesis_set: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(FormulationError) as err:
        compare(thesis_set, ["a3", "target-aim"], tmp_path / "api", EXACT)
    msg = str(err.value)
    assert "'target-aim'" in msg and "no plan(observation)" in msg
    solvable = msg.split("compare solves with: ")[1]
    assert "a3" in solvable and "t24-raising" in solvable  # a plugin that has plan()
    assert "t24-decide-only" not in solvable and "target-aim" not in solvable
    assert not (tmp_path / "api").exists()  # refused before any work
    code = main(["compare", str(thesis_set), "--planners", "a3,t24-decide-only",
                 "--out", str(tmp_path / "cli")])
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err_lines) == 1
    assert err_lines[0].startswith("mpctrack: error: <command line>: --planners: ")
    assert not (tmp_path / "cli").exists()


def test_raising_planner_counted_serial_cli_exit_1(thesis_set: Path, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    # the command line's options, with the fast reference of these tests
    fast = functools.partial(CompareOptions, enum_budget=81, astar_b_max=3, multistart=0)
    monkeypatch.setattr(compare_mod, "CompareOptions", fast)
    code = main(["compare", str(thesis_set), "--planners", "a3,t24-raising", "--repeats", "1",
                 "--executor", "serial", "--out", str(tmp_path)])
    assert code == 1
    report = (tmp_path / "report.md").read_text()
    assert "**3 failed**" in report and "3 solve(s) raised an exception" in report


def test_process_pool_keeps_every_other_result(thesis_set: Path, tmp_path: Path) -> None:
    df = compare(thesis_set, ["a3", "t24-raising", "t24-dying"], tmp_path, EXACT,
                 executor="processes", workers=2, figures=False)
    _assert_kept_and_counted(df, "t24-raising", 3)
    raising = df[df["planner"] == "t24-raising"]
    assert (raising["status"] == "exception:ValueError").all()
    assert raising["error"].str.contains("t24 planner gave up").all()
    dying = df[df["planner"] == "t24-dying"]
    assert len(dying) == 3 and (dying["status"] == "task-error:WorkerDied").all()
    # one whole task failed, three solves raised: 4, and the report says it
    assert len(df.attrs["failures"]) == 1 and df.attrs["n_failed"] == 4
    assert "**4 failed**" in (tmp_path / "report.md").read_text()
    # the failed task is not stored (--resume tries it again); the solved ones are reused
    solves = (tmp_path / "solves.jsonl").read_text()
    assert "t24-dying" not in solves and solves.count("t24-raising") == 1
    again = compare(thesis_set, ["a3", "t24-raising"], tmp_path, EXACT, executor="serial",
                    resume=True, figures=False)
    assert (tmp_path / "solves.jsonl").read_text() == solves
    assert again.attrs["n_failed"] == 3 and len(again) == 6


def test_dask_keeps_every_other_result(thesis_set: Path, tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    df = compare(thesis_set, ["a3", "t24-raising"], tmp_path, dataclasses.replace(EXACT),
                 executor="dask", workers=2, figures=False)
    _assert_kept_and_counted(df, "t24-raising", 3)
    assert (df[df["planner"] == "t24-raising"]["status"] == "exception:ValueError").all()
    assert df.attrs["n_failed"] == 3 and not df.attrs["failures"]
