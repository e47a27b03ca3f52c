"""Gaps, summary table and Dolan–Moré performance profiles of ``mpctrack compare``.

* :func:`gaps` — per instance, the reference J_ref = least of the certified references
  (enumeration, A*, multistart NLP) and every solver's J_p, and each solver's
  gap = (J − J_ref)/(J_ref + s) ≥ 0 (a failed solve: gap ∞);
* :func:`summary` — per set and solver: mean and shifted geometric mean of the gap
  (shift 0.01), share within 1 % (gap ≤ 0.01), failure rate, NFZ-violation rate, time
  median/p95, and instances within 1 % per millisecond of solve time;
* :func:`profiles` — Dolan & Moré (2002) performance profiles, pooled over the sets of
  one cost variant: time ratio r = t/min_s t over the solvers within 1 % (∞ for a solver
  not within 1 % or failed), and the shifted cost ratio r = (J + s)/(J_ref + s) = 1 + gap;
  ρ_s(τ) = share of instances with r ≤ τ.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.experiments.compare_stats import TIME_SHIFT_MS, fastest_at, paired, pivot, sgm

WITHIN = 0.01  # "within 1 % of the reference"
EXACT = 1e-6  # "exact": gap ≤ 1e-6
SGM_SHIFT = 0.01  # shift of the shifted geometric mean of gaps
FAILED_GAP = 1e6  # the gap a failed solve counts as in the shifted geometric mean
ZERO = 1e-9  # a J_p this small counts as zero cost


def _label(planner: str, mode: str) -> str:
    return planner if mode == "cold" else f"{planner}{WARM}"


def gaps(lines: Sequence[dict[str, Any]], shift: float = 1.0) -> list[dict[str, Any]]:
    """One row per (set, instance, solver, mode) with its reference and gap."""
    by_set: dict[str, list[dict[str, Any]]] = {}
    for line in lines:
        by_set.setdefault(line["set_key"], []).append(line)
    rows: list[dict[str, Any]] = []
    for group in by_set.values():
        refs = {r["instance"]: r for g in group if g["mode"] == "ref" for r in g["rows"]}
        solved = [g for g in group if g["mode"] != "ref"]
        best: dict[int, tuple[float, str]] = {}
        for i, r in refs.items():
            cands = [(r.get("enum"), f"enum(b={r.get('enum_b')})"),
                     (r.get("astar"), f"astar(b={r.get('astar_b')})"),
                     (r.get("multistart"), "multistart-nlp"),
                     (r.get("ref"), str(r.get("ref_method", "ref")))]  # references.py's best
            for j, src in cands:
                if j is not None and (i not in best or j < best[i][0]):
                    best[i] = (float(j), src)
        certified = dict(best)
        for g in solved:
            for r in g["rows"]:
                j, i = r.get("cost"), r["instance"]
                if j is not None and (i not in best or j < best[i][0] - 1e-12):
                    best[i] = (float(j), _label(g["planner"], g["mode"]))
        for g in solved:
            for r in g["rows"]:
                i = r["instance"]
                ref, src = best.get(i, (math.nan, "none"))
                ref_r = refs.get(i, {})
                j = r.get("cost")
                gap = math.inf if j is None else max(0.0, (j - ref) / (ref + shift))
                proven_b = ref_r.get("astar_b") or ref_r.get("enum_b")
                rows.append({
                    "set": g["set"], "cost_variant": g["cost_variant"], "set_key": g["set_key"],
                    "instance": i, "sequence": r.get("sequence"), "step": r.get("step"),
                    "planner": g["planner"], "mode": g["mode"], "cost": j,
                    "planner_cost": r.get("planner_cost"), "ref": ref, "ref_source": src,
                    "ref_certified": certified.get(i, (None,))[0],
                    "ref_proven_b": proven_b, "ref_proven": src.startswith(("enum", "astar")),
                    "gap": gap, "time_ms": r.get("time_ms"), "iterations": r.get("iterations"),
                    "status": r.get("status"), "failure": bool(r.get("failure")),
                    "error": r.get("error"), "nfz_violation_m": r.get("nfz_violation_m"),
                    "zero_ref": ref <= ZERO, **_bounds(ref_r, j, ref, shift)})
    return rows


def _bounds(rec: dict[str, Any], j: float | None, ref: float, shift: float) -> dict[str, Any]:
    """references.bound_columns of one row (lower_bound, lb_method, gap_bound, certified,
    below_lower_bound); gap_bound NaN where the reference carries no lower bound."""
    from mpctrack.experiments.references import bound_columns

    cols = bound_columns(rec, j, ref, shift)
    if cols["lower_bound"] is None:
        cols["gap_bound"] = math.nan
    cols["certified"] = bool(cols["certified"]) and math.isfinite(ref)
    return cols


ERROR_STATUS = ("exception:", "task-error:")  # a solve that raised, a task that failed whole


def is_error(status: Any) -> bool:
    """Whether a row's status is an error (the solver raised, or its whole task failed),
    as opposed to a solver's own reported failure or fallback."""
    return isinstance(status, str) and status.startswith(ERROR_STATUS)


