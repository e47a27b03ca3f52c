"""How far A*'s branching b and depth N go within one decision period (thesis 5.5.1).

The thesis cropped A* to b = 6 bank values per node ("if we tried to use more than 6 child
nodes, the code would become slow") and bounds the depth by d_max = log_b(T_cr / T_e),
T_e the time to examine a node. This script replays decision states of a chapter-5 run
through A* for a grid of (b, N) and prints, all measured in this one run:

* node expansions per decision (median, p95, max) against the worst case Σ b^k;
* wall time per decision (median, p95, max) and its ratio to greedy with D = 41;
* the thesis's d_max from the measured T_e, and whether p95 fits the decision period;
* the effect of the admissible heuristic (vs h = 0) and of batched expansion (vs 1).

Two families of decisions: ``road`` — one UAV on the complex road network, where the
thesis's plateau costs (J_e = 0 inside the range band, no shadow nearby) often leave a
zero-cost path and A* stops early; ``team`` — the hierarchical UAV II, whose no-overlap
term J_ov (5.6.1) is positive everywhere, so A* must really search.

Run: ``PYTHONPATH=. python benchmarks/bench_search.py [--states 40]``.
Timings on a shared machine are noisy; the ratios within one run are what to read.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

import mpctrack
from mpctrack.interfaces import Observation
from mpctrack.planners import search
from mpctrack.problem.load import find_formulation
from mpctrack.problem.registry import planners
from mpctrack.sim.loop import make_planners


def decision_states(form, planner: str, n: int, seed: int = 0) -> list[Observation]:
    """``n`` observations from a run, half of them where the planner's cost was > 0."""
    res = mpctrack.simulate(form, planner, seed=seed, duration=900.0)
    log = res.log
    every = form.sim.decide_every
    ticks = np.arange(0, len(log.t), every)[: len(log.decision_cost)]
    seen = log.team_visible[ticks]
    busy = ticks[seen & (log.decision_cost[: len(ticks)] > 0)]
    calm = ticks[seen & ~(log.decision_cost[: len(ticks)] > 0)]
    rng = np.random.default_rng(seed)
    n_calm = min(len(calm), n - min(len(busy), n // 2))
    n_busy = min(len(busy), n - n_calm)
    pick = np.concatenate([rng.choice(busy, n_busy, replace=False),
                           rng.choice(calm, n_calm, replace=False)])
    out = []
    for k in np.sort(pick):
        tgt = log.target[k]
        out.append(Observation(float(log.t[k]), log.uav[k].copy(), log.visible[k].copy(), True,
                               tgt[:2].copy(), float(tgt[2]), float(tgt[3]), float(log.t[k])))
    return out, int(len(busy))


def build(form, variant: str, uav: int = 0, **changes):
    """Planner variant ``variant`` commanding UAV ``uav``, with some options changed."""
    spec = form.planner_spec(variant)
    spec = dataclasses.replace(spec, options=dataclasses.replace(spec.options, **changes))
    rngs = [np.random.default_rng(i) for i in range(2 + len(form.uavs))]
    return dict((idx[0], p) for p, idx in make_planners(form, spec, rngs))[uav]


class SearchTimer:
    """Times the search calls alone (not prediction, scene filtering or the guard)."""

    def __init__(self) -> None:
        self.ms = 0.0
        self._orig = search.astar_search

    def __enter__(self) -> SearchTimer:
        def timed(*a, **k):  # noqa: ANN002, ANN003, ANN202
            t0 = time.perf_counter()
            out = self._orig(*a, **k)
            self.ms += (time.perf_counter() - t0) * 1e3
            return out

        search.astar_search = timed
        return self

    def __exit__(self, *exc: object) -> None:
        search.astar_search = self._orig


def measure(planner, states: list[Observation], partners=None) -> dict[str, float]:
    ms, exp, budget = [], [], 0
    with SearchTimer() as timer:
        for i, obs in enumerate(states):
            if hasattr(planner, "predictor") and hasattr(planner.predictor, "road"):
                planner.predictor.road._choices.clear()
            t0 = time.perf_counter()
            plan = planner.plan(obs, partners[i] if partners is not None else ())
            ms.append((time.perf_counter() - t0) * 1e3)
            exp.append(plan.info.get("iterations", 0))
            budget += plan.info.get("status") == "budget"
    ms_a, exp_a = np.array(ms), np.array(exp, float)
    return {"ms_med": float(np.median(ms_a)), "ms_p95": float(np.percentile(ms_a, 95)),
            "ms_max": float(ms_a.max()), "exp_med": float(np.median(exp_a)),
            "exp_p95": float(np.percentile(exp_a, 95)), "exp_max": float(exp_a.max()),
            "search_ms": timer.ms, "exp_total": float(exp_a.sum()), "budget": budget}


def grid(label: str, form, variant: str, greedy: str, states, partners, args,
         uav: int = 0) -> None:
    period = form.sim.dt * form.sim.decide_every
    base = measure(build(form, greedy, uav), states, partners)
    print(f"## {label}: {len(states)} decision states of {form.name}; decision period "
          f"{period:.2f} s; δT = {form.planner_spec(variant).options.step_s} s")
    print(f"greedy D=41 N=6: {base['ms_med']:.2f} ms median, {base['ms_p95']:.2f} ms p95")
    print()
    print("| b | N | worst-case nodes Σb^k | expansions med / p95 / max | ms med / p95 / max"
          " | × greedy (median) | T_e µs | d_max = log_b(T/T_e) | p95 < period | budget hits |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for b in (int(x) for x in args.branching.split(",")):
        for n in (int(x) for x in args.depths.split(",")):
            r = measure(build(form, variant, uav, branching=b, horizon=n,
                              max_expansions=args.budget), states, partners)
            worst = sum(b**k for k in range(n))
            t_e = r["search_ms"] / max(r["exp_total"], 1.0) * 1e3  # µs of search per node
            d_max = math.log(period * 1e6 / t_e, b) if b > 1 and t_e > 0 else float("inf")
            print(f"| {b} | {n} | {worst:,} | {r['exp_med']:.0f} / {r['exp_p95']:.0f} / "
                  f"{r['exp_max']:.0f} | {r['ms_med']:.2f} / {r['ms_p95']:.2f} / "
                  f"{r['ms_max']:.1f} | {r['ms_med'] / base['ms_med']:.1f} | {t_e:.0f} | "
                  f"{d_max:.1f} | {'yes' if r['ms_p95'] < period * 1e3 else 'no'} | "
                  f"{r['budget']} |", flush=True)
    print()
    print(f"{label}, thesis setting b = 6, N = 6: heuristic and batching (same optimum):")
    print()
    print("| variant | expansions med / p95 | ms med / p95 |")
    print("|---|---|---|")
    for name, changes in (("reach heuristic, batch 16 (default)", {}),
                          ("reach heuristic, batch 1 (textbook A*)", {"batch": 1}),
                          ("h = 0, batch 16", {"heuristic": "zero"}),
                          ("h = 0, batch 1", {"heuristic": "zero", "batch": 1})):
        r = measure(build(form, variant, uav, branching=6, horizon=6, **changes), states,
                    partners)
        print(f"| {name} | {r['exp_med']:.0f} / {r['exp_p95']:.0f} | {r['ms_med']:.2f} / "
              f"{r['ms_p95']:.2f} |", flush=True)
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--states", type=int, default=40)
    ap.add_argument("--branching", default="2,4,6,8,10")
    ap.add_argument("--depths", default="3,4,6,8")
    ap.add_argument("--budget", type=int, default=20000)
    ap.add_argument("--families", default="road,team")
    args = ap.parse_args()
    planners()  # load registrations
    fams = args.families.split(",")
    if "road" in fams:
        form = mpctrack.load_formulation(find_formulation("ch5-road-complex"))
        states, busy = decision_states(form, "astar-pred", args.states)
        print(f"(road: {busy} of the run's decisions had cost > 0; half the sample is drawn "
              "from them)")
        grid("road", form, "astar-pred", "greedy-pred", states, None, args)
    if "team" in fams:
        form = mpctrack.load_formulation(find_formulation("ch5-team-2uav"))
        states, _ = decision_states(form, "hierarchical", args.states)
        leader = build(form, "astar")
        partners = []
        for obs in states:
            p = leader.plan(obs)
            partners.append([(p.times, p.path)])
        # the follower commands UAV II
        grid("team (UAV II against UAV I's plan)", form, "astar-follower", "greedy-follower",
             states, partners, args, uav=1)


if __name__ == "__main__":
    main()
