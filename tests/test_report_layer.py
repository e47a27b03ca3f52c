"""The report layer (issue 18): the "ours" column is the mean ± 95% CI of the stored runs,
the thesis column never feeds it nor the findings, and the findings checks reach their
verdict both ways on inputs whose verdict is known. References computed here."""

from __future__ import annotations

import inspect
import math
import statistics

import pytest

from mpctrack.reproduce.spec import Cell, Samples, TableSpec, paired_check, render_table, tables
from mpctrack.reproduce.stats import HOLDS, REVERSED, Verdict

T_975_2 = 4.302652729911275  # Student t quantile 0.975 with 2 degrees of freedom (tables)

ROWS, COLS = ("r1", "r2"), ("A", "B")


def _spec(thesis_scale: float = 1.0) -> TableSpec:
    cells = {(r, c): Cell(f"form-{r}", f"plan-{c}",
                          {"vis_loss_s": thesis_scale * 777.7, "visibility_ratio": 0.123})
             for r in ROWS for c in COLS}
    check = paired_check(("r1", "A"), ("r1", "B"), "vis_loss_s", "lower",
                         "A loses less ({ours:.1f} vs {theirs:.1f})")
    return TableSpec(name="t", title="t", thesis_ref="none", metrics=("vis_loss_s",
                     "visibility_ratio"), rows=ROWS, columns=COLS, cells=cells, seeds=3,
                     checks=(check,))


def _records(shift: float = 0.0) -> list[dict]:
    out = []
    for i, (r, c) in enumerate([(r, c) for r in ROWS for c in COLS]):
        for seed, v in enumerate((10.0, 14.0, 21.0)):
            loss = v + 5.0 * i + (shift if c == "A" else 0.0) + 0.1 * seed * (c == "A")
            out.append({"formulation": f"form-{r}", "planner": f"plan-{c}", "seed": seed,
                        "metrics": {"vis_loss_s": loss, "visibility_ratio": 0.5 + 0.01 * seed
                                    + 0.02 * i}})
    return out


def _ours(text: str, metric_header: str) -> list[list[str]]:
    """The table of ``metric_header``: the rows' cells, thesis and ours alternating."""
    lines = text.splitlines()
    start = next(i for i, x in enumerate(lines) if x.startswith(f"| {metric_header} |"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def test_ours_is_the_mean_and_interval_of_the_stored_runs() -> None:
    records = _records()
    text = render_table(_spec(), records, quick=False)
    for row in _ours(text, "loss (s)"):
        r = row[0]
        for j, c in enumerate(COLS):
            vals = [x["metrics"]["vis_loss_s"] for x in records
                    if x["formulation"] == f"form-{r}" and x["planner"] == f"plan-{c}"]
            mean = statistics.fmean(vals)
            half = T_975_2 * statistics.stdev(vals) / math.sqrt(3)
            assert row[1 + 2 * j] == "777.7"  # the thesis column
            assert row[2 + 2 * j] == f"{mean:.1f} ± {half:.1f}"
    for row in _ours(text, "τ_vis"):
        r = row[0]
        for j, c in enumerate(COLS):
            vals = [x["metrics"]["visibility_ratio"] for x in records
                    if x["formulation"] == f"form-{r}" and x["planner"] == f"plan-{c}"]
            mean = statistics.fmean(vals)
            half = T_975_2 * statistics.stdev(vals) / math.sqrt(3)
            assert row[1 + 2 * j] == "12.3%"
            assert row[2 + 2 * j] == f"{100 * mean:.1f}% ± {100 * half:.1f}"


def test_the_thesis_column_feeds_neither_ours_nor_the_findings() -> None:
    records = _records()
    a = render_table(_spec(1.0), records, quick=False)
    b = render_table(_spec(0.5), records, quick=False)
    ours_a = [row[2::2] for row in _ours(a, "loss (s)")]
    ours_b = [row[2::2] for row in _ours(b, "loss (s)")]
    assert ours_a == ours_b
    assert [row[1::2] for row in _ours(b, "loss (s)")][0] == ["388.9", "388.9"]
    findings = lambda t: [x for x in t.splitlines() if x.startswith("- ")]  # noqa: E731
    assert findings(a) == findings(b) and findings(a)


def test_the_findings_line_follows_the_runs_both_ways() -> None:
    """A clearly better cell A gives ✔, a clearly worse one ✘ (paired over the seeds)."""
    better = render_table(_spec(), _records(shift=-20.0), quick=False)
    worse = render_table(_spec(), _records(shift=+20.0), quick=False)
    line = lambda t: next(x for x in t.splitlines() if "A loses less" in x)  # noqa: E731
    assert line(better).startswith(f"- {HOLDS}")
    assert line(worse).startswith(f"- {REVERSED}")


def _paired_checks():
    for name, spec in tables().items():
        for k, check in enumerate(spec.checks):
            cv = inspect.getclosurevars(check).nonlocals
            if {"ours", "theirs", "metric", "better"} <= set(cv):
                yield pytest.param(spec, check, cv, id=f"{name}-{k}")


@pytest.mark.parametrize("spec,check,cv", list(_paired_checks()))
def test_every_paired_finding_reaches_both_verdicts(spec, check, cv) -> None:
    """Each registered paired finding, fed runs where ``ours`` is clearly better on its
    metric (and then clearly worse) on every seed, holds (and then is reversed)."""
    def samples(sign: float) -> Samples:
        recs = []
        for key, cell in spec.cells.items():
            for seed in range(4):
                base = 50.0 + 3.0 * seed
                if key == cv["ours"]:
                    step = 10.0 + seed if cv["better"] == "higher" else -10.0 - seed
                    base += sign * step
                recs.append({"formulation": cell.formulation, "planner": cell.planner,
                             "seed": seed, "metrics": {cv["metric"]: base}})
        return Samples(spec, recs)

    _, holds = check(samples(+1.0))
    _, reversed_ = check(samples(-1.0))
    assert isinstance(holds, Verdict) and holds.symbol == HOLDS
    assert isinstance(reversed_, Verdict) and reversed_.symbol == REVERSED
