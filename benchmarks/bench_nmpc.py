"""NMPC and LTV-MPC against greedy and A* on the chapter-5 formulations, measured in one run.

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_nmpc.py [--part a,b,c,d,j] [--horizons 10,20,40]
        [--duration-a 60] [--duration-b 600] [--seeds 1] [--quick] [--json FILE]

(a) Per-step solve time (median, p95) of every solver option of ``nmpc`` and of
    ``ltv-mpc`` at N = 10, 20, 40 (δT as in the formulation), with greedy and A* on the
    same formulation, in closed loop; and the ratio "cold IPOPT / warm-started RTI or
    SQP" at N = 20 (cold: every solve from holding the current bank, zero multipliers,
    no IPOPT warm-start options — the same NLP).
(b) Closed loop on every table-5.x formulation row: score V_is, visibility ratio,
    decision time, NFZ incursions, solver failures — NMPC (ipopt, fatrop, rti) and
    LTV-MPC beside greedy and A*, with the same predictor and cost options as the row's
    A* variant; then the targets of issue 5 checked as measured.
(c) If do-mpc is importable: the same OCP (nodes only, m = 1; same cost terms from
    mpctrack.costs.thesis, same model, same NFZ constraints, the prediction as time-varying
    parameters) solved by do-mpc's MPC (IPOPT, its own warm start) on exactly the inputs
    our NMPC sees along one closed loop; per-step time ratio and command agreement.
(d) Open loop on common states: along A*'s closed loop on every table-5.x row, every
    planner (greedy, NMPC per solver, NMPC seeded by A*, LTV-MPC) plans from the same
    observation; mean J_p against A*'s, share of decisions better or worse.
(j) Issue 15/23 targets to JSON (nmpc_targets.py; acados too); ``--quick`` runs (j) only.

NMPC/LTV variants derive from each row's A* variant (horizon, δT, predictor, prediction,
cost). Every number printed is measured in this run; none is hard-coded.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import statistics
import sys
import time
from collections.abc import Callable
from types import MappingProxyType
from typing import Any

import numpy as np

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.experiments.acados_peer import AcadosOptions  # the peer, not instrumented
from mpctrack.interfaces import Decision
from mpctrack.planners.mpc.ltv import LTVMPC, LTVOptions
from mpctrack.planners.mpc.nmpc import NMPC, NMPCOptions
from mpctrack.planners.search import AStar, AStarOptions
from mpctrack.problem import registry
from mpctrack.problem.schema import Formulation, PlannerSpec

# ------------------------------------------------------------------ instrumentation
RECORDS: list[dict[str, Any]] = []  # per-decision info of the instrumented planners


def _recording(cls: type) -> Callable[..., Any]:
    def factory(ctx: Any, opts: Any) -> Any:
        planner = cls(ctx, opts)
        inner = planner.plan

        def plan(obs: Any, partners: Any = ()) -> Any:
            p = inner(obs, partners)
            RECORDS.append(dict(p.info))
            return p

        planner.plan = plan
        return planner
    return factory


registry.planners()  # load the shipped planners first
registry.register_planner("bench-nmpc", NMPCOptions)(_recording(NMPC))
registry.register_planner("bench-ltv", LTVOptions)(_recording(LTVMPC))

SEARCH_ONLY = {"branching", "heuristic", "max_expansions", "bank_values"}


def derive(form: Formulation, base_variant: str, kind: str, **opts: Any) -> PlannerSpec:
    """An ``nmpc``/``ltv-mpc``/``acados`` variant with the search variant's shared options."""
    base = form.planners[base_variant].options
    cls = {"nmpc": NMPCOptions, "ltv": LTVOptions, "acados": AcadosOptions}[kind]
    names = {f.name for f in dataclasses.fields(cls)}
    kw = {f.name: getattr(base, f.name) for f in dataclasses.fields(base) if f.name in names}
    kw.update(opts)
    bench_kind = {"nmpc": "bench-nmpc", "ltv": "bench-ltv", "acados": "acados-peer"}[kind]
    label = kind if not opts else f"{kind}[{','.join(f'{k}={v}' for k, v in opts.items())}]"
    return PlannerSpec(label, bench_kind, cls(**kw))


