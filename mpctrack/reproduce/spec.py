"""``mpctrack reproduce``: the thesis's result tables, run and printed beside the thesis.

A table is a grid of cells; each cell names a shipped formulation, a planner variant of
it and the thesis's number for that cell (None where the thesis has none: our extra
methods, e.g. NMPC columns). Running a table runs every distinct (formulation, planner)
pair over the seeds, then prints, for each metric, the thesis number next to our mean and
95% confidence interval (clipped to the metric's range), plus decision-time columns, and the
table's qualitative checks (the thesis's orderings) decided by paired statistics: every
method runs on the same seeds, a check compares seed-paired values with
:func:`mpctrack.reproduce.stats.paired_verdict` and prints ✔ (holds, significant), ≈ (not
significant at this number of seeds) or ✘ (significantly reversed).

Chapter modules register their tables with :func:`register_table`; they are found through
the ``mpctrack.tables`` entry-point group (``pyproject.toml``), as a third party's are.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mpctrack.reproduce.table import (  # noqa: F401 - the public names, re-exported
    _TABLES,
    SAFETY_METRICS,
    TIME_METRICS,
    Cell,
    LeftOut,
    Samples,
    TableSpec,
    _cell_records,
    paired_check,
    register_table,
    seeds_of,
    table_jobs,
    table_records,
    tables,
)


def _fmt_clipped(metric: str, mean: float, half: float) -> str:
    """``mean ± half``, or ``mean [low, high]`` where the interval leaves the metric's
    range and is clipped to it."""
    from mpctrack.experiments.report import METRIC_RANGE, fmt
    from mpctrack.reproduce.stats import clip_interval

    lo_b, hi_b = METRIC_RANGE.get(metric, (None, None))
    if not (math.isfinite(mean) and math.isfinite(half)):
        return fmt(metric, mean, half)
    lo, hi = clip_interval(mean, half, lo_b, hi_b)
    if (lo, hi) == (mean - half, mean + half):
        return fmt(metric, mean, half)
    if metric == "visibility_ratio":
        return f"{100 * mean:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"
    return f"{fmt(metric, mean)} [{fmt(metric, lo)}, {fmt(metric, hi)}]"


UNDECIDED = "–"  # a finding the run is too small to decide: no verdict printed
NOT_RUN = "·"  # a finding whose cells the quick run left out, or that could not run


def findings(spec: TableSpec, samples: Samples, quick: bool = False
             ) -> list[tuple[str, str]]:
    """``(symbol, line)`` per finding of the table: ✔/≈/✘ with the paired statistic behind
    it when decided — at least :data:`~.stats.MIN_PAIRS` paired seeds, or deterministic
    runs ("deterministic: one run is the answer", no p-value) —, else ``–`` "too small to
    decide (n = …)" and no verdict; ``·`` where a cell it needs is not in the quick run."""
    from mpctrack.reproduce.stats import WORDS, Verdict

    run = "quick run: " if quick else ""
    # deterministic runs answer for their own duration only: shorter quick runs decide nothing
    short = quick and spec.deterministic and spec.quick_duration is not None and \
        spec.quick_duration != spec.duration
    out = []
    for check in spec.checks:
        try:
            statement, verdict = check(samples)
        except LeftOut as err:
            out.append((NOT_RUN, f"- · {run}not decided, cell {err.args[0][0]} / "
                                 f"{err.args[0][1]} is left out of the quick run"))
            continue
        except (KeyError, ValueError, TypeError) as err:
            out.append((NOT_RUN, f"- · could not be decided (check could not run: {err})"))
            continue
        if isinstance(verdict, Verdict) and short:
            full = "the formulations' own duration" if spec.duration is None else \
                f"{spec.duration:g} s"
            out.append((UNDECIDED, f"- – {run}too short to decide ({spec.quick_duration:g} s "
                                   f"runs; deterministic, so the full run at {full} is the "
                                   f"answer), no verdict: {statement} (Δ {_delta(verdict)})"))
        elif isinstance(verdict, Verdict) and not verdict.decided:
            out.append((UNDECIDED, f"- – {run}too small to decide (n = {verdict.n}), no "
                                   f"verdict: {statement} (Δ {_delta(verdict)})"))
        elif isinstance(verdict, Verdict):
            out.append((verdict.symbol, f"- {verdict.symbol} {verdict.word}: {statement} "
                                        f"({verdict.describe()})"))
        elif isinstance(verdict, bool):
            symbol = "✔" if verdict else "✘"
            out.append((symbol, f"- {symbol} by means, untested: {statement}"))
        else:
            out.append((str(verdict), f"- {verdict} {WORDS.get(str(verdict), '?')}: "
                                      f"{statement}"))
    return out


