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
    findings: each takes a :class:`Samples` (``samples[(row, column)][metric]`` is the mean,
    ``samples.paired(a, b, metric, better)`` the paired verdict of cell a against cell b)
    and returns ``(statement, verdict)``, the verdict a :class:`~.stats.Verdict` or a
    ✔/≈/✘ symbol (a bare bool is printed as "by means, untested").
    ``derive`` optionally computes extra rows from the means (Table 5.4 from 5.1–5.3).
    ``figures(out_dir, quick)`` returns PNG paths, or ``(path, caption)`` pairs whose
    caption says which seed and duration a re-simulated figure shows.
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
    deterministic: bool = False  # the runs do not depend on the seed (no noise at all)
    duration: float | None = None  # None: the formulation's own
    quick_duration: float | None = None
    notes: str = ""
    checks: Sequence[Callable[[Any], tuple[str, Any]]] = ()
    derive: Callable[[Mapping[tuple[str, str], Mapping[str, float]]], Any] | None = None
    # figures(out_dir: Path, quick: bool) -> list of written PNG paths. The hook runs the
    # (short, seed-0) simulations it draws itself: sweeps run in worker processes and keep
    # metrics, not logs.
    figures: Callable[[Any, bool], list[Any]] | None = None
    # result_figures(samples: Samples, out_dir: Path) -> PNG paths or (path, caption): figures
    # drawn from the table's own measured runs (no re-simulation)
    result_figures: Callable[[Any, Any], list[Any]] | None = None
    # --quick runs only these rows / columns (None: all); the report says which it left out
    quick_rows: tuple[str, ...] | None = None
    quick_columns: tuple[str, ...] | None = None
    ours: bool = False  # beyond the thesis: placed after the thesis's tables
    # the report summary's cell (row, column): default, the first cell with a thesis number
    headline: tuple[str, str] | None = None

    def __post_init__(self) -> None:
        for key in self.cells:
            if key[0] not in self.rows or key[1] not in self.columns:
                raise ValueError(f"{self.name}: cell {key} outside rows/columns")
        for name, kept, every in (("quick_rows", self.quick_rows, self.rows),
                                  ("quick_columns", self.quick_columns, self.columns)):
            if kept is not None and not set(kept) <= set(every):
                raise ValueError(f"{self.name}: {name} {sorted(set(kept) - set(every))} "
                                 "not in the table")

    def rows_of(self, quick: bool) -> tuple[str, ...]:
        """The rows a (quick) run has, in table order."""
        keep = self.quick_rows if quick else None
        return self.rows if keep is None else tuple(r for r in self.rows if r in keep)

    def columns_of(self, quick: bool) -> tuple[str, ...]:
        """The columns a (quick) run has, in table order."""
        keep = self.quick_columns if quick else None
        return self.columns if keep is None else tuple(c for c in self.columns if c in keep)

    def cells_of(self, quick: bool) -> dict[tuple[str, str], Cell]:
        """The cells a (quick) run has: those of :meth:`rows_of` × :meth:`columns_of`."""
        rows, cols = set(self.rows_of(quick)), set(self.columns_of(quick))
        return {k: c for k, c in self.cells.items() if k[0] in rows and k[1] in cols}


_TABLES: dict[str, TableSpec] = {}


def register_table(spec: TableSpec) -> TableSpec:
    """Register a table under ``spec.name``."""
    if spec.name in _TABLES and _TABLES[spec.name] is not spec:
        raise ValueError(f"table {spec.name!r} registered twice")
    _TABLES[spec.name] = spec
    return spec


def tables() -> Mapping[str, TableSpec]:
    """All registered tables, in thesis order, the thesis's first, then ours."""
    registry.load_entry_points(registry.TABLE_GROUP)
    return dict(sorted(_TABLES.items(), key=lambda kv: (kv[1].ours, _thesis_order(kv[0]))))


