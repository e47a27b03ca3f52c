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
