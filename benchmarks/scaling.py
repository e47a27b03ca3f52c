"""How each part's cost grows with the problem: measured curves and fitted exponents.

Issue 26 item 3. Every curve is measured through the public API (``mpctrack.simulate`` on
shipped formulations changed with ``Formulation.override`` or ``formulation_from_dict``,
``World.line_of_sight``, the thesis cost of ``mpctrack.costs.thesis``, the
``mpctrack.games`` solvers on boards built by ``games.board``/``payoffs``), so
the numbers are those a user gets. For each curve: the median time at each point, the
log-log least-squares slope over the points named in ``fit.points`` (and, for a curve
whose theory is exponential, the growth factor per unit of x from a semi-log fit), the
theoretical expectation, and whether the measurement departs from it.

    python benchmarks/scaling.py [--quick] [--json FILE] [--png FILE] [--only NAME,...]

Timings: the decision times are the simulator's own (``decision_ms_median``, wall time
of each planner call); the micro-benchmarks (line of sight, costs, games) give the median
wall and thread-CPU time of repeated calls. CPU times are the ones to read on a loaded
machine; the load average is recorded beside every curve.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import mpctrack
from mpctrack import games, option, register_planner
from mpctrack.costs.scene import Scene
from mpctrack.costs.thesis import CostOptions, uav_stage_cost
from mpctrack.problem.registry import planners
from mpctrack.problem.schema import PlannerSpec
from mpctrack.world.world import DiscOccluders

HERE = Path(__file__).resolve().parent


def load() -> list[float]:
    """The 1-, 5- and 15-minute load averages."""
    return [round(x, 2) for x in os.getloadavg()]


# --------------------------------------------------------------------------- fitting
def fit_power(x: Sequence[float], y: Sequence[float]) -> dict[str, Any]:
    """Least-squares line of log y on log x: ``y ≈ c · x**exponent``. Returns the
    exponent, log c, R² and the points used."""
    xa, ya = np.asarray(x, float), np.asarray(y, float)
    if len(xa) < 2 or not (np.all(xa > 0) and np.all(ya > 0) and np.all(np.isfinite(xa))
                           and np.all(np.isfinite(ya))):
        raise ValueError("fit_power needs two or more positive, finite points")
    lx, ly = np.log(xa), np.log(ya)
    slope, icpt = np.polyfit(lx, ly, 1)
    res = ly - (slope * lx + icpt)
    tot = float(np.sum((ly - ly.mean()) ** 2))
    r2 = 1.0 - float(np.sum(res ** 2)) / tot if tot > 0 else 1.0
    return {"exponent": round(float(slope), 3), "log_c": round(float(icpt), 3),
            "r2": round(r2, 3), "points": [[float(a), float(b)] for a, b in zip(x, y, strict=True)]}


def fit_exp(x: Sequence[float], y: Sequence[float]) -> dict[str, Any]:
    """Least-squares line of log y on x: ``y ≈ c · base**x`` (the growth per unit of x)."""
    slope, icpt = np.polyfit(np.asarray(x, float), np.log(np.asarray(y, float)), 1)
    return {"base": round(float(np.exp(slope)), 3), "log_c": round(float(icpt), 3)}


def timed(fn: Callable[[], Any], repeat: int, warm: bool = True) -> tuple[float, float, Any]:
    """Median wall and median thread-CPU milliseconds of ``repeat`` calls of ``fn`` (after
    one warm-up call: imports, caches of first use), and the last call's result."""
    if warm:
        fn()
    walls, cpus = [], []
    for _ in range(repeat):
        c0, t0 = time.thread_time(), time.perf_counter()
        out = fn()
        walls.append((time.perf_counter() - t0) * 1e3)
        cpus.append((time.thread_time() - c0) * 1e3)
    return float(np.median(walls)), float(np.median(cpus)), out


