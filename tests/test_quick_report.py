"""The main job's report (issue 25, items 1-2): summary and contents first, tables in
thesis order, no verdict on fewer than 3 paired seeds unless the runs are deterministic
(and then without a p-value), the quick run's rows and columns, progress in every phase,
the end summary, and the figures drawn from the table's own runs."""

from __future__ import annotations

import io
import re

import pytest

from mpctrack.reproduce import runner
from mpctrack.reproduce.spec import (
    _TABLES,
    Cell,
    TableSpec,
    overall,
    register_table,
    render_table,
    run_tables,
    table_jobs,
    tables,
)

VIS = "visibility_ratio"


def _spec(**kw) -> TableSpec:
    base = dict(name="table-q", title="quick check", thesis_ref="none", metrics=(VIS,),
                rows=("a", "b"), columns=("x", "y"),
                cells={("a", "x"): Cell("f1", "p1", {VIS: 0.9}), ("b", "x"): Cell("f1", "p2"),
                       ("a", "y"): Cell("f2", "p1"), ("b", "y"): Cell("f2", "p2")},
                checks=(lambda s: ("a above b", s.paired(("a", "x"), ("b", "x"), VIS,
                                                         "higher")),),
                seeds=5, quick_seeds=2)
    base.update(kw)
    return TableSpec(**base)


def _records(seeds: int, gap: float = 0.2) -> list[dict]:
    out = []
    for s in range(seeds):
        for f in ("f1", "f2"):
            for p, v in (("p1", 0.7 + gap + 0.01 * s), ("p2", 0.7 - 0.02 * s * s)):
                out.append({"formulation": f, "planner": p, "seed": s, "metrics": {VIS: v}})
    return out


def test_no_verdict_below_three_paired_seeds():
    two = render_table(_spec(), _records(2), quick=True)
    assert "- – quick run: too small to decide (n = 2), no verdict: a above b" in two
    lines = [x for x in two.splitlines() if x.startswith("- ")]
    assert len(lines) == 1 and not re.search(r"✔|✘|≈|, p ", lines[0])
    three = render_table(_spec(), _records(3), quick=False)
    assert re.search(r"- ✔ holds: a above b \(Δ \+\S+ \[.*\], p [\d.e-]+, n 3, paired t\)",
                     three), three


def test_deterministic_runs_give_their_answer_without_a_p_value():
    text = render_table(_spec(deterministic=True), _records(1), quick=False)
    assert "- ✔ holds: a above b (deterministic: one run is the answer, Δ +0.2)" in text
    # a quick run of deterministic runs shorter than the full ones answers nothing
    short = render_table(_spec(deterministic=True, quick_duration=60.0, duration=600.0),
                         _records(1), quick=True)
    assert "too short to decide (60 s runs; deterministic, so the full run at 600 s is the " \
        "answer), no verdict: a above b" in short
    assert not any(x.startswith("- ✔") for x in short.splitlines())


def test_quick_rows_and_columns_leave_cells_out_and_say_so():
    spec = _spec(quick_columns=("x",), checks=(
        lambda s: ("a at y", s.paired(("a", "y"), ("b", "y"), VIS, "higher")),))
    assert {k for k in spec.cells_of(True)} == {("a", "x"), ("b", "x")}
    assert spec.cells_of(False) == dict(spec.cells)
    text = render_table(spec, _records(3), quick=True)
    assert "Quick run: 1 of 2 columns (y) left out" in text
    assert "- · quick run: not decided, cell a / y is left out of the quick run" in text
    assert "y ours" not in text
    with pytest.raises(ValueError, match="quick_rows"):
        _spec(quick_rows=("nope",))


def test_overall_verdict_of_a_table():
    assert overall(["✔", "✔", "–"]) == "✔"
    assert overall(["✔", "≈"]) == "≈"
    assert overall(["✔", "✘", "≈"]) == "✘"
    assert overall(["–", "·"]) == "–"
    assert overall([]) == ""


