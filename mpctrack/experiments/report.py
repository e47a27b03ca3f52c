"""Markdown reports: mean and 95% confidence interval over seeds, thesis numbers beside.

The interval is Student's t: mean ± t₀.₉₇₅(n−1)·s/√n over the seeds of one
(formulation, planner) pair.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

from mpctrack.experiments.results import group

# metric → (column header, formatter of a value, lower is better?)
METRICS: dict[str, tuple[str, str, bool | None]] = {
    "visibility_ratio": ("τ_vis", "pct", False),
    "vis_loss_s": ("loss (s)", "1f", True),
    "score": ("V_is score (NFZ flags)", "1f", True),
    "score_thesis_flags": ("V_is, thesis flags (every obstacle)", "1f", True),
    "lost_pct": ("T_lost %", "1f", True),
    "flags": ("flags", "1f", True),
    "thesis_flags": ("flags, every obstacle", "1f", True),
    "leader_lost_s": ("UAV I's own loss (s)", "1f", True),
    "partner_only_s": ("seen by a partner only (s)", "1f", False),
    "partner_nearest_pct": ("partner nearer the target (%)", "1f", None),
    "nfz_incursions": ("NFZ incursions", "1f", True),
    "min_nfz_clearance_m": ("min NFZ clearance (m)", "1f", None),
    "decision_ms_median": ("decide ms (median)", "2f", True),
    "decision_ms_p95": ("decide ms (p95)", "2f", True),
    "realtime_factor": ("real-time ×", "0f", None),
    "solver_failures": ("solver failures", "0f", True),
    "fallbacks": ("fallbacks", "0f", True),
    "safety_overrides": ("guard overrides", "0f", True),
}

# metric → (unit, direction) as printed by `mpctrack run` (docs/conventions.md)
CONVENTIONS: dict[str, tuple[str, str]] = {
    "visibility_ratio": ("%", "higher is better"),
    "vis_loss_s": ("s", "lower is better"),
    "score": ("", "lower is better"),
    "score_thesis_flags": ("", "lower is better"),
    "lost_pct": ("", "lower is better"),
    "flags": ("", "lower is better"),
    "thesis_flags": ("", "lower is better"),
    "nfz_incursions": ("", "must be 0"),
    "min_nfz_clearance_m": ("m", "higher is safer; < 0 inside a NFZ"),
    "decision_ms_median": ("ms", "lower is faster"),
    "decision_ms_p95": ("ms", "lower is faster"),
    "realtime_factor": ("×", "higher is faster"),
    "solver_failures": ("", "lower is better"),
    "fallbacks": ("", "lower is better"),
    "safety_overrides": ("", "NFZ guard corrections; fewer is better"),
}

RUN_METRICS = ("visibility_ratio", "vis_loss_s", "score", "flags", "score_thesis_flags",
               "thesis_flags", "nfz_incursions",
               "min_nfz_clearance_m", "decision_ms_median", "decision_ms_p95",
               "realtime_factor", "solver_failures", "fallbacks", "safety_overrides")


def metric_line(metric: str, value: Any) -> str:
    """``name  value unit  (direction)`` for one run's metric, rounded to what the
    metric can resolve (percent to 0.1, seconds and metres to 0.1, ms to 0.01)."""
    unit, direction = CONVENTIONS.get(metric, ("", ""))
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        text = "–" + (" (no NFZ)" if metric == "min_nfz_clearance_m" else "")
    elif isinstance(value, int | np.integer) and not isinstance(value, bool):
        text = str(int(value))  # a count of one run
    else:
        text = fmt(metric, float(value))
        if unit and unit != "%":
            text += f" {unit}" if unit != "×" else "×"
    return f"{metric:<22} {text:<14} {direction}".rstrip()


# what makes two runs of one (formulation, planner) different samples: never pooled
SAMPLE_KEYS = ("duration_s", "formulation_hash")


def arrow(metric: str) -> str:
    """``↓`` lower is better, ``↑`` higher is better, ``""`` neither (docs/conventions.md)."""
    lower = METRICS.get(metric, ("", "", None))[2]
    return "" if lower is None else ("↓" if lower else "↑")


# a metric's range: intervals are clipped to it (None: unbounded on that side)
METRIC_RANGE: dict[str, tuple[float | None, float | None]] = {
    "visibility_ratio": (0.0, 1.0), "vis_loss_s": (0.0, None), "score": (0.0, None),
    "score_thesis_flags": (0.0, None), "flags": (0.0, None), "thesis_flags": (0.0, None),
    "lost_pct": (0.0, 100.0), "leader_lost_s": (0.0, None), "partner_only_s": (0.0, None),
    "partner_nearest_pct": (0.0, 100.0)}

BENCH_METRICS = ("nfz_incursions", "visibility_ratio", "vis_loss_s", "score",
                 "min_nfz_clearance_m", "decision_ms_median", "decision_ms_p95",
                 "realtime_factor")  # incursions first: they are never traded against score


def mean_ci(values: Iterable[float | None]) -> tuple[float, float, int]:
    """``(mean, half-width of the 95% CI, n)`` over the finite values."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    n = len(v)
    if n == 0:
        return math.nan, math.nan, 0
    if n == 1:
        return float(v[0]), math.nan, 1
    half = float(stats.t.ppf(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n))
    return float(v.mean()), half, n


