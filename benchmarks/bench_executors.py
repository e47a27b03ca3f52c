"""Sweep throughput: the process pool against serial execution, measured in one run.

Issue 7's goal: 3 formulations × 4 planners × 10 seeds with ``--workers 2`` reaches at
least 1.7× the serial throughput. Both sweeps run the same jobs back to back; the script
prints runs per second for each, their ratio, and checks that both give the same
deterministic metrics (wall-clock keys excluded).

    python benchmarks/bench_executors.py [--formulations a,b,c] [--planners p,q,r,s]
                                         [--seeds 10] [--duration 300] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

from mpctrack.experiments.sweep import Job, run_sweep
from mpctrack.problem.load import find_formulation
from mpctrack.sim.build import load_formulation
from mpctrack.sim.metrics import deterministic

DEFAULT_FORMS = "demo-roads,demo-arena,ch4-static"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--formulations", default=DEFAULT_FORMS)
    ap.add_argument("--planners", default="target-aim,random-arcs,spiral,greedy",
                    help="comma-separated; each must exist for every formulation")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    jobs = []
    for name in args.formulations.split(","):
        path = str(find_formulation(name))
        form = load_formulation(path)
        for planner in args.planners.split(","):
            form.planner_spec(planner)
            jobs += [Job(path, planner, s, args.duration) for s in range(args.seeds)]
    print(f"{len(jobs)} runs of {args.duration:g} s simulated each")
    timings, results = {}, {}
    for label, executor, workers in (("serial", "serial", 1),
                                     (f"processes ×{args.workers}", "processes", args.workers)):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            recs, fails = run_sweep(jobs, tmp, executor=executor, workers=workers,
                                    progress=False)
            timings[label] = time.perf_counter() - t0
        assert not fails, fails
        results[label] = sorted(json.dumps([r["formulation"], r["planner"], r["seed"],
                                            deterministic(r["metrics"])], sort_keys=True)
                                for r in recs)
    (a, ta), (b, tb) = timings.items()
    print(f"{'executor':<16} {'wall s':>8} {'runs/s':>8}")
    for label, t in timings.items():
        print(f"{label:<16} {t:8.1f} {len(jobs) / t:8.2f}")
    ratio = ta / tb
    same = results[a] == results[b]
    print(f"throughput ratio {b} / {a}: {ratio:.2f}× (goal ≥ 1.7×: "
          f"{'MET' if ratio >= 1.7 else 'NOT MET'}); identical metrics: {same}")


if __name__ == "__main__":
    main()