def count_failed(df: Any, failures: Sequence[Any] = ()) -> int:
    """Failed tasks (``failures``) plus solves that raised inside a task that ran: the
    run's exit status is non-zero when this is."""
    raised = int(sum(str(s).startswith(ERROR_STATUS[0]) for s in df["status"])) if len(df) \
        else 0
    return len(failures) + raised


def summary(df: Any) -> Any:
    """Per set and solver (see the module docstring); a DataFrame."""
    import pandas as pd

    out = []
    for (cv, s, p, m), g in df.groupby(["cost_variant", "set", "planner", "mode"], sort=False):
        gap = g["gap"].to_numpy(float)
        t = g["time_ms"].to_numpy(float)
        fin = np.isfinite(gap)
        within = int(np.sum(gap <= WITHIN))
        tf = t[np.isfinite(t)]
        bound = g["gap_bound"].to_numpy(float) if "gap_bound" in g else np.full(len(g), np.nan)
        has_lb = ~np.isnan(bound)
        out.append({"cost_variant": cv, "set": s, "solver": _label(p, m), "n": len(g),
                    "gap_mean": float(np.mean(gap[fin])) if fin.any() else math.nan,
                    "gap_sgm": sgm(np.where(fin, gap, FAILED_GAP), SGM_SHIFT),
                    "within_1pct": within / len(g),
                    "exact": float(np.mean((gap <= EXACT) & ~g["failure"].to_numpy(bool))),
                    "failures": float(g["failure"].mean()),
                    "errors": int(sum(is_error(x) for x in g["status"])),
                    "nfz_violations": float((g["nfz_violation_m"].fillna(0) > 0).mean()),
                    "time_med_ms": float(np.median(tf)) if tf.size else math.nan,
                    "time_p95_ms": float(np.percentile(tf, 95)) if tf.size else math.nan,
                    "time_sgm_ms": sgm(tf, TIME_SHIFT_MS),
                    "within_per_ms": within / max(float(np.sum(tf)), 1e-9),
                    "gap_bound_sgm": sgm(np.where(np.isfinite(bound), bound, FAILED_GAP)[has_lb],
                                         SGM_SHIFT) if has_lb.any() else math.nan,
                    "proven_1pct": float(np.mean(bound[has_lb] <= WITHIN)) if has_lb.any()
                    else math.nan})
    return pd.DataFrame(out)


def profiles(df: Any, tau_time: np.ndarray | None = None, tau_gap: np.ndarray | None = None
             ) -> dict[str, Any]:
    """ρ_s(τ) of time and of shifted cost per cost variant: {variant: {kind: (τ, {s: ρ})}}."""
    tau_time = np.logspace(0, 3, 121) if tau_time is None else tau_time
    tau_gap = np.logspace(0, 1, 121) if tau_gap is None else tau_gap
    res: dict[str, Any] = {}
    for cv, g in df.groupby("cost_variant", sort=False):
        g = g.assign(solver=[_label(p, m) for p, m in zip(g["planner"], g["mode"], strict=True)])
        piv_t = g.pivot_table(index=["set_key", "instance"], columns="solver", values="time_ms",
                              aggfunc="first")
        piv_g = g.pivot_table(index=["set_key", "instance"], columns="solver", values="gap",
                              aggfunc="first", dropna=False)
        fail = g.pivot_table(index=["set_key", "instance"], columns="solver", values="failure",
                             aggfunc="first").astype(bool)
        ok = (piv_g <= WITHIN) & ~fail
        t = piv_t.where(ok)
        ratio_t = t.div(t.min(axis=1), axis=0).fillna(np.inf)
        ratio_g = (1.0 + piv_g).fillna(np.inf)
        res[str(cv)] = {
            "time": (tau_time, {s: np.mean(ratio_t[s].to_numpy()[:, None] <= tau_time[None], 0)
                                for s in ratio_t.columns}),
            "gap": (tau_gap, {s: np.mean(ratio_g[s].to_numpy()[:, None] <= tau_gap[None], 0)
                              for s in ratio_g.columns})}
    return res


