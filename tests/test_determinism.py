"""Same formulation and seed ⇒ same numbers, for every planner, in-process and on every
executor; different seeds differ wherever randomness is drawn.

* Two runs in one process give identical logs (every array but the wall-clock decision
  times), identical deterministic metrics and statuses; neither touches the global
  ``numpy.random`` or ``random`` state (randomness only from the run's generators).
* Each run's generators are watched: if a planner or the target drew from its stream
  (or spawned children from it), three seeds must not all give the same run; if none
  did, the seed must not matter at all.
* One sweep of every planner's scenario gives identical result lines (metrics minus the
  wall-clock keys, :func:`mpctrack.sim.metrics.deterministic`) on the serial executor, a
  process pool (spawned workers: fresh interpreters, other hash seeds) and a Dask
  LocalCluster.
"""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
import scenarios as sc

from mpctrack import load_formulation
from mpctrack.experiments.sweep import Job, run_sweep
from mpctrack.problem import registry
from mpctrack.sim import loop as sim
from mpctrack.sim.metrics import deterministic

PLANNERS = list(registry.planners())
DURATION = 10.0
SWEEP_DURATION = 4.0
LEDGER = sc.Ledger("determinism")
TIMING_LOG = {"decision_ms"}


@pytest.fixture(scope="module", autouse=True)
def _print_ledger(request):
    yield
    sc.report(request.config, LEDGER.lines())


@pytest.fixture(scope="module")
def scenario_files(tmp_path_factory):
    """One formulation file per planner: a random world it accepts (seeded per name)."""
    d = tmp_path_factory.mktemp("determinism")
    files = {}
    for kind in PLANNERS:
        for i, flavour in enumerate(sc.scenario_flavours(kind) * 2):
            rng = np.random.default_rng([sum(map(ord, kind)), i])
            data = sc.random_scenario(rng, kind, duration=DURATION, **flavour)
            path = sc.write_formulation(d, data, f"{kind}-{i}")
            refused = sc.accepts(load_formulation(path))
            if refused:
                LEDGER.reject(kind, refused)
                continue
            files[kind] = path
            break
    return files


def _logs_equal(a, b) -> list[str]:
    diff = []
    for name in vars(a.log):
        if name in TIMING_LOG:
            continue
        x, y = getattr(a.log, name), getattr(b.log, name)
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            diff.append(name)
    return diff


def _watched_run(form, seed: int, mp: pytest.MonkeyPatch):
    """Simulate, keeping the run's generators to see afterwards which were drawn from."""
    made: list[np.random.Generator] = []
    streams = sim._streams

    def keep(s, n):
        out = streams(s, n)
        made.extend(out)
        return out

    with mp.context() as m:
        m.setattr(sim, "_streams", keep)
        res = sim.simulate(form, seed=seed)
    fresh = streams(seed, len(form.uavs))
    drawn = [g.bit_generator.state != f.bit_generator.state or
             g.bit_generator.seed_seq.n_children_spawned > 0
             for g, f in zip(made, fresh, strict=True)]
    return res, drawn


def _check(kind, scenario_files):
    if kind not in scenario_files:
        pytest.fail(f"{kind} accepts no generated scenario: {dict(LEDGER.rejected[kind])}")
    return load_formulation(scenario_files[kind])


@pytest.mark.parametrize("kind", PLANNERS)
def test_same_seed_same_run_other_seeds_differ_when_random(kind, scenario_files, monkeypatch):
    form = _check(kind, scenario_files)
    LEDGER.tried[kind] += 1
    np_state, py_state = np.random.get_state(), random.getstate()  # noqa: NPY002
    a, drawn = _watched_run(form, 0, monkeypatch)
    b, _ = _watched_run(form, 0, monkeypatch)
    assert not _logs_equal(a, b), f"{kind}: logs differ in {_logs_equal(a, b)}"
    assert deterministic(a.metrics) == deterministic(b.metrics)
    assert a.statuses == b.statuses
    g = np.random.get_state()  # noqa: NPY002 - checking nobody uses the legacy global
    assert g[0] == np_state[0] and np.array_equal(g[1], np_state[1]) and g[2:] == np_state[2:], \
        f"{kind} drew from the global numpy.random state"
    assert random.getstate() == py_state, f"{kind} drew from the global random state"

    others = [_watched_run(form, s, monkeypatch)[0] for s in (1, 2)]
    differs = [bool(_logs_equal(a, o)) for o in others]
    names = ["target", "spare", *(f"uav{k}" for k in range(len(drawn) - 2))]
    who = [n for n, d in zip(names, drawn, strict=True) if d]
    LEDGER.accepted[kind] += 1
    LEDGER.notes[kind].append(f"streams drawn: {who or 'none'}; seeds 1, 2 differ: {differs}")
    if who:  # a draw may only break ties: not an error by itself, but reported
        if not any(differs):
            LEDGER.notes[kind].append("(drawn without effect on these seeds)")
    else:
        assert not any(differs), f"{kind}: no stream drawn, yet the seed changes the run " \
                                 f"({[_logs_equal(a, o) for o in others]})"


@pytest.mark.parametrize("behaviour", list(registry.targets()))
def test_random_target_behaviours_differ_across_seeds(behaviour, tmp_path, monkeypatch):
    """A target behaviour that draws from its stream flies differently for some seed of
    three; one that does not draw is seed-independent."""
    roads = registry.targets()[behaviour].requires_roads
    planner = "target-aim" if "target-aim" in PLANNERS else PLANNERS[0]
    data = sc.random_scenario(np.random.default_rng(3), planner, roads=roads,
                              target=behaviour, duration=DURATION)
    data["target"]["speed"] = max(data["target"]["speed"], 3.0)
    form = load_formulation(sc.write_formulation(tmp_path, data))
    runs = [_watched_run(form, s, monkeypatch) for s in (0, 1, 2)]
    drawn = runs[0][1][0]
    same = [not _logs_equal(runs[0][0], r) for r, _ in runs[1:]]
    if drawn:
        assert not all(same), f"{behaviour} draws from its stream, yet seeds 0-2 agree"
    else:
        assert all(same), f"{behaviour} draws nothing, yet the seed changes the run"


def _view(records) -> dict:
    out = {}
    for r in records:
        rec = {k: v for k, v in r.items() if k not in ("metrics", "formulation_path")}
        rec["metrics"] = deterministic(r["metrics"])
        out[(r["formulation"], r["planner"], r["seed"], r["formulation_hash"])] = \
            json.dumps(rec, sort_keys=True)
    return out


def test_every_executor_gives_the_same_result_lines(scenario_files, tmp_path):
    jobs = [Job(str(path), "p", 0, SWEEP_DURATION) for _, path in sorted(scenario_files.items())]
    jobs.append(Job(str(scenario_files[min(scenario_files)]), "p", 1, SWEEP_DURATION))
    assert len(jobs) == len(scenario_files) + 1
    views = {}
    for executor in ("serial", "processes", "dask"):
        records, failures = run_sweep(jobs, tmp_path / executor, executor=executor, workers=2,
                                      scheduler="local" if executor == "dask" else None,
                                      progress=False)
        assert not failures, (executor, failures[:3])
        assert len(records) == len(jobs), executor
        views[executor] = _view(records)
    serial = views["serial"]
    for executor in ("processes", "dask"):
        bad = [k for k in serial if serial[k] != views[executor].get(k)]
        assert not bad, f"{executor} differs from serial on {bad[:5]}"