def with_horizon(spec: PlannerSpec, n: int) -> PlannerSpec:
    return PlannerSpec(spec.name, spec.kind, dataclasses.replace(spec.options, horizon=n))


def run(form: Formulation, spec: PlannerSpec, seed: int, duration: float) -> dict[str, Any]:
    """One closed loop: metrics, per-decision times, and solver info when recorded."""
    RECORDS.clear()
    t0 = time.perf_counter()
    res = simulate(form, spec, seed=seed, duration=duration)
    wall = time.perf_counter() - t0
    ms = np.asarray(res.log.decision_ms)
    solve = np.array([r["solve_ms"] for r in RECORDS if "solve_ms" in r]) if RECORDS else ms
    n = len(ms)
    m = res.metrics
    return {"metrics": m, "n": n, "wall": wall, "decide_med": float(np.median(ms)),
            "decide_p95": float(np.percentile(ms, 95)), "solve_med": float(np.median(solve)),
            "solve_p95": float(np.percentile(solve, 95)),
            "fail": int(m.get("solver_failures", 0)), "statuses": res.statuses}


def table(header: list[str], rows: list[list[Any]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


# --------------------------------------------------------------------------- (a)
NMPC_OPTIONS: list[dict[str, Any]] = [
    dict(solver="ipopt", warm_start=False, greedy_init=False),  # cold IPOPT
    dict(solver="ipopt"),
    dict(solver="sqpmethod", qpsol="qrqp"), dict(solver="sqpmethod", qpsol="osqp"),
    dict(solver="sqpmethod", qpsol="hpipm"), dict(solver="fatrop"),
    dict(solver="rti", qpsol="qrqp"), dict(solver="rti", qpsol="osqp"),
    dict(solver="rti", qpsol="hpipm"),
]


def part_a(formulations: list[tuple[str, str]], horizons: list[int], duration: float,
           seed: int) -> None:
    print("## (a) per-step solve time, closed loop, by solver and horizon\n")
    for fname, variant in formulations:
        form = load_formulation(find_formulation(fname))
        period = form.sim.dt * form.sim.decide_every
        print(f"### {fname} (rows derived from `{variant}`; δT = "
              f"{form.planners[variant].options.step_s:g} s, decision period {period:g} s, "
              f"{duration:g} s simulated)\n")
        specs = [("greedy", form.planners[variant.replace("astar", "greedy")]),
                 ("astar", form.planners[variant])]
        specs += [(derive(form, variant, "nmpc", **o).name, derive(form, variant, "nmpc", **o))
                  for o in NMPC_OPTIONS]
        specs.append(("ltv-mpc", derive(form, variant, "ltv")))
        rows, cold, warm = [], {}, {}
        for n in horizons:
            for label, spec in specs:
                r = run(form, with_horizon(spec, n), seed, duration)
                rows.append([n, label, f"{r['solve_med']:.2f}", f"{r['solve_p95']:.2f}",
                             f"{r['decide_med']:.2f}", f"{r['decide_p95']:.2f}",
                             f"{r['fail']}/{r['n']}", f"{r['metrics']['score']:.1f}",
                             r["metrics"]["nfz_incursions"]])
                if "warm_start=False" in label:
                    cold[n] = r["solve_med"]
                elif label.startswith("nmpc[solver=rti") or label.startswith(
                        "nmpc[solver=sqpmethod"):
                    warm[(n, label)] = r["solve_med"]
                print(f"  measured N={n} {label}: solve median {r['solve_med']:.2f} ms "
                      f"({r['wall']:.1f} s wall)", flush=True)
        print()
        print(table(["N", "planner", "solve ms median", "solve ms p95", "decide ms median",
                     "decide ms p95", "failures", "score", "NFZ incursions"], rows))
        print()
        if 20 in cold:
            print("Target: warm-started RTI or SQP at N = 20 at least 10x faster per step than "
                  "a cold IPOPT solve of the same NLP (median solve time):\n")
            ratio_rows = [[label, f"{cold[20]:.2f}", f"{t:.2f}", f"{cold[20] / t:.1f}x",
                           "yes" if cold[20] / t >= 10 else "no"]
                          for (n, label), t in warm.items() if n == 20]
            print(table(["warm variant", "cold IPOPT ms", "warm ms", "ratio", "≥ 10x"],
                        ratio_rows))
            print()


# --------------------------------------------------------------------------- (b)
TABLE_ROWS = [  # (table, row, formulation, A* variant)
    ("5.1", "Road + target prediction", "ch5-road-simple", "astar-pred"),
    ("5.1", "Road + no target prediction", "ch5-road-simple", "astar-none"),
    ("5.1", "Off-road + target prediction", "ch5-offroad", "astar-pred"),
    ("5.1", "Off-road + no target prediction", "ch5-offroad", "astar-none"),
    ("5.2", "Road + target prediction", "ch5-road-medium", "astar-pred"),
    ("5.2", "Road + no target prediction", "ch5-road-medium", "astar-none"),
    ("5.3", "Road + target prediction", "ch5-road-complex", "astar-pred"),
    ("5.3", "Road + no target prediction", "ch5-road-complex", "astar-none"),
]
CLOSED_LOOP = [("nmpc-ipopt", dict(solver="ipopt")), ("nmpc-fatrop", dict(solver="fatrop")),
               ("nmpc-rti", dict(solver="rti", qpsol="qrqp"))]


def _team_form(form: Formulation, variant_specs: dict[str, PlannerSpec]) -> Formulation:
    """A copy of ``form`` whose planner table also holds ``variant_specs`` (for teams)."""
    new = copy.copy(form)
    object.__setattr__(new, "planners", MappingProxyType({**form.planners, **variant_specs}))
    return new


def part_b(duration: float, seeds: int) -> None:
    print(f"## (b) closed loop on the table-5.x rows ({duration:g} s, {seeds} seed(s) each)\n")
    rows, checks = [], []
    total_steps = total_fail = 0
    worst_p95_frac = 0.0
    incursions = 0
    forms: dict[str, Formulation] = {}
    for tab, row, fname, variant in TABLE_ROWS:
        form = forms.setdefault(fname, load_formulation(find_formulation(fname)))
        period = form.sim.dt * form.sim.decide_every
        specs = [("greedy", form.planners[variant.replace("astar", "greedy")]),
                 ("astar", form.planners[variant])]
        specs += [(lab, derive(form, variant, "nmpc", **o)) for lab, o in CLOSED_LOOP]
        specs.append(("ltv-mpc", derive(form, variant, "ltv")))
        scores: dict[str, float] = {}
        for label, spec in specs:
            rs = [run(form, spec, s, duration) for s in range(seeds)]
            score = statistics.fmean(r["metrics"]["score"] for r in rs)
            vis = statistics.fmean(r["metrics"]["visibility_ratio"] for r in rs)
            p95 = max(r["decide_p95"] for r in rs)
            med = statistics.fmean(r["decide_med"] for r in rs)
            fail = sum(r["fail"] for r in rs)
            n = sum(r["n"] for r in rs)
            inc = sum(r["metrics"]["nfz_incursions"] for r in rs)
            scores[label] = score
            incursions += inc
            if label.startswith("nmpc") or label == "ltv-mpc":
                total_steps += n
                total_fail += fail
                worst_p95_frac = max(worst_p95_frac, p95 / 1e3 / period)
            rows.append([f"{tab} {row}", label, f"{score:.1f}", f"{vis:.3f}", f"{med:.1f}",
                         f"{p95:.1f}", inc, f"{fail}/{n}"])
            print(f"  measured {tab} {row} {label}: score {score:.1f}", flush=True)
        for lab, _ in CLOSED_LOOP:
            checks.append((f"{tab} {row}: {lab} score {scores[lab]:.1f} ≤ A* {scores['astar']:.1f}",
                           scores[lab] <= scores["astar"]))
    # Table 5.5: one UAV vs two hierarchical UAVs, NMPC members
    for fname in ("ch5-team-1uav", "ch5-team-2uav"):
        form = load_formulation(find_formulation(fname))
        if fname.endswith("1uav"):
            specs = [("astar", form.planners["astar"]),
                     ("nmpc-ipopt", derive(form, "astar", "nmpc", solver="ipopt"))]
        else:
            lead = derive(form, "astar", "nmpc", solver="ipopt")
            follow = derive(form, "astar-follower", "nmpc", solver="ipopt")
            extra = {"nmpc-lead": PlannerSpec("nmpc-lead", lead.kind, lead.options),
                     "nmpc-follow": PlannerSpec("nmpc-follow", follow.kind, follow.options)}
            form = _team_form(form, extra)
            hier = form.planners["hierarchical"]
            specs = [("astar hierarchical", hier),
                     ("nmpc hierarchical", PlannerSpec("nmpc-hier", hier.kind, dataclasses.replace(
                         hier.options, leader="nmpc-lead", follower="nmpc-follow")))]
        for label, spec in specs:
            rs = [run(form, spec, s, duration) for s in range(seeds)]
            loss = statistics.fmean(r["metrics"]["vis_loss_s"] for r in rs)
            score = statistics.fmean(r["metrics"]["score"] for r in rs)
            vis = statistics.fmean(r["metrics"]["visibility_ratio"] for r in rs)
            inc = sum(r["metrics"]["nfz_incursions"] for r in rs)
            incursions += inc
            med = statistics.fmean(r["decide_med"] for r in rs)
            p95 = max(r["decide_p95"] for r in rs)
            fail = sum(r["fail"] for r in rs)
            n = sum(r["n"] for r in rs)
            rows.append([f"5.5 {fname}", label, f"{score:.1f} (loss {loss:.0f} s)", f"{vis:.3f}",
                         f"{med:.1f}", f"{p95:.1f}", inc, f"{fail}/{n}"])
            print(f"  measured 5.5 {fname} {label}: loss {loss:.0f} s", flush=True)
    print()
    print(table(["table row", "planner", "score V_is", "visibility", "decide ms median",
                 "decide ms p95 (max)", "NFZ incursions", "solver failures"], rows))
    print("\n### Targets (issue 5), as measured\n")
    for text, held in checks:
        print(f"- [{'x' if held else ' '}] {text}")
    frac = total_fail / max(total_steps, 1)
    print(f"- [{'x' if incursions == 0 else ' '}] NFZ incursions everywhere: {incursions}")
    print(f"- [{'x' if frac < 0.01 else ' '}] solver failures of NMPC/LTV: {total_fail} of "
          f"{total_steps} steps ({100 * frac:.2f} %, target < 1 %)")
    print(f"- [{'x' if worst_p95_frac < 0.1 else ' '}] worst p95 decision time of NMPC/LTV: "
          f"{100 * worst_p95_frac:.1f} % of the decision period (target < 10 %)")
    print()


# --------------------------------------------------------------------------- (c)
def part_c(fname: str, variant: str, duration: float, n: int) -> None:
    print(f"## (c) do-mpc on the same OCP ({fname}, `{variant}`, N = {n}, {duration:g} s)\n")
    try:
        import do_mpc  # noqa: F401
    except ImportError as err:
        print(f"do-mpc is not importable here ({err}); part (c) skipped.\n")
        return
    import casadi

    from mpctrack.dynamics.xp import CASADI

    form = load_formulation(find_formulation(fname))
    spec = with_horizon(derive(form, variant, "nmpc", solver="ipopt", nfz_substeps=1), n)
    pairs: list[tuple[float, ...]] = []  # times, first banks, exact J_p: ours, do-mpc

    def factory(ctx: Any, opts: NMPCOptions) -> Any:
        ours = NMPC(ctx, opts)
        mpc, state = _do_mpc_controller(ours, casadi, CASADI)
        prepare = ours.prepare

        def capture(obs: Any, partners: Any = ()) -> Any:
            state["step"] = step = prepare(obs, partners)
            return step

        def decide(obs: Any) -> Decision:
            p = ours.plan(obs)  # the NMPC flies; do-mpc solves the same inputs alongside
            step = state["step"]
            if not pairs:
                mpc.x0 = step.state.copy()
                mpc.set_initial_guess()
            t0 = time.perf_counter()
            u_do = mpc.make_step(step.state.copy())
            t_do = time.perf_counter() - t0
            seq = np.array([float(mpc.opt_x_num["_u", k, 0]) for k in range(ours.N)])
            _, xs = ours.rollout(step.state, seq)
            pairs.append((p.info["solve_ms"] / 1e3, t_do, float(ours.stored.u[0]),
                          float(np.ravel(u_do)[0]), p.info["cost"],
                          ours.exact_cost(xs, step.stage)))
            return Decision(p.bank, p.info)

        ours.prepare = capture
        ours.decide = decide
        return ours

    registry.register_planner("bench-dompc", NMPCOptions)(factory)
    res = simulate(form, PlannerSpec("dompc", "bench-dompc", spec.options), seed=0,
                   duration=duration)
    arr = np.array(pairs[1:])  # the first call includes do-mpc's lazy set-up
    ours_ms, do_ms = 1e3 * arr[:, 0], 1e3 * arr[:, 1]
    diff = np.degrees(np.abs(arr[:, 2] - arr[:, 3]))
    print(table(["", "ours (nmpc ipopt, nlpsol built once)", "do-mpc MPC (ipopt)"],
                [["median ms per step", f"{np.median(ours_ms):.2f}", f"{np.median(do_ms):.2f}"],
                 ["p95 ms per step", f"{np.percentile(ours_ms, 95):.2f}",
                  f"{np.percentile(do_ms, 95):.2f}"]]))
    print(f"\nratio do-mpc / ours (median): {np.median(do_ms) / np.median(ours_ms):.2f}x over "
          f"{len(arr)} steps; first-command difference median {np.median(diff):.3f}°, "
          f"p95 {np.percentile(diff, 95):.3f}° (both warm-started from their own previous "
          f"solution; where J_p is flat many commands are optimal); exact J_p of do-mpc's plan "
          f"minus ours: median {np.median(arr[:, 5] - arr[:, 4]):.4f}, min "
          f"{np.min(arr[:, 5] - arr[:, 4]):.4f}, max {np.max(arr[:, 5] - arr[:, 4]):.4f} "
          f"(ours' mean J_p {np.mean(arr[:, 4]):.2f}); closed-loop score "
          f"{res.metrics['score']:.1f}.\n")


def _do_mpc_controller(ours: NMPC, casadi: Any, CASADI: Any) -> tuple[Any, dict[str, Any]]:
    """do-mpc's MPC of the same OCP as ``ours`` (nodes only): discrete model = the shared
    arc step over δT, lterm/mterm = J_i^d from mpctrack.costs.thesis, NFZ slots as nl constraints,
    targets and slots as time-varying parameters."""
    import do_mpc

    N, dT, Kn, Ko = ours.N, ours.dT, ours.Kn, ours.Ko
    model = do_mpc.model.Model("discrete")
    x = model.set_variable("_x", "x")
    y = model.set_variable("_x", "y")
    psi = model.set_variable("_x", "psi")
    phi = model.set_variable("_x", "phi")
    u = model.set_variable("_u", "bank")
    tgt = model.set_variable("_tvp", "tgt", (2, 1))
    nfz = model.set_variable("_tvp", "nfz", (3, max(Kn, 1)))
    occ = model.set_variable("_tvp", "occ", (2, max(Ko, 1)))
    x1, y1, p1, b1 = ours.model.step(x, y, psi, phi, u, dT, CASADI)
    for name, rhs in (("x", x1), ("y", y1), ("psi", p1), ("phi", b1)):
        model.set_rhs(name, rhs)
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = dT
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                                "ipopt.tol": ours.opts.tol, "ipopt.max_iter": ours.opts.max_iter}
    j = ours.stage_cost(x, y, psi, tgt[0], tgt[1], occ[:, :Ko])
    mpc.set_objective(lterm=j, mterm=j)
    mpc.set_rterm(bank=0.0)
    mpc.bounds["lower", "_u", "bank"] = -ours.ac.bank_max
    mpc.bounds["upper", "_u", "bank"] = ours.ac.bank_max
    for s in range(Kn):
        d = casadi.sqrt((x - nfz[0, s]) ** 2 + (y - nfz[1, s]) ** 2 + 1e-6)
        mpc.set_nl_cons(f"nfz{s}", nfz[2, s] + ours.opts.nfz_margin - d, ub=0.0)
    template = mpc.get_tvp_template()
    state: dict[str, Any] = {}

    def tvp_fun(t_now: float) -> Any:
        step = state.get("step")
        if step is None:  # do-mpc's set-up probe
            return template
        # do-mpc's stage k costs x_k; ours costs X_{k+1} against target k: shift by one
        for k in range(N + 1):
            template["_tvp", k, "tgt"] = step.targets[max(k - 1, 0)]
            if Kn:
                template["_tvp", k, "nfz"] = step.nfz
            if Ko:
                template["_tvp", k, "occ"] = step.occ
        return template

    mpc.set_tvp_fun(tvp_fun)
    mpc.setup()
    return mpc, state


# --------------------------------------------------------------------------- (d)
OPEN_LOOP = [("greedy", None), ("nmpc-ipopt", dict(solver="ipopt")),
             ("nmpc-fatrop", dict(solver="fatrop")), ("nmpc-rti", dict(solver="rti")),
             ("nmpc-fatrop + A* seed", dict(solver="fatrop", astar_init=6)),
             ("ltv-mpc", {})]
SHADOWS: list[tuple[str, PlannerSpec]] = []  # the planners asked at every A* decision
OPEN_COSTS: list[dict[str, float]] = []  # per decision: planner label -> exact J_p


def _shadowed(ctx: Any, opts: AStarOptions) -> AStar:
    """A* flying the loop; at each of its decisions every planner of ``SHADOWS`` plans
    from the very same observation (keeping its own warm start), and all J_p are kept."""
    ref = AStar(ctx, opts)
    others = [(label, registry.planners()[spec.kind].factory(ctx, spec.options))
              for label, spec in SHADOWS]
    inner = ref.plan

    def plan(obs: Any, partners: Any = ()) -> Any:
        p = inner(obs, partners)
        OPEN_COSTS.append({"astar": p.cost, **{lab: o.plan(obs).cost for lab, o in others}})
        return p

    ref.plan = plan  # type: ignore[method-assign]
    return ref


registry.register_planner("bench-shadowed", AStarOptions)(_shadowed)


def part_d(duration: float, seed: int) -> None:
    """Open loop on common states: the optimisers compared on identical problems."""
    print(f"## (d) open loop: every planner's J_p at the states of A*'s closed loop "
          f"({duration:g} s, seed {seed})\n")
    print("At each decision of A*'s closed loop every planner plans from the same "
          "observation (the same J_p, eq. 5.11); ratio = mean J_p / A*'s mean J_p; "
          "better/worse = share of decisions with J_p below/above A*'s by more than "
          "1e-6·(1 + J_p).\n")
    rows = []
    forms: dict[str, Formulation] = {}
    for tab, row, fname, variant in TABLE_ROWS:
        form = forms.setdefault(fname, load_formulation(find_formulation(fname)))
        SHADOWS[:] = [(lab, form.planners[variant.replace("astar", "greedy")] if o is None
                       else derive(form, variant, "nmpc" if lab.startswith("nmpc") else "ltv",
                                   **o)) for lab, o in OPEN_LOOP]
        OPEN_COSTS.clear()
        simulate(form, PlannerSpec("astar", "bench-shadowed", form.planners[variant].options),
                 seed=seed, duration=duration)
        a = np.array([c["astar"] for c in OPEN_COSTS])
        tol = 1e-6 * (1.0 + a)
        rows.append([f"{tab} {row}", "astar", f"{a.mean():.4g}", "1", "–", "–",
                     f"{100 * np.mean(a <= 1e-9):.1f}%"])
        for lab, _ in OPEN_LOOP:
            c = np.array([x[lab] for x in OPEN_COSTS])
            ratio = c.mean() / a.mean() if a.mean() > 0 else float("nan")
            rows.append([f"{tab} {row}", lab, f"{c.mean():.4g}", f"{ratio:.3f}",
                         f"{100 * np.mean(c < a - tol):.1f}%",
                         f"{100 * np.mean(c > a + tol):.1f}%",
                         f"{100 * np.mean(c <= 1e-9):.1f}%"])
        print(f"  measured {tab} {row}: {len(a)} decisions", flush=True)
    print()
    print(table(["table row", "planner", "mean J_p", "ratio to A*", "better than A*",
                 "worse than A*", "J_p = 0"], rows))
    print()


# ------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", default="a,b,c,d,j")
    ap.add_argument("--horizons", default="10,20,40")
    ap.add_argument("--duration-a", type=float, default=60.0)
    ap.add_argument("--duration-b", type=float, default=600.0)
    ap.add_argument("--duration-c", type=float, default=120.0)
    ap.add_argument("--duration-d", type=float, default=900.0)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--duration-j", type=float, default=300.0)
    ap.add_argument("--json", default=None, help="write the issue-15 targets (part j) here")
    ap.add_argument("--quick", action="store_true", help="part j only unless --part; short")
    a = ap.parse_args()
    if a.quick and a.part == "a,b,c,d,j":
        a.part, a.duration_j = "j", 120.0
    parts = set(a.part.split(","))
    horizons = [int(h) for h in a.horizons.split(",")]
    if a.quick:
        horizons, a.duration_a, a.duration_b, a.duration_c = [10, 20], 20.0, 60.0, 30.0
        a.duration_d = 60.0
    t0 = time.perf_counter()
    if "a" in parts:
        part_a([("ch5-road-simple", "astar-pred"), ("ch5-offroad", "astar-pred")], horizons,
               a.duration_a, seed=0)
    if "b" in parts:
        part_b(a.duration_b, a.seeds)
    if "c" in parts:
        part_c("ch5-road-simple", "astar-pred", a.duration_c, n=20)
    if "d" in parts:
        part_d(a.duration_d, seed=0)
    if "j" in parts:
        import nmpc_targets  # benchmarks/ is on sys.path when this file runs as a script

        nmpc_targets.part_j(sys.modules[__name__], "ch5-road-simple", "astar-pred",
                            a.duration_j, 20, a.json)
    print(f"(benchmark wall time {time.perf_counter() - t0:.0f} s; timings on a shared "
          "machine are noisy: compare ratios from the same run)")


if __name__ == "__main__":
    main()
