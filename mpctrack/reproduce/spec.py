"""``mpctrack reproduce``: the thesis's result tables, run and printed beside the thesis.

A table is a grid of cells; each cell names a shipped formulation, a planner variant of
it and the thesis's number for that cell (None where the thesis has none: our extra
methods, e.g. NMPC columns). Running a table runs every distinct (formulation, planner)
pair over the seeds, then prints, for each metric, the thesis number next to our mean and
95% confidence interval, plus decision-time columns, and the table's qualitative checks
(the thesis's orderings) as measured.

Chapter modules register their tables with :func:`register_table`; they are found through
the ``mpctrack.tables`` entry-point group (``pyproject.toml``), as a third party's are.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from mpctrack.problem import registry


@dataclass(frozen=True)
class Cell:
    """One cell: which run produces it and what the thesis printed there."""

    formulation: str  # shipped formulation name (formulations/<name>.toml)
    planner: str  # planner variant of that formulation, or a registered planner
    thesis: Mapping[str, float] = field(default_factory=dict)  # metric → thesis value


@dataclass(frozen=True)
class TableSpec:
    """A thesis table to reproduce (see the module docstring).

    ``metrics`` are the run-metric keys shown (e.g. ``visibility_ratio``, ``score``,
    ``vis_loss_s``); ``cells[(row, column)]``. ``checks`` are the thesis's qualitative
    findings: each takes ``means[(row, column)][metric]`` and returns ``(statement, held)``.
    ``derive`` optionally computes extra rows from the means (Table 5.4 from 5.1–5.3).
    """

    name: str  # "table-4.1"
    title: str
    thesis_ref: str
    metrics: tuple[str, ...]
    rows: tuple[str, ...]
    columns: tuple[str, ...]
    cells: Mapping[tuple[str, str], Cell]
    seeds: int = 10
    quick_seeds: int = 3
    duration: float | None = None  # None: the formulation's own
    quick_duration: float | None = None
    notes: str = ""
    checks: Sequence[Callable[[Mapping[tuple[str, str], Mapping[str, float]]],
                              tuple[str, bool]]] = ()
    derive: Callable[[Mapping[tuple[str, str], Mapping[str, float]]], Any] | None = None
    # figures(out_dir: Path, quick: bool) -> list of written PNG paths. The hook runs the
    # (short, seed-0) simulations it draws itself: sweeps run in worker processes and keep
    # metrics, not logs.
    figures: Callable[[Any, bool], list[Any]] | None = None

    def __post_init__(self) -> None:
        for key in self.cells:
            if key[0] not in self.rows or key[1] not in self.columns:
                raise ValueError(f"{self.name}: cell {key} outside rows/columns")


_TABLES: dict[str, TableSpec] = {}


def register_table(spec: TableSpec) -> TableSpec:
    """Register a table under ``spec.name``."""
    if spec.name in _TABLES and _TABLES[spec.name] is not spec:
        raise ValueError(f"table {spec.name!r} registered twice")
    _TABLES[spec.name] = spec
    return spec


def tables() -> Mapping[str, TableSpec]:
    """All registered tables, in thesis order."""
    registry.load_entry_points(registry.TABLE_GROUP)
    return dict(sorted(_TABLES.items(), key=lambda kv: _thesis_order(kv[0])))


def _thesis_order(name: str) -> list[tuple[int, int | str]]:
    """Sort key: numeric parts numerically, text parts after them ("table-5.10" > "5.9")."""
    return [(0, int(p)) if p.isdigit() else (1, p) for p in name.replace("-", ".").split(".")]


# --------------------------------------------------------------------------- running

TIME_METRICS = ("decision_ms_median", "decision_ms_p95", "realtime_factor")
SAFETY_METRICS = ("nfz_incursions", "min_nfz_clearance_m", "flags", "solver_failures",
                  "fallbacks", "safety_overrides")


def table_jobs(spec: TableSpec, quick: bool) -> list[Any]:
    """The distinct runs a table needs."""
    from mpctrack.experiments.sweep import Job
    from mpctrack.problem.load import find_formulation

    seeds = spec.quick_seeds if quick else spec.seeds
    duration = spec.quick_duration if quick else spec.duration
    jobs = []
    for cell in spec.cells.values():
        path = str(find_formulation(cell.formulation))
        jobs += [Job(path, cell.planner, s, duration) for s in range(seeds)]
    return list(dict.fromkeys(jobs))


def render_table(spec: TableSpec, records: Sequence[dict[str, Any]], quick: bool) -> str:
    """Markdown for one table: thesis beside ours for each metric, compute cost, checks."""
    from mpctrack.experiments.report import METRICS, fmt, markdown_table, summarize

    wanted = tuple(dict.fromkeys(spec.metrics + TIME_METRICS + SAFETY_METRICS))
    summary = summarize(records, wanted)
    cell_stats = {key: summary.get((c.formulation, c.planner), {}) for key, c in
                  spec.cells.items()}
    seeds = spec.quick_seeds if quick else spec.seeds
    duration = spec.quick_duration if quick else spec.duration
    length = "each formulation's own duration" if duration is None else f"{duration:g} s runs"
    out = [f"## {spec.name}: {spec.title}", "", f"Thesis: {spec.thesis_ref}. "
           f"{seeds} seed{'s' if seeds != 1 else ''} per cell, {length}"
           f"{' (quick)' if quick else ''}; ours = mean ± 95% CI (Student t).", ""]
    if spec.notes:
        out += [spec.notes, ""]
    for metric in spec.metrics:
        header = [METRICS.get(metric, (metric,))[0]]
        for col in spec.columns:
            header += [f"{col} thesis", f"{col} ours"]
        rows = []
        for row in spec.rows:
            line = [row]
            for col in spec.columns:
                cell = spec.cells.get((row, col))
                if cell is None:
                    line += ["", ""]
                    continue
                st = cell_stats[(row, col)].get(metric, (math.nan, math.nan, 0))
                line += [fmt(metric, cell.thesis.get(metric)), fmt(metric, st[0], st[1])]
            rows.append(line)
        out += [markdown_table(header, rows), ""]
    # compute cost and safety, one line per cell
    header = ["cell", "planner", "decide ms median", "decide ms p95", "real-time ×",
              "NFZ incursions", "min NFZ clearance (m)", "guard overrides", "solver failures",
              "fallbacks"]
    rows = []
    for (row, col), cell in spec.cells.items():
        st = cell_stats[(row, col)]

        def g(m: str, st: Mapping[str, tuple[float, float, int]] = st) -> float:
            return st.get(m, (math.nan,))[0]

        rows.append([f"{row} / {col}", f"`{cell.formulation}` · `{cell.planner}`",
                     fmt("decision_ms_median", g("decision_ms_median")),
                     fmt("decision_ms_p95", g("decision_ms_p95")),
                     fmt("realtime_factor", g("realtime_factor")),
                     _total(records, cell, "nfz_incursions"),
                     fmt("min_nfz_clearance_m", _min(records, cell, "min_nfz_clearance_m")),
                     _total(records, cell, "safety_overrides"),
                     _total(records, cell, "solver_failures"),
                     _total(records, cell, "fallbacks")])
    out += ["Compute cost and safety (totals over seeds for counts):", "",
            markdown_table(header, rows), ""]
    means = {key: {m: v[0] for m, v in st.items()} for key, st in cell_stats.items()}
    if spec.derive is not None:
        derived = spec.derive(means)
        if derived:
            out += [str(derived), ""]
    if spec.checks:
        out += ["Thesis findings, as measured here:", ""]
        for check in spec.checks:
            try:
                statement, held = check(means)
            except (KeyError, ValueError, TypeError) as err:
                statement, held = f"(check could not run: {err})", False
            out.append(f"- {'✔ holds' if held else '✘ does not hold'}: {statement}")
        out.append("")
    return "\n".join(out)


def _cell_records(records: Sequence[dict[str, Any]], cell: Cell) -> list[dict[str, Any]]:
    return [r for r in records if r.get("formulation") == cell.formulation and
            r.get("planner") == cell.planner]


def _total(records: Sequence[dict[str, Any]], cell: Cell, metric: str) -> str:
    vals = [r["metrics"].get(metric) or 0 for r in _cell_records(records, cell)]
    return str(int(sum(vals))) if vals else "–"


def _min(records: Sequence[dict[str, Any]], cell: Cell, metric: str) -> float | None:
    vals = [r["metrics"].get(metric) for r in _cell_records(records, cell)]
    vals = [v for v in vals if v is not None]
    return min(vals) if vals else None


def _metric_vs_time(spec: TableSpec, records: Sequence[dict[str, Any]], out: Any) -> Any:
    """The table's first metric against decision time, one point per planner (the solver
    comparison at a glance), from this table's runs only."""
    from pathlib import Path

    from mpctrack.experiments.plots import score_vs_decision_time

    pairs = {(c.formulation, c.planner) for c in spec.cells.values()}
    mine = [r for r in records if (r.get("formulation"), r.get("planner")) in pairs]
    return score_vs_decision_time(mine, Path(out) / f"{spec.name}-{spec.metrics[0]}-vs-time.png",
                                  spec.metrics[0])


