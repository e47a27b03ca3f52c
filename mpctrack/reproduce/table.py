"""Result tables as data: cells, their specs, the registry and what a finding reads.

A :class:`TableSpec` names its cells (a shipped formulation and a planner variant each, with
the thesis's numbers), its seeds and durations (full and ``--quick``, with the rows and
columns a quick run keeps) and its findings; :class:`Samples` is what a finding reads from
the table's run records. Rendering and running live in :mod:`mpctrack.reproduce.spec`.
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
        self.quick = quick  # a --quick run (its rows, columns, seeds and durations)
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


def _cell_records(records: Sequence[dict[str, Any]], cell: Cell) -> list[dict[str, Any]]:
    return [r for r in records if r.get("formulation") == cell.formulation and
            r.get("planner") == cell.planner]