def _delta(v: Any) -> str:
    return "–" if not math.isfinite(v.diff) else f"{v.diff:+.3g}"


def render_findings(spec: TableSpec, samples: Samples, quick: bool = False) -> list[str]:
    """The table's findings, one line each (see :func:`findings`)."""
    return [line for _, line in findings(spec, samples, quick)]


def overall(symbols: Sequence[str]) -> str:
    """One symbol for a table's findings: ✘ if any is reversed, ✔ if every decided one
    holds, ≈ if some is not significant, – if none could be decided ("" without findings)."""
    decided = [s for s in symbols if s in ("✔", "≈", "✘")]
    if "✘" in decided:
        return "✘"
    if decided:
        return "✔" if all(s == "✔" for s in decided) else "≈"
    return UNDECIDED if symbols else ""


def headline(spec: TableSpec, samples: Samples) -> tuple[str, str]:
    """The summary's figure: (``row / column: metric``, ``thesis X, ours Y``) for the
    table's headline cell (:attr:`TableSpec.headline`, else the first cell of the run with
    a thesis number, else its first cell)."""
    from mpctrack.experiments.report import METRICS, fmt

    ran = [k for k in spec.cells if samples.has(k)]
    key = spec.headline if spec.headline in ran else next(
        (k for k in ran if spec.cells[k].thesis), ran[0] if ran else None)
    if key is None:
        return "–", "no runs"
    cell = spec.cells[key]
    metric = next((m for m in spec.metrics if m in cell.thesis), spec.metrics[0])
    ours = fmt(metric, samples[key].get(metric))
    theirs = fmt(metric, cell.thesis.get(metric)) if metric in cell.thesis else "–"
    label = METRICS.get(metric, (metric,))[0]
    return f"{key[0]} / {key[1]}: {label}", f"thesis {theirs}, ours {ours}"


def render_table(spec: TableSpec, records: Sequence[dict[str, Any]], quick: bool,
                 n_seeds: int | None = None) -> str:
    """Markdown for one table: thesis beside ours for each metric, compute cost, checks."""
    return render_table_parts(spec, records, quick, n_seeds)[0]