def curve(name: str, x_label: str, xs: list[float], rows: list[dict[str, Any]], key: str,
          theory: str, expected: float | None, tol: float, exp_fit: bool = False,
          fit_from: int = 0, worst_base: float | None = None) -> dict[str, Any]:
    """One curve: ``rows[i][key]`` against ``xs``, fitted over ``xs[fit_from:]``.
    ``end_slope`` is the log-log slope of the last two points (where a fixed cost per call
    weighs least); ``worst_base``: the worst-case growth per unit of x of an exponential
    curve (A*: b), beside which the semi-log fit's base is read."""
    ys = [r[key] for r in rows]
    fx, fy = xs[fit_from:], ys[fit_from:]
    out: dict[str, Any] = {"name": name, "x": x_label, "y": key, "xs": xs, "rows": rows,
                           "fit": fit_power(fx, fy), "theory": theory,
                           "expected_exponent": expected, "load": load()}
    out["end_slope"] = round(math.log(ys[-1] / ys[-2]) / math.log(xs[-1] / xs[-2]), 3)
    if exp_fit:
        out["fit_exp"] = fit_exp(fx, fy)
        if worst_base is not None:
            base = out["fit_exp"]["base"]
            out["departs"] = bool(base < 0.5 * worst_base)
            out["verdict"] = (f"growth ×{base:.2f} per step against the worst case "
                              f"×{worst_base:g} (b)" + (": the heuristic prunes most of "
                                                        "the tree" if out["departs"] else ""))
    if key == "cpu_ms" and "ms" in rows[0]:  # the wall-clock medians, for comparison
        out["fit_wall"] = fit_power(fx, [r["ms"] for r in rows[fit_from:]])
    if expected is not None:
        dev = out["fit"]["exponent"] - expected
        out["departs"] = bool(abs(dev) > tol)
        out["verdict"] = (f"exponent {out['fit']['exponent']:.2f} against {expected:g}"
                          + (f": departs by {dev:+.2f}" if out["departs"] else ": as expected"))
    return out


# ------------------------------------------------------------------ decision curves
CPU_MS: list[float] = []  # thread CPU of each decision of the current run, ms


@dataclass(frozen=True)
class TimerOptions:
    """Options of ``scaling-cpu-timer``."""

    inner: str = option("the formulation's planner variant that is timed", default="")


