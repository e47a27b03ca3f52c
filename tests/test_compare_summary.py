"""The summary of ``mpctrack compare`` (issue 24, item 3): the fastest solver at a stated
accuracy, its runner-up and the factor, what a faster solver's speed buys, paired
Wilcoxon verdicts checked against an exact sign-flip enumeration, the bounds columns, and
profile figures that can be read."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest

from mpctrack.experiments.compare_report import (
    gaps,
    profile_figure,
    render,
    summary,
    time_grid,
)
from mpctrack.experiments.compare_stats import HOLDS, REVERSED, UNCLEAR, fastest_at, paired, sgm


def _exact_wilcoxon_p(d: np.ndarray) -> float:
    """Two-sided p of the signed-rank statistic by enumerating all 2^n sign flips (ranks of
    |d|, no ties, no zeros): an independent reference for scipy's exact test."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1.0
    observed = abs(float(np.sum(ranks * np.sign(d))))
    stats = [abs(float(np.dot(ranks, signs)))
             for signs in itertools.product((-1.0, 1.0), repeat=len(d))]
    return float(np.mean(np.asarray(stats) >= observed - 1e-9))


def test_paired_p_equals_the_exact_sign_flip_distribution() -> None:
    rng = np.random.default_rng(24)
    for n in (5, 8, 11):
        for _ in range(4):
            b = rng.uniform(0, 1, n)
            d = rng.permutation(np.linspace(0.1, 1.0, n)) * rng.choice([-1, 1], n, p=[.7, .3])
            v = paired(b + d, b)
            assert v.p == pytest.approx(_exact_wilcoxon_p(d), rel=1e-9, abs=1e-12)
            assert (v.better, v.worse, v.n) == (int(np.sum(d < 0)), int(np.sum(d > 0)), n)
            assert v.symbol == (UNCLEAR if v.p >= 0.05 else HOLDS if np.sum(
                np.argsort(np.argsort(np.abs(d)))[d < 0] + 1) > np.sum(
                np.argsort(np.argsort(np.abs(d)))[d > 0] + 1) else REVERSED)