def render_table_parts(spec: TableSpec, records: Sequence[dict[str, Any]], quick: bool,
                       n_seeds: int | None = None) -> tuple[str, list[str], Samples]:
    """:func:`render_table`'s markdown, its findings' symbols and its :class:`Samples`."""
    from mpctrack.experiments.report import METRICS, fmt, markdown_table, summarize

    wanted = tuple(dict.fromkeys(spec.metrics + TIME_METRICS + SAFETY_METRICS))
    summary = summarize(records, wanted)
    cells = spec.cells_of(quick)
    cell_stats = {key: summary.get((c.formulation, c.planner), {}) for key, c in
                  cells.items()}
    rows_run, cols_run = spec.rows_of(quick), spec.columns_of(quick)
    seeds = seeds_of(spec, quick, n_seeds)
    duration = spec.quick_duration if quick else spec.duration
    length = "each formulation's own duration" if duration is None else f"{duration:g} s runs"
    det = ", deterministic: one run is the answer" if spec.deterministic else ""
    seeds_text = (f"1 seed per cell (seed 0){det}" if seeds == 1 else
                  f"{seeds} seeds per cell (seeds 0–{seeds - 1}, the same for every cell)")
    out = [f'<a id="{spec.name}"></a>', "", f"## {spec.name}: {spec.title}", "",
           f"Thesis: {spec.thesis_ref}. {seeds_text}, {length}{' (quick)' if quick else ''}; "
           "ours = mean ± 95% CI (Student t, clipped to the metric's range); the seeds each "
           "cell actually ran are in the compute-cost table.", ""]
    left = _left_out(spec.rows, rows_run, "row") + _left_out(spec.columns, cols_run, "column")
    if left:
        out += [f"Quick run: {' and '.join(left)} left out; the full run has them all.", ""]
    if spec.notes:
        out += [spec.notes, ""]
    for metric in spec.metrics:
        header = [METRICS.get(metric, (metric,))[0]]
        for col in cols_run:
            header += [f"{col} thesis", f"{col} ours"]
        rows = []
        for row in rows_run:
            line = [row]
            for col in cols_run:
                cell = cells.get((row, col))
                if cell is None:
                    line += ["", ""]
                    continue
                st = cell_stats[(row, col)].get(metric, (math.nan, math.nan, 0))
                line += [fmt(metric, cell.thesis.get(metric)),
                         _fmt_clipped(metric, st[0], st[1]) + _safety_mark(records, cell)]
            rows.append(line)
        out += [markdown_table(header, rows), ""]
    # compute cost and safety, one line per cell
    header = ["cell", "planner", "seeds", "decide ms median", "decide ms p95", "real-time ×",
              "NFZ incursions", "min NFZ clearance (m)", "guard overrides (planner + simulator)",
              "solver failures",
              "fallbacks"]
    rows = []
    for (row, col), cell in cells.items():
        st = cell_stats[(row, col)]

        def g(m: str, st: Mapping[str, tuple[float, float, int]] = st) -> float:
            return st.get(m, (math.nan,))[0]

        rows.append([f"{row} / {col}", f"`{cell.formulation}` · `{cell.planner}`",
                     str(len(_cell_records(records, cell))),
                     fmt("decision_ms_median", g("decision_ms_median")),
                     fmt("decision_ms_p95", g("decision_ms_p95")),
                     fmt("realtime_factor", g("realtime_factor")),
                     _total(records, cell, "nfz_incursions"),
                     fmt("min_nfz_clearance_m", _min(records, cell, "min_nfz_clearance_m")),
                     _total(records, cell, "safety_overrides", "guard_overrides"),
                     _total(records, cell, "solver_failures"),
                     _total(records, cell, "fallbacks")])
    out += ["Compute cost and safety (totals over seeds for counts):", "",
            markdown_table(header, rows), ""]
    samples = Samples(spec, records, quick)
    if spec.derive is not None:
        try:
            derived = spec.derive(samples)
        except LeftOut as err:
            derived = (f"(derived rows: cell {err.args[0][0]} / {err.args[0][1]} is left out "
                       "of the quick run)")
        if derived:
            out += [str(derived), ""]
    symbols: list[str] = []
    if spec.checks:
        out += ["Thesis findings, as measured here (paired over the seeds both cells ran; "
                "✔ holds and significant at 5%, ≈ not significant at this size, ✘ "
                "significantly reversed, – too small to decide: fewer than 3 paired seeds "
                "of runs that depend on the seed, so no verdict; Δ is the mean paired "
                "difference, positive when the finding's direction holds, with its 95% "
                "interval):", ""]
        found = findings(spec, samples, quick)
        symbols = [sym for sym, _ in found]
        out += [line for _, line in found]
        out.append("")
    return "\n".join(out), symbols, samples


