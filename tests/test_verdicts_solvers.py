"""The solver findings of the table-5.x reports ("NMPC ≤ A*", "converged NMPC ≤ RTI" on J_p,
paired over identical instances), both ways and at the 5 % threshold, on hand-built
compare results (issue 27): ``mpctrack.experiments.compare.compare`` is replaced by one
returning the per-instance frame of :func:`compare_report.gaps` on constructed lines, so
the section's findings, table and failure lines are checked without solving anything."""

from __future__ import annotations

import json

import numpy as np
import pytest
import verdict_samples as vs
from scipy import stats

from mpctrack.experiments import compare as compare_mod
from mpctrack.experiments import compare_report
from mpctrack.reproduce import solvers
from mpctrack.reproduce.spec import tables

FORM, SUFFIX, LABEL = "ch5-road-simple", "pred", "Road + target prediction"
A, N, R = "astar-pred", "nmpc-pred", "nmpc-pred[solver=rti]"
ROWS = ((LABEL, FORM, SUFFIX), ("Road + no target prediction", FORM, "none"))


def _lines(costs: dict[str, np.ndarray], cv: str = "thesis") -> list[dict]:
    """compare's raw lines: one reference line (enumeration at 10 + 2·i) and one per
    planner with its J_p per instance (None: failed) and 1 + i ms."""
    n = len(next(iter(costs.values())))
    key = f"set-{cv}"
    out = [{"set_key": key, "set": f"{FORM}.{A}/{cv}", "cost_variant": cv, "mode": "ref",
            "planner": "reference",
            "rows": [{"instance": i, "enum": 10.0 + 2 * i, "enum_b": 5} for i in range(n)]}]
    for p, js in costs.items():
        out.append({"set_key": key, "set": f"{FORM}.{A}/{cv}", "cost_variant": cv,
                    "mode": "cold", "planner": p,
                    "rows": [{"instance": i, "cost": None if j is None else float(j),
                              "time_ms": 1.0 + i, "failure": j is None}
                             for i, j in enumerate(js)]})
    return out


@pytest.fixture
def fake(monkeypatch, tmp_path):
    """Shipped instance sets under tmp_path and a compare returning ``state['lines']``'s
    gaps; records the calls."""
    import pandas as pd

    for suffix in (SUFFIX, "none"):
        d = tmp_path / f"{FORM}.astar-{suffix}" / "thesis"
        d.mkdir(parents=True)
        (d / "manifest.json").write_text(json.dumps({"cost_variant": "thesis"}))
    (tmp_path / f"{FORM}.astar-{SUFFIX}" / "stray").mkdir()  # no manifest: not a set
    monkeypatch.setattr(solvers, "INSTANCES", tmp_path)
    state: dict = {"calls": [], "lines": [], "failures": []}

    def compare(sets, planners, out, opts):
        state["calls"].append(([str(s) for s in sets], list(planners), opts))
        lines, failures = state.get("per_call", {}).get(len(state["calls"]) - 1, (
            state["lines"], state["failures"]))
        df = pd.DataFrame(compare_report.gaps(lines))
        if failures is not None:
            df.attrs["failures"] = list(failures)
        return df
    monkeypatch.setattr(compare_mod, "compare", compare)
    return state


def _finding_line(symbol: str, text: str, d: np.ndarray) -> str:
    """The section's line for paired differences ``d`` (ours − theirs, lower better)."""
    res = stats.ttest_1samp(-d, 0.0)
    ci = res.confidence_interval(0.95)
    f = solvers._f
    return (f"- {symbol} {text}: Δ = {f(float(np.mean(-d)))} [{f(float(ci.low))}, "
            f"{f(float(ci.high))}], n = {len(d)} instances, paired t")


