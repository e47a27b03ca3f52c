"""The "solvers on identical instances" section of the table-5.x reports (issue 14).

Closed-loop means compare tie-breaking among optimal plans (J_p is 0 at most decisions of
the thesis's cost), so the findings about the *solvers* — NMPC ≤ A*, converged NMPC vs
its real-time iteration — are decided here: on the shipped instance sets of the table's
rows (``instances/<formulation>.<A* variant>/{thesis,nonflat}``, made by ``mpctrack
instances --shipped``), every solver's exact J_p on the same instances, paired over the
instances (:func:`mpctrack.reproduce.stats.paired_verdict`, paired t at 5 %).

A quick run uses the first row's sets only and the cheap references (enumeration and A*,
no multistart NLP); a full run every row's sets and every reference.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

INSTANCES = Path(__file__).resolve().parents[2] / "instances"  # the repository's shipped sets


def _sets(cells: Sequence[tuple[str, str]]) -> list[Path]:
    return [d for f, v in cells for d in sorted((INSTANCES / f"{f}.{v}").glob("*"))
            if (d / "manifest.json").is_file()]


def section(rows: Sequence[tuple[str, str, str]], quick: bool) -> str:
    """Markdown for ``rows`` = (row label, formulation, variant suffix): the A* variant is
    ``astar-<suffix>``, the NMPC ``nmpc-<suffix>`` (the table's own), RTI the same NMPC
    with ``solver = rti``."""
    from mpctrack.experiments.compare import CompareOptions, compare
    from mpctrack.experiments.compare_report import summary
    from mpctrack.experiments.report import markdown_table
    from mpctrack.reproduce.stats import paired_verdict

    use = rows[:1] if quick else rows
    opts = (CompareOptions(repeats=1, multistart=0, astar_b_max=7) if quick else
            CompareOptions(repeats=1))
    out = ["### Solvers on identical instances", ""]
    found = False
    findings: list[str] = []
    failed: list[str] = []
    table_rows = []
    for label, form, suffix in use:
        sets = _sets([(form, f"astar-{suffix}")])
        if not sets:
            continue
        found = True
        a, n, r = f"astar-{suffix}", f"nmpc-{suffix}", f"nmpc-{suffix}[solver=rti]"
        df = compare(sets, [a, n, r], None, opts)
        failed += df.attrs.get("failures", [])
        if not len(df):
            continue
        for s in summary(df).itertuples():
            table_rows.append([label, s.cost_variant, s.solver, str(s.n), _f(s.gap_mean),
                               f"{100 * s.within_1pct:.0f} %", f"{100 * s.failures:.0f} %",
                               _f(s.time_med_ms)])
        for cv, g in df.groupby("cost_variant", sort=False):
            cost = {p: g[g["planner"] == p].sort_values("instance")["cost"].to_numpy(float)
                    for p in (a, n, r)}
            for text, ours, theirs in ((f"NMPC ≤ A* on J_p ({label}, {cv} cost)", n, a),
                                       (f"converged NMPC ≤ RTI on J_p ({label}, {cv} cost)",
                                        n, r)):
                if len(cost[ours]) != len(cost[theirs]):  # a solver failed as a whole
                    findings.append(f"- ≈ {text}: not measured (a solver failed, below)")
                    continue
                v = paired_verdict(cost[ours], cost[theirs], "lower")
                findings.append(f"- {v.symbol} {text}: Δ = {_f(v.diff)} "
                                f"[{_f(v.low)}, {_f(v.high)}], n = {v.n} instances, {v.method}")
    if not found:
        return "\n".join(out + [f"(no shipped instance sets under {INSTANCES}: run `mpctrack "
                                "instances --shipped`)", ""])
    out += ["Every solver's exact J_p (eq. 5.11) on the same frozen decision points of the "
            "row's A* closed loop (cold solves); gap against the certified reference (see "
            "`mpctrack compare`). Solver findings are decided here, paired over the "
            "instances (Δ = mean J_p difference, positive when the finding holds).", "",
            markdown_table(["row", "cost", "solver", "n", "gap mean", "within 1 %",
                            "failures", "time med ms"], table_rows), "", *findings, ""]
    if failed:
        out += ["Failed solver runs:", "", *[f"- {m}" for m in failed], ""]
    return "\n".join(out)


def _f(v: Any) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3g}"


def derive_with(rows: Sequence[tuple[str, str, str]], quick_duration: float | None
                ) -> Callable[[Any], str]:
    """A ``TableSpec.derive`` hook: the section, quick when the table's runs were quick."""
    def derive(samples: Any) -> str:
        durations = {d for key in samples for d in samples.values(key, "duration_s")
                     if d == d}
        quick = quick_duration is not None and durations == {quick_duration}
        return section(rows, quick)
    return derive


__all__ = ["derive_with", "section"]