def _thesis_order(name: str) -> list[tuple[int, int | str]]:
    """Sort key: numeric parts numerically, text parts after them ("table-5.10" > "5.9")."""
    return [(0, int(p)) if p.isdigit() else (1, p) for p in name.replace("-", ".").split(".")]


# --------------------------------------------------------------------------- running

class LeftOut(KeyError):
    """A check read a cell the quick run left out (:attr:`TableSpec.quick_rows`)."""


class Samples(Mapping[tuple[str, str], Mapping[str, float]]):
    """What a check reads: ``samples[(row, col)][metric]`` is the cell's mean over its
    seeds (as before), :meth:`values` the per-seed values and :meth:`paired` the paired
    verdict of two cells (common random numbers: value k of each is from seed k)."""

    def __init__(self, spec: TableSpec, records: Sequence[dict[str, Any]],
                 quick: bool = False) -> None:
        self.deterministic = spec.deterministic
        self._by_seed: dict[tuple[str, str], dict[int, Mapping[str, Any]]] = {}
        self._statuses: dict[tuple[str, str], dict[str, int]] = {}
        self.left_out = set(spec.cells) - set(spec.cells_of(quick))  # by a quick run
        for key, cell in spec.cells_of(quick).items():
            runs = _cell_records(records, cell)
            self._by_seed[key] = {int(r.get("seed", 0)): r["metrics"] for r in runs}
            counts: dict[str, int] = {}
            for r in runs:
                for status, n in (r.get("statuses") or {}).items():
                    counts[status] = counts.get(status, 0) + int(n)
            self._statuses[key] = counts

    def __getitem__(self, key: tuple[str, str]) -> Mapping[str, float]:
        runs = self._runs(key)
        if not runs:
            raise KeyError(f"no runs for cell {key}")
        names = {m for metrics in runs.values() for m in metrics}
        out = {}
        for m in names:
            vals = [v for v in (r.get(m) for r in runs.values())
                    if isinstance(v, int | float) and math.isfinite(v)]
            out[m] = float(sum(vals) / len(vals)) if vals else math.nan
        return out

    def __iter__(self) -> Any:
        return iter(self._by_seed)

    def __len__(self) -> int:
        return len(self._by_seed)

    def _runs(self, key: tuple[str, str]) -> dict[int, Mapping[str, Any]]:
        if key in self.left_out:
            raise LeftOut(key)
        return self._by_seed[key]

    def has(self, key: tuple[str, str]) -> bool:
        """Whether the cell ran (in this run's rows and columns, with at least one seed)."""
        return bool(self._by_seed.get(key))

    def statuses(self, key: tuple[str, str]) -> dict[str, int]:
        """The cell's decision statuses (``RunResult.statuses``) summed over its seeds."""
        return dict(self._statuses.get(key, {}))

    def seeds(self, key: tuple[str, str]) -> list[int]:
        """The seeds the cell ran, in order."""
        return sorted(self._runs(key))

    def values(self, key: tuple[str, str], metric: str,
               seeds: Sequence[int] | None = None) -> list[float]:
        """The cell's ``metric`` per seed (NaN where missing), in seed order."""
        runs = self._runs(key)
        out = []
        for s in self.seeds(key) if seeds is None else seeds:
            v = runs.get(s, {}).get(metric)
            out.append(float(v) if isinstance(v, int | float) else math.nan)
        return out

    def paired(self, ours: tuple[str, str], theirs: tuple[str, str], metric: str,
               better: str, scale_theirs: float = 1.0) -> Any:
        """:func:`~.stats.paired_verdict` of cell ``ours`` against cell ``theirs`` on the
        seeds both ran (``theirs`` times ``scale_theirs``: "loses over a quarter" compares
        ours with 0.75·theirs)."""
        from mpctrack.reproduce.stats import paired_verdict

        common = sorted(set(self._runs(ours)) & set(self._runs(theirs)))
        b = [scale_theirs * v for v in self.values(theirs, metric, common)]
        return paired_verdict(self.values(ours, metric, common), b, better,  # type: ignore[arg-type]
                              deterministic=self.deterministic)