def profile_figure(tau: np.ndarray, rho: dict[str, np.ndarray], title: str, xlabel: str
                   ) -> Any:
    """A profile on a log τ axis, the legend outside the curves (right), one colour per
    planner, cold solves solid and warm ones dashed; a matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.0, 4.0))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    planners = sorted({s.removesuffix(WARM) for s in rho})
    for s, r in sorted(rho.items()):
        warm = s.endswith(WARM)
        k = planners.index(s.removesuffix(WARM))
        ax.step(tau, r, where="post", label=s, color=colours[k % len(colours)],
                linestyle="--" if warm else "-", linewidth=1.6,
                marker=None if k < len(colours) else "o", markevery=0.2)
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("share of instances ρ(τ)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              title="solid: cold · dashed: warm", title_fontsize=7)
    fig.tight_layout()
    return fig


def _plot(tau: np.ndarray, rho: dict[str, np.ndarray], title: str, xlabel: str,
          path: Path) -> Path:
    import io

    import matplotlib.pyplot as plt

    from mpctrack.experiments.results import write_atomic

    fig = profile_figure(tau, rho, title, xlabel)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, buf.getvalue())
    return path


WARM = " (warm)"


def time_grid(df: Any) -> np.ndarray:
    """τ of the time profile: from 1 to the largest finite time ratio among the solvers
    within 1 % (a decade at least 3), so that no curve is cut off before it rises."""
    ok = (df["gap"] <= WITHIN) & ~df["failure"].astype(bool)
    t = df.assign(solver=[_label(p, m) for p, m in zip(df["planner"], df["mode"], strict=True)]
                  )[ok].pivot_table(index=["set_key", "instance"], columns="solver",
                                    values="time_ms", aggfunc="first")
    ratio = t.div(t.min(axis=1), axis=0).to_numpy(float)
    top = float(np.nanmax(ratio)) if np.isfinite(ratio).any() else 1.0
    decades = max(3, math.ceil(math.log10(max(top, 1.0)) + 1e-9))
    return np.logspace(0, decades, 40 * decades + 1)


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–" if v is None or math.isnan(v) else "∞"
    return f"{v:.{nd}g}" if isinstance(v, float) else str(v)


COLUMNS = [
    ("n", "instances of the set the solver was asked to solve"),
    ("gap", "(J − J_ref)/(J_ref + 1) ≥ 0, J the exact J_p (eq. 5.11) of the plan, J_ref the "
            "least J_p known for the instance (the reference searches and every solver's "
            "own plan); ∞ for a failed solve"),
    ("gap mean", "mean gap over the solves that did not fail"),
    ("gap sgm", f"shifted geometric mean of the gap, exp(mean(log(gap + {SGM_SHIFT}))) − "
                f"{SGM_SHIFT}, a failed solve counted as a gap of {FAILED_GAP:g}"),
    ("within 1 %", "share of instances with gap ≤ 0.01"),
    ("exact", "share of instances with gap ≤ 1e-6 (and no failure)"),
    ("failures", "share of solves that failed: an exception, a task that failed whole, the "
                 "solver's own failure or fallback, or an invalid plan"),
    ("errors", "solves that raised an exception or whose whole task failed (these make the "
               "run's exit status 1)"),
    ("NFZ viol.", "share of plans with a node inside a no-fly zone"),
    ("time med / p95 ms", "median and 95th percentile of the solve time (each the median "
                          "of the repeats)"),
    ("time sgm ms", f"shifted geometric mean of the solve time, shift {TIME_SHIFT_MS:g} ms"),
    ("within 1 % per ms", "instances within 1 % per millisecond of total solve time (a "
                          "throughput, not a ranking)"),
    ("lower bound", "a proven lower bound on the continuous optimum of J_p "
                    "(experiments/references.py, experiments/bounds.py)"),
    ("gap bound", "(J − lower bound)/max(|lower bound|, 1): an upper bound on the gap to the "
                  "true optimum; 'gap bound sgm' its shifted geometric mean as for the gap"),
    ("proven within 1 %", "share of instances with gap bound ≤ 0.01 (a solver), or whose "
                          "J_ref and lower bound meet within 1 % of max(|J_ref|, 1) (a set: "
                          "'certified')"),
    ("fastest at an accuracy", "among the solvers whose gap ≤ the accuracy (and no failure) "
                               "on at least the stated share of the instances of a cost "
                               "(sets pooled), the least time sgm; the factor is the "
                               "runner-up's time sgm over it"),
    ("paired verdict", "Wilcoxon signed-rank test over the instances (both solvers on the "
                       "same instance; ties dropped), two-sided, α = 0.05: ✔ the first "
                       "solver significantly lower (better), ✘ significantly higher, ≈ not "
                       "significant or fewer than 3 instances differ; on gap a failure ranks "
                       "worst; on time the ratio is the geometric mean of t_A / t_B"),
]


def _with_labels(df: Any) -> Any:
    return df.assign(solver=[_label(p, m) for p, m in zip(df["planner"], df["mode"],
                                                          strict=True)])


def _set_line(s: str, g: Any) -> str:
    ref = g.drop_duplicates(["set_key", "instance"])
    srcs = ref["ref_source"].value_counts().to_dict()
    beaten = int(((ref["ref_certified"].fillna(np.inf) - ref["ref"]) > 1e-9).sum())
    line = (f"**{s}** — {len(ref)} instances; J_ref = 0 on "
            f"{100 * ref['zero_ref'].mean():.1f} %; reference set by "
            + ", ".join(f"{k} {v}" for k, v in srcs.items())
            + f"; proven optimal for its discretisation on {100 * ref['ref_proven'].mean():.0f} "
            f"% (finest proven b: {_fmt(ref['ref_proven_b'].max())}); searched reference "
            f"beaten by a solver on {beaten}.")
    if "lower_bound" in ref and ref["lower_bound"].notna().any():
        has = ref["lower_bound"].notna()
        methods = ref.loc[has, "lb_method"].astype(str).str.split("(").str[0]
        below = int(g["below_lower_bound"].fillna(False).astype(bool).sum()) \
            if "below_lower_bound" in g else 0
        line += (f" Lower bounds on {int(has.sum())} of {len(ref)} instances "
                 f"({', '.join(sorted(set(methods)))}); proven within 1 % (certified: J_ref − "
                 f"lower bound ≤ 1 % of max(|J_ref|, 1)) on "
                 f"**{100 * ref['certified'].mean():.0f} %**; solves below their lower bound "
                 f"(by more than 1e-9 relative: a bug): {below}.")
    return line


def _fastest(sub: Any, share: float) -> list[str]:
    """The fastest solver at 1 % and at 1e-6, its runner-up, and what faster ones pay."""
    out = []
    winners: dict[float, dict[str, Any]] = {}
    t_piv = pivot(sub, "time_ms")
    g_piv = pivot(sub, "gap")
    for acc, name in ((WITHIN, "gap ≤ 1 %"), (EXACT, "gap ≤ 1e-6")):
        ranked = fastest_at(sub, acc, share)
        if not ranked:
            top = max(fastest_at(sub, acc, 0.0), key=lambda r: (r["reach"], -r["time_sgm_ms"]),
                      default=None)
            best = (" (none on any instance)" if top is None or top["reach"] == 0 else
                    f" (the most: {top['solver']}, on {100 * top['reach']:.0f} %)")
            out.append(f"- **{name}** on ≥ {100 * share:g} % of the instances: no "
                       f"solver{best}.")
            continue
        b = winners[acc] = ranked[0]
        text = (f"- **{name}** on ≥ {100 * share:g} % of the instances: fastest "
                f"**{b['solver']}** (reaches it on {100 * b['reach']:.0f} %, time sgm "
                f"{_fmt(b['time_sgm_ms'])} ms)")
        if len(ranked) > 1:
            r = ranked[1]
            v = paired(t_piv[b["solver"]], t_piv[r["solver"]], log=True)
            text += (f"; runner-up {r['solver']} ({100 * r['reach']:.0f} %, time sgm "
                     f"{_fmt(r['time_sgm_ms'])} ms): **{r['time_sgm_ms'] / b['time_sgm_ms']:.3g}"
                     f"×** slower; paired time {v.describe()}")
        else:
            text += f"; no other solver reaches it on ≥ {100 * share:g} %"
        out.append(text + ".")
    exact = winners.get(EXACT) or winners.get(WITHIN)
    if exact is None:
        return out
    summ = {r["solver"]: r for r in fastest_at(sub, -1.0, 0.0)}  # every solver's time sgm
    reach1 = ((sub["gap"] <= WITHIN) & ~sub["failure"]).groupby(sub["solver"]).mean()
    reach6 = ((sub["gap"] <= EXACT) & ~sub["failure"]).groupby(sub["solver"]).mean()
    gsgm = sub.groupby("solver")["gap"].apply(
        lambda x: sgm(np.where(np.isfinite(x), x, FAILED_GAP), SGM_SHIFT))
    e = exact["solver"]
    faster = sorted((r for s, r in summ.items() if r["time_sgm_ms"] < summ[e]["time_sgm_ms"]),
                    key=lambda r: r["time_sgm_ms"])
    if faster:
        out += ["", f"What speed buys against **{e}** (the fastest at the strictest accuracy "
                    "reached):", ""]
    for r in faster:
        s = r["solver"]
        vg = paired(g_piv[s], g_piv[e])
        vt = paired(t_piv[s], t_piv[e], log=True)
        out.append(f"- {s}: **{summ[e]['time_sgm_ms'] / r['time_sgm_ms']:.3g}× faster** (time "
                   f"sgm {_fmt(r['time_sgm_ms'])} vs {_fmt(summ[e]['time_sgm_ms'])} ms; paired "
                   f"time {vt.describe()}), for gap ≤ 1 % on {100 * reach1[s]:.0f} % (vs "
                   f"{100 * reach1[e]:.0f} %), gap ≤ 1e-6 on {100 * reach6[s]:.0f} % (vs "
                   f"{100 * reach6[e]:.0f} %), gap sgm {_fmt(gsgm[s])} (vs {_fmt(gsgm[e])}); "
                   f"paired gap {vg.describe()}.")
    return out


def fastest_lines(df: Any, share: float = 0.95) -> list[str]:
    """The report's "fastest at a stated accuracy" lines, per cost variant (for the CLI)."""
    out = []
    labelled = _with_labels(df)
    for cv, sub in labelled.groupby("cost_variant", sort=False):
        out += [f"cost {cv} (sets pooled):", *_fastest(sub, share)]
    return out


