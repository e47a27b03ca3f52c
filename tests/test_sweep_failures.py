"""``bench`` / ``reproduce`` sweeps lose nothing (issue 24, item 1): a planner that raises
an exception that cannot be pickled, one that kills its worker process, or a plugin that
cannot be imported in the worker, is that job's failure only, reported in one line; and
the ``--resume`` key ignores options left at their defaults."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from mpctrack.experiments.results import iter_records, run_key
from mpctrack.experiments.sweep import (
    Job,
    changed_options,
    experiment_key,
    job_key,
    run_job,
    run_sweep,
)
from mpctrack.problem.load import find_formulation
from mpctrack.problem.registry import load_plugins

PLUGIN = textwrap.dedent('''
    """Planners that fail in a worker (tests/test_sweep_failures.py)."""
    import os
    from dataclasses import dataclass

    from mpctrack import Decision, register_planner


    @dataclass(frozen=True)
    class NoOptions:
        pass


    class OddError(Exception):  # Exception's pickling cannot rebuild it (two arguments)
        def __init__(self, a, b):
            super().__init__(f"odd {a} {b}")


    class Crash:
        def decide(self, obs):
            os._exit(3)  # the worker process dies, as on a segfault or the OOM killer


    class Odd:
        def decide(self, obs):
            raise OddError(1, 2)


    @register_planner("t24-crash", NoOptions)
    def make_crash(ctx, opts):
        return Crash()


    @register_planner("t24-odd", NoOptions)
    def make_odd(ctx, opts):
        return Odd()
''')


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory) -> str:
    path = tmp_path_factory.mktemp("plugin") / "t24_failing.py"
    path.write_text(PLUGIN)
    load_plugins([str(path)])
    return str(path)


def test_a_crash_and_an_unpicklable_error_fail_only_their_jobs(plugin: str,
                                                               tmp_path: Path) -> None:
    arena = str(find_formulation("demo-arena"))
    broken = tmp_path / "t24_broken.py"  # a plugin that cannot be imported
    broken.write_text("raise ImportError('t24: a missing dependency')\n")
    bad = [Job(arena, "t24-crash", 0, 5.0, plugins=(plugin,)),
           Job(arena, "t24-odd", 0, 5.0, plugins=(plugin,)),
           Job(arena, "random-arcs", 2, 5.0, plugins=(plugin, str(broken)))]
    good = [Job(arena, "random-arcs", s, 5.0, plugins=(plugin,)) for s in range(2)]
    # the crash last: the pool is restarted for the calls in flight only (fewer spawns)
    records, failures = run_sweep(bad[1:] + good + bad[:1], tmp_path, executor="processes",
                                  workers=2, progress=False)
    assert sorted(r["seed"] for r in records) == [0, 1]
    assert {r["planner"] for r in records} == {"random-arcs"}
    why = {(j.planner, j.seed): msg for j, msg in failures}
    assert set(why) == {("t24-crash", 0), ("t24-odd", 0), ("random-arcs", 2)}
    assert why["t24-crash", 0].startswith("WorkerDied: the worker process died")
    assert "OddError: odd 1 2" in why["t24-odd", 0]
    assert why["random-arcs", 2] == (f"mpctrack.problem.config.FormulationError: plugin "
                                     f"{broken}: <plugin>: ImportError: t24: a missing "
                                     "dependency")
    assert len(list(iter_records(tmp_path))) == 2
    # the serial executor reports the same failures
    _, serial = run_sweep(bad[1:], None, executor="serial", progress=False)
    assert [m for _, m in serial] == [why["t24-odd", 0], why["random-arcs", 2]]


def test_the_resume_key_ignores_options_at_their_defaults(tmp_path: Path) -> None:
    job = Job(str(find_formulation("demo-arena")), "random-arcs", 0, 5.0)
    rec = run_job(job)
    assert rec["key"] == job_key(job) == experiment_key(rec)
    opts = rec["options"]
    default_keys = [k for k in opts if k not in changed_options(rec["kind"], opts)]
    assert default_keys, "random-arcs has options at their defaults"
    # a record written before one of them existed: the same experiment
    older = dict(rec, options={k: v for k, v in opts.items() if k != default_keys[0]})
    assert experiment_key(older) == rec["key"]
    # a changed value is a new experiment
    value = opts[default_keys[0]]
    other = value + 1 if isinstance(value, int | float) and not isinstance(value, bool) \
        else (not value if isinstance(value, bool) else f"{value}-x")
    assert experiment_key(dict(rec, options={**opts, default_keys[0]: other})) != rec["key"]
    # options that all differ from the defaults keep the key run_key gives them
    changed = changed_options(rec["kind"], opts)
    assert experiment_key(dict(rec, options=changed)) == run_key(dict(rec, options=changed))
    # --resume finds that older record (stored with the every-option key of its day)
    stale = dict(older, key=run_key(older))
    (tmp_path / "results.jsonl").write_text(json.dumps(stale) + "\n")
    records, failures = run_sweep([job], tmp_path, executor="serial", resume=True,
                                  progress=False)
    assert not failures and len(records) == 1 and records[0]["key"] == job_key(job)
    assert len(list(iter_records(tmp_path))) == 1  # nothing re-run, nothing appended


def test_nested_defaults_are_dropped_key_by_key() -> None:
    from mpctrack.costs.thesis import CostOptions
    from mpctrack.problem.config import to_plain
    from mpctrack.sim.build import load_formulation

    spec = load_formulation(find_formulation("ch5-road-simple")).planner_spec("astar-pred")
    cost, default = to_plain(spec.options)["cost"], to_plain(CostOptions())
    changed = changed_options(spec.kind, to_plain(spec.options))["cost"]
    assert changed and set(changed) < set(cost)
    assert all(cost[k] == default[k] for k in set(cost) - set(changed))
    assert all(changed[k] == cost[k] != default[k] for k in changed)
    assert changed_options("no-such-kind", {"a": 1}) == {"a": 1}
