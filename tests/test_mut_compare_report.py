"""Issue 27: compare's report decisions at their edges, by hand (compare_report: gaps,
summary, profiles, the per-set line, the fastest-at-accuracy lines; compare_stats'
fastest_at rows): gaps exactly at 1 % and 1e-6, a reference beaten by exactly 1e-12 or
1e-9, a failed solve with a lower bound, the winner at 1e-6 differing from the one at 1 %,
sets without lower bounds, results without times, and result rows from an older run."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from mpctrack.experiments import compare_report as cr
from mpctrack.experiments.compare_stats import fastest_at


def ref_line(rows: list[dict], key: str = "k", s: str = "S", cv: str = "c") -> dict:
    return {"set_key": key, "set": s, "cost_variant": cv, "mode": "ref", "planner": "ref",
            "rows": rows}


def solver_line(p: str, rows: list[dict], key: str = "k", s: str = "S", cv: str = "c",
                mode: str = "cold") -> dict:
    return {"set_key": key, "set": s, "cost_variant": cv, "mode": mode, "planner": p,
            "rows": rows}


def sgm(v: list[float], shift: float) -> float:
    return math.exp(sum(math.log(x + shift) for x in v) / len(v)) - shift


# ---------------------------------------------------------------------------- gaps
def test_an_instance_without_any_reference_or_plan() -> None:
    rows = cr.gaps([ref_line([{"instance": 0, "enum": 1.0, "enum_b": 3}]),
                    solver_line("P", [{"instance": 0, "cost": 1.0, "iterations": 7,
                                       "error": None},
                                      {"instance": 1, "cost": None, "failure": True,
                                       "iterations": 3, "error": "boom", "status": "x"}])])
    one = rows[1]
    assert one["instance"] == 1 and math.isnan(one["ref"]) and one["ref_source"] == "none"
    assert one["gap"] == math.inf and one["failure"] and not one["ref_proven"]
    assert one["iterations"] == 3 and one["error"] == "boom" and one["status"] == "x"
    assert rows[0]["iterations"] == 7 and rows[0]["error"] is None


def test_a_solver_must_beat_the_reference_by_more_than_1e_12() -> None:
    j = 1.0 - 1e-12  # exactly the margin below the enumeration's 1.0: not a new reference
    rows = cr.gaps([ref_line([{"instance": 0, "enum": 1.0, "enum_b": 3}]),
                    solver_line("P", [{"instance": 0, "cost": j}])])
    assert rows[0]["ref_source"] == "enum(b=3)" and rows[0]["ref"] == 1.0
    rows = cr.gaps([ref_line([{"instance": 0, "enum": 1.0, "enum_b": 3}]),
                    solver_line("P", [{"instance": 0, "cost": 1.0 - 2e-12}])])
    assert rows[0]["ref_source"] == "P"


def test_zero_reference_up_to_and_including_1e_9() -> None:
    for ref, zero in ((1e-9, True), (2e-9, False), (0.0, True)):
        rows = cr.gaps([ref_line([{"instance": 0, "enum": ref, "enum_b": 3}]),
                        solver_line("P", [{"instance": 0, "cost": 1.0}])])
        assert rows[0]["zero_ref"] is zero


# ------------------------------------------------------------------------- summary
def test_summary_edges_by_hand() -> None:
    # instance 0: J_ref 0; P's J 1e-6 (gap exactly 1e-6: exact), lower bound 0 (gap bound
    # 1e-6); instance 1: J_ref 0; P's J 0.01 (gap 0.01), lower bound 0 (gap bound exactly
    # 0.01: proven within 1 %); instance 2: P failed with a lower bound (gap bound ∞);
    # instance 3: P's plan equals J_ref but the solve is flagged a failure (a fallback)
    refs = [{"instance": i, "enum": 0.0, "enum_b": 3, "lower_bound": 0.0,
             "lb_method": "bnb(tol)"} for i in range(4)]
    lines = [ref_line(refs),
             solver_line("P", [{"instance": 0, "cost": 1e-6, "time_ms": 0.125},
                               {"instance": 1, "cost": 0.01, "time_ms": 0.125},
                               {"instance": 2, "cost": None, "failure": True, "time_ms": 0.125},
                               {"instance": 3, "cost": 0.0, "failure": True,
                                "time_ms": 0.125}])]
    df = pd.DataFrame(cr.gaps(lines))
    assert df["gap"].tolist() == [1e-6, 0.01, math.inf, 0.0]
    assert df["gap_bound"].tolist() == [1e-6, 0.01, math.inf, 0.0]
    row = cr.summary(df).iloc[0].to_dict()
    assert row["exact"] == 0.25  # instance 0 only: 3 is a failure, 1 and 2 are not exact
    assert row["within_1pct"] == 0.75  # 0, 1 and 3 (the share counts plans, failed or not)
    assert row["failures"] == 0.5
    assert row["time_sgm_ms"] == pytest.approx(0.125, abs=1e-12)
    # 3 within 1 % per 0.5 ms of solve time (not per the 1e-9 floor's 1 ms)
    assert row["within_per_ms"] == pytest.approx(6.0)
    assert row["proven_1pct"] == 0.75  # 1e-6, 0.01 (at the limit) and 0; not ∞
    assert row["gap_bound_sgm"] == pytest.approx(sgm([1e-6, 0.01, cr.FAILED_GAP, 0.0], 0.01))


def test_summary_without_bound_columns_or_times() -> None:
    lines = [ref_line([{"instance": 0, "enum": 1.0, "enum_b": 3}]),
             solver_line("P", [{"instance": 0, "cost": 1.0}])]
    df = pd.DataFrame(cr.gaps(lines))
    assert df["time_ms"].isna().all()  # no solve time recorded
    row = cr.summary(df).iloc[0].to_dict()
    assert math.isnan(row["time_med_ms"]) and math.isnan(row["time_p95_ms"])
    assert math.isnan(row["time_sgm_ms"]) and row["within_per_ms"] == pytest.approx(1e9)
    assert math.isnan(row["gap_bound_sgm"]) and math.isnan(row["proven_1pct"])
    # results of a run before lower bounds existed: no gap_bound column at all
    old = df.drop(columns=["gap_bound"])
    row = cr.summary(old).iloc[0].to_dict()
    assert math.isnan(row["gap_bound_sgm"]) and math.isnan(row["proven_1pct"])
    assert row["within_1pct"] == 1.0 and row["exact"] == 1.0
    # and no solver at all reaches a time: the fastest lines say so
    assert cr.fastest_lines(df.assign(failure=False), share=0.5)[1] == (
        "- **gap ≤ 1 %** on ≥ 50 % of the instances: no solver (none on any instance).")


# ------------------------------------------------------------------------ profiles
def test_profiles_keep_the_cost_variants_order_and_count_a_gap_of_exactly_1pct() -> None:
    lines = [ref_line([{"instance": 0, "enum": 0.0, "enum_b": 3}], "k1", "S1", "thesis"),
             solver_line("A", [{"instance": 0, "cost": 0.01, "time_ms": 2.0}],
                         "k1", "S1", "thesis"),
             solver_line("B", [{"instance": 0, "cost": 0.0, "time_ms": 1.0}],
                         "k1", "S1", "thesis"),
             ref_line([{"instance": 0, "enum": 0.0, "enum_b": 3}], "k2", "S2", "nonflat"),
             solver_line("A", [{"instance": 0, "cost": 0.0, "time_ms": 1.0}],
                         "k2", "S2", "nonflat")]
    df = pd.DataFrame(cr.gaps(lines))
    prof = cr.profiles(df, tau_time=np.array([1.0, 2.0, 4.0]), tau_gap=np.array([1.0, 1.01]))
    assert list(prof) == ["thesis", "nonflat"]  # as they come, not sorted
    _, rho = prof["thesis"]["time"]
    assert rho["A"].tolist() == [0.0, 1.0, 1.0] and rho["B"].tolist() == [1.0, 1.0, 1.0]
    _, rho = prof["thesis"]["gap"]
    assert rho["A"].tolist() == [0.0, 1.0] and rho["B"].tolist() == [1.0, 1.0]


# ----------------------------------------------------------------- the set line
BASE = ("**L** — 3 instances; J_ref = 0 on 0.0 %; reference set by enum(b=3) 2, P 1; proven "
        "optimal for its discretisation on 67 % (finest proven b: 3); searched reference "
        "beaten by a solver on 1.")


def set_frame(bounds: bool = True) -> pd.DataFrame:
    """Set L: references 2, 3, 4 by enumeration (lower bounds 1.5 bnb, 2.99 grid, 3.98 bnb);
    P plans 1.0 (below its lower bound: J_ref 1.0 from P), 3.0, 4.0."""
    lb = [(1.5, "bnb(tol, 9 boxes)"), (2.99, "grid(b=5)"), (3.98, "bnb(budget)")]
    refs = [{"instance": i, "enum": float(i + 2), "enum_b": 3,
             **({"lower_bound": lb[i][0], "lb_method": lb[i][1]} if bounds else {})}
            for i in range(3)]
    lines = [ref_line(refs, s="L"),
             solver_line("P", [{"instance": i, "cost": c} for i, c in enumerate([1.0, 3.0, 4.0])],
                         s="L")]
    return cr._with_labels(pd.DataFrame(cr.gaps(lines)))


def test_set_line_without_lower_bounds_is_the_base_line() -> None:
    assert cr._set_line("L", set_frame(bounds=False)) == BASE


def test_set_line_with_lower_bounds_by_hand() -> None:
    g = set_frame()
    tail = (" Lower bounds on 3 of 3 instances (bnb, grid); proven within 1 % (certified: "
            "J_ref − lower bound ≤ 1 % of max(|J_ref|, 1)) on **100 %**; solves below their "
            "lower bound (by more than 1e-9 relative: a bug): ")
    assert cr._set_line("L", g) == BASE + tail + "1."
    # rows of an older run, without the below_lower_bound column, count as not below
    old = g.assign(planner="Q", solver="Q").drop(columns=["below_lower_bound"])
    both = pd.concat([g, old], ignore_index=True)
    assert both["below_lower_bound"].isna().sum() == 3
    assert cr._set_line("L", both) == BASE + tail + "1."
    assert cr._set_line("L", g.drop(columns=["below_lower_bound"])) == BASE + tail + "0."
    # a column present but empty (NaN throughout, a float column): none below
    assert cr._set_line("L", g.assign(below_lower_bound=np.nan)) == BASE + tail + "0."


def test_set_line_counts_a_reference_beaten_by_more_than_1e_9() -> None:
    # instance 0: the searched reference 1e-9, P's plan 0: beaten by exactly 1e-9 (not
    # counted); instance 1 has no searched reference at all: P's plan sets it (counted)
    lines = [ref_line([{"instance": 0, "enum": 1e-9, "enum_b": 3}], s="B"),
             solver_line("P", [{"instance": 0, "cost": 0.0}, {"instance": 1, "cost": 2.0}],
                         s="B")]
    g = cr._with_labels(pd.DataFrame(cr.gaps(lines)))
    assert cr._set_line("B", g).endswith("searched reference beaten by a solver on 1.")


# ------------------------------------------------------- fastest at an accuracy
def fastest_frame() -> pd.DataFrame:
    """Three instances (J_ref 0, 0, 1): A (2 ms) gaps 0, 0.01, 0.005 (within 1 % on all,
    exact on one); D (3 ms) gaps 1e-6, 0, failed (within 1 % and exact on two); C (1 ms)
    gap 0.5 on all."""
    refs = [{"instance": i, "enum": e, "enum_b": 3} for i, e in enumerate([0.0, 0.0, 1.0])]
    a = [{"instance": i, "cost": c, "time_ms": 2.0} for i, c in enumerate([0.0, 0.01, 1.01])]
    d = [{"instance": 0, "cost": 1e-6, "time_ms": 3.0}, {"instance": 1, "cost": 0.0,
                                                         "time_ms": 3.0},
         {"instance": 2, "cost": None, "failure": True, "time_ms": 3.0}]
    c = [{"instance": i, "cost": j, "time_ms": 1.0} for i, j in enumerate([0.5, 0.5, 2.0])]
    return pd.DataFrame(cr.gaps([ref_line(refs), solver_line("A", a), solver_line("D", d),
                                 solver_line("C", c)]))


def test_fastest_lines_when_the_strictest_winner_is_not_the_fastest_at_1pct() -> None:
    lines = cr.fastest_lines(fastest_frame(), share=0.6)
    assert lines[0] == "cost c (sets pooled):"
    # at 1 %: A (100 %) then D (67 %); runner-up factor 3 / 2
    assert lines[1].startswith("- **gap ≤ 1 %** on ≥ 60 % of the instances: fastest **A** "
                               "(reaches it on 100 %, time sgm 2 ms); runner-up D (67 %, "
                               "time sgm 3 ms): **1.5×** slower; paired time ")
    assert lines[2] == ("- **gap ≤ 1e-6** on ≥ 60 % of the instances: fastest **D** (reaches "
                        "it on 67 %, time sgm 3 ms); no other solver reaches it on ≥ 60 %.")
    # what speed buys against D, the winner at 1e-6: C (1 ms) and A (2 ms), fastest first
    assert lines[3:6] == ["", "What speed buys against **D** (the fastest at the strictest "
                          "accuracy reached):", ""]
    g_a = sgm([0.0, 0.01, 0.005], 0.01)
    g_d = sgm([1e-6, 0.0, cr.FAILED_GAP], 0.01)
    g_c = sgm([0.5, 0.5, 0.5], 0.01)
    assert lines[6].startswith("- C: **3× faster** (time sgm 1 vs 3 ms; paired time ")
    assert (f"for gap ≤ 1 % on 0 % (vs 67 %), gap ≤ 1e-6 on 0 % (vs 67 %), gap sgm "
            f"{g_c:.3g} (vs {g_d:.3g}); paired gap ") in lines[6]
    assert lines[7].startswith("- A: **1.5× faster** (time sgm 2 vs 3 ms; paired time ")
    assert (f"for gap ≤ 1 % on 100 % (vs 67 %), gap ≤ 1e-6 on 33 % (vs 67 %), gap sgm "
            f"{g_a:.3g} (vs {g_d:.3g}); paired gap ") in lines[7]
    assert len(lines) == 8


def test_fastest_lines_fall_back_to_the_winner_at_1pct() -> None:
    # without D nobody reaches 1e-6 on 60 %: the most is A on 33 %, and what speed buys is
    # measured against A, the winner at 1 %
    df = fastest_frame()
    lines = cr.fastest_lines(df[df["planner"] != "D"], share=0.6)
    assert lines[2] == ("- **gap ≤ 1e-6** on ≥ 60 % of the instances: no solver (the most: "
                        "A, on 33 %).")
    assert lines[4] == ("What speed buys against **A** (the fastest at the strictest "
                        "accuracy reached):")
    assert lines[6].startswith("- C: **2× faster** (time sgm 1 vs 2 ms;")


def test_fastest_at_rows_carry_the_instance_count() -> None:
    df = cr._with_labels(fastest_frame())
    rows = fastest_at(df, 0.01, 0.6)
    assert rows == [{"solver": "A", "reach": 1.0, "time_sgm_ms": pytest.approx(2.0), "n": 3},
                    {"solver": "D", "reach": pytest.approx(2 / 3), "time_sgm_ms":
                     pytest.approx(3.0), "n": 3}]