class CpuTimed:
    """A planner variant, unchanged, whose every decision's thread CPU time is recorded
    (the simulator records only wall time, which a loaded machine inflates)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def decide(self, obs: mpctrack.Observation) -> mpctrack.Decision:
        c0 = time.thread_time()
        out = self.inner.decide(obs)
        CPU_MS.append((time.thread_time() - c0) * 1e3)
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


@register_planner("scaling-cpu-timer", TimerOptions, multi_uav=True, internal=True)
def _cpu_timer(ctx: mpctrack.Context, opts: TimerOptions) -> CpuTimed:
    """The variant ``opts.inner`` built as the simulator builds it (same context, same
    random stream), wrapped in :class:`CpuTimed`."""
    spec = ctx.formulation.planner_spec(opts.inner)
    entry = planners(include_internal=True)[spec.kind]
    if not entry.multi_uav and len(ctx.uav_indices) != 1:
        raise ValueError("scaling-cpu-timer wraps a one-UAV planner in one-UAV formulations "
                         "only")
    return CpuTimed(entry.factory(ctx, spec.options))


def decision_time(form: mpctrack.Formulation, planner: str, duration: float,
                  changes: dict[str, Any]) -> dict[str, Any]:
    """Median decision wall time (and counters) of one closed-loop run with ``changes``."""
    f = form.override(changes) if changes else form
    CPU_MS.clear()
    c0, t0 = time.process_time(), time.perf_counter()
    run = mpctrack.simulate(f, PlannerSpec("cpu-timed", "scaling-cpu-timer",
                                           TimerOptions(planner)), seed=0, duration=duration)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    m, decide_s = run.metrics, float(np.sum(run.log.decision_ms)) / 1e3
    n = max(int(m["n_decisions"]), 1)
    return {"ms": round(m["decision_ms_median"], 4), "p95_ms": round(m["decision_ms_p95"], 4),
            "cpu_ms": round(float(np.median(CPU_MS)), 4),
            "cpu_p95_ms": round(float(np.percentile(CPU_MS, 95)), 4),
            "decisions": n, "fallbacks": m.get("fallbacks", 0),
            "solver_failures": m.get("solver_failures", 0),
            "run_cpu_ms_per_decision": round(1e3 * cpu / n, 3),
            "realtime_factor": round(m["realtime_factor"], 2), "run_wall_s": round(wall, 2),
            "run_cpu_s": round(cpu, 3), "decide_wall_s": round(decide_s, 3),
            "rtf_cpu": round(duration / cpu, 2),
            "sim_wall_s_per_sim_s": round(max(wall - decide_s, 1e-9) / duration, 6),
            "load": load()}


def horizon_curves(quick: bool) -> list[dict[str, Any]]:
    """Greedy, A*, NMPC (RTI and converged) and LTV-MPC on ch5-road-simple against N."""
    form = mpctrack.load_formulation(mpctrack.find_formulation("ch5-road-simple"))
    dur = 30.0 if quick else 90.0
    b = float(form.planner_spec("astar-pred").options.branching)
    specs = [
        ("greedy", "greedy-pred", {}, [2, 4, 8, 16, 32, 48],
         "O(N·D): D constant-bank rollouts of N steps, each step's cost O(1) in N",
         1.0, False),
        ("astar", "astar-pred", {}, [2, 3, 4, 5, 6] if quick else [2, 3, 4, 5, 6, 7, 8],
         "O(b^N) nodes in the worst case; with the admissible heuristic O(b*^N), b* the "
         "effective branching (semi-log base), capped by max_expansions", None, True),
        ("astar-nonflat", "astar-pred", {"cost.w_track": 1.0},
         [2, 3, 4, 5, 6] if quick else [2, 3, 4, 5, 6, 7, 8],
         "as astar, on a J_p with no zero-cost plateau (w_track = 1, |d − d*|): the "
         "search cannot stop at the first zero-cost leaf", None, True),
        ("nmpc-rti", "nmpc-pred", {"solver": "rti"}, [4, 8, 16] if quick else [4, 8, 16, 32],
         "one QP per decision: O(N) for a banded (Riccati / sparse) QP, plus the O(N·D) "
         "greedy initial guess", 1.0, False),
        ("nmpc-converged", "nmpc-pred", {}, [4, 8, 16] if quick else [4, 8, 16, 32],
         "fatrop (structure-exploiting interior point): O(N) per iteration × iterations "
         "(which may grow with N)", 1.0, False),
        ("ltv-mpc", "ltv-pred", {}, [4, 8, 16] if quick else [4, 8, 16, 32],
         "one sparse QP (OSQP): O(N) per ADMM iteration × iterations, plus the linearisation "
         "rollouts O(N)", 1.0, False),
    ]
    out = []
    for name, variant, extra, ns, theory, expected, exp_fit in specs:
        rows = []
        for n in ns:
            ch = {f"planners.{variant}.horizon": n}
            ch.update({f"planners.{variant}.{k}": v for k, v in extra.items()})
            rows.append({"N": n, **decision_time(form, variant, dur, ch)})
            print(f"  {name} N={n}: {rows[-1]['cpu_ms']:.3f} ms CPU, {rows[-1]['ms']:.3f} "
                  f"wall (fallbacks "
                  f"{rows[-1]['fallbacks']}), load {rows[-1]['load'][0]}", flush=True)
        out.append(curve(f"{name} vs N", "horizon N", [float(n) for n in ns], rows, "cpu_ms",
                         theory, expected, 0.35, exp_fit, worst_base=b if exp_fit else None))
    return out


def branching_curve(quick: bool) -> list[dict[str, Any]]:
    """A* against the branching b at N = 6 (ch5-road-simple, astar-pred), on the thesis
    J_p and on a J_p without zero-cost plateau."""
    form = mpctrack.load_formulation(mpctrack.find_formulation("ch5-road-simple"))
    bs = [2, 3, 4, 6, 8] if quick else [2, 3, 4, 6, 8, 11]
    n = form.planner_spec("astar-pred").options.horizon
    out = []
    for label, extra in (("astar", {}), ("astar-nonflat", {"cost.w_track": 1.0})):
        rows = []
        for b in bs:
            ch = {"planners.astar-pred.branching": b}
            ch.update({f"planners.astar-pred.{k}": v for k, v in extra.items()})
            rows.append({"b": b, **decision_time(form, "astar-pred", 30.0 if quick else 90.0,
                                                 ch)})
            print(f"  {label} b={b}: {rows[-1]['cpu_ms']:.3f} ms CPU (fallbacks "
                  f"{rows[-1]['fallbacks']}), load {rows[-1]['load'][0]}", flush=True)
        out.append(curve(f"{label} vs b", "branching b", [float(b) for b in bs], rows,
                         "cpu_ms", f"O(b^N) = b^{n} nodes in the worst case (N = {n}): "
                         f"log-log slope up to {n}; the heuristic cuts it", float(n), 1.0))
    return out


# --------------------------------------------------------------- world and costs
def _discs(rng: np.random.Generator, n: int, half: float) -> tuple[np.ndarray, ...]:
    c = rng.uniform(-half, half, (n, 2))
    return c, rng.uniform(5.0, 10.0, n), rng.uniform(10.0, 30.0, n)


def world_curves(quick: bool) -> list[dict[str, Any]]:
    """Line of sight and the scene costs against the number of occluders and of NFZs."""
    rng = np.random.default_rng(0)
    ns = [10, 30, 100, 300, 1000]
    half, pairs = 1000.0, 1024 if quick else 4096
    obs = np.column_stack([rng.uniform(-half, half, (pairs, 2)), np.full(pairs, 100.0)])
    tgt = obs[:, :2] + rng.uniform(-150.0, 150.0, (pairs, 2))
    # the cost points of one greedy decision: D = 41 paths of N = 6 steps
    px = rng.uniform(-half, half, 41 * 6)
    py, psi = rng.uniform(-half, half, 41 * 6), rng.uniform(-np.pi, np.pi, 41 * 6)
    tx, ty = float(px[0]) + 50.0, float(py[0])
    opts = CostOptions()
    p0, tgts = np.array([px[0], py[0]]), np.array([[tx, ty]])
    rep = 9 if quick else 25
    los, occ, nfz, near = [], [], [], []
    for n in ns:
        c, r, h = _discs(rng, n, half)
        world = mpctrack.World(bounds=np.array([-half, -half, half, half]),
                               cylinders=DiscOccluders(c, r, h))
        w, cpu, vis = timed(lambda w=world: w.line_of_sight(obs, tgt), rep)
        los.append({"n": n, "ms": round(w, 4), "cpu_ms": round(cpu, 4),
                    "pairs": pairs, "visible": int(vis.sum()), "load": load()})
        s_occ = Scene(occ_centers=c, occ_radii=r)
        s_nfz = Scene(nfz_centers=c, nfz_radii=r)
        c2, r2, _ = _discs(rng, n, half)
        s_all = Scene(nfz_centers=c2, nfz_radii=r2, occ_centers=c, occ_radii=r,
                      nfz_margin=10.0)
        def planner_cost(s: Scene = s_all) -> Any:  # what search.py / mpc/core.py do
            sub = s.near(p0, 120.0, tgts, 10.0, opts.r_sh, opts.c1)
            return uav_stage_cost(px, py, psi, tx, ty, sub, opts), len(sub.occ_radii)
        w, cpu, (_, kept) = timed(planner_cost, rep)
        near.append({"n": n, "ms": round(w, 4), "cpu_ms": round(cpu, 4), "kept": kept,
                     "load": load()})
        for scene, rows in ((s_occ, occ), (s_nfz, nfz)):
            w, cpu, j = timed(lambda s=scene: uav_stage_cost(px, py, psi, tx, ty, s, opts), rep)
            rows.append({"n": n, "ms": round(w, 4), "cpu_ms": round(cpu, 4),
                         "points": len(px), "cost_sum": float(np.sum(j)), "load": load()})
        print(f"  n={n}: LOS {los[-1]['cpu_ms']:.3f} ms CPU, J (occluders) "
              f"{occ[-1]['cpu_ms']:.3f}, J (NFZs) {nfz[-1]['cpu_ms']:.3f}, J on Scene.near "
              f"{near[-1]['cpu_ms']:.3f} ({near[-1]['kept']} occluders kept)", flush=True)
    x = [float(n) for n in ns]
    return [
        curve("line of sight vs occluders", "cylinders", x, los, "cpu_ms",
              f"O(pairs · occluders): one closed-form quadratic per (pair, cylinder); "
              f"{pairs} pairs", 1.0, 0.25, fit_from=2),
        curve("J_i^d vs occluders", "occluders", x, occ, "cpu_ms",
              "O(points · occluders): the shadow term (5.5) sums over the shadow centres",
              1.0, 0.25, fit_from=2),
        curve("J_i^d vs NFZs", "NFZs", x, nfz, "cpu_ms",
              "O(points · NFZs): the NFZ term (5.1) sums over the zones", 1.0, 0.25,
              fit_from=2),
        curve("J_i^d on Scene.near's sub-scene vs occluders + NFZs", "occluders", x, near,
              "cpu_ms", "O(n) for the exact filter (one distance per obstacle) + "
              "O(points · kept) for the cost: linear in n with a small slope until the "
              "filter dominates", 1.0, 0.5, fit_from=2),
    ]


# ------------------------------------------------------------------------- games
def game_curves(quick: bool) -> list[dict[str, Any]]:
    """Payoff build, zero-sum LP, double oracle and tabu Nash against the board cells,
    on ch6-medium's arena (boards of n × n cells covering the same 160 m square)."""
    from mpctrack.games import board as gboard
    from mpctrack.games import payoffs
    form = mpctrack.load_formulation(mpctrack.find_formulation("ch6-medium"))
    world, alt = form.world, form.uavs[0].altitude
    sides = [10, 14, 20, 25, 30] if quick else [10, 14, 20, 30, 40, 50]
    pw, ew = payoffs.PursuerWeights(), payoffs.EvaderWeights()
    rows: dict[str, list[dict[str, Any]]] = {k: [] for k in ("build", "lp", "do", "tabu")}
    for side in sides:
        brd = gboard.Board.around(np.zeros(2), 160.0 / side, side)
        m = brd.m
        rep = 1 if m > 700 else 3
        w, cpu, (A, B) = timed(lambda b=brd: payoffs.payoff_matrices(b, world, alt, pw, ew),
                               rep, warm=m <= 700)
        rows["build"].append({"cells": m, "ms": round(w, 3), "cpu_ms": round(cpu, 3),
                              "load": load()})
        w, cpu, (x, y, v) = timed(lambda a=A: games.solve_zero_sum(a), rep)
        check_mixed(A, x, y, v)
        rows["lp"].append({"cells": m, "ms": round(w, 3), "cpu_ms": round(cpu, 3),
                           "value": float(v), "load": load()})
        w, cpu, (x2, y2, v2) = timed(lambda a=A: games.double_oracle(a), rep)
        check_mixed(A, x2, y2, v2)
        rows["do"].append({"cells": m, "ms": round(w, 3), "cpu_ms": round(cpu, 3),
                           "value": float(v2), "lp_value": float(v),
                           "iterations": games.double_oracle_search(A).iterations,
                           "support": [int((x2 > 1e-9).sum()), int((y2 > 1e-9).sum())],
                           "load": load()})

        def tabu(a: np.ndarray = A, b: np.ndarray = B, m: int = m) -> Any:
            return games.tabu_search(a, b, start=(m // 2, m // 2),
                                     rng=np.random.default_rng(0), max_steps=300)
        w, cpu, sol = timed(tabu, rep)
        rows["tabu"].append({"cells": m, "ms": round(w, 3), "cpu_ms": round(cpu, 3),
                             "found_pure": sol.pure is not None, "steps": sol.iterations,
                             "evaluations": sol.evaluations, "load": load()})
        print(f"  cells={m}: build {rows['build'][-1]['cpu_ms']:.1f} ms, LP "
              f"{rows['lp'][-1]['cpu_ms']:.1f}, DO {rows['do'][-1]['cpu_ms']:.1f} "
              f"(support {rows['do'][-1]['support']}), tabu {rows['tabu'][-1]['cpu_ms']:.1f} "
              f"({sol.iterations} steps, {sol.evaluations} entries)", flush=True)
    xs = [float(s * s) for s in sides]
    return [
        curve("payoff build vs cells", "board cells m", xs, rows["build"], "cpu_ms",
              "O(m² · samples · occluders): the m × m strategy-shadow line-of-sight matrix",
              2.0, 0.3),
        curve("zero-sum LP vs cells", "board cells m", xs, rows["lp"], "cpu_ms",
              "an m × m dense LP (cvxpy + HiGHS): at least O(m²) to read the matrix, "
              "O(m³) worst for interior point; fitted from m ≥ 196 (the fixed cvxpy "
              "set-up weighs on the smallest)", 2.0, 0.5, fit_from=1),
        curve("double oracle vs cells", "board cells m", xs, rows["do"], "cpu_ms",
              "iterations × (small LP + O(m·k) best responses): O(m) to O(m²) when the "
              "support k stays small", 1.5, 0.5),
        curve("tabu Nash vs cells", "board cells m", xs, rows["tabu"], "cpu_ms",
              "300 steps (the budget, spent in full without a pure equilibrium), each "
              "reading one row and one column: O(steps · m)", 1.0, 0.3),
    ]


def check_mixed(A: np.ndarray, x: np.ndarray, y: np.ndarray, v: float, tol: float = 1e-5
                ) -> None:
    """A zero-sum answer is a pair of distributions whose best responses meet at v."""
    for p in (x, y):
        if not (np.all(p >= -1e-9) and abs(p.sum() - 1.0) < 1e-6):
            raise AssertionError("a zero-sum strategy is not a distribution")
    scale = max(1.0, float(np.abs(A).max()))
    if not (np.min(x @ A) >= v - tol * scale and np.max(A @ y) <= v + tol * scale):
        raise AssertionError(f"zero-sum answer value {v} not an equilibrium")


# ------------------------------------------------------------------- teams and sim
def team_curve(quick: bool) -> dict[str, Any]:
    """``hierarchical`` on ch5-team-2uav with 1 to 8 UAVs on a circle round the target."""
    base = mpctrack.load_formulation(mpctrack.find_formulation("ch5-team-2uav"))
    data = base.to_dict()
    ns = [1, 2, 3, 4] if quick else [1, 2, 3, 4, 6, 8]
    rows = []
    for n in ns:
        d = json.loads(json.dumps(data))
        uavs = []
        for k in range(n):
            a = -math.pi / 2 + 2 * math.pi * k / n
            u = dict(d["uav"][min(k, 1)])
            u["position"] = [120.0 * math.cos(a), 120.0 * math.sin(a)]
            u["heading_deg"] = math.degrees(a) + 90.0
            uavs.append(u)
        d["uav"] = uavs
        form = mpctrack.formulation_from_dict(d, base.path)
        rows.append({"uavs": n, **decision_time(form, "hierarchical", 20.0 if quick else 60.0,
                                                {})})
        print(f"  hierarchical uavs={n}: {rows[-1]['cpu_ms']:.2f} ms CPU, "
              f"{rows[-1]['ms']:.2f} wall, load {rows[-1]['load'][0]}", flush=True)
    return curve("hierarchical vs UAVs", "UAVs", [float(n) for n in ns], rows, "cpu_ms",
                 "UAV k searches alone (A*, its own cost) plus the no-overlap term against "
                 "the k−1 plans before it: O(n) searches, O(n²) overlap terms; linear while "
                 "the search dominates; fitted from n = 2 (UAV I alone is a different "
                 "search: no partner, often a zero-cost plateau)", 1.0, 0.35, fit_from=1)


def rtf_curve(quick: bool) -> list[dict[str, Any]]:
    """The simulator's real-time factor against the mission length (greedy, ch5-road-simple)."""
    form = mpctrack.load_formulation(mpctrack.find_formulation("ch5-road-simple"))
    ts = [60, 120, 240, 480] if quick else [60, 120, 240, 480, 960, 1920]
    rows = []
    for t in ts:
        r = decision_time(form, "greedy-pred", float(t), {})
        rows.append({"duration_s": t, **r})
        print(f"  sim {t} s: real-time factor {r['realtime_factor']:.1f} (CPU "
              f"{r['rtf_cpu']:.1f}), decisions {r['decide_wall_s']:.2f} s of "
              f"{r['run_wall_s']:.2f} s wall, load {r['load'][0]}", flush=True)
    xs = [float(t) for t in ts]
    flat = ("flat: every tick costs the same (preallocated logs, no growing state), so "
            "simulated s per second is constant")
    return [curve("real-time factor vs mission length", "simulated s", xs, rows,
                  "realtime_factor", flat + " (wall: the metric users see)", 0.0, 0.1),
            curve("CPU real-time factor vs mission length", "simulated s", xs, rows,
                  "rtf_cpu", flat + " (simulated s per CPU s of the whole run)", 0.0, 0.1),
            curve("simulator wall per simulated s (decisions excluded)", "simulated s", xs,
                  rows, "sim_wall_s_per_sim_s", "flat: the loop without the planner calls",
                  0.0, 0.1)]


# ------------------------------------------------------------------------ figure
def figure(curves: list[dict[str, Any]], path: Path) -> None:
    """Log-log panels, one per family of curves."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = [("horizon N", "decision CPU ms (median)"),
              ("branching b", "decision CPU ms (median)"),
              ("cylinders|occluders|NFZs", "CPU ms per call"),
              ("board cells m", "CPU ms per call"), ("UAVs", "decision CPU ms (median)"),
              ("simulated s", "real-time factor")]
    fig, axes = plt.subplots(2, 3, figsize=(15, 9))
    for ax, (xl, yl) in zip(axes.flat, panels, strict=True):
        for c in curves:
            if c["x"] in xl.split("|"):
                xs, ys = c["xs"], [r[c["y"]] for r in c["rows"]]
                ax.loglog(xs, ys, "o-", label=f"{c['name']} (slope {c['fit']['exponent']:.2f})")
        ax.set_xlabel(xl.replace("|", " / "))
        ax.set_ylabel(yl)
        ax.grid(True, which="both", alpha=0.3)
        if ax.has_data():
            ax.legend(fontsize=7)
    fig.suptitle("mpctrack scaling (benchmarks/scaling.py); load " + str(load()))
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


PARTS: dict[str, Callable[[bool], Any]] = {
    "horizon": horizon_curves, "branching": branching_curve, "world": world_curves,
    "games": game_curves, "teams": team_curve, "sim": rtf_curve}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer, smaller points (~5 min)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--png", type=Path, help="figure (default: next to --json)")
    ap.add_argument("--only", default=",".join(PARTS), help=",".join(PARTS))
    args = ap.parse_args(argv)
    t0, c0 = time.perf_counter(), time.process_time()
    res: dict[str, Any] = {"quick": args.quick, "load_start": load(), "curves": []}
    for part in args.only.split(","):
        print(f"# {part} (load {load()})", flush=True)
        got = PARTS[part](args.quick)
        res["curves"] += got if isinstance(got, list) else [got]
    res.update(load_end=load(), wall_s=round(time.perf_counter() - t0, 1),
               cpu_s=round(time.process_time() - c0, 1))
    print(f"\n{'curve':<52} {'exponent':>8} {'R²':>5} {'end':>6} {'expected':>8}  verdict")
    for c in res["curves"]:
        extra = f"; growth ×{c['fit_exp']['base']:.2f} per unit" if "fit_exp" in c else ""
        exp = "—" if c["expected_exponent"] is None else f"{c['expected_exponent']:g}"
        print(f"{c['name']:<52} {c['fit']['exponent']:8.2f} {c['fit']['r2']:5.2f} "
              f"{c['end_slope']:6.2f} {exp:>8}  {c.get('verdict', '')}{extra}")
        print(f"    theory: {c['theory']}")
    print(f"wall {res['wall_s']} s, CPU {res['cpu_s']} s, load {res['load_start']} → "
          f"{res['load_end']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=1) + "\n")
    png = args.png or (args.json.with_suffix(".png") if args.json else None)
    if png:
        figure(res["curves"], png)
        print(f"figure: {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