def test_nmpc_below_astar_just_below_alpha_and_rti_just_above(fake) -> None:
    base = np.array([10.0, 12.0, 14.0, 16.0, 18.0])  # = the enumeration reference
    a = base + 1.0
    d_na = -vs.diffs(vs.JUST_BELOW)  # NMPC − A*: significantly lower
    n = a + d_na
    d_nr = -vs.diffs(vs.JUST_ABOVE, noise=vs.NOISE[::-1].copy())
    r = n - d_nr  # NMPC − RTI = d_nr: lower, p just above 5 %
    fake["lines"] = _lines({A: a, N: n, R: r})
    text = solvers.section(ROWS, quick=True)
    lines = text.splitlines()
    assert lines[0] == "### Solvers on identical instances"
    assert _finding_line("✔", f"NMPC ≤ A* on J_p ({LABEL}, thesis cost)", d_na) in lines
    assert _finding_line("≈", f"converged NMPC ≤ RTI on J_p ({LABEL}, thesis cost)",
                         d_nr) in lines
    # quick: the first row only, cheap references; the three solvers on its one set
    assert len(fake["calls"]) == 1
    sets, planners, opts = fake["calls"][0]
    assert sets == [str(solvers.INSTANCES / f"{FORM}.astar-{SUFFIX}" / "thesis")]
    assert planners == [A, N, R]
    assert (opts.repeats, opts.multistart, opts.astar_b_max) == (1, 0, 7)
    # the summary rows: gap to the least of enumeration and every solver's own J_p
    ref = np.minimum.reduce([base, a, n, r])
    gap_a = np.maximum(0.0, (a - ref) / (ref + 1.0))
    row_a = (f"| {LABEL} | thesis | {A} | 5 | {solvers._f(float(gap_a.mean()))} | "
             f"{100 * np.mean(gap_a <= 0.01):.0f} % | 0 % | 3 |")
    assert row_a in lines
    assert "Failed solver runs:" not in text


def test_the_reversed_and_the_full_run(fake) -> None:
    a = np.array([10.0, 12.0, 14.0, 16.0, 18.0])
    d = vs.diffs(vs.JUST_BELOW)  # NMPC − A* > 0: A* significantly lower
    n = a + d
    fake["lines"] = _lines({A: a, N: n, R: n + 5.0})
    text = solvers.section(ROWS, quick=False)
    assert _finding_line("✘", f"NMPC ≤ A* on J_p ({LABEL}, thesis cost)", d) in text
    assert "- ✔ converged NMPC ≤ RTI on J_p" in text  # exactly 5 lower on every instance
    # a full run: every row's sets, every reference (the default options)
    assert len(fake["calls"]) == 2
    assert fake["calls"][0][2] == compare_mod.CompareOptions(repeats=1)
    assert fake["calls"][1][1] == ["astar-none", "nmpc-none", "nmpc-none[solver=rti]"]


def test_a_solver_failing_as_a_whole_is_not_measured(fake) -> None:
    a = np.array([10.0, 12.0, 14.0, 16.0, 18.0])
    fake["lines"] = _lines({A: a, N: a - 1.0})  # RTI missing altogether
    fake["failures"] = ["nmpc-pred[solver=rti] (cold) on somewhere: RuntimeError: boom"]
    text = solvers.section(ROWS, quick=True)
    assert (f"- ≈ converged NMPC ≤ RTI on J_p ({LABEL}, thesis cost): not measured (a solver "
            "failed, below)") in text.splitlines()
    assert "- ✔ NMPC ≤ A* on J_p" in text
    assert text.splitlines()[-3:] == ["Failed solver runs:", "",
                                      "- nmpc-pred[solver=rti] (cold) on somewhere: "
                                      "RuntimeError: boom"]


def test_no_results_and_no_sets(fake, monkeypatch, tmp_path) -> None:
    fake["lines"] = []  # sets, but no result line: no finding and no "no sets" line
    text = solvers.section(ROWS, quick=True)
    assert "(no shipped instance sets" not in text and "NMPC ≤ A*" not in text
    monkeypatch.setattr(solvers, "INSTANCES", tmp_path / "nothing")
    assert solvers.section(ROWS, quick=True) == (
        "### Solvers on identical instances\n\n(no shipped instance sets under "
        f"{tmp_path / 'nothing'}: run `mpctrack instances --shipped`)\n")


def test_derive_is_quick_only_when_every_run_had_the_quick_duration(fake) -> None:
    a = np.array([10.0, 12.0, 14.0, 16.0, 18.0])
    fake["lines"] = _lines({A: a, N: a - 1.0, R: a})

    spec = tables()["table-5.2"]

    def runs(duration):
        return vs.samples(spec, lambda key, seed: {"duration_s": duration(key, seed)})

    derive = solvers.derive_with(ROWS, 150.0)
    first = next(iter(spec.cells))
    derive(runs(lambda key, seed: 150.0 if key != first or seed else float("nan")))
    assert fake["calls"][-1][2].multistart == 0  # quick (a missing duration aside)
    derive(runs(lambda key, seed: 150.0 if key != first or seed else 3600.0))
    assert fake["calls"][-1][2].multistart == 8  # one long run: full
    solvers.derive_with(ROWS, None)(runs(lambda key, seed: 150.0))
    assert fake["calls"][-1][2].multistart == 8