def _left_out(every: Sequence[str], kept: Sequence[str], what: str) -> list[str]:
    """``["2 of 5 columns (90 m, 130 m)"]``: what a quick run leaves out (names when few)."""
    gone = [x for x in every if x not in kept]
    if not gone:
        return []
    names = f" ({'; '.join(gone)})" if len(gone) <= 4 else ""
    return [f"{len(gone)} of {len(every)} {what}s{names}"]


def _total(records: Sequence[dict[str, Any]], cell: Cell, *metrics: str) -> str:
    vals = [r["metrics"].get(m) or 0 for r in _cell_records(records, cell) for m in metrics]
    return str(int(sum(vals))) if vals else "–"


def _safety_mark(records: Sequence[dict[str, Any]], cell: Cell) -> str:
    """A warning beside a cell's value when any of its runs entered a no-fly zone or flew
    with the simulator's guard off: such a value is reported, never ranked as a result."""
    runs = _cell_records(records, cell)
    inc = sum(r["metrics"].get("nfz_incursions") or 0 for r in runs)
    unsafe = any(r.get("unsafe") for r in runs)
    notes = ([f"{inc} NFZ incursion{'s' if inc != 1 else ''}"] if inc else []) + \
        (["unsafe: guard off"] if unsafe else [])
    return f" ⚠ {', '.join(notes)}" if notes else ""


def _min(records: Sequence[dict[str, Any]], cell: Cell, metric: str) -> float | None:
    vals = [r["metrics"].get(metric) for r in _cell_records(records, cell)]
    vals = [v for v in vals if v is not None]
    return min(vals) if vals else None


def _metric_vs_time(spec: TableSpec, records: Sequence[dict[str, Any]], out: Any,
                    quick: bool) -> list[tuple[Path, str]]:
    """The table's first metric against decision time, one point per planner, one panel
    per formulation with at least two planners (a single point is no comparison)."""
    from mpctrack.experiments.plots import score_vs_decision_time

    cells = spec.cells_of(quick).values()
    planners: dict[str, set[str]] = {}
    for c in cells:
        planners.setdefault(c.formulation, set()).add(c.planner)
    pairs = {(c.formulation, c.planner) for c in cells if len(planners[c.formulation]) > 1}
    mine = [r for r in records if (r.get("formulation"), r.get("planner")) in pairs]
    if not mine:
        return []
    left = sorted(f for f, p in planners.items() if len(p) == 1)
    metric = spec.metrics[0]
    path = score_vs_decision_time(mine, Path(out) / f"{spec.name}-{metric}-vs-time.png", metric)
    note = f"; formulations with one planner not drawn ({', '.join(left)})" if left else ""
    return [(path, f"{metric} (mean ± 95% Student-t CI over this table's seeds, clipped to "
                   f"the metric's range; no bar with one seed) against median decision time, "
                   f"log axis{note}")]


def _figures(spec: TableSpec, samples: Samples, mine: list[dict[str, Any]], out: Path,
             quick: bool) -> list[tuple[Any, str]]:
    items: list[Any] = list(_metric_vs_time(spec, mine, out, quick))
    if spec.result_figures is not None:
        items += spec.result_figures(samples, out)
    if spec.figures is not None:
        items += spec.figures(out, quick)
    return [item if isinstance(item, tuple) else (item, "") for item in items]


def _summary(rows: list[tuple[TableSpec, list[str], Samples]]) -> list[str]:
    """One line per table: headline cell, thesis beside ours, verdicts of its findings."""
    from mpctrack.experiments.report import markdown_table

    body = []
    for spec, symbols, samples in rows:
        where, figure = headline(spec, samples)
        if samples.quick and spec.quick_duration is not None:
            figure += f" ({spec.quick_duration:g} s quick runs)"
        counts = "  ".join(f"{s} {symbols.count(s)}" for s in ("✔", "≈", "✘", "–", "·")
                           if symbols.count(s))
        body.append([f"[{spec.name}](#{spec.name})" + (" (ours)" if spec.ours else ""),
                     overall(symbols) or "·", counts or "–", f"{where}: {figure}"])
    return ["## Summary", "",
            "One line per table: its findings' overall verdict (✔ every decided finding "
            "holds, ≈ some not significant, ✘ some significantly reversed, – too small to "
            "decide: no verdict, · no finding in this run), the count of each, and its "
            "headline cell, thesis beside ours.", "",
            markdown_table(["table", "verdict", "findings", "headline: thesis, ours"], body),
            ""]


