"""Issue 26 item 1: sweeps start the longest jobs first, and still return the records in the
jobs' own order with the same numbers."""

from __future__ import annotations

import mpctrack
from mpctrack.experiments.sweep import Job, longest_first, run_sweep, simulated_seconds

F = str(mpctrack.find_formulation("demo-arena"))


def test_longest_first_orders_by_simulated_duration_stably():
    jobs = [Job(F, "target-aim", 0, 5.0), Job(F, "target-aim", 1, 20.0),
            Job(F, "target-aim", 2, 5.0), Job(F, "target-aim", 3, None)]
    full = mpctrack.load_formulation(F).sim.duration
    assert simulated_seconds(jobs[3]) == full
    ordered = longest_first(jobs)
    durations = [simulated_seconds(j) for j in ordered]
    assert durations == sorted(durations, reverse=True)
    fives = [j.seed for j in ordered if j.duration == 5.0]
    assert fives == [0, 2]  # ties keep their order


def test_run_sweep_returns_records_in_job_order_with_the_same_numbers(tmp_path):
    jobs = [Job(F, "target-aim", 0, 4.0), Job(F, "target-aim", 1, 8.0),
            Job(F, "random-arcs", 0, 6.0)]
    records, failures = run_sweep(jobs, tmp_path / "a", "serial", 1, progress=False)
    assert not failures
    assert [(r["planner"], r["seed"], r["duration_s"]) for r in records] == \
        [("target-aim", 0, 4.0), ("target-aim", 1, 8.0), ("random-arcs", 0, 6.0)]
    again, _ = run_sweep(list(reversed(jobs)), tmp_path / "b", "serial", 1, progress=False)
    by = {(r["planner"], r["seed"]): r["metrics"] for r in again}
    for r in records:
        m, n = r["metrics"], by[(r["planner"], r["seed"])]
        assert {k: v for k, v in m.items() if "ms" not in k and k not in
                ("wall_s", "realtime_factor")} == \
            {k: v for k, v in n.items() if "ms" not in k and k not in
             ("wall_s", "realtime_factor")}
