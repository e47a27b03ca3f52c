"""A two-instance, two-solver ``mpctrack compare`` computed by hand (issue 27): the
reference each instance gets and from where, every gap, the within-1 % shares, the shifted
geometric mean, the failure, NFZ and time columns, the profiles' data, the per-set line of
the report, through compare_report's public functions on hand-built result lines.

Set ``S`` (cost "thesis"), solvers P and Q, cold:

* instance 0: enumeration (b = 5) 4.0, A* (b = 7) 3.0, multistart NLP 3.5 → J_ref = 3.0 from
  ``astar(b=7)`` (certified, proven); P 3.03: gap 0.03/4 = 0.0075 (within 1 %); Q 3.2: gap
  0.2/4 = 0.05;
* instance 1: enumeration (b = 5) 2.0, no A*, multistart 1.5 → certified 1.5; Q 1.2 beats
  it, so J_ref = 1.2 from Q (not proven); Q's gap 0, P failed (gap ∞).

A second set ``T`` (cost "nonflat") with one instance whose reference is 0 shows that
references never leak across sets.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from mpctrack.experiments.compare_report import (
    fastest_lines,
    gaps,
    profiles,
    render,
    summary,
)


def _lines() -> list[dict]:
    ref_s = {"set_key": "kS", "set": "S", "cost_variant": "thesis", "mode": "ref",
             "planner": "reference",
             "rows": [{"instance": 0, "enum": 4.0, "enum_b": 5, "astar": 3.0, "astar_b": 7,
                       "multistart": 3.5},
                      {"instance": 1, "enum": 2.0, "enum_b": 5, "astar": None, "astar_b": None,
                       "multistart": 1.5}]}

    def solver(p, rows, key="kS", s="S", cv="thesis", mode="cold"):
        return {"set_key": key, "set": s, "cost_variant": cv, "mode": mode, "planner": p,
                "rows": rows}
    p = solver("P", [{"instance": 0, "cost": 3.03, "time_ms": 2.0, "nfz_violation_m": 0.3},
                     {"instance": 1, "cost": None, "time_ms": 4.0, "failure": True}])
    q = solver("Q", [{"instance": 0, "cost": 3.2, "time_ms": 1.0},
                     {"instance": 1, "cost": 1.2, "time_ms": 1.0}])
    ref_t = {"set_key": "kT", "set": "T", "cost_variant": "nonflat", "mode": "ref",
             "planner": "reference",
             "rows": [{"instance": 0, "enum": 0.0, "enum_b": 4, "multistart": None}]}
    pt = solver("P", [{"instance": 0, "cost": 0.5, "time_ms": 3.0}], "kT", "T", "nonflat")
    qt = solver("Q", [{"instance": 0, "cost": 0.0, "time_ms": 5.0}], "kT", "T", "nonflat")
    return [ref_s, p, q, ref_t, pt, qt]


@pytest.fixture
def df() -> pd.DataFrame:
    return pd.DataFrame(gaps(_lines()))


def _row(df: pd.DataFrame, s: str, planner: str, i: int) -> dict:
    sel = df[(df["set"] == s) & (df["planner"] == planner) & (df["instance"] == i)]
    assert len(sel) == 1
    return sel.iloc[0].to_dict()


def test_references_and_gaps_by_hand(df: pd.DataFrame) -> None:
    assert len(df) == 6
    p0, q0 = _row(df, "S", "P", 0), _row(df, "S", "Q", 0)
    for r in (p0, q0):
        assert (r["ref"], r["ref_source"], r["ref_certified"]) == (3.0, "astar(b=7)", 3.0)
        assert r["ref_proven"] is True and r["ref_proven_b"] == 7 and r["zero_ref"] is False
    assert p0["gap"] == pytest.approx(0.03 / 4.0, rel=1e-12)
    assert q0["gap"] == pytest.approx(0.2 / 4.0, rel=1e-12)
    assert p0["nfz_violation_m"] == 0.3 and p0["failure"] is False
    p1, q1 = _row(df, "S", "P", 1), _row(df, "S", "Q", 1)
    for r in (p1, q1):
        assert (r["ref"], r["ref_source"], r["ref_certified"]) == (1.2, "Q", 1.5)
        assert r["ref_proven"] is False and r["ref_proven_b"] == 5  # no A*: the enumeration's b
    assert q1["gap"] == 0.0
    assert p1["gap"] == math.inf and p1["failure"] is True and pd.isna(p1["cost"])
    # set T: its own reference (enumeration 0), not S's
    pt, qt = _row(df, "T", "P", 0), _row(df, "T", "Q", 0)
    assert (pt["ref"], pt["ref_source"], pt["zero_ref"]) == (0.0, "enum(b=4)", True)
    assert pt["gap"] == pytest.approx(0.5) and qt["gap"] == 0.0
    assert pt["cost_variant"] == "nonflat"


def test_the_gap_shift_and_a_tie_with_the_certified_reference() -> None:
    lines = _lines()
    lines[2]["rows"][0]["cost"] = 3.0  # Q ties A* on instance 0: the certified source stays
    d = pd.DataFrame(gaps(lines, shift=2.0))
    q0, p0 = _row(d, "S", "Q", 0), _row(d, "S", "P", 0)
    assert q0["ref_source"] == "astar(b=7)" and q0["gap"] == 0.0
    assert p0["gap"] == pytest.approx(0.03 / 5.0, rel=1e-12)  # (3.03 − 3)/(3 + 2)
    # a solver a hair below the reference (within 1e-12) does not replace it either
    lines[2]["rows"][0]["cost"] = 3.0 - 1e-13
    assert _row(pd.DataFrame(gaps(lines)), "S", "Q", 0)["ref_source"] == "astar(b=7)"
    lines[2]["rows"][0]["cost"] = 2.9  # below: Q sets it
    q0 = _row(pd.DataFrame(gaps(lines)), "S", "Q", 0)
    assert (q0["ref"], q0["ref_source"], q0["ref_certified"]) == (2.9, "Q", 3.0)
    # a warm run is labelled apart
    lines.append({**lines[1], "mode": "warm",
                  "rows": [{"instance": 0, "cost": 2.5, "time_ms": 1.0}]})
    d = pd.DataFrame(gaps(lines))
    assert set(d[(d["set"] == "S") & (d["instance"] == 0)]["ref_source"]) == {"P (warm)"}


def test_summary_by_hand(df: pd.DataFrame) -> None:
    s = summary(df).set_index(["set", "solver"])
    assert list(s.index) == [("S", "P"), ("S", "Q"), ("T", "P"), ("T", "Q")]
    p, q = s.loc[("S", "P")], s.loc[("S", "Q")]
    assert p["n"] == 2 and q["n"] == 2
    # within 1 %: gap ≤ 0.01; the mean over the solves that did not fail
    assert q["gap_mean"] == pytest.approx(0.025)
    assert p["within_1pct"] == 0.5 and q["within_1pct"] == 0.5
    # shifted geometric mean, shift 0.01, a failure counted as a gap of 1e6
    assert p["gap_sgm"] == pytest.approx(math.sqrt((0.0075 + 0.01) * (1e6 + 0.01)) - 0.01)
    assert q["gap_sgm"] == pytest.approx(math.sqrt((0.05 + 0.01) * (0.0 + 0.01)) - 0.01)
    assert (p["failures"], q["failures"]) == (0.5, 0.0)
    assert (p["nfz_violations"], q["nfz_violations"]) == (0.5, 0.0)
    assert (p["time_med_ms"], q["time_med_ms"]) == (3.0, 1.0)
    assert p["time_p95_ms"] == pytest.approx(2.0 + 0.95 * 2.0) and q["time_p95_ms"] == 1.0
    assert p["within_per_ms"] == pytest.approx(1 / 6) and q["within_per_ms"] == 0.5
    t = s.loc[("T", "P")]
    assert t["cost_variant"] == "nonflat" and t["gap_sgm"] == pytest.approx(0.5)
    assert t["within_1pct"] == 0.0 and math.isnan(
        summary(df[df["failure"] & (df["set"] == "S")])["gap_mean"].iloc[0])


def test_gap_mean_skips_failures(df: pd.DataFrame) -> None:
    p = summary(df).set_index(["set", "solver"]).loc[("S", "P")]
    assert p["gap_mean"] == pytest.approx(0.0075)


def test_a_zero_sgm_stays_zero() -> None:
    d = pd.DataFrame(gaps(_lines()))
    q = summary(d[d["planner"] == "Q"]).set_index("set").loc["T"]
    assert q["gap_sgm"] == 0.0  # exp(mean(log(0.01))) − 0.01 is 3.5e-18: printed 0
    assert q["gap_mean"] == 0.0 and q["within_1pct"] == 1.0


def test_a_zero_sgm_prints_zero(tmp_path) -> None:
    text = render(pd.DataFrame(gaps(_lines())), tmp_path, figures=False)
    assert "| T | Q | 1 | 0 | 0 | 100 % |" in text


def test_profiles_data_by_hand(df: pd.DataFrame) -> None:
    tau_t = np.array([0.5, 1.0, 1.5, 10.0])
    tau_g = np.array([1.0, 1.005, 1.01, 1.06, 1.6])
    prof = profiles(df, tau_t, tau_g)
    assert set(prof) == {"thesis", "nonflat"}
    tt, rho_t = prof["thesis"]["time"]
    assert tt is tau_t
    # instance 0: only P within 1 % (ratio 1, Q ∞); instance 1: P failed, Q within (ratio 1)
    np.testing.assert_array_equal(rho_t["P"], [0.0, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(rho_t["Q"], [0.0, 0.5, 0.5, 0.5])
    # shifted cost ratio 1 + gap: P (1.0075, ∞), Q (1.05, 1.0)
    _, rho_g = prof["thesis"]["gap"]
    np.testing.assert_array_equal(rho_g["P"], [0.0, 0.0, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(rho_g["Q"], [0.5, 0.5, 0.5, 1.0, 1.0])
    # set T: Q within (0 gap), P not (0.5): Q's time ratio 1, P's ∞
    _, rho_t = prof["nonflat"]["time"]
    np.testing.assert_array_equal(rho_t["Q"], [0.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(rho_t["P"], [0.0, 0.0, 0.0, 0.0])
    _, rho_g = prof["nonflat"]["gap"]
    np.testing.assert_array_equal(rho_g["P"], [0.0, 0.0, 0.0, 0.0, 1.0])


def test_time_ratio_is_against_the_fastest_solver_within_one_percent() -> None:
    lines = _lines()
    lines[2]["rows"][0]["cost"] = 3.0  # Q now within 1 % on instance 0 too, 1 ms vs P's 2
    prof = profiles(pd.DataFrame(gaps(lines)), np.array([1.0, 1.9, 2.0, 2.1]),
                    np.array([1.0]))
    _, rho_t = prof["thesis"]["time"]
    np.testing.assert_array_equal(rho_t["P"], [0.0, 0.0, 0.5, 0.5])  # 2 ms / 1 ms
    np.testing.assert_array_equal(rho_t["Q"], [1.0, 1.0, 1.0, 1.0])


def test_default_profile_grids() -> None:
    prof = profiles(pd.DataFrame(gaps(_lines())))
    tt, _ = prof["thesis"]["time"]
    tg, _ = prof["thesis"]["gap"]
    np.testing.assert_allclose(tt, np.logspace(0, 3, 121))
    np.testing.assert_allclose(tg, np.logspace(0, 1, 121))


def test_the_report_set_line_by_hand(df: pd.DataFrame, tmp_path) -> None:
    text = render(df, tmp_path, figures=False)
    assert ("**S** — 2 instances; J_ref = 0 on 0.0 %; reference set by astar(b=7) 1, Q 1; "
            "proven optimal for its discretisation on 50 % (finest proven b: 7); searched "
            "reference beaten by a solver on 1.") in text
    assert ("**T** — 1 instances; J_ref = 0 on 100.0 %; reference set by enum(b=4) 1; proven "
            "optimal for its discretisation on 100 % (finest proven b: 4); searched reference "
            "beaten by a solver on 0.") in text
    assert "## cost: thesis" in text and "## cost: nonflat" in text


def test_the_fastest_at_accuracy_lines_by_hand(df: pd.DataFrame) -> None:
    """Set S (thesis): P and Q each within 1 % on one instance of two (50 %); Q's time sgm
    √((1 + 1)(1 + 1)) − 1 = 1 ms, P's √((2 + 1)(4 + 1)) − 1 = √15 − 1 ms; only Q exact
    (gap 0) anywhere. Set T (nonflat): only Q within 1 % (5 ms); P faster (3 ms), gap 0.5."""
    t_p = math.sqrt(15.0) - 1.0
    lines = fastest_lines(df, share=0.5)
    assert lines == [
        "cost thesis (sets pooled):",
        "- **gap ≤ 1 %** on ≥ 50 % of the instances: fastest **Q** (reaches it on 50 %, time "
        f"sgm 1 ms); runner-up P (50 %, time sgm {t_p:.3g} ms): **{t_p:.3g}×** slower; paired "
        f"time ≈ better on 2, worse on 0, equal on 0 of 2, time ratio {math.sqrt(1 / 8):.3g}×, "
        "p –.",
        "- **gap ≤ 1e-6** on ≥ 50 % of the instances: fastest **Q** (reaches it on 50 %, time "
        "sgm 1 ms); no other solver reaches it on ≥ 50 %.",
        "cost nonflat (sets pooled):",
        "- **gap ≤ 1 %** on ≥ 50 % of the instances: fastest **Q** (reaches it on 100 %, time "
        "sgm 5 ms); no other solver reaches it on ≥ 50 %.",
        "- **gap ≤ 1e-6** on ≥ 50 % of the instances: fastest **Q** (reaches it on 100 %, time "
        "sgm 5 ms); no other solver reaches it on ≥ 50 %.",
        "", "What speed buys against **Q** (the fastest at the strictest accuracy reached):", "",
        "- P: **1.67× faster** (time sgm 3 vs 5 ms; paired time ≈ better on 1, worse on 0, "
        "equal on 0 of 1, time ratio 0.6×, p –), for gap ≤ 1 % on 0 % (vs 100 %), gap ≤ 1e-6 "
        "on 0 % (vs 100 %), gap sgm 0.5 (vs 0); paired gap ≈ better on 0, worse on 1, equal on "
        "0 of 1, p –."]
    # at the default share of 95 % no solver of S reaches either accuracy; the closest is
    # named (at 1 %: P and Q tie at 50 %, Q the faster; at 1e-6 only Q reaches it, on 50 %)
    assert fastest_lines(df)[1:3] == [
        "- **gap ≤ 1 %** on ≥ 95 % of the instances: no solver (the most: Q, on 50 %).",
        "- **gap ≤ 1e-6** on ≥ 95 % of the instances: no solver (the most: Q, on 50 %)."]


def test_every_field_of_a_gap_row_and_the_other_references() -> None:
    """A row carries the instance's sequence, step and the planner's own cost; the
    reference may come from the multistart NLP or from references.py's best plan (named by
    its method); an instance without a reference row is measured against the solvers."""
    lines = [{"set_key": "k", "set": "S", "cost_variant": "c", "mode": "ref", "planner": "ref",
              "rows": [{"instance": 0, "enum": 5.0, "enum_b": 3, "multistart": 4.0},
                       {"instance": 1, "enum": 5.0, "enum_b": 3, "ref": 2.0,
                        "ref_method": "bnb-centre"},
                       {"instance": 2, "enum": 5.0, "enum_b": 3, "ref": 2.5}]},
             {"set_key": "k", "set": "S", "cost_variant": "c", "mode": "cold", "planner": "P",
              "rows": [{"instance": i, "cost": 4.5, "sequence": 7, "step": i, "time_ms": 1.0,
                        "planner_cost": 4.25} for i in range(4)]}]
    d = pd.DataFrame(gaps(lines)).set_index("instance")
    assert list(d["ref_source"]) == ["multistart-nlp", "bnb-centre", "ref", "P"]
    assert list(d["ref"]) == [4.0, 2.0, 2.5, 4.5]
    assert list(d["sequence"]) == [7] * 4 and list(d["step"]) == [0, 1, 2, 3]
    assert list(d["planner_cost"]) == [4.25] * 4
    assert d.loc[3, "gap"] == 0.0 and pd.isna(d.loc[3, "ref_certified"])
    assert pd.isna(d.loc[3, "ref_proven_b"]) and not d.loc[3, "ref_proven"]
    # a reference tie between candidates keeps the first one listed (enumeration)
    lines[0]["rows"][0]["enum"] = 4.0  # = the multistart NLP's
    assert gaps(lines)[0]["ref_source"] == "enum(b=3)"
    # a gap of exactly 1 % is within 1 %: J_ref 0, J 0.01, gap 0.01/(0 + 1)
    lines = [{**lines[0], "rows": [{"instance": 0, "enum": 0.0, "enum_b": 3}]},
             {**lines[1], "rows": [{"instance": 0, "cost": 0.01, "time_ms": 1.0}]}]
    d = pd.DataFrame(gaps(lines))
    assert d["gap"].iloc[0] == 0.01
    assert summary(d)["within_1pct"].iloc[0] == 1.0
    lines[1]["rows"][0]["failure"] = False
    assert fastest_lines(d, share=1.0)[1].startswith("- **gap ≤ 1 %** on ≥ 100 % of the "
                                                      "instances: fastest **P** (reaches it "
                                                      "on 100 %")


def test_a_tiny_sgm_is_kept_and_a_rounding_one_is_zero() -> None:
    from mpctrack.experiments.compare_stats import sgm

    assert sgm([1e-11], 0.01) == pytest.approx(1e-11, rel=1e-3)  # above 1e-12·shift
    assert sgm([0.0, 0.0], 0.01) == 0.0
    assert math.isnan(sgm([], 0.01))