def fmt(metric: str, value: float | None, half: float | None = None) -> str:
    """A metric value (± half-width) for a table cell."""
    if value is None or not math.isfinite(value):
        return "–"
    style = METRICS.get(metric, ("", "2f", None))[1]
    if style == "pct":
        text = f"{100 * value:.1f}%"
        if half is not None and math.isfinite(half):
            text += f" ± {100 * half:.1f}"
        return text
    text = f"{value:.{style}}"
    if half is not None and math.isfinite(half):
        text += f" ± {half:.{style}}"
    return text


def summarize(records: Iterable[dict[str, Any]], metrics: Sequence[str] = BENCH_METRICS,
              by: Sequence[str] = ("formulation", "planner")
              ) -> dict[tuple, dict[str, tuple[float, float, int]]]:
    """``{(formulation, planner): {metric: (mean, half, n)}}`` (keys: the ``by`` fields).
    Callers that may hold runs of several durations or formulation versions group by
    ``SAMPLE_KEYS`` too (as :func:`bench_report` does), so that no cell pools them."""
    out = {}
    for key, recs in group(records, *by).items():
        out[key] = {m: mean_ci(r["metrics"].get(m) for r in recs) for m in metrics}
    return out


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def rank_key(stats_: Mapping[str, tuple[float, float, int]], unsafe: bool) -> tuple:
    """Order of the rows of a report: a planner with any NFZ incursion (or flown with the
    simulator's guard off) never ranks above one without; then the V_is score (lower is
    better), then τ_vis."""
    inc = stats_.get("nfz_incursions", (0.0, 0.0, 0))[0] or 0.0
    score = stats_.get("score", (math.inf, 0.0, 0))[0]
    vis = stats_.get("visibility_ratio", (0.0, 0.0, 0))[0] or 0.0
    return (inc > 0, unsafe, math.inf if score is None else score, -vis)


def _overrides_text(recs: Iterable[dict[str, Any]]) -> str:
    texts = {", ".join(f"{k}={v}" for k, v in sorted(r.get("overrides", {}).items()))
             for r in recs}
    return " | ".join(sorted(x for x in texts if x))


def bench_report(records: Sequence[dict[str, Any]], title: str = "mpctrack bench") -> str:
    """Per formulation, one row per planner, ranked by :func:`rank_key` (incursions ahead
    of the score): mean ± 95% CI of each metric. Runs of different durations or
    formulation contents (``formulation_hash``, e.g. ``--grid`` overrides) are never pooled:
    each such sample gets its own section, headed by its overrides."""
    summary = summarize(records, by=("formulation", *SAMPLE_KEYS, "planner"))
    by_sample = group(records, "formulation", *SAMPLE_KEYS)
    unsafe = {k for k, recs in group(records, "formulation", *SAMPLE_KEYS, "planner").items()
              if any(r.get("unsafe") for r in recs)}
    samples = sorted({k[:3] for k in summary}, key=lambda k: (str(k[0]), k[1] or 0, str(k[2])))
    versions: dict[str, set] = {}
    for form, _, digest in samples:
        versions.setdefault(form, set()).add(digest)
    parts = [f"# {title}", ""]
    for form, duration, digest in samples:
        head = f"## {form}" + (f" · {duration:g} s" if duration is not None else "")
        over = _overrides_text(by_sample.get((form, duration, digest), []))
        if over:
            head += f" · {over}"
        elif len(versions[form]) > 1:
            head += f" · formulation {str(digest)[:10]}"
        parts += [head, ""]
        cells = [(k, s) for k, s in summary.items() if k[:3] == (form, duration, digest)]
        cells.sort(key=lambda kv: (rank_key(kv[1], kv[0] in unsafe), str(kv[0])))
        rows = []
        for rank, (key, stats_) in enumerate(cells, 1):
            n = max(s[2] for s in stats_.values())
            label = key[3] + (" (unsafe: guard off)" if key in unsafe else "")
            rows.append([str(rank), label, str(n)] +
                        [fmt(m, *stats_[m][:2]) for m in BENCH_METRICS])
        header = ["rank", "planner", "seeds"] + [f"{METRICS[m][0]} {arrow(m)}".rstrip()
                                                 for m in BENCH_METRICS]
        parts.append(markdown_table(header, rows))
        parts.append("")
    return "\n".join(parts)


def means_of(summary: Mapping[tuple[str, str], Mapping[str, tuple[float, float, int]]]
             ) -> dict[tuple[str, str], dict[str, float]]:
    return {k: {m: v[0] for m, v in s.items()} for k, s in summary.items()}


def to_html(markdown_text: str, base_dir: Any, title: str = "mpctrack report") -> str:
    """A self-contained HTML page from a report's markdown, PNG figures embedded."""
    import base64
    import re
    from pathlib import Path

    import markdown

    def embed(match: re.Match) -> str:
        alt, src = match.group(1), match.group(2)
        p = Path(base_dir) / src
        if not p.is_file():
            return match.group(0)
        data = base64.b64encode(p.read_bytes()).decode()
        return f"![{alt}](data:image/png;base64,{data})"

    text = re.sub(r"!\[([^\]]*)\]\(([^)]+\.png)\)", embed, markdown_text)
    body = markdown.markdown(text, extensions=["tables"])
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse;margin:1em 0;font-size:13px}"
             "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}"
             "td:first-child,th:first-child{text-align:left}img{max-width:100%}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title>"
            f"<style>{style}</style></head><body>{body}</body></html>\n")