def run_tables(names: Sequence[str], quick: bool, out_dir: Any, executor: str = "processes",
               workers: int = 2, scheduler: str | None = None, resume: bool = False,
               progress: bool = True, figures: bool = True) -> tuple[str, list[Any]]:
    """Run the named tables into ``out_dir``; write ``report.md``; return it and failures."""
    from pathlib import Path

    from mpctrack.experiments.results import write_atomic
    from mpctrack.experiments.sweep import run_sweep

    specs = [tables()[n] for n in names]
    jobs = [j for s in specs for j in table_jobs(s, quick)]
    records, failures = run_sweep(jobs, out_dir, executor, workers, scheduler, resume, progress)
    out = Path(out_dir)
    parts = ["# mpctrack reproduce" + (" (quick)" if quick else ""), ""]
    for spec in specs:
        parts.append(render_table(spec, records, quick))
        if figures:
            paths = [_metric_vs_time(spec, records, out)]
            paths += spec.figures(out, quick) if spec.figures is not None else []
            for path in paths:
                rel = Path(path).relative_to(out) if Path(path).is_relative_to(out) else path
                parts.append(f"![{Path(path).stem}]({rel})")
            parts.append("")
    if failures:
        parts += ["## Failed runs", ""] + [f"- {j.formulation} · {j.planner} · seed {j.seed}: "
                                           f"{msg}" for j, msg in failures]
    text = "\n".join(parts) + "\n"
    write_atomic(out / "report.md", text)
    from mpctrack.experiments.report import to_html

    write_atomic(out / "report.html", to_html(text, out, "mpctrack reproduce"))
    return text, failures