def paired_check(ours: tuple[str, str], theirs: tuple[str, str], metric: str,
                 better: str, text: str) -> Callable[[Samples], tuple[str, Any]]:
    """A finding "cell ``ours`` is better than cell ``theirs`` on ``metric``", decided by
    the paired verdict; ``text`` may use ``{ours}`` and ``{theirs}`` (the two means)."""
    def check(samples: Samples) -> tuple[str, Any]:
        a, b = samples[ours][metric], samples[theirs][metric]
        return (text.format(ours=a, theirs=b),
                samples.paired(ours, theirs, metric, better))
    return check


TIME_METRICS = ("decision_ms_median", "decision_ms_p95", "realtime_factor")
SAFETY_METRICS = ("nfz_incursions", "min_nfz_clearance_m", "flags", "solver_failures",
                  "fallbacks", "safety_overrides")


def seeds_of(spec: TableSpec, quick: bool, seeds: int | None = None) -> int:
    """Seeds per cell: ``seeds`` (``reproduce --seeds N``) or the table's own."""
    if seeds is not None:
        return seeds
    return spec.quick_seeds if quick else spec.seeds


def table_jobs(spec: TableSpec, quick: bool, n_seeds: int | None = None) -> list[Any]:
    """The distinct runs a table needs (seeds 0 … N−1 for every cell of the run, the
    quick run's rows and columns only: common random numbers across the table's methods)."""
    from mpctrack.experiments.sweep import Job
    from mpctrack.problem.load import find_formulation

    seeds = seeds_of(spec, quick, n_seeds)
    duration = spec.quick_duration if quick else spec.duration
    jobs = []
    for cell in spec.cells_of(quick).values():
        path = str(find_formulation(cell.formulation))
        jobs += [Job(path, cell.planner, s, duration) for s in range(seeds)]
    return list(dict.fromkeys(jobs))


def table_records(spec: TableSpec, records: Sequence[dict[str, Any]], quick: bool,
                  n_seeds: int | None = None) -> list[dict[str, Any]]:
    """The records of this table's own runs: those whose key (formulation content hash,
    planner, options, seed, duration: the ``--resume`` key) is one of the table's jobs.
    A cell never pools another table's duration or an older formulation's runs."""
    from mpctrack.experiments.results import run_key
    from mpctrack.experiments.sweep import job_key

    keys = {job_key(j) for j in table_jobs(spec, quick, n_seeds)}
    return [r for r in records if (r.get("key") or run_key(r)) in keys]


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
        if isinstance(verdict, Verdict) and not verdict.decided:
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
    left = [r for r in spec.rows if r not in rows_run] + \
        [c for c in spec.columns if c not in cols_run]
    if left:
        out += [f"Quick run: {len(left)} of {len(spec.rows) + len(spec.columns)} rows and "
                f"columns left out ({'; '.join(left)}); the full run has them all.", ""]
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


def _cell_records(records: Sequence[dict[str, Any]], cell: Cell) -> list[dict[str, Any]]:
    return [r for r in records if r.get("formulation") == cell.formulation and
            r.get("planner") == cell.planner]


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




def run_tables(names: Sequence[str], quick: bool, out_dir: Any, executor: str = "processes",
               workers: int = 2, scheduler: str | None = None, resume: bool = False,
               progress: bool = True, figures: bool = True, seeds: int | None = None
               ) -> tuple[str, list[Any]]:
    """Run the named tables into ``out_dir``; write ``report.md``; return it and failures
    (:func:`mpctrack.reproduce.runner.run_tables`)."""
    from mpctrack.reproduce.runner import run_tables as run

    return run(names, quick, out_dir, executor, workers, scheduler, resume, progress,
               figures, seeds)
