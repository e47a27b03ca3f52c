"""The ``mpctrack reproduce`` runner: runs, report, figures, each phase with its progress.

:func:`run_tables` runs every job of the named tables (seeds 0 … N−1 of each cell; seed 0
keeps its log under ``out/logs`` so that a figure draws the very run its table counts),
renders ``report.md`` — a summary (one line per table: headline cell, thesis beside ours,
the findings' verdicts), a table of contents, then the tables in thesis order — and the
figures. Every phase shows a bar (runs done / total, elapsed, ETA) on a terminal, and a
plain line every few seconds when stderr is not a terminal or has no width (CI logs).
:func:`end_summary` is what the command prints at the end: the report's path and the
summary, not the whole report.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from mpctrack.reproduce.spec import (
    Samples,
    TableSpec,
    headline,
    overall,
    render_table_parts,
    table_jobs,
    table_records,
    tables,
)


def _columns(stream: TextIO) -> int:
    """The terminal's width behind ``stream`` (0: not a terminal, or no width)."""
    try:
        if not stream.isatty():
            return 0
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m}:{s:02d}"


class Phase:
    """Progress of one phase (``runs``, ``report``, ``figures``): a tqdm bar (count,
    elapsed, ETA) on a terminal with a width, else a line ``[mpctrack] runs 12/40,
    elapsed 0:31, ETA 1:19`` at most every ``every`` seconds and at the end."""

    def __init__(self, label: str, total: int, enabled: bool = True, every: float = 5.0,
                 stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.label, self.total, self.done = label, total, 0
        self.stream = sys.stderr if stream is None else stream
        self.enabled, self.every, self.clock = enabled and total > 0, every, clock
        self.t0 = self._last = clock()
        self.bar = None
        if self.enabled and _columns(self.stream) > 0:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit="", file=self.stream,
                            bar_format="{desc}: {bar} {n_fmt}/{total_fmt} "
                                       "[elapsed {elapsed}, ETA {remaining}]{postfix}")

    def tick(self, n: int = 1, what: str = "") -> None:
        """``n`` more steps done (``what``: shown beside the count)."""
        self.done += n
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(n)
            if what:
                self.bar.set_postfix_str(what, refresh=False)
            return
        now = self.clock()
        if now - self._last >= self.every or self.done >= self.total:
            self._line(now, what)

    def _line(self, now: float, what: str = "") -> None:
        elapsed = now - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.nan
        print(f"[mpctrack] {self.label} {self.done}/{self.total}, elapsed {_clock(elapsed)}, "
              f"ETA {_clock(eta) if self.done < self.total else '0:00'}"
              + (f" ({what})" if what else ""), file=self.stream, flush=True)
        self._last = now

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.enabled and self.done < self.total:
            self._line(self.clock(), "stopped")


LOGS = "logs"


def figure_run(out: Any, formulation: str, planner: str, duration: float | None,
               seed: int = 0) -> tuple[Any, str]:
    """The run a figure draws, and how it was got: this reproduction's own run
    (``out/logs``, written by the sweep for every seed-0 job) when its duration and
    formulation version are the ones asked for, else a re-simulation of that same job
    (deterministic: the same numbers). ``duration`` None: the formulation's own."""
    from mpctrack.experiments.results import StoredRun, log_path
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation
    from mpctrack.sim.loop import simulate

    form = load_formulation(find_formulation(formulation))
    want = form.sim.duration if duration is None else duration
    path = log_path(Path(out) / LOGS, form.name, planner, seed)
    if path.is_file():
        run = StoredRun(path)
        if not run.stale and run.record.get("duration_s") == want:
            return run, f"this table's run (seed {seed}, {want:g} s)"
    return (simulate(form, planner, seed=seed, duration=duration),
            f"re-simulated: the table's job (seed {seed}, {want:g} s)")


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
        counts = " ".join(f"{s} {symbols.count(s)}" for s in ("✔", "≈", "✘", "–", "·")
                          if symbols.count(s))
        body.append([f"[{spec.name}](#{spec.name})" + (" (ours)" if spec.ours else ""),
                     overall(symbols) or "no finding", counts or "–", f"{where}: {figure}"])
    return ["## Summary", "",
            "One line per table: its findings' overall verdict (✔ every decided finding "
            "holds, ≈ some not significant, ✘ some significantly reversed, – too small to "
            "decide: no verdict), the count of each, and its headline cell, thesis beside "
            "ours.", "",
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

    out = Path(out_dir)
    specs = [tables()[n] for n in names]
    logs = str(out / LOGS)
    jobs = [replace(j, log_dir=logs) if j.seed == 0 and figures else j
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


def end_summary(text: str, out_dir: Any, lines: int = 10) -> str:
    """What ``mpctrack reproduce`` prints at the end: the report's path, then the summary
    table's rows (at most ``lines``; the rest named by count), not the whole report."""
    rows = text.split("## Summary", 1)[-1].split("## Contents", 1)[0].splitlines()
    table = [r for r in rows if r.startswith("| [")]
    head = next((r for r in text.splitlines() if " runs of " in r), "")
    out = [f"report: {Path(out_dir) / 'report.md'}", head]
    for r in table[:lines]:
        cols = [c.strip() for c in r.strip("|").split("|")]
        name = cols[0].split("]")[0].lstrip("[")
        out.append(f"  {cols[1]:<3} {name:<26} {cols[2]:<14} {cols[3]}")
    if len(table) > lines:
        out.append(f"  … {len(table) - lines} more tables in the report")
    return "\n".join(out)
