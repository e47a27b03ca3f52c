"""Four-hour missions (dt = 0.5 s: 28 800 steps, 14 400 decisions) with every fast
planner: each finishes and its memory stays bounded.

*Fast* is measured, not listed: a planner is fast when the p95 of its decisions' CPU
time over the mission's first target lap (the first 7 %: 1 008 decisions, the whole
geometry once) is under ``FAST_MS`` = 1 ms; a 10 s probe on the same world
(:func:`scenarios.long_world`) first screens out those whose median is already over.
Measured here: the reactive planners, the teams of them, greedy and A* 0.05–0.35 ms;
LTV-MPC 1.8 ms (its four-hour mission alone takes ~50 s); NMPC and the board games
5–160 ms (median). 1 ms rather than the issue's example of 2 ms keeps the selection a
factor of five away from either side and the suite within its budget. The others are
reported as not fast (skipped with their measured time).

Memory: the simulator preallocates its log, so after the first 10 % of the mission the
resident set (sampled at 24 decisions, after ``gc.collect`` and ``malloc_trim``) may
grow only as the log's pages are first touched: by at most the log's size plus
``RSS_SLACK`` (4 MiB). A leak of ≥ 0.4 KB per decision (≥ 5.5 MiB) fails it.

The missions run two at a time in spawned worker processes (CI has two cores), each in a
fresh interpreter so that one mission's memory does not blur another's.
"""

from __future__ import annotations

import multiprocessing as mp
import statistics
import tempfile
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import scenarios as sc

from mpctrack import load_formulation, simulate
from mpctrack.problem import registry

PLANNERS = list(registry.planners())
MISSION_S = 4 * 3600.0
RSS_SLACK = 4 << 20  # measured noise: < 0.2 MiB over a 4-h target-aim mission
LEDGER = sc.Ledger("long runs")


@pytest.fixture(scope="module", autouse=True)
def _print_ledger(request):
    yield
    sc.report(request.config, LEDGER.lines())


FAST_MS = 1.0  # see the module docstring


@pytest.fixture(scope="module")
def screened(tmp_path_factory):
    """Median decision time (ms) of every planner on a 10 s probe of the long world
    (first decision excluded): planners above ``FAST_MS`` are not fast, the others are
    candidates whose mission checks its own first lap."""
    d = tmp_path_factory.mktemp("probe")
    out = {}
    for kind in PLANNERS:
        form = load_formulation(sc.write_formulation(d, sc.long_world(kind, 10.0), kind))
        out[kind] = float(np.median(simulate(form).log.decision_ms[1:]))
    return out


@pytest.fixture(scope="module")
def missions(screened):
    """Submit every candidate's four-hour mission to two worker processes at once."""
    tmp = tempfile.TemporaryDirectory()
    pool = ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("spawn"))
    futures = {k: pool.submit(sc.long_mission, k, MISSION_S, tmp.name, fast_ms=FAST_MS,
                              check_frac=0.07)
               for k in PLANNERS if screened[k] < FAST_MS}
    yield futures
    pool.shutdown(cancel_futures=True)
    tmp.cleanup()


@pytest.mark.slow
@pytest.mark.parametrize("kind", PLANNERS)
def test_four_hour_mission_finishes_with_bounded_memory(kind, screened, missions):
    LEDGER.tried[kind] += 1
    why = f"decision median {screened[kind]:.2f} ms on a 10 s probe"
    if kind in missions:
        r = missions[kind].result(timeout=1800)
        if "not_fast" in r:
            why = f"decision p95 {r['not_fast']:.2f} ms over the mission's first " \
                  f"{r['checked']} decisions"
    if kind not in missions or "not_fast" in r:
        LEDGER.notes[kind].append(f"not fast: {why} (limit {FAST_MS:g} ms)")
        pytest.skip(f"not a fast planner: {why} (limit {FAST_MS:g} ms)")
    why = f"p95 {r['p95_first']:.2f} ms over the first lap"
    LEDGER.accepted[kind] += 1
    m = r["metrics"]
    assert r["steps"] == r["n_steps"] == int(MISSION_S / 0.5)
    assert m["duration_s"] == MISSION_S and r["t_last"] == MISSION_S - 0.5
    assert m["n_decisions"] == r["steps"] // 2  # one planner instance, every 2nd step
    samples = r["rss"]
    assert len(samples) >= 20, samples
    start = samples[len(samples) // 10][1]
    growth = max(b for _, b in samples[len(samples) // 10:] + [(0, r["rss_after"])]) - start
    LEDGER.notes[kind].append(
        f"{why}; {r['wall_s']:.0f} s wall, RSS +{growth / 2**20:.1f} MiB after 10 % "
        f"(log {r['log_bytes'] / 2**20:.1f} MiB), decision p95 "
        f"{m['decision_ms_p95']:.2f} ms, median RSS step "
        f"{statistics.median(np.diff([b for _, b in samples])) / 1024:.0f} KiB")
    assert growth <= r["log_bytes"] + RSS_SLACK, \
        f"{kind}: RSS grew {growth / 2**20:.1f} MiB after the first 10 % of the mission " \
        f"(log {r['log_bytes'] / 2**20:.1f} MiB, slack {RSS_SLACK >> 20} MiB): {samples}"


def test_memory_check_catches_a_leak(tmp_path, monkeypatch):
    """The bound is not vacuous: a planner that keeps ~2.5 KB per decision (its
    observations and a work array) on a one-hour mission grows past it."""
    kind = "target-aim" if "target-aim" in PLANNERS else PLANNERS[0]
    kept: list = []

    class Hoarder:
        def __init__(self, planner):
            self.planner = planner

        def decide(self, obs):
            kept.append((obs, np.ones(256)))  # the leak
            return self.planner.decide(obs)

    from mpctrack.sim import loop as sim

    make = sim.make_planners
    monkeypatch.setattr(sim, "make_planners",
                        lambda *a, **k: [(Hoarder(p), i) for p, i in make(*a, **k)])
    r = sc.long_mission(kind, MISSION_S / 4, str(tmp_path))
    samples = r["rss"]
    start = samples[len(samples) // 10][1]
    growth = max(b for _, b in samples) - start
    assert growth > r["log_bytes"] + RSS_SLACK, (growth, r["log_bytes"])
