"""The table runner's verdict and formatting paths, by hand (issue 27): what a check reads
(Samples: means, per-seed values, pairing by seed), the finding lines it prints for every
kind of answer, and a table's overall verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from mpctrack.reproduce.spec import Cell, Samples, TableSpec, findings, overall, paired_check
from mpctrack.reproduce.stats import paired_verdict

VIS = "visibility_ratio"


def _spec(checks=(), **kw) -> TableSpec:
    cells = {("r", "a"): Cell("ch4-static", "spiral"), ("r", "b"): Cell("ch4-static", "circle")}
    return TableSpec(name="t", title="t", thesis_ref="-", metrics=(VIS,), rows=("r",),
                     columns=("a", "b"), cells=cells, checks=tuple(checks), **kw)


def _records(values: dict[str, list], extra: dict | None = None) -> list[dict]:
    return [{"formulation": "ch4-static", "planner": p, "seed": s,
             "metrics": {VIS: v, **(extra or {})}} for p, vals in values.items()
            for s, v in enumerate(vals) if v is not None]


A = [0.70, 0.52, 0.61, 0.83, 0.44]
D = np.array([0.012, 0.031, 0.005, 0.022, 0.018])
B = list(np.array(A) - D)


def test_samples_means_values_and_pairing() -> None:
    recs = _records({"spiral": [0.5, float("nan"), 0.7, None], "circle": [0.4, 0.6, 0.3]})
    recs.append({"formulation": "ch4-static", "planner": "spiral", "seed": 5,
                 "metrics": {VIS: "n/a"}})
    s = Samples(_spec(), recs)
    assert s[("r", "a")][VIS] == pytest.approx(0.6)  # finite numbers only
    assert s.seeds(("r", "a")) == [0, 1, 2, 5]
    v = s.values(("r", "a"), VIS)
    assert v[0] == 0.5 and math.isnan(v[1]) and v[2] == 0.7 and math.isnan(v[3])
    assert s.values(("r", "b"), VIS, [2, 0, 9])[:2] == [0.3, 0.4]
    assert math.isnan(s.values(("r", "b"), VIS, [9])[0])
    assert len(s) == 2 and set(s) == {("r", "a"), ("r", "b")}
    # paired over the seeds both ran (0, 1, 2; 1 is NaN on one side and dropped)
    assert s.paired(("r", "a"), ("r", "b"), VIS, "higher").n == 2


def test_paired_scales_theirs_and_knows_deterministic_tables() -> None:
    s = Samples(_spec(), _records({"spiral": A, "circle": B}))
    v = s.paired(("r", "a"), ("r", "b"), VIS, "higher", scale_theirs=0.5)
    assert v == paired_verdict(A, [0.5 * b for b in B], "higher")
    v = s.paired(("r", "b"), ("r", "a"), VIS, "lower")
    assert v.symbol == "✔" and v.diff == pytest.approx(float(D.mean()))
    det = Samples(_spec(deterministic=True), _records({"spiral": [0.7], "circle": [0.5]}))
    v = det.paired(("r", "a"), ("r", "b"), VIS, "higher")
    assert (v.symbol, v.n, v.decided) == ("✔", 1, True)
    und = Samples(_spec(), _records({"spiral": [0.7], "circle": [0.5]}))
    assert und.paired(("r", "a"), ("r", "b"), VIS, "higher").decided is False


def test_statuses_are_summed_over_seeds() -> None:
    recs = _records({"spiral": [0.5, 0.6], "circle": [0.4]})
    recs[0]["statuses"] = {"ok": 3, "fallback": 1}
    recs[1]["statuses"] = {"ok": 2}
    s = Samples(_spec(), recs)
    assert s.statuses(("r", "a")) == {"ok": 5, "fallback": 1}
    assert s.statuses(("r", "b")) == {}


def _line(check, recs, quick=False) -> tuple[str, str]:
    spec = _spec([check])
    (out,) = findings(spec, Samples(spec, recs), quick)
    return out


def test_finding_lines_for_each_verdict() -> None:
    check = paired_check(("r", "a"), ("r", "b"), VIS, "higher", "a above b ({ours:.3f} vs "
                         "{theirs:.3f})")
    sym, line = _line(check, _records({"spiral": A, "circle": B}))
    res = stats.ttest_1samp(D, 0.0)
    ci = res.confidence_interval(0.95)
    assert sym == "✔"
    assert line == (f"- ✔ holds: a above b ({np.mean(A):.3f} vs {np.mean(B):.3f}) "
                    f"(Δ {D.mean():+.3g} [{ci.low:+.3g}, {ci.high:+.3g}], p {res.pvalue:.2g}, "
                    "n 5, paired t)")
    sym, line = _line(check, _records({"spiral": B, "circle": A}))
    assert sym == "✘" and line.startswith("- ✘ reversed: a above b (")
    noisy = list(np.array(B) + np.array([0.05, -0.05, 0.04, -0.03, 0.0]))
    sym, line = _line(check, _records({"spiral": A, "circle": noisy}))
    assert sym == "≈" and line.startswith("- ≈ not significant: a above b (")
    sym, line = _line(check, _records({"spiral": A[:2], "circle": B[:2]}), quick=True)
    assert sym == "–"
    assert line == (f"- – quick run: too small to decide (n = 2), no verdict: a above b "
                    f"({np.mean(A[:2]):.3f} vs {np.mean(B[:2]):.3f}) "
                    f"(Δ {D[:2].mean():+.3g})")


def test_finding_lines_for_other_answers() -> None:
    recs = _records({"spiral": A, "circle": B})
    assert _line(lambda s: ("by means", True), recs) == (
        "✔", "- ✔ by means, untested: by means")
    assert _line(lambda s: ("by means", False), recs) == (
        "✘", "- ✘ by means, untested: by means")
    assert _line(lambda s: ("a symbol", "≈"), recs) == ("≈", "- ≈ not significant: a symbol")
    assert _line(lambda s: ("odd", "?!"), recs) == ("?!", "- ?! ?: odd")

    def missing(s):
        return "x", s[("r", "nowhere")]
    assert _line(missing, recs) == ("·", "- · could not be decided (check could not run: "
                                         "('r', 'nowhere'))")

    def bad(s):
        raise ValueError("unpaired")
    assert _line(bad, recs) == ("·", "- · could not be decided (check could not run: "
                                     "unpaired)")

    def nan_diff(s):
        return "empty", paired_verdict([], [], "higher")
    assert _line(nan_diff, recs) == ("–", "- – too small to decide (n = 0), no verdict: "
                                          "empty (Δ –)")


@pytest.mark.parametrize("symbols,expected", [
    (["✔", "✔"], "✔"), (["✔", "≈"], "≈"), (["≈", "✔", "✘"], "✘"), (["✘"], "✘"),
    (["–", "✔"], "✔"), (["–", "·"], "–"), (["·"], "–"), ([], ""), (["–", "≈"], "≈")])
def test_a_tables_overall_verdict(symbols, expected) -> None:
    assert overall(symbols) == expected


def test_cell_values_clipped_to_the_metrics_range() -> None:
    from mpctrack.reproduce.spec import _fmt_clipped

    assert _fmt_clipped("visibility_ratio", 0.5, 0.1) == "50.0% ± 10.0"  # inside [0, 1]
    assert _fmt_clipped("visibility_ratio", 0.95, 0.1) == "95.0% [85.0, 100.0]"
    assert _fmt_clipped("visibility_ratio", 0.05, 0.1) == "5.0% [0.0, 15.0]"
    assert _fmt_clipped("visibility_ratio", 0.5, float("nan")) == "50.0%"  # one seed
    assert _fmt_clipped("visibility_ratio", float("nan"), 0.1) == "–"
    assert _fmt_clipped("vis_loss_s", 3.0, 5.0) == "3.0 [0.0, 8.0]"  # seconds ≥ 0
    assert _fmt_clipped("vis_loss_s", 3.0, 2.0) == "3.0 ± 2.0"
    assert _fmt_clipped("min_nfz_clearance_m", -1.0, 3.0) == "-1.0 ± 3.0"  # no range


def test_cells_left_out_of_a_quick_run() -> None:
    spec = _spec(quick_columns=("a",))
    recs = _records({"spiral": A, "circle": B})
    s = Samples(spec, recs, quick=True)
    assert s.quick is True and Samples(spec, recs).quick is False
    assert s.has(("r", "a")) and not s.has(("r", "b"))
    with pytest.raises(LookupError) as err:
        s[("r", "b")]
    assert err.value.args[0] == ("r", "b")
    assert Samples(spec, recs)[("r", "b")][VIS] == pytest.approx(float(np.mean(B)))
    check = paired_check(("r", "a"), ("r", "b"), VIS, "higher", "a above b")
    spec = _spec([check, check], quick_columns=("a",))
    lines = [line for _, line in findings(spec, Samples(spec, recs, quick=True), quick=True)]
    assert lines == ["- · quick run: not decided, cell r / b is left out of the quick run"] * 2
    lines = [line for _, line in findings(spec, Samples(spec, recs))]  # not quick: decided
    assert lines[0].startswith("- ✔ holds: a above b (Δ ")


def test_a_cell_without_runs_and_a_record_without_a_seed() -> None:
    recs = [{"formulation": "ch4-static", "planner": "spiral", "metrics": {VIS: 0.5}}]
    s = Samples(_spec(), recs)
    assert s.seeds(("r", "a")) == [0]
    with pytest.raises(KeyError, match=r"no runs for cell \('r', 'b'\)"):
        s[("r", "b")]
    assert s.statuses(("r", "nowhere")) == {}


def test_pairs_are_the_seeds_both_cells_ran() -> None:
    recs = _records({"spiral": A[:4], "circle": B})  # circle has one more seed
    v = Samples(_spec(), recs).paired(("r", "a"), ("r", "b"), VIS, "higher")
    assert v == paired_verdict(A[:4], B[:4], "higher")


def test_every_check_is_reported_after_one_fails() -> None:
    recs = _records({"spiral": A, "circle": B})
    ok = paired_check(("r", "a"), ("r", "b"), VIS, "higher", "fine")

    def bad(s):
        raise KeyError("x")
    spec = _spec([bad, ok])
    out = findings(spec, Samples(spec, recs))
    assert [sym for sym, _ in out] == ["·", "✔"]


def test_deterministic_quick_runs_shorter_than_the_full_run_decide_nothing() -> None:
    recs = _records({"spiral": [0.7], "circle": [0.5]})
    check = paired_check(("r", "a"), ("r", "b"), VIS, "higher", "a above b")

    def line(quick, **kw):
        spec = _spec([check], deterministic=True, **kw)
        return findings(spec, Samples(spec, recs), quick)[0]

    sym, text = line(True, quick_duration=100.0, duration=600.0)
    assert sym == "–" and text.startswith("- – quick run: too short to decide (100 s runs")
    assert "at 600 s is the answer" in text and text.endswith("no verdict: a above b (Δ +0.2)")
    sym, text = line(True, quick_duration=100.0)
    assert sym == "–" and "at the formulations' own duration is the answer" in text
    for quick, kw in ((False, dict(quick_duration=100.0, duration=600.0)),
                      (True, dict(quick_duration=600.0, duration=600.0)),
                      (True, dict(duration=600.0))):
        sym, text = line(quick, **kw)
        assert sym == "✔" and text.startswith(("- ✔ holds: a above b", "- ✔ holds: a above")), kw
    spec = _spec([check], quick_duration=100.0, duration=600.0)  # seeded runs: n decides
    sym, text = findings(spec, Samples(spec, _records({"spiral": A, "circle": B})), True)[0]
    assert sym == "✔"


def test_findings_are_not_a_quick_runs_by_default() -> None:
    check = paired_check(("r", "a"), ("r", "b"), VIS, "higher", "a above b")
    spec = _spec([check])
    (_, line), = findings(spec, Samples(spec, _records({"spiral": A[:2], "circle": B[:2]})))
    assert line.startswith("- – too small to decide (n = 2), no verdict: a above b")