def test_paired_directions_ties_and_failures() -> None:
    a = np.array([0.0, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    b = np.zeros(8)
    worse = paired(a, b)
    assert worse.symbol == REVERSED and (worse.better, worse.worse) == (0, 6)
    assert worse.p == pytest.approx(2 / 2 ** 6)  # exact: all six differences one way
    assert paired(a[3:], b[3:]).symbol == UNCLEAR  # five one way: p = 2/32 > 0.05
    assert paired(b, a).symbol == HOLDS
    assert paired(b, b).symbol == UNCLEAR and paired(b, b).p == 1.0
    # a failure (∞) ranks worst; two failures on the same instance are a tie
    inf = np.array([np.inf, np.inf, np.inf, np.inf, np.inf, np.inf])
    assert paired(np.zeros(6), inf).symbol == HOLDS
    assert paired(inf, inf).symbol == UNCLEAR
    # fewer than 3 differing instances: not decided
    assert paired(np.array([0.0, 0.0, 1.0]), np.zeros(3)).symbol == UNCLEAR
    t = paired(np.full(6, 2.0) * np.arange(1, 7), np.arange(1, 7), log=True)
    assert t.ratio == pytest.approx(2.0) and t.symbol == REVERSED


def test_sgm_by_hand() -> None:
    assert sgm([0.0, 0.0], 0.01) == 0.0
    assert sgm([1.0, 3.0], 1.0) == pytest.approx(math.sqrt(2 * 4) - 1)
    assert math.isnan(sgm([], 1.0))


def _frame() -> pd.DataFrame:
    """Eight instances of one set: E exact in 10 ms, M exact in 20 ms, G within 1 % on 7 of
    8 in 1 ms (0.5 % off on 6, 0 on 1, 5 % off on 1), X fails on 2."""
    ref = {"set_key": "k", "set": "S", "cost_variant": "thesis", "mode": "ref",
           "planner": "<reference>",
           "rows": [{"instance": i, "enum": 1.0, "enum_b": 5, "astar": None,
                     "multistart": None, "ref": 1.0, "ref_method": "enum(b=5)",
                     "lower_bound": 0.999 if i < 6 else 0.5, "lb_method": "bnb(tol, 3 boxes)"}
                    for i in range(8)]}

    def line(p: str, costs: list, t: float) -> dict:
        return {"set_key": "k", "set": "S", "cost_variant": "thesis", "mode": "cold",
                "planner": p, "rows": [{"instance": i, "cost": c, "time_ms": t * (1 + i / 10),
                                        "failure": c is None, "status":
                                            "ok" if c is not None else "exception:ValueError"}
                                       for i, c in enumerate(costs)]}
    g_costs = [1.01] * 6 + [1.0, 1.1]  # gap = 0.01/2 = 0.5 % on 6, 0, 5 %
    return pd.DataFrame(gaps([ref, line("E", [1.0] * 8, 10.0), line("M", [1.0] * 8, 20.0),
                              line("G", g_costs, 1.0), line("X", [1.0] * 6 + [None] * 2, 0.5)]))


def test_fastest_at_a_stated_accuracy_by_hand() -> None:
    df = _frame().assign(solver=lambda d: d["planner"])
    t = {p: 1 + np.arange(8) / 10 for p in "EMGX"}
    exact = fastest_at(df, 1e-6, 0.95)
    assert [r["solver"] for r in exact] == ["E", "M"]  # G and X do not reach it
    assert exact[0]["time_sgm_ms"] == pytest.approx(sgm(10 * t["E"], 1.0))
    assert exact[1]["time_sgm_ms"] / exact[0]["time_sgm_ms"] == pytest.approx(
        sgm(20 * t["M"], 1.0) / sgm(10 * t["E"], 1.0))
    # at 1 %, 7 of 8 is 87.5 %: G qualifies at a share of 0.85, not at 0.95
    assert [r["solver"] for r in fastest_at(df, 0.01, 0.95)] == ["E", "M"]
    assert [r["solver"] for r in fastest_at(df, 0.01, 0.85)] == ["G", "E", "M"]
    assert fastest_at(df, 0.01, 0.85)[0]["reach"] == pytest.approx(7 / 8)


def test_the_report_names_the_fastest_exact_solver_and_what_speed_buys(tmp_path) -> None:
    text = render(_frame(), tmp_path, figures=False, share=0.95)
    assert "- **gap ≤ 1e-6** on ≥ 95 % of the instances: fastest **E** (reaches it on 100 %" \
        in text
    assert "runner-up M (100 %" in text
    buys = next(ln for ln in text.splitlines() if ln.startswith("- G: "))
    assert "faster** (time sgm" in buys and "gap ≤ 1 % on 88 % (vs 100 %)" in buys
    assert "paired gap ✘ better on 0, worse on 7, equal on 1 of 8" in buys
    assert "paired time ✔ better on 8" in buys
    # every summary column is defined, gap sgm with its shift
    assert "- **gap sgm**: shifted geometric mean of the gap, exp(mean(log(gap + 0.01)))" in text
    assert "- **time sgm ms**: shifted geometric mean of the solve time, shift 1 ms" in text
    # bounds: six instances certified (J_ref − lb = 0.001 ≤ 1 %), two not (0.5)
    assert "Lower bounds on 8 of 8 instances (bnb); proven within 1 % (certified" in text
    assert "on **75 %**; solves below their lower bound (by more than 1e-9 relative: a " \
        "bug): 0." in text
    # the failed solves are counted (2 raised) and make the exit status 1
    assert "**2 failed**" in text


def test_summary_bounds_columns() -> None:
    s = summary(_frame()).set_index("solver")
    # E: J = 1, lb 0.999 on six (gap bound 0.001), 0.5 on two (gap bound 0.5)
    assert s.loc["E", "proven_1pct"] == pytest.approx(6 / 8)
    assert s.loc["E", "gap_bound_sgm"] == pytest.approx(
        sgm([0.001] * 6 + [0.5] * 2, 0.01))
    assert s.loc["X", "errors"] == 2 and s.loc["E", "exact"] == 1.0
    assert s.loc["X", "gap_mean"] == 0.0  # the mean over the solves that did not fail
    no_lb = summary(pd.DataFrame(gaps([{**line, "rows": [
        {k: v for k, v in r.items() if k not in ("lower_bound", "lb_method")}
        for r in line["rows"]]} if line["mode"] == "ref" else line for line in [
        {"set_key": "k", "set": "S", "cost_variant": "c", "mode": "ref", "planner": "r",
         "rows": [{"instance": 0, "enum": 1.0, "enum_b": 3, "lower_bound": 0.9}]},
        {"set_key": "k", "set": "S", "cost_variant": "c", "mode": "cold", "planner": "P",
         "rows": [{"instance": 0, "cost": 1.0, "time_ms": 1.0}]}]])))
    assert math.isnan(no_lb["proven_1pct"].iloc[0])


def test_profile_figure_is_readable() -> None:
    tau = np.logspace(0, 2, 21)
    rho = {"a": np.linspace(0, 1, 21), "a (warm)": np.linspace(0, 0.9, 21),
           "b": np.linspace(0, 0.5, 21)}
    fig = profile_figure(tau, rho, "t", "τ")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"
    fig.canvas.draw()
    legend = ax.get_legend().get_window_extent()
    assert legend.x0 >= ax.get_window_extent().x1  # outside the curves, to the right
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert lines["a"].get_linestyle() == "-" and lines["a (warm)"].get_linestyle() == "--"
    assert lines["a"].get_color() == lines["a (warm)"].get_color() != lines["b"].get_color()
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_time_grid_reaches_the_largest_ratio() -> None:
    df = _frame()
    df.loc[df["planner"] == "M", "time_ms"] *= 1e3  # ratios up to 2e4 against G
    tau = time_grid(df)
    within = df[(df["gap"] <= 0.01) & ~df["failure"]]
    piv = within.pivot_table(index="instance", columns="planner", values="time_ms")
    assert tau[0] == 1.0 and tau[-1] >= float((piv.max(axis=1) / piv.min(axis=1)).max())


def test_fastest_lines_are_the_reports() -> None:
    from mpctrack.experiments.compare_report import fastest_lines

    df = _frame()
    lines = fastest_lines(df, 0.95)
    text = render(df, __import__("pathlib").Path("."), figures=False, share=0.95)
    assert lines[0] == "cost thesis (sets pooled):"
    assert all(ln in text for ln in lines[1:])
    assert any(ln.startswith("- **gap ≤ 1e-6**") and "**E**" in ln for ln in lines)


def test_a_solve_below_its_lower_bound_is_counted(tmp_path) -> None:
    df = _frame()
    low = (df["planner"] == "G") & (df["instance"] == 7)
    df.loc[low, "cost"] = 0.4  # below the instance's lower bound 0.5: flagged, counted
    df.loc[low, "below_lower_bound"] = True
    text = render(df, tmp_path, figures=False)
    assert "solves below their lower bound (by more than 1e-9 relative: a bug): 1." in text
    assert int(pd.DataFrame(gaps([{"set_key": "k", "set": "S", "cost_variant": "c", "mode": "ref",
                                   "planner": "r", "rows": [{"instance": 0, "enum": 1.0,
                                                             "lower_bound": 0.5}]},
                                  {"set_key": "k", "set": "S", "cost_variant": "c",
                                   "mode": "cold", "planner": "P",
                                   "rows": [{"instance": 0, "cost": 0.4, "time_ms": 1.0}]}])
                            )["below_lower_bound"].sum()) == 1


def test_no_solver_at_the_share_names_the_closest() -> None:
    from mpctrack.experiments.compare_report import fastest_lines

    lines = fastest_lines(_frame(), 1.0)  # X fails twice, G misses 1e-6: at 100 % ...
    assert "- **gap ≤ 1e-6** on ≥ 100 % of the instances: fastest **E**" in lines[2]
    lines = fastest_lines(_frame()[lambda d: d["planner"].isin(["G", "X"])], 0.95)
    assert lines[1] == ("- **gap ≤ 1 %** on ≥ 95 % of the instances: no solver (the most: "
                        "G, on 88 %).")
    lines = fastest_lines(_frame()[lambda d: (d["planner"] == "G") & (d["instance"] != 6)],
                          0.95)
    assert lines[2].endswith("no solver (none on any instance).")  # G off the optimum
