"""Issue 15's targets, measured in one run on common inputs (part j of bench_nmpc.py).

``python benchmarks/bench_nmpc.py --quick --json FILE`` runs it: along one closed loop
(NMPC ipopt flying, N = 20, nodes only m = 1 — the OCP do-mpc also poses), at every
decision each of our solvers, compiled and interpreted, plans from the same observation
(each keeping its own warm start), greedy (D = 41) decides, do-mpc solves the same
OCP, and so do acados RTI and SQP (PARTIAL_CONDENSING_HPIPM; :mod:`mpctrack.experiments.
acados_peer`, where ``mpctrack peers install acados`` has run: else the JSON says why) from
the same prepared inputs and guesses as ours. Issue 23's fields: ``ratio_vs_acados_rti``
(nmpc's default RTI per-step time over acados RTI's, with both mean J_p),
``acados_sqp_vs_fatrop``, ``gn_vs_exact_rti`` (where nmpc has ``hessian = "gauss-newton"``)
and ``compiles_per_weight_sweep`` (NLP compiles for 5 values of w_sh in an empty cache).
Times are wall clock and, robust to other jobs on the machine, thread CPU time;
per phase: prepare (prediction, slots, initial guesses), solve (the whole solver step:
packing, the CasADi call, unpacking) with the function evaluations and the QP inside it,
and the rest (rollout, exact J_p, guard). Every number is measured in the run.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.dynamics.xp import CASADI
from mpctrack.experiments import acados_env
from mpctrack.interfaces import Decision
from mpctrack.planners.mpc.nmpc import NMPC, NMPCOptions
from mpctrack.problem import registry
from mpctrack.problem.config import ConfigValueError, FormulationError
from mpctrack.problem.schema import PlannerSpec
from mpctrack.sim.loop import _streams, make_planners

# --------------------------------------------------------------------------- (j)
JSON_SOLVERS = [("ipopt", dict(solver="ipopt")), ("fatrop", dict(solver="fatrop")),
                ("sqp-qrqp", dict(solver="sqpmethod", qpsol="qrqp")),
                ("rti-qrqp", dict(solver="rti", qpsol="qrqp")),
                ("rti-hpipm", dict(solver="rti", qpsol="hpipm"))]
# RTI with a cheaper initial guess (compiled only; the default RTI above is the target's):
# the greedy guess at every 5th decision only (option greedy_init_every), or from D = 11
# constant banks instead of 41 (fallback_bank_values, which also sets the fallback's D)
RTI_GUESS_VARIANTS = [("rti-qrqp guess every 5", dict(solver="rti", qpsol="qrqp",
                                                      greedy_init_every=5)),
                      ("rti-qrqp guess D=11", dict(solver="rti", qpsol="qrqp",
                                                   fallback_bank_values=11))]
# Issue 15 item 3 (compiled only): RTI with each QP solver, multiple shooting (MS) and
# condensed (transcription = single-shooting, the N banks the only variables, a dense QP);
# rti-qrqp and rti-hpipm MS are the rows above. A refused combination prints its reason.
RTI_QP_VARIANTS = [(f"rti-{qp}{' condensed' if ss else ''}",
                    dict(solver="rti", qpsol=qp,
                         transcription="single-shooting" if ss else "multiple-shooting"))
                   for ss in (False, True) for qp in ("qrqp", "hpipm", "daqp", "qpoases")
                   if ss or qp in ("daqp", "qpoases")]
# Issue 23: nmpc's default RTI (whatever its default QP solver is: the target's "our default
# RTI"), acados on the same OCP (item 5), Gauss-Newton RTI (item 3, where nmpc has it)
DEFAULT_RTI = ("rti-default", dict(solver="rti"))
# the same RTI at acados MIRROR's regularisation (its ε is 1e-4 in this wheel, not an option):
# the one setting in which the two RTIs are the same algorithm on the same OCP
SAME_REG_RTI = ("rti-acados-eps", dict(solver="rti", convexify_margin=1e-4))
ACADOS_SOLVERS = [("acados-rti", dict(nlp_solver="rti")), ("acados-sqp", dict(nlp_solver="sqp"))]
SWEEP_WEIGHT, SWEEP_VALUES = "w_sh", (0.25, 0.5, 1.0, 2.0, 4.0)  # compiles_per_weight_sweep
PHASES = ("decide_ms", "decide_cpu_ms", "solve_ms", "prepare_ms", "fun_ms", "qp_ms",
          "rest_ms", "call_ms", "call_cpu_ms", "fun_cpu_ms", "qp_cpu_ms", "python_ms",
          "python_cpu_ms", "internal_cpu_ms")


def _stats(rows: list[dict[str, float]], key: str) -> dict[str, float]:
    v = np.array([r[key] for r in rows if key in r], float)
    if not len(v):
        return {}
    return {f"{key}_median": float(np.median(v)), f"{key}_p95": float(np.percentile(v, 95))}


def part_j(bench: ModuleType, fname: str, variant: str, duration: float, n: int,
           path: str | None) -> None:
    """The issue-15 targets from one run, on common inputs: the observations of one closed
    loop (NMPC ipopt flying, nodes only m = 1, the OCP do-mpc also poses); at each of them
    every solver, compiled and interpreted, plans (each keeping its own warm start), greedy
    (D = 41) decides, and do-mpc solves the same OCP. Per phase: prepare (prediction, slots,
    guesses), solve (the CasADi call), function evaluations and QP inside it, and the rest
    of the decision (rollout, exact J_p, guard)."""
    derive, with_horizon, table = bench.derive, bench.with_horizon, bench.table
    print(f"## (j) issue-15 targets on common inputs ({fname}, `{variant}`, N = {n}, "
          f"{duration:g} s)\n")
    form = load_formulation(find_formulation(fname))
    base = with_horizon(derive(form, variant, "nmpc", solver="ipopt", nfz_substeps=1,
                               compile=False), n)
    observations: list[Any] = []

    def recorder(ctx: Any, opts: NMPCOptions) -> Any:
        pl = NMPC(ctx, opts)
        inner = pl.decide

        def decide(obs: Any) -> Decision:
            observations.append(obs)
            return inner(obs)

        pl.decide = decide
        return pl

    registry.register_planner("bench-record", NMPCOptions)(recorder)
    simulate(form, PlannerSpec("rec", "bench-record", base.options), seed=0, duration=duration)

    def build(spec: PlannerSpec) -> tuple[Any, float]:
        t0 = time.perf_counter()
        pl = make_planners(form, spec, _streams(0, 1))[0][0]
        return pl, time.perf_counter() - t0

    out: dict[str, Any] = {"formulation": fname, "variant": variant, "N": n,
                           "steps": len(observations), "solvers": {}}
    planners: list[tuple[str, str, Any]] = []
    runs = [(label, o, ("compiled", "interpreted")) for label, o in JSON_SOLVERS]
    runs += [(label, o, ("compiled",)) for label, o in RTI_GUESS_VARIANTS + RTI_QP_VARIANTS]
    runs.append((*DEFAULT_RTI, ("compiled",)))
    runs.append((*SAME_REG_RTI, ("compiled",)))
    gn = gauss_newton_rows()
    if isinstance(gn, list):
        runs += [(label, o, ("compiled",)) for label, o in gn]
    refused: dict[str, str] = {}
    for label, o, modes in runs:
        for mode in modes:
            spec = with_horizon(derive(form, variant, "nmpc", nfz_substeps=1,
                                       compile=mode == "compiled", **o), n)
            try:
                pl, build_s = build(PlannerSpec(label, "nmpc", spec.options))
            except (ConfigValueError, FormulationError) as err:  # a refused combination
                refused[label] = str(err)
                print(f"  {label}: refused: {err}")
                continue
            if mode == "compiled" and not pl.compiled:
                print(f"  {label}: no compiler, compiled row skipped")
                continue
            out["solvers"].setdefault(label, {})[mode] = {"build_s": build_s}
            planners.append((label, mode, pl))
            print(f"  built {label} {mode} in {build_s:.1f} s", flush=True)
    acados_why = acados_env.unavailable()
    out["acados"] = {"available": acados_why is None, "why": acados_why,
                     "wheel": f"{acados_env.WHEEL} {acados_env.WHEEL_VERSION}",
                     "dir": str(acados_env.acados_dir())}
    if acados_why is not None:
        print(f"  acados rows skipped: {acados_why}")
    for label, o in ACADOS_SOLVERS if acados_why is None else []:
        spec = with_horizon(derive(form, variant, "acados", nfz_substeps=1, **o), n)
        try:
            pl, build_s = build(PlannerSpec(label, "acados-peer", spec.options))
        except (ConfigValueError, FormulationError, RuntimeError, OSError) as err:
            refused[label] = out["acados"]["why"] = f"{type(err).__name__}: {err}"
            print(f"  {label}: not built: {err}")
            continue
        out["solvers"][label] = {"compiled": {"build_s": build_s, "generated": pl.built,
                                              "wrapper": type(pl.solver).__name__}}
        out["acados"]["wrapper"] = type(pl.solver).__name__
        planners.append((label, "compiled", pl))
        how = "generated and compiled" if pl.built else "from the cache"
        print(f"  built {label} in {build_s:.1f} s ({how}, {type(pl.solver).__name__})",
              flush=True)
    greedy_spec = form.planners[variant.replace("astar", "greedy")]
    greedy_spec = PlannerSpec("greedy", greedy_spec.kind, dataclasses.replace(
        greedy_spec.options, horizon=n, bank_values=41))
    greedy, _ = build(greedy_spec)
    ref, _ = build(base)  # prepares do-mpc's inputs (its own warm start kept apart)
    mpc, dstate = (bench._do_mpc_controller(ref, __import__("casadi"), CASADI) if _has_dompc()
                   else (None, {}))
    rows: dict[tuple[str, str], list[dict[str, float]]] = {k[:2]: [] for k in planners}
    g_ms, do_rows = [], []
    for i, obs in enumerate(observations):
        t0, c0 = time.perf_counter(), time.thread_time()
        greedy.decide(obs)
        g_ms.append((1e3 * (time.perf_counter() - t0), 1e3 * (time.thread_time() - c0)))
        # each round in another order (rotated by one): no solver always runs first, after
        # the greedy, or right after a solver of its own kind (cache state, measured to move
        # the per-round ratio by several per cent between runs in a fixed order)
        for label, mode, pl in planners[i % len(planners):] + planners[:i % len(planners)]:
            t0, c0 = time.perf_counter(), time.thread_time()
            p = pl.plan(obs)
            dec, cpu = 1e3 * (time.perf_counter() - t0), 1e3 * (time.thread_time() - c0)
            info = p.info
            nan = np.nan
            call, call_cpu = info.get("call_ms", nan), info.get("call_cpu_ms", nan)
            fun_cpu, qp_cpu = info.get("fun_cpu_ms", nan), info.get("qp_cpu_ms", nan)
            rows[(label, mode)].append(dict(
                decide_ms=dec, decide_cpu_ms=cpu, solve_ms=info["solve_ms"],
                prepare_ms=info["prepare_ms"],
                fun_ms=info.get("fun_ms", nan), qp_ms=info.get("qp_ms", nan),
                rest_ms=dec - info["solve_ms"] - info["prepare_ms"], J_p=p.cost,
                call_ms=call, call_cpu_ms=call_cpu, fun_cpu_ms=fun_cpu, qp_cpu_ms=qp_cpu,
                python_ms=dec - call, python_cpu_ms=cpu - call_cpu,
                internal_cpu_ms=call_cpu - fun_cpu - qp_cpu,
                fail=info["solver_failures"], viol=info.get("answer_violations", 0)))
        if mpc is not None:
            dstate["step"] = step = ref.prepare(obs)
            if i == 0:
                mpc.x0 = step.state.copy()
                mpc.set_initial_guess()
            t0, c0 = time.perf_counter(), time.thread_time()
            mpc.make_step(step.state.copy())
            t_do = 1e3 * (time.perf_counter() - t0)
            c_do = 1e3 * (time.thread_time() - c0)
            seq = np.array([float(mpc.opt_x_num["_u", k, 0]) for k in range(ref.N)])
            _, xs = ref.rollout(step.state, seq)
            do_rows.append(dict(decide_ms=t_do, decide_cpu_ms=c_do,
                                J_p=ref.exact_cost(xs, step.stage)))
    skip = 1  # the first decision of each includes lazy set-up (do-mpc's, CasADi's)
    table_rows = []
    for (label, mode), rs in rows.items():
        rs = rs[skip:]
        d: dict[str, float] = {}
        for key in PHASES:
            d.update(_stats(rs, key))
        d["mean_J_p"] = float(np.mean([r["J_p"] for r in rs]))
        d["failures"] = int(sum(r["fail"] for r in rs))
        d["answer_violations"] = int(sum(r["viol"] for r in rs))
        out["solvers"][label][mode].update(d)
        table_rows.append([label, mode, f"{d['decide_ms_median']:.2f}",
                           f"{d['decide_ms_p95']:.2f}", f"{d['decide_cpu_ms_median']:.2f}",
                           f"{d['prepare_ms_median']:.2f}",
                           f"{d['solve_ms_median']:.2f}", f"{d.get('fun_ms_median', 0):.2f}",
                           f"{d.get('qp_ms_median', 0):.2f}", f"{d['rest_ms_median']:.2f}",
                           f"{d['mean_J_p']:.4g}", d["failures"]])
    g = np.array(g_ms[skip:])
    out["greedy"] = {"decide_ms_median": float(np.median(g[:, 0])),
                     "decide_ms_p95": float(np.percentile(g[:, 0], 95)),
                     "decide_cpu_ms_median": float(np.median(g[:, 1])),
                     "decide_cpu_ms_p95": float(np.percentile(g[:, 1], 95))}
    table_rows.append(["greedy D=41", "", f"{np.median(g[:, 0]):.2f}",
                       f"{np.percentile(g[:, 0], 95):.2f}", f"{np.median(g[:, 1]):.2f}",
                       "", "", "", "", "", "", ""])
    print(table(["solver", "mode", "decide ms median", "decide ms p95", "decide CPU ms",
                 "prepare ms",
                 "solve ms", "  fun-eval ms", "  QP ms", "rest ms", "mean J_p", "failures"],
                table_rows))
    speed = {label: m["interpreted"]["decide_ms_median"] / m["compiled"]["decide_ms_median"]
             for label, m in out["solvers"].items() if len(m) == 2}
    solve_speed = {label: m["interpreted"]["solve_ms_median"] / m["compiled"]["solve_ms_median"]
                   for label, m in out["solvers"].items() if len(m) == 2}
    out["speedup_compiled_by_solver"] = speed
    out["speedup_compiled_solve_by_solver"] = solve_speed
    out["speedup_compiled"] = max(speed.values()) if speed else None
    # nmpc's default RTI (its default QP solver: qrqp until issue 23 item 2 changes it)
    out["rti_default_qpsol"] = NMPCOptions().qpsol
    rti = (out["solvers"].get(DEFAULT_RTI[0], {}).get("compiled")
           or out["solvers"]["rti-qrqp"]["interpreted"])  # no compiler: the interpreted one
    out["rti_decide_over_greedy"] = rti["decide_ms_median"] / out["greedy"]["decide_ms_median"]
    out["rti_decide_over_greedy_cpu"] = (rti["decide_cpu_ms_median"]
                                         / out["greedy"]["decide_cpu_ms_median"])
    cpu = {label: m["interpreted"]["decide_cpu_ms_median"] / m["compiled"]["decide_cpu_ms_median"]
           for label, m in out["solvers"].items() if len(m) == 2}
    out["speedup_compiled_cpu_by_solver"] = cpu
    gw, gc = out["greedy"]["decide_ms_median"], out["greedy"]["decide_cpu_ms_median"]
    out["rti_guess_variants"] = {
        label: {"decide_over_greedy": m["compiled"]["decide_ms_median"] / gw,
                "decide_over_greedy_cpu": m["compiled"]["decide_cpu_ms_median"] / gc,
                "mean_J_p": m["compiled"]["mean_J_p"]}
        for label, m in out["solvers"].items() if label in dict(RTI_GUESS_VARIANTS)
        and "compiled" in m}
    print("\nPer phase, medians in ms (wall / thread CPU): the solver call split into CasADi's "
          "function evaluations, its QP, and the rest of the call (solver internals: "
          "iterations, linear algebra, CasADi's own overhead); Python = the decision "
          "outside the solver call (prediction, slots, guesses, exact J_p, rollout, guard)\n")
    phase_rows = []
    for (label, mode), _ in rows.items():
        d = out["solvers"][label][mode]
        v = {k: d.get(f"{k}_median", np.nan) for k in PHASES}
        phase_rows.append([label, mode, f"{v['decide_ms']:.2f} / {v['decide_cpu_ms']:.2f}",
                           f"{v['call_ms']:.2f} / {v['call_cpu_ms']:.2f}",
                           f"{v['fun_ms']:.2f} / {v['fun_cpu_ms']:.2f}",
                           f"{v['qp_ms']:.2f} / {v['qp_cpu_ms']:.2f}",
                           f"{v['internal_cpu_ms']:.2f}",
                           f"{v['python_ms']:.2f} / {v['python_cpu_ms']:.2f}"])
    print(table(["solver", "mode", "decide", "solver call", "  fun-eval", "  QP",
                 "  internal (CPU)", "Python"], phase_rows))
    if do_rows:
        drs = do_rows[skip:]
        do_med = float(np.median([r["decide_ms"] for r in drs]))
        do_j = float(np.mean([r["J_p"] for r in drs]))
        do_cpu = float(np.median([r["decide_cpu_ms"] for r in drs]))
        out["dompc"] = {"decide_ms_median": do_med, "decide_cpu_ms_median": do_cpu,
                        "decide_ms_p95": float(np.percentile([r["decide_ms"] for r in drs], 95)),
                        "mean_J_p": do_j}
        ok = [(m[mode]["decide_ms_median"], label, mode) for label, m in out["solvers"].items()
              for mode in m if m[mode]["mean_J_p"] <= do_j * 1.01 + 1e-12
              and label not in dict(ACADOS_SOLVERS)]  # ours only
        qp_labels = dict(RTI_QP_VARIANTS)
        before = [r for r in ok if r[1] not in qp_labels]  # without the item-3 rows
        out["speedup_vs_dompc_without_qp_variants"] = (
            do_med / min(before)[0] if before else None)
        out["rti_qp_variants"] = {
            label: {"J_p_over_dompc": m["compiled"]["mean_J_p"] / do_j if do_j > 0 else np.nan,
                    "decide_over_greedy": m["compiled"]["decide_ms_median"] / gw,
                    "decide_over_greedy_cpu": m["compiled"]["decide_cpu_ms_median"] / gc,
                    **{k: m["compiled"].get(k) for k in (
                        "decide_ms_median", "decide_ms_p95", "decide_cpu_ms_median",
                        "decide_cpu_ms_p95", "fun_cpu_ms_median", "qp_cpu_ms_median",
                        "internal_cpu_ms_median", "python_cpu_ms_median", "mean_J_p",
                        "failures")}}
            for label, m in out["solvers"].items()
            if (label in qp_labels or label in ("rti-qrqp", "rti-hpipm")) and "compiled" in m}
        if ok:
            t, label, mode = min(ok)
            out["speedup_vs_dompc"] = do_med / t
            out["speedup_vs_dompc_solver"] = f"{label} ({mode})"
            out["speedup_vs_dompc_cpu"] = do_cpu / min(
                out["solvers"][lab][mo]["decide_cpu_ms_median"] for _, lab, mo in ok)
        else:
            out["speedup_vs_dompc"], out["speedup_vs_dompc_solver"] = None, "none within 1 %"
        print(f"\ndo-mpc (ipopt, same OCP, same inputs): median {do_med:.2f} ms, mean J_p "
              f"{do_j:.4g}")
    else:
        out["speedup_vs_dompc"] = None
        print("\ndo-mpc is not importable: install the optional extra `peers`")
    out["refused"] = refused
    jp = {label: np.array([r["J_p"] for r in rs[skip:]]) for (label, mode), rs in rows.items()
          if mode == "compiled"}
    times = {label: np.array([[r["decide_ms"], r["decide_cpu_ms"]] for r in rs[skip:]])
             for (label, mode), rs in rows.items() if mode == "compiled"}
    issue23(out, gn, acados_why, jp, times)
    out["compiles_per_weight_sweep"], out["weight_sweep"] = weight_sweep(
        lambda **o: PlannerSpec("sweep", "nmpc", with_horizon(derive(
            form, variant, "nmpc", solver="rti", nfz_substeps=1, **o), n).options),
        form.planners[variant].options.cost, lambda spec: build(spec)[0])
    for label, v in out.get("rti_qp_variants", {}).items():
        print(f"- {label}: decide median/p95 {v['decide_ms_median']:.2f}/"
              f"{v['decide_ms_p95']:.2f} ms, CPU {v['decide_cpu_ms_median']:.2f}/"
              f"{v['decide_cpu_ms_p95']:.2f} ms (fun {v['fun_cpu_ms_median']:.2f}, QP "
              f"{v['qp_cpu_ms_median']:.2f}, internal {v['internal_cpu_ms_median']:.2f}, "
              f"Python {v['python_cpu_ms_median']:.2f}), mean J_p {v['mean_J_p']:.4g} = "
              f"{v['J_p_over_dompc']:.4f} x do-mpc's, over greedy {v['decide_over_greedy']:.2f}"
              f" wall / {v['decide_over_greedy_cpu']:.2f} CPU, failures {v['failures']}")
    for key in ("speedup_vs_dompc", "speedup_vs_dompc_without_qp_variants",
                "speedup_vs_dompc_cpu", "speedup_vs_dompc_solver",
                "speedup_compiled", "rti_decide_over_greedy", "rti_decide_over_greedy_cpu",
                "rti_guess_variants", "rti_default_qpsol", "ratio_vs_acados_rti",
                "ratio_vs_acados_rti_cpu", "ratio_vs_acados_rti_solver_call",
                "ratio_vs_acados_rti_J_p", "ratio_vs_acados_rti_per_round",
                "ratio_vs_acados_rti_why", "ratio_vs_acados_rti_same_regularisation",
                "acados_sqp_vs_fatrop",
                "acados", "gn_vs_exact_rti", "compiles_per_weight_sweep", "weight_sweep"):
        print(f"- {key}: {out.get(key)}")
    print(f"- speedup_compiled_by_solver (decide): "
          f"{ {k: round(v, 2) for k, v in speed.items()} }")
    print(f"- speedup_compiled_cpu_by_solver (decide CPU): "
          f"{ {k: round(v, 2) for k, v in cpu.items()} }")
    print(f"- speedup_compiled_solve_by_solver (solve call only): "
          f"{ {k: round(v, 2) for k, v in solve_speed.items()} }\n")
    if path:
        with open(path, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"wrote {path}\n")


def gauss_newton_rows() -> list[tuple[str, dict[str, Any]]] | str:
    """The exact- and Gauss-Newton-Hessian RTI rows where ``nmpc`` has an option
    ``hessian`` with a ``gauss-newton`` choice (issue 23 item 3), else why not."""
    field = NMPCOptions.__dataclass_fields__.get("hessian")
    if field is None:
        return "not available: nmpc has no option hessian (issue 23 item 3 not landed)"
    choices = re.findall(r"[\"']([^\"']+)[\"']", str(field.type))
    exact = [c for c in choices if c != "gauss-newton"]
    if "gauss-newton" not in choices or not exact:
        return f"not available: nmpc's option hessian offers {choices}, not gauss-newton and " \
               "an exact one"
    return [("rti-gn", dict(solver="rti", hessian="gauss-newton")),
            ("rti-exact", dict(solver="rti", hessian=exact[0]))]


def _pair(out: dict[str, Any], a: str, b: str) -> dict[str, Any] | None:
    """Decide-time ratio a / b (wall, CPU, solver call) with both mean J_p, or None."""
    ma, mb = (out["solvers"].get(k, {}).get("compiled") for k in (a, b))
    if not ma or not mb or "decide_ms_median" not in ma or "decide_ms_median" not in mb:
        return None
    return {"time_ratio": ma["decide_ms_median"] / mb["decide_ms_median"],
            "cpu_ratio": ma["decide_cpu_ms_median"] / mb["decide_cpu_ms_median"],
            "solver_call_ratio": ma["call_ms_median"] / mb["call_ms_median"],
            f"{a}_mean_J_p": ma["mean_J_p"], f"{b}_mean_J_p": mb["mean_J_p"],
            "J_p_ratio": ma["mean_J_p"] / mb["mean_J_p"] if mb["mean_J_p"] else float("nan"),
            f"{a}_failures": ma["failures"], f"{b}_failures": mb["failures"]}


def paired(jp: dict[str, np.ndarray], a: str, b: str) -> dict[str, float] | None:
    """Decision by decision on the same inputs: the shares where a's exact J_p is below /
    above b's (by more than 1e-6·(1 + J_p)), and both medians (the means are dominated by
    a few decisions of J_p in the hundreds)."""
    if a not in jp or b not in jp:
        return None
    x, y = jp[a], jp[b]
    tol = 1e-6 * (1.0 + np.abs(y))
    return {"lower_share": float(np.mean(x < y - tol)), "higher_share": float(np.mean(x > y + tol)),
            f"{a}_median_J_p": float(np.median(x)), f"{b}_median_J_p": float(np.median(y)),
            "decisions": int(len(x))}


def per_round_ratio(times: dict[str, np.ndarray], a: str, b: str, seed: int = 0,
                    boot: int = 2000) -> dict[str, Any] | None:
    """Decision by decision (the same observation, solved by a then b in the same round):
    the median of the per-round time ratios a/b, wall and thread CPU, each with a 95 %
    bootstrap interval over the rounds (seeded), and the verdict on "a is no slower than b"
    (✔ when the CPU interval lies at or below 1, ✘ above, ≈ when it straddles 1)."""
    if a not in times or b not in times or len(times[a]) != len(times[b]) or not len(times[a]):
        return None
    r = times[a] / times[b]  # (rounds, [wall, cpu])
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(r), size=(boot, len(r)))
    out: dict[str, Any] = {"rounds": int(len(r))}
    for j, name in enumerate(("wall", "cpu")):
        meds = np.median(r[idx, j], axis=1)
        lo, hi = np.percentile(meds, [2.5, 97.5])
        out[name] = {"median": float(np.median(r[:, j])), "ci95": [float(lo), float(hi)]}
    lo, hi = out["cpu"]["ci95"]
    out["no_slower_cpu"] = "✔" if hi <= 1.0 else "✘" if lo > 1.0 else "≈"
    return out


def _versus_acados(out: dict[str, Any], ours: str, jp: dict[str, np.ndarray],
                   times: dict[str, np.ndarray]) -> dict[str, Any] | None:
    """``ours`` against acados RTI: per-step time ratios (wall, CPU, solver call), the
    per-round ratio with its interval, both mean J_p with the two-sided 1 % check, the
    paired comparison; None where a side is missing."""
    r = _pair(out, ours, "acados-rti")
    if r is None:
        return None
    ratio = r["J_p_ratio"]
    return {"time_ratio": r["time_ratio"], "cpu_ratio": r["cpu_ratio"],
            "solver_call_ratio": r["solver_call_ratio"],
            "per_round": per_round_ratio(times, ours, "acados-rti"),
            "J_p": {"ours": r[f"{ours}_mean_J_p"], "acados": r["acados-rti_mean_J_p"],
                    "ours_over_acados": ratio,
                    "within_1_percent": bool(abs(ratio - 1.0) <= 0.01),
                    "not_above_1_percent": bool(ratio <= 1.01),
                    "ours_failures": r[f"{ours}_failures"],
                    "acados_failures": r["acados-rti_failures"],
                    "paired": paired(jp, ours, "acados-rti")}}


def issue23(out: dict[str, Any], gn: list[Any] | str, acados_why: str | None,
            jp: dict[str, np.ndarray] | None = None,
            times: dict[str, np.ndarray] | None = None) -> None:
    """The issue-23 fields: ``ratio_vs_acados_rti`` (our default RTI's per-step time over
    acados RTI's, same OCP, same inputs; with both mean J_p, the paired comparison and the
    per-round ratio with its interval), the same for our RTI at acados' regularisation
    (``ratio_vs_acados_rti_same_regularisation``: the same algorithm, whose J_p must be
    acados' within 1 % both ways), ``acados_sqp_vs_fatrop``, ``gn_vs_exact_rti``; where a
    side is missing, why."""
    jp, times = jp or {}, times or {}
    d = _versus_acados(out, DEFAULT_RTI[0], jp, times)
    out["ratio_vs_acados_rti_per_round"] = d["per_round"] if d else None
    if d is None:
        out["ratio_vs_acados_rti"] = None
        out["ratio_vs_acados_rti_why"] = acados_why or out["refused"].get(
            "acados-rti", "acados-rti was not built")
    else:
        out["ratio_vs_acados_rti"] = d["time_ratio"]
        out["ratio_vs_acados_rti_cpu"] = d["cpu_ratio"]
        out["ratio_vs_acados_rti_solver_call"] = d["solver_call_ratio"]
        out["ratio_vs_acados_rti_J_p"] = d["J_p"]
    out["ratio_vs_acados_rti_same_regularisation"] = _versus_acados(
        out, SAME_REG_RTI[0], jp, times) or (acados_why or "not built")
    out["acados_sqp_vs_fatrop"] = _pair(out, "acados-sqp", "fatrop") or (
        acados_why or out["refused"].get("acados-sqp", "acados-sqp was not built"))
    if isinstance(out["acados_sqp_vs_fatrop"], dict):
        out["acados_sqp_vs_fatrop"]["paired"] = paired(jp, "acados-sqp", "fatrop")
    if isinstance(gn, str):
        out["gn_vs_exact_rti"] = gn
    else:
        out["gn_vs_exact_rti"] = _pair(out, "rti-gn", "rti-exact") or (
            "not available: " + "; ".join(out["refused"].get(k, f"{k} not built")
                                          for k in ("rti-gn", "rti-exact")))
        if isinstance(out["gn_vs_exact_rti"], dict):
            out["gn_vs_exact_rti"]["paired"] = paired(jp, "rti-gn", "rti-exact")


def weight_sweep(spec_of: Callable[..., PlannerSpec], cost: Any, build: Callable[..., Any],
                 ) -> tuple[int | str, dict[str, Any]]:
    """``compiles_per_weight_sweep``: NMPC (RTI) built for 5 values of one cost weight in an
    empty code cache (``$MPCTRACK_CACHE``), counting the NLP libraries compiled (C of
    distinct NLPs; the rollout functions, the same for every weight, apart) and every
    compiler run (``codegen.COMPILES``)."""
    from mpctrack.planners.mpc import codegen

    if not hasattr(codegen, "COMPILES"):
        return "not available: mpctrack.planners.mpc.codegen has no COMPILES counter", {}
    if codegen.compiler() is None:
        return "not available: no C compiler (nothing is compiled)", {}
    old = os.environ.get("MPCTRACK_CACHE")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["MPCTRACK_CACHE"] = tmp
        try:
            n0 = len(codegen.COMPILES)
            for v in SWEEP_VALUES:
                build(spec_of(cost=dataclasses.replace(cost, **{SWEEP_WEIGHT: v})))
            runs = len(codegen.COMPILES) - n0
            nlp = [p for p in Path(tmp).glob("nlp_*.so") if not p.is_symlink()]
        finally:
            if old is None:
                os.environ.pop("MPCTRACK_CACHE", None)
            else:
                os.environ["MPCTRACK_CACHE"] = old
    detail = {"weight": SWEEP_WEIGHT, "values": list(SWEEP_VALUES), "nlp_compiles": len(nlp),
              "compiler_runs": runs, "wall_s": time.perf_counter() - t0}
    print(f"  weight sweep: {SWEEP_WEIGHT} in {list(SWEEP_VALUES)}: {len(nlp)} NLP compiles, "
          f"{runs} compiler runs, {detail['wall_s']:.1f} s", flush=True)
    return len(nlp), detail


def _has_dompc() -> bool:
    try:
        import do_mpc  # noqa: F401
    except ImportError:
        return False
    return True