def _pairs(sub: Any) -> list[list[str]]:
    g_piv, t_piv = pivot(sub, "gap"), pivot(sub, "time_ms")
    labels = sorted(g_piv.columns)
    rows = []
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            rows.append([a, b, paired(g_piv[a], g_piv[b]).describe(),
                         paired(t_piv[a], t_piv[b], log=True).describe()])
    return rows


def render(df: Any, out: Path, failures: Sequence[Any] = (), figures: bool = True,
           share: float = 0.95) -> str:
    """report.md text (and its figures under ``out``); ``share``: the share of instances a
    solver must reach an accuracy on to be named fastest at it."""
    from mpctrack.experiments.report import markdown_table

    parts = ["# mpctrack compare", "",
             "Every solver on the same frozen instances (cold: from scratch; warm: along each "
             "sequence). J_p exact (eq. 5.11) of the plan's flown-model path, re-evaluated from "
             "the instance data; gap = (J − J_ref)/(J_ref + 1); J_ref = least of the reference "
             "searches (enumeration, A*, multistart NLP, branch-and-bound centres) and every "
             "solver's own J_p; 'certified' only where a proven lower bound meets J_ref within "
             "1 %.", ""]
    summ = summary(df)
    n_failed = count_failed(df, failures)
    if n_failed:
        raised = n_failed - len(failures)
        parts += [f"**{n_failed} failed**: {len(failures)} task(s) failed as a whole (each "
                  f"counted as its solver's failure on every instance of its set) and "
                  f"{raised} solve(s) raised an exception; every other result is kept. The "
                  "run's exit status is 1.", ""]
    parts += ["Columns:", ""] + [f"- **{k}**: {v}" for k, v in COLUMNS] + [""]
    labelled = _with_labels(df)
    for cv in summ["cost_variant"].unique():
        parts += [f"## cost: {cv}", ""]
        sub = labelled[labelled["cost_variant"] == cv]
        for s, g in sub.groupby("set", sort=False):
            parts += [_set_line(s, g), ""]
        cur = summ[summ["cost_variant"] == cv]
        rows = [[r.set, r.solver, str(r.n), _fmt(r.gap_mean), _fmt(r.gap_sgm),
                 f"{100 * r.within_1pct:.0f} %", f"{100 * r.failures:.0f} %",
                 f"{100 * r.nfz_violations:.0f} %", _fmt(r.time_med_ms), _fmt(r.time_p95_ms),
                 _fmt(r.within_per_ms)] for r in cur.itertuples()]
        parts.append(markdown_table(["set", "solver", "n", "gap mean", "gap sgm", "within 1 %",
                                     "failures", "NFZ viol.", "time med ms", "time p95 ms",
                                     "within 1 % per ms"], rows))
        bounds = cur["proven_1pct"].notna().any()
        head = ["set", "solver", "exact", "errors", "time sgm ms"] + (
            ["gap sgm", "gap bound sgm", "proven within 1 %"] if bounds else [])
        rows = [[r.set, r.solver, f"{100 * r.exact:.0f} %", str(r.errors), _fmt(r.time_sgm_ms)]
                + ([_fmt(r.gap_sgm), _fmt(r.gap_bound_sgm), "–" if math.isnan(r.proven_1pct)
                    else f"{100 * r.proven_1pct:.0f} %"] if bounds else [])
                for r in cur.itertuples()]
        parts += ["", markdown_table(head, rows), "",
                  f"### Fastest at a stated accuracy ({cv}, sets pooled)", "",
                  *_fastest(sub, share), "",
                  f"### Paired comparisons ({cv}; Wilcoxon signed-rank over the instances)",
                  "", markdown_table(["A", "B", "gap: A vs B", "time: A vs B"], _pairs(sub)),
                  ""]
    for cv, prof in (_profiles_for_report(df) if figures else {}).items():
        for kind, (tau, rho) in prof.items():
            xl = ("τ: time / best time among solvers within 1 % (log)" if kind == "time" else
                  "τ: (J + 1)/(J_ref + 1) (log)")
            p = _plot(tau, rho, f"Dolan–Moré profile of {kind} · cost {cv}", xl,
                      out / f"profile-{kind}-{cv}.png")
            parts.append(f"![profile-{kind}-{cv}]({p.name})")
    parts.append("")
    if failures:
        parts += ["## Failed tasks", ""] + [f"- {t.label} ({t.mode}) on {t.set_dir}: {m}"
                                            for t, m in failures]
    return "\n".join(parts) + "\n"


def _profiles_for_report(df: Any) -> dict[str, Any]:
    out = {}
    for _, g in df.groupby("cost_variant", sort=False):
        out.update(profiles(g, time_grid(g)))
    return out


def write(df: Any, out: Path, failures: Sequence[Any] = (), figures: bool = True,
          share: float = 0.95) -> str:
    """results.jsonl (one line per instance and solver), report.md and report.html."""
    from mpctrack.experiments.report import to_html
    from mpctrack.experiments.results import _clean, write_atomic

    lines = [json.dumps(_clean(r), sort_keys=True, allow_nan=False, default=_np)
             for r in df.to_dict("records")]
    write_atomic(out / "results.jsonl", "\n".join(lines) + ("\n" if lines else ""))
    text = (render(df, out, failures, figures, share) if len(df)
            else "# mpctrack compare\n\nno results\n")
    write_atomic(out / "report.md", text)
    write_atomic(out / "report.html", to_html(text, out, "mpctrack compare"))
    return text


def _np(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(type(v).__name__)


__all__ = ["count_failed", "fastest_lines", "gaps", "is_error", "profile_figure", "profiles",
           "render", "summary", "time_grid", "write"]
