"""The wind tables' findings at the 5 % threshold, their statements, their reading of plain
means, and the paired effects of the robustness figure, by hand (issue 27; the clear
both-ways cases are in tests/test_findings_wind.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import verdict_samples as vs
from scipy import stats

from mpctrack.reproduce import robustness as rb
from mpctrack.reproduce.spec import tables
from mpctrack.reproduce.stats import HOLDS, REVERSED, UNCLEAR, Verdict

VIS = "visibility_ratio"
ROB, FT = tables()["robustness"], tables()["table-4.4.3-flight-test"]
SPIRAL, ASTAR = "Spiral (thesis)", "ch. 5 A* + prediction"
SPIRAL_WIND = "Spiral, L1 wind triangle, known wind (ours)"
NMPC, NMPC_WIND = "NMPC, ch. 5 cost with J_f (ours)", "NMPC, known wind in its model (ours)"
# (table, check index, row, calm column, harsh column): "harsh costs visibility"
COSTS = (("robustness", 1, SPIRAL, "0 m/s", "7 m/s"), ("robustness", 2, ASTAR, "0 m/s", "7 m/s"),
         ("robustness", 3, ASTAR, "0 m/s", "0 m/s noisy"),
         ("robustness", 4, SPIRAL, "0 m/s", "0 m/s noisy"),
         ("table-4.4.3-flight-test", 0, SPIRAL, "0 m/s", "7 m/s"))
# (table, check index, aware row, unaware row, column): "knowing the wind helps"
KNOWING = (("table-4.4.3-flight-test", 3, NMPC_WIND, NMPC, "7 m/s"),
           ("table-4.4.3-flight-test", 4, SPIRAL_WIND, SPIRAL, "7 m/s"))


def test_the_wind_tables_have_these_findings() -> None:
    assert len(ROB.checks) == 5 and len(FT.checks) == 5


def _verdict(name: str, check, moves: dict) -> tuple[str, Verdict]:
    spec = tables()[name]
    text, v = check(vs.samples(spec, vs.shifted(VIS, moves, {"nfz_incursions": 0.0})))
    assert isinstance(v, Verdict)
    return text, v


@pytest.mark.parametrize("name,k,row,calm,harsh", COSTS)
def test_a_harsher_condition_at_the_threshold(name, k, row, calm, harsh) -> None:
    spec = tables()[name]
    check = rb.costs_visibility(row, calm, harsh)  # built afresh: the factory is reached
    rng = np.random.default_rng(k)
    noise = {key: rng.normal(0.0, 0.05, vs.SEEDS) for key in spec.cells}
    s = vs.samples(spec, lambda key, seed: {VIS: 0.5 + noise[key][seed]})
    assert spec.checks[k](s) == check(s)  # the table's finding is this one
    d = vs.diffs(vs.JUST_BELOW)
    text, v = _verdict(name, check, {(row, harsh): -d})
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    m = float(np.mean([vs.base(s) for s in range(vs.SEEDS)]))
    assert text == (f"{row}: {harsh} costs visibility against {calm} "
                    f"({m - d.mean():.1%} vs {m:.1%})")
    _, v = _verdict(name, check, {(row, harsh): -vs.diffs(vs.JUST_ABOVE)})
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    _, v = _verdict(name, check, {(row, calm): -d})
    assert v.symbol == REVERSED


@pytest.mark.parametrize("name,k,aware,unaware,col", KNOWING)
def test_knowing_the_wind_at_the_threshold(name, k, aware, unaware, col) -> None:
    spec = tables()[name]
    check = rb.knowing_helps(aware, unaware, col)
    rng = np.random.default_rng(k)
    noise = {key: rng.normal(0.0, 0.05, vs.SEEDS) for key in spec.cells}
    s = vs.samples(spec, lambda key, seed: {VIS: 0.5 + noise[key][seed]})
    assert spec.checks[k](s) == check(s)
    d = vs.diffs(vs.JUST_BELOW)
    text, v = _verdict(name, check, {(aware, col): d})
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    m = float(np.mean([vs.base(s) for s in range(vs.SEEDS)]))
    assert text == f"at {col}, {aware} sees more than {unaware} ({m + d.mean():.1%} vs {m:.1%})"
    _, v = _verdict(name, check, {(aware, col): vs.diffs(vs.JUST_ABOVE)})
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    _, v = _verdict(name, check, {(unaware, col): d})
    assert v.symbol == REVERSED
    other = "3 m/s"  # the claim is about its own column
    _, v = _verdict(name, check, {(aware, other): d})
    assert v.symbol == UNCLEAR


def test_without_paired_runs_the_findings_read_plain_means() -> None:
    """A mapping of means (no per-seed runs) is decided by the means alone."""
    means = {(SPIRAL, "0 m/s"): {VIS: 0.9}, (SPIRAL, "7 m/s"): {VIS: 0.6},
             (SPIRAL_WIND, "7 m/s"): {VIS: 0.7}}
    costs = rb.costs_visibility(SPIRAL, "0 m/s", "7 m/s")
    assert costs(means) == ("Spiral (thesis): 7 m/s costs visibility against 0 m/s (60.0% vs "
                            "90.0%)", True)
    assert rb.costs_visibility(SPIRAL, "7 m/s", "0 m/s")(means)[1] is False
    knows = rb.knowing_helps(SPIRAL_WIND, SPIRAL, "7 m/s")
    assert knows(means)[1] is True
    assert rb.knowing_helps(SPIRAL, SPIRAL_WIND, "7 m/s")(means)[1] is False
    equal = {(SPIRAL, "0 m/s"): {VIS: 0.6}, (SPIRAL, "7 m/s"): {VIS: 0.6}}
    assert costs(equal)[1] is False  # no loss is not a cost
    assert rb.costs_visibility(SPIRAL, "7 m/s", "0 m/s")(equal)[1] is False


@pytest.mark.parametrize("best,held", [(0.6, True), (0.8, True), (0.7, True),
                                       (0.5999, False), (0.8001, False)])
def test_up_to_70_percent_band_edges(best: float, held: bool) -> None:
    spiral_near_70 = FT.checks[1]
    means = {(SPIRAL, "0 m/s"): {VIS: 0.97}, (SPIRAL, "3 m/s"): {VIS: best - 0.2},
             (SPIRAL, "5 m/s"): {VIS: best}, (SPIRAL, "7 m/s"): {VIS: best - 0.1}}
    text, ok = spiral_near_70(means)
    assert ok is held
    assert text == (f"the spiral in 3-7 m/s wind reaches 'up to 70 %' (best {best:.1%}, range "
                    f"{best - 0.2:.1%}-{best:.1%}; held if the best lies in 60-80 %)")


def test_no_incursion_statement_names_the_worst_cell() -> None:
    no_incursion = ROB.checks[0]
    means = {("a", "b"): {"nfz_incursions": 0.0}, ("c", "d"): {},
             ("e", "f"): {"nfz_incursions": 0.4}}
    assert no_incursion(means) == ("no NFZ incursion in any cell (most: 0.4)", False)
    means[("e", "f")] = {"nfz_incursions": 0.0}
    assert no_incursion(means) == ("no NFZ incursion in any cell (most: 0)", True)


def test_paired_effects_by_hand() -> None:
    """Each cell's mean paired difference to its row's calm, noise-free cell on the same
    seed, with the Student-t 95 % half-width; unmatched seeds are left out."""
    calm, harsh = rb.ROBUST_CELLS[(SPIRAL, "0 m/s")], rb.ROBUST_CELLS[(SPIRAL, "7 m/s noisy")]
    recs = [{"formulation": calm.formulation, "planner": calm.planner, "seed": s,
             "metrics": {VIS: v}} for s, v in enumerate((0.5, 0.6, 0.7, 0.8))]
    recs += [{"formulation": harsh.formulation, "planner": harsh.planner, "seed": s,
              "metrics": {VIS: v}} for s, v in enumerate((0.4, 0.45, 0.5))]
    recs.append({"formulation": harsh.formulation, "planner": harsh.planner, "seed": 7,
                 "metrics": {VIS: 0.0}})  # no calm run of seed 7: not paired
    recs.append({"formulation": harsh.formulation, "planner": harsh.planner, "seed": 8,
                 "metrics": {"score": 1.0}})  # no visibility: not paired
    eff = rb.paired_effects(recs)
    d = np.array([-0.1, -0.15, -0.2])
    mean, half, n = eff[(SPIRAL, "7 m/s noisy")]
    assert n == 3 and mean == pytest.approx(d.mean())
    assert half == pytest.approx(stats.t.ppf(0.975, 2) * d.std(ddof=1) / math.sqrt(3))
    assert eff[(SPIRAL, "0 m/s")][:1] == (0.0,) and eff[(SPIRAL, "0 m/s")][2] == 4
    assert eff[(ASTAR, "7 m/s")][2] == 0
    eff = rb.paired_effects(recs, "score")
    assert eff[(SPIRAL, "7 m/s noisy")][2] == 0


def test_plain_means_lower_is_better() -> None:
    means = {("r", "a"): {VIS: 0.4}, ("r", "b"): {VIS: 0.5}, ("r", "c"): {VIS: 0.5}}
    assert rb._paired(means, ("r", "a"), ("r", "b"), VIS, "lower") is True
    assert rb._paired(means, ("r", "b"), ("r", "a"), VIS, "lower") is False
    assert rb._paired(means, ("r", "b"), ("r", "c"), VIS, "lower") is False
    assert rb._paired(means, ("r", "b"), ("r", "c"), VIS, "higher") is False
