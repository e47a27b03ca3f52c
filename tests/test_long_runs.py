"""Long missions (dt = 0.5 s, a decision every 2nd step) with every registered planner:
each finishes and its memory stays bounded.

Coverage is fixed by name, not measured, so it is the same on every machine (issue 18):
the planners of ``FOUR_HOUR`` — the reactive ones, greedy, A* and the teams of them,
0.05–0.35 ms per decision — fly four hours (28 800 steps, 14 400 decisions); every other
planner (NMPC, LTV-MPC, the board games: 2–160 ms per decision), and any planner
registered later, flies ``SHORT_S`` = 2 minutes (120 decisions) on the same world rather
than being skipped.

Memory: the simulator preallocates its log, so after the first 10 % of the mission the
resident set (sampled at 24 decisions, after ``gc.collect`` and ``malloc_trim``) may
grow only as the log's pages are first touched: by at most the log's size plus
``RSS_SLACK`` (4 MiB). A leak of ≥ 0.4 KB per decision (≥ 5.5 MiB over four hours) fails
it.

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

from mpctrack.problem import registry

PLANNERS = list(registry.planners())
MISSION_S = 4 * 3600.0
RSS_SLACK = 4 << 20  # measured noise: < 0.2 MiB over a 4-h target-aim mission
LEDGER = sc.Ledger("long runs")


@pytest.fixture(scope="module", autouse=True)
def _print_ledger(request):
    yield
    sc.report(request.config, LEDGER.lines())


FOUR_HOUR = frozenset({"circle", "rose", "spiral", "spiral-in", "target-aim", "random-arcs",
                       "two-arcs", "greedy", "astar", "hierarchical", "leader-random"})
SHORT_S = 120.0


def mission_s(kind: str) -> float:
    return MISSION_S if kind in FOUR_HOUR else SHORT_S


@pytest.fixture(scope="module")
def missions():
    """Submit every planner's mission to two worker processes at once."""
    tmp = tempfile.TemporaryDirectory()
    pool = ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("spawn"))
    futures = {k: pool.submit(sc.long_mission, k, mission_s(k), tmp.name)
               for k in sorted(PLANNERS, key=lambda k: k in FOUR_HOUR)}
    yield futures
    pool.shutdown(cancel_futures=True)
    tmp.cleanup()


@pytest.mark.slow
@pytest.mark.parametrize("kind", PLANNERS)
def test_long_mission_finishes_with_bounded_memory(kind, missions):
    LEDGER.tried[kind] += 1
    duration = mission_s(kind)
    r = missions[kind].result(timeout=1800)
    LEDGER.accepted[kind] += 1
    why = f"{duration / 3600:g} h, p95 {r['p95_first']:.2f} ms over the first decisions"
    m = r["metrics"]
    assert r["steps"] == r["n_steps"] == int(duration / 0.5)
    assert m["duration_s"] == duration and r["t_last"] == duration - 0.5
    assert m["n_decisions"] == r["steps"] // 2  # one planner instance, every 2nd step
    samples = r["rss"]
    assert len(samples) >= 20, samples
    # warm-up (caches of the board games fill for ~90 s): the first 10 % of a 4-h mission,
    # the first half of a 2-min one (which can only catch a gross leak)
    warm = len(samples) // (10 if duration == MISSION_S else 2)
    start = samples[warm][1]
    growth = max(b for _, b in samples[warm:] + [(0, r["rss_after"])]) - start
    LEDGER.notes[kind].append(
        f"{why}; {r['wall_s']:.0f} s wall, RSS +{growth / 2**20:.1f} MiB after warm-up "
        f"(log {r['log_bytes'] / 2**20:.1f} MiB), decision p95 "
        f"{m['decision_ms_p95']:.2f} ms, median RSS step "
        f"{statistics.median(np.diff([b for _, b in samples])) / 1024:.0f} KiB")
    assert growth <= r["log_bytes"] + RSS_SLACK, \
        f"{kind}: RSS grew {growth / 2**20:.1f} MiB after the warm-up of the mission " \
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