def test_the_whole_section_by_hand(fake) -> None:
    """Two cost variants in the order compare gives them (not sorted), the summary rows
    (within 1 % and failure shares), both findings per variant, the failures of every row."""
    a = np.array([10.0, 12.0, 14.0, 16.0, 18.0])
    thesis = _lines({A: a, N: a, R: a + 1.0}, "thesis")
    for r in thesis[1]["rows"][:3]:  # A* flags 3 of its 5 answers as failures
        r["failure"] = True
    nonflat = _lines({A: a + 1.0, N: a, R: a}, "nonflat")
    fake["per_call"] = {0: (thesis + nonflat, ["first row: x"]),
                        1: ([], ["second row: y"])}
    text = solvers.section(ROWS, quick=False)
    f = solvers._f
    rows = [f"| {LABEL} | thesis | {A} | 5 | 0 | 100 % | 60 % | 3 |",
            f"| {LABEL} | thesis | {N} | 5 | 0 | 100 % | 0 % | 3 |",
            f"| {LABEL} | thesis | {R} | 5 | {f(float(np.mean(1.0 / (a + 1.0))))} | 0 % | 0 % "
            "| 3 |",
            f"| {LABEL} | nonflat | {A} | 5 | {f(float(np.mean(1.0 / (a + 1.0))))} | 0 % | "
            "0 % | 3 |",
            f"| {LABEL} | nonflat | {N} | 5 | 0 | 100 % | 0 % | 3 |",
            f"| {LABEL} | nonflat | {R} | 5 | 0 | 100 % | 0 % | 3 |"]
    assert text == "\n".join([
        "### Solvers on identical instances", "",
        "Every solver's exact J_p (eq. 5.11) on the same frozen decision points of the row's "
        "A* closed loop (cold solves); gap against the certified reference (see `mpctrack "
        "compare`). Solver findings are decided here, paired over the instances (Δ = mean J_p "
        "difference, positive when the finding holds).", "",
        "| row | cost | solver | n | gap mean | within 1 % | failures | time med ms |",
        "|---|---|---|---|---|---|---|---|", *rows, "",
        f"- ≈ NMPC ≤ A* on J_p ({LABEL}, thesis cost): Δ = 0 [0, 0], n = 5 instances, "
        "exact (all pairs equal)",
        f"- ✔ converged NMPC ≤ RTI on J_p ({LABEL}, thesis cost): Δ = 1 [1, 1], n = 5 "
        "instances, exact (all pairs equal)",
        f"- ✔ NMPC ≤ A* on J_p ({LABEL}, nonflat cost): Δ = 1 [1, 1], n = 5 instances, "
        "exact (all pairs equal)",
        f"- ≈ converged NMPC ≤ RTI on J_p ({LABEL}, nonflat cost): Δ = 0 [0, 0], n = 5 "
        "instances, exact (all pairs equal)", "",
        "Failed solver runs:", "", "- first row: x", "- second row: y", ""])


def test_rows_without_sets_or_results_are_skipped_not_the_end(fake, tmp_path) -> None:
    """A row with no shipped set, or whose compare returned nothing, does not stop the
    rows after it; a frame without a failures list is no failure."""
    a = np.array([10.0, 12.0, 14.0, 16.0, 18.0])
    rows = (("no sets", "ch5-nowhere", "pred"), ("empty", FORM, "none"), ROWS[0])
    fake["per_call"] = {0: ([], None), 1: (_lines({A: a, N: a - 1.0, R: a}), None)}
    text = solvers.section(rows, quick=False)
    assert len(fake["calls"]) == 2
    assert f"- ✔ NMPC ≤ A* on J_p ({LABEL}, thesis cost)" in text
    assert "Failed solver runs:" not in text


def test_nmpc_failing_as_a_whole_leaves_both_findings_unmeasured(fake) -> None:
    a = np.array([10.0, 12.0, 14.0, 16.0, 18.0])
    fake["lines"] = _lines({A: a, R: a})
    lines = solvers.section(ROWS, quick=True).splitlines()
    for text in ("NMPC ≤ A*", "converged NMPC ≤ RTI"):
        assert (f"- ≈ {text} on J_p ({LABEL}, thesis cost): not measured (a solver failed, "
                "below)") in lines


def test_number_format() -> None:
    assert solvers._f(None) == "–" and solvers._f(float("nan")) == "–"
    assert solvers._f(0.012345) == "0.0123" and solvers._f(3) == "3"