def test_tables_in_thesis_order_then_ours():
    names = list(tables())
    ours = [n for n, s in tables().items() if s.ours]
    assert {"prelim-5.5", "robustness", "table-4.1-dmax"} <= set(ours)
    assert names[-len(ours):] == ours  # ours after every thesis table
    thesis = names[:-len(ours)]
    assert thesis[:3] == ["table-4.1", "table-4.2", "table-4.4.3-flight-test"]
    assert thesis.index("table-5.5") < thesis.index("table-6.1") < thesis.index("table-6.4")


def test_quick_run_touches_every_table_within_its_size():
    """Every table has quick runs; the distinct quick runs stay what was measured to fit
    300 CPU-s (263 runs, 37,110 simulated seconds at this commit)."""
    jobs: dict = {}
    for name, spec in tables().items():
        mine = table_jobs(spec, quick=True)
        assert mine, f"{name}: no quick run"
        jobs.update(dict.fromkeys(mine))
    assert len(jobs) <= 280


def test_progress_lines_without_a_terminal():
    now = [0.0]
    out = io.StringIO()  # not a TTY: plain lines, at most every 5 s, and at the end
    bar = runner.Phase("runs", 4, stream=out, clock=lambda: now[0], ticker=False)
    for t in (1.0, 6.0, 7.0, 12.0):
        now[0] = t
        bar.tick(what="f · p")
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines == ["[mpctrack] runs 2/4, elapsed 0:06, ETA 0:06 (f · p)",
                     "[mpctrack] runs 4/4, elapsed 0:12, ETA 0:00 (f · p)"]

    class NoWidth(io.StringIO):  # a terminal without columns (some CI logs)
        def isatty(self) -> bool:
            return True

    assert runner._columns(NoWidth()) == 0
    quiet = io.StringIO()
    runner.Phase("x", 3, enabled=False, stream=quiet).tick()
    assert quiet.getvalue() == ""


def test_runner_report_opens_with_summary_and_contents(tmp_path):
    spec = TableSpec(
        name="table-test-q", title="runner check", thesis_ref="none", metrics=(VIS,),
        rows=("arcs", "aim"), columns=("arena",),
        cells={("arcs", "arena"): Cell("demo-arena", "random-arcs", {VIS: 0.5}),
               ("aim", "arena"): Cell("demo-arena", "target-aim", {VIS: 0.9})},
        seeds=2, quick_seeds=2, quick_duration=15.0,
        checks=(lambda s: ("aim above arcs", s.paired(("aim", "arena"), ("arcs", "arena"),
                                                      VIS, "higher")),),
        figures=lambda out, quick: [runner_figure(out)])
    register_table(spec)
    try:
        text, failures = run_tables(["table-test-q"], True, tmp_path, executor="serial",
                                    progress=False)
    finally:
        _TABLES.pop("table-test-q")
    assert not failures
    assert text.startswith("# mpctrack reproduce (quick)")
    assert text.index("## Summary") < text.index("## Contents") < text.index("## table-test-q")
    assert "| [table-test-q](#table-test-q) | – | – 1 | arcs / arena: τ_vis: thesis 50.0%, " \
        "ours " in text
    assert "(15 s quick runs) |" in text
    assert "too small to decide (n = 2)" in text
    # the figure drew the table's own seed-0 run (its log), not a re-simulation
    assert (tmp_path / "logs" / "demo-arena--target-aim--seed0.npz").is_file()
    assert "*figure of this table's run (seed 0, 15 s)*" in text
    end = runner.end_summary(text, tmp_path)
    assert end.splitlines()[0] == f"report: {tmp_path / 'report.md'}"
    assert "table-test-q" in end and len(end.splitlines()) <= 12


def runner_figure(out):
    run, how = runner.figure_run(out, "demo-arena", "target-aim", 15.0)
    assert run.metrics["duration_s"] == 15.0
    from mpctrack.experiments import plots

    return plots.save(plots.trajectory(run).figure, out / "aim.png"), f"figure of {how}"
