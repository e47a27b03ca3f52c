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

WITHIN = 0.01  # "within 1 % of the reference"
SGM_SHIFT = 0.01  # shift of the shifted geometric mean of gaps
ZERO = 1e-9  # a J_p this small counts as zero cost


def _label(planner: str, mode: str) -> str:
    return planner if mode == "cold" else f"{planner} (warm)"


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
                     (r.get("multistart"), "multistart-nlp")]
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
                    "zero_ref": ref <= ZERO})
    return rows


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
        sgm = max(0.0, float(np.exp(np.mean(np.log(np.where(fin, gap, 1e6) + SGM_SHIFT)))
                             - SGM_SHIFT))
        tf = t[np.isfinite(t)]
        out.append({"cost_variant": cv, "set": s, "solver": _label(p, m), "n": len(g),
                    "gap_mean": float(np.mean(np.where(fin, gap, np.nan))) if fin.any()
                    else math.nan, "gap_sgm": sgm, "within_1pct": within / len(g),
                    "failures": float(g["failure"].mean()),
                    "errors": int(sum(is_error(x) for x in g["status"])),
                    "nfz_violations": float((g["nfz_violation_m"].fillna(0) > 0).mean()),
                    "time_med_ms": float(np.median(tf)) if tf.size else math.nan,
                    "time_p95_ms": float(np.percentile(tf, 95)) if tf.size else math.nan,
                    "within_per_ms": within / max(float(np.sum(tf)), 1e-9)})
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


def _plot(tau: np.ndarray, rho: dict[str, np.ndarray], title: str, xlabel: str,
          path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import io

    import matplotlib.pyplot as plt

    from mpctrack.experiments.results import write_atomic

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    styles = ["-", "--", "-.", ":"]
    for k, (s, r) in enumerate(sorted(rho.items())):
        ax.step(tau, r, where="post", label=s, linestyle=styles[k % 4], linewidth=1.6)
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("share of instances ρ(τ)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, buf.getvalue())
    return path


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–" if v is None or math.isnan(v) else "∞"
    return f"{v:.{nd}g}" if isinstance(v, float) else str(v)


def render(df: Any, out: Path, failures: Sequence[Any] = (), figures: bool = True) -> str:
    """report.md text (and its figures under ``out``)."""
    from mpctrack.experiments.report import markdown_table

    parts = ["# mpctrack compare", "",
             "Every solver on the same frozen instances (cold: from scratch; warm: along each "
             "sequence). J_p exact (eq. 5.11) of the plan's flown-model path, re-evaluated from "
             "the instance data; gap = (J − J_ref)/(J_ref + 1); J_ref = least of the certified "
             "references (enumeration, A*, multistart NLP) and every solver's own J_p.", ""]
    summ = summary(df)
    n_failed = count_failed(df, failures)
    if n_failed:
        raised = n_failed - len(failures)
        parts += [f"**{n_failed} failed**: {len(failures)} task(s) failed as a whole (each "
                  f"counted as its solver's failure on every instance of its set) and "
                  f"{raised} solve(s) raised an exception; every other result is kept. The "
                  "run's exit status is 1.", ""]
    for cv in summ["cost_variant"].unique():
        parts += [f"## cost: {cv}", ""]
        sub = df[df["cost_variant"] == cv]
        for s, g in sub.groupby("set", sort=False):
            ref = g.drop_duplicates(["set_key", "instance"])
            srcs = ref["ref_source"].value_counts().to_dict()
            beaten = int(((ref["ref_certified"].fillna(np.inf) - ref["ref"]) > 1e-9).sum())
            parts.append(f"**{s}** — {len(ref)} instances; J_ref = 0 on "
                         f"{100 * ref['zero_ref'].mean():.1f} %; reference set by "
                         + ", ".join(f"{k} {v}" for k, v in srcs.items())
                         + f"; proven optimal for its discretisation on "
                         f"{100 * ref['ref_proven'].mean():.0f} % (finest proven b: "
                         f"{_fmt(ref['ref_proven_b'].max())}); certified reference "
                         f"beaten by a solver on "
                         f"{beaten}.")
            parts.append("")
        rows = [[r.set, r.solver, str(r.n), _fmt(r.gap_mean), _fmt(r.gap_sgm),
                 f"{100 * r.within_1pct:.0f} %", f"{100 * r.failures:.0f} %",
                 f"{100 * r.nfz_violations:.0f} %", _fmt(r.time_med_ms), _fmt(r.time_p95_ms),
                 _fmt(r.within_per_ms)]
                for r in summ[summ["cost_variant"] == cv].itertuples()]
        parts.append(markdown_table(["set", "solver", "n", "gap mean", "gap sgm", "within 1 %",
                                     "failures", "NFZ viol.", "time med ms", "time p95 ms",
                                     "within 1 % per ms"], rows))
        best = summ[summ["cost_variant"] == cv].groupby("solver")["within_per_ms"].mean()
        if len(best):
            parts += ["", f"Most instances within 1 % per millisecond ({cv}): "
                      f"**{best.idxmax()}** ({best.max():.3g} per ms, mean over sets).", ""]
    for cv, prof in (profiles(df) if figures else {}).items():
        for kind, (tau, rho) in prof.items():
            xl = ("τ: time / best time among solvers within 1 %" if kind == "time" else
                  "τ: (J + 1)/(J_ref + 1)")
            p = _plot(tau, rho, f"Dolan–Moré profile of {kind} · cost {cv}", xl,
                      out / f"profile-{kind}-{cv}.png")
            parts.append(f"![profile-{kind}-{cv}]({p.name})")
    parts.append("")
    if failures:
        parts += ["## Failed tasks", ""] + [f"- {t.label} ({t.mode}) on {t.set_dir}: {m}"
                                            for t, m in failures]
    return "\n".join(parts) + "\n"


def write(df: Any, out: Path, failures: Sequence[Any] = (), figures: bool = True) -> str:
    """results.jsonl (one line per instance and solver), report.md and report.html."""
    from mpctrack.experiments.report import to_html
    from mpctrack.experiments.results import _clean, write_atomic

    lines = [json.dumps(_clean(r), sort_keys=True, allow_nan=False, default=_np)
             for r in df.to_dict("records")]
    write_atomic(out / "results.jsonl", "\n".join(lines) + ("\n" if lines else ""))
    text = render(df, out, failures, figures) if len(df) else "# mpctrack compare\n\nno results\n"
    write_atomic(out / "report.md", text)
    write_atomic(out / "report.html", to_html(text, out, "mpctrack compare"))
    return text


def _np(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(type(v).__name__)


__all__ = ["gaps", "profiles", "render", "summary", "write"]