def run_tables(names: Sequence[str], quick: bool, out_dir: Any, executor: str = "processes",
               workers: int = 2, scheduler: str | None = None, resume: bool = False,
               progress: bool = True, figures: bool = True, seeds: int | None = None
               ) -> tuple[str, list[Any]]:
    """Run the named tables into ``out_dir``; write ``report.md`` (and ``report.html``);
    return its text and the failures. ``seeds`` overrides every table's seeds per cell."""
    from dataclasses import replace

    from mpctrack.experiments.report import to_html
    from mpctrack.experiments.results import done_keys, write_atomic
    from mpctrack.experiments.sweep import job_key, run_sweep
    from mpctrack.reproduce.runner import Phase

    out = Path(out_dir)
    specs = [tables()[n] for n in names]
    jobs = [replace(j, log_dir=str(out)) if j.seed == 0 and figures else j
            for s in specs for j in table_jobs(s, quick, seeds)]
    jobs = list(dict.fromkeys(jobs))
    todo = len(jobs)
    if resume and (out / "results.jsonl").is_file():
        have = done_keys(out / "results.jsonl")
        todo = sum(job_key(j) not in have for j in jobs)
    bar = Phase("runs", todo, progress)
    try:
        records, failures = run_sweep(jobs, out_dir, executor, workers, scheduler, resume,
                                      progress=False, on_record=lambda r: bar.tick(
                                          what=f"{r.get('formulation')} · {r.get('planner')}"))
    finally:
        bar.close()
    rendered = []
    bar = Phase("report", len(specs), progress)
    for spec in specs:
        mine = table_records(spec, records, quick, seeds)
        text, symbols, samples = render_table_parts(spec, mine, quick, seeds)
        rendered.append((spec, text, symbols, samples, mine))
        bar.tick(what=spec.name)
    bar.close()
    drawn: dict[str, list[tuple[Any, str]]] = {}
    if figures:
        bar = Phase("figures", len(specs), progress)
        for spec, _, _, samples, mine in rendered:
            drawn[spec.name] = _figures(spec, samples, mine, out, quick)
            bar.tick(what=spec.name)
        bar.close()
    n_runs = len(records)
    parts = ["# mpctrack reproduce" + (" (quick)" if quick else ""), "",
             f"{n_runs} runs of {len(specs)} tables"
             + (" (quick: fewer seeds, rows and seconds; a first look, not a result)"
                if quick else "") + f"; {len(failures)} failed.", ""]
    parts += _summary([(s, sym, smp) for s, _, sym, smp, _ in rendered])
    parts += ["## Contents", ""] + [f"- [{s.name}](#{s.name}): {s.title}"
                                    for s, *_ in rendered] + [""]
    for spec, text, *_ in rendered:
        parts.append(text)
        for path, caption in drawn.get(spec.name, []):
            rel = Path(path).relative_to(out) if Path(path).is_relative_to(out) else path
            parts.append(f"![{Path(path).stem}]({rel})")
            if caption:
                parts += ["", f"*{caption}*", ""]
        parts.append("")
    if failures:
        parts += ["## Failed runs", ""] + [f"- {j.formulation} · {j.planner} · seed {j.seed}: "
                                           f"{msg}" for j, msg in failures]
    text = "\n".join(parts) + "\n"
    write_atomic(out / "report.md", text)
    write_atomic(out / "report.html", to_html(text, out, "mpctrack reproduce"))
    return text, failures
