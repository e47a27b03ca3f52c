"""Known verdicts, both ways, for every chapter-5 finding (issue 27): the orderings of
Tables 5.1–5.3 and the preliminary run (A* below greedy, prediction helps, the off-road
reversal), Table 5.4's benefit of prediction across road complexities, Table 5.5's losses.

Each finding is fed constructed runs (tests/verdict_samples.py) where its claim holds at a
p-value just below 5 % (✔), is reversed (✘), or holds with p just above 5 % (≈); the
cells each claim compares are written here from the claim, not read from the check."""

from __future__ import annotations

import numpy as np
import pytest
import verdict_samples as vs
from scipy import stats

from mpctrack.reproduce import ch5
from mpctrack.reproduce.spec import Samples, tables
from mpctrack.reproduce.stats import HOLDS, REVERSED, UNCLEAR, Verdict

VIS_IS = "score_thesis_flags"
PRED, NONE, OFF_PRED, OFF_NONE = ch5.PRED, ch5.NONE, ch5.OFF_PRED, ch5.OFF_NONE
COLUMNS = ("Greedy", "A*", "NMPC", "LTV-MPC")
PRELIM_ROW = "Target on a circle, UAV within 100 m"
T55 = ("1 UAV", "2 UAVs (UAV2: Random)", "2 UAVs (UAV2: Hierarchical)")


def _orderings():
    """(table, check index, cell that must be LOWER for the claim, cell it is compared
    with, metric, expected statement given the two means, the check built afresh)."""
    cases = []
    for name in ("table-5.1", "table-5.2", "table-5.3"):
        rows = (PRED, NONE, OFF_PRED, OFF_NONE) if name == "table-5.1" else (PRED, NONE)
        k = 0
        for r in rows:
            cases.append((name, k, (r, "A*"), (r, "Greedy"), VIS_IS,
                          lambda a, b, r=r: f"A* below Greedy, {r} ({a:.2f} vs {b:.2f})",
                          lambda r=r: ch5._astar_beats_greedy(r)))
            k += 1
        for c in COLUMNS:
            cases.append((name, k, (PRED, c), (NONE, c), VIS_IS,
                          lambda a, b, c=c: f"{c}: prediction helps ({PRED} {a:.2f} < {NONE} "
                                            f"{b:.2f})",
                          lambda c=c: ch5._prediction_helps(PRED, NONE, c)))
            k += 1
        if name == "table-5.1":
            for c in ("Greedy", "A*"):  # the thesis's off-road reversal
                cases.append((name, k, (OFF_NONE, c), (OFF_PRED, c), VIS_IS,
                              lambda a, b, c=c: f"{c}, off-road: no prediction beats "
                                                f"prediction (thesis; {a:.2f} vs {b:.2f})",
                              lambda c=c: ch5._prediction_helps(OFF_PRED, OFF_NONE, c,
                                                                better=False)))
                k += 1
    cases.append(("prelim-5.5", 0, (PRELIM_ROW, "A*"), (PRELIM_ROW, "Greedy"), VIS_IS,
                  lambda a, b: f"A* below Greedy, {PRELIM_ROW} ({a:.2f} vs {b:.2f})",
                  lambda: ch5._astar_beats_greedy(PRELIM_ROW)))
    row = "Vis Loss (sec)"
    for k, (x, y) in enumerate(((T55[2], T55[1]), (T55[1], T55[0]), (T55[2], T55[0]))):
        cases.append(("table-5.5", k, (row, x), (row, y), "vis_loss_s",
                      lambda a, b, x=x, y=y: f"{x} loses the target for less time than {y} "
                                             f"({a:.1f} s vs {b:.1f} s)",
                      lambda x=x, y=y: ch5._less_loss(x, y)))
    return cases


ORDERINGS = _orderings()
IDS = [f"{c[0]}-{c[1]}" for c in ORDERINGS]


def test_every_ordering_finding_has_a_case() -> None:
    for name in ("table-5.1", "table-5.2", "table-5.3", "prelim-5.5", "table-5.5"):
        assert len(tables()[name].checks) == sum(c[0] == name for c in ORDERINGS), name


def _level(seed: int) -> float:
    return 150.0 + 7.0 * seed


def _run(name: str, make, metric: str, moves: dict) -> tuple[str, Verdict]:
    """The check built afresh by ``make`` (so that a mutation test reaches the factory)
    on runs of table ``name``."""
    spec = tables()[name]
    statement, verdict = make()(vs.samples(spec, vs.shifted(metric, moves, level=_level)))
    assert isinstance(verdict, Verdict)
    return statement, verdict


@pytest.mark.parametrize("name,k,low,other,metric,text,make", ORDERINGS, ids=IDS)
def test_the_table_runs_the_check_its_finding_names(name, k, low, other, metric, text,
                                                    make) -> None:
    """The registered check and the one built afresh agree on random runs."""
    spec = tables()[name]
    rng = np.random.default_rng(k)
    noise = {key: rng.normal(0.0, 3.0, vs.SEEDS) for key in spec.cells}
    s = vs.samples(spec, lambda key, seed: {metric: 150.0 + noise[key][seed]})
    assert spec.checks[k](s) == make()(s)


@pytest.mark.parametrize("name,k,low,other,metric,text,make", ORDERINGS, ids=IDS)
def test_an_ordering_holds_just_below_alpha_and_is_reversed_the_other_way(
        name, k, low, other, metric, text, make) -> None:
    d = vs.diffs(vs.JUST_BELOW)
    statement, v = _run(name, make, metric, {low: -d})
    assert v.symbol == HOLDS and v.n == vs.SEEDS
    assert v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    assert v.diff == pytest.approx(float(d.mean()), rel=1e-9)
    lo_mean = float(np.mean([150.0 + 7.0 * s for s in range(vs.SEEDS)]))
    assert statement == text(lo_mean - float(d.mean()), lo_mean)
    _, v = _run(name, make, metric, {low: +d})
    assert v.symbol == REVERSED and v.diff == pytest.approx(-float(d.mean()), rel=1e-9)
    # the same, moving the other cell: the claim is about the difference
    _, v = _run(name, make, metric, {other: +d})
    assert v.symbol == HOLDS


@pytest.mark.parametrize("name,k,low,other,metric,text,make", ORDERINGS, ids=IDS)
def test_an_ordering_just_above_alpha_is_not_significant(name, k, low, other, metric,
                                                         text, make) -> None:
    d = vs.diffs(vs.JUST_ABOVE)
    _, v = _run(name, make, metric, {low: -d})
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    _, v = _run(name, make, metric, {low: +d})
    assert v.symbol == UNCLEAR


# ----------------------------------------------------------------- Table 5.4
T54 = tables()["table-5.4"]
WORLDS = ("simple", "medium", "complex")
NOISE2 = np.array([-0.003, 0.007, -0.002, 0.001, -0.003])  # a second zero-mean pattern


def _benefit_samples(col: str, benefit: dict[str, np.ndarray]):
    """V_is(prediction) = 150·(1 + world index) + 7·seed; V_is(no prediction) = that +
    benefit[world][seed] in column ``col`` (every other column: benefit 0)."""
    return vs.samples(T54, _value_of(col, benefit))


def _value_of(col: str, benefit: dict[str, np.ndarray]):
    def value(key, s):
        world, kind = key[0].split(" · ")
        v = 150.0 * (1 + WORLDS.index(world.lower())) + 7.0 * s  # each world its own level
        if kind == "no prediction" and key[1] == col:
            v += float(benefit[world.lower()][s])
        return {VIS_IS: v}
    return value


def _make54(k: int):
    """Table 5.4's check ``k``, built afresh."""
    return (ch5._benefit_complex_over_simple("Greedy"), ch5._benefit_complex_over_simple("A*"),
            ch5._benefit_grows("A*"))[k]


def _t54(k: int, col: str, benefit: dict[str, np.ndarray]) -> tuple[str, Verdict]:
    return _make54(k)(_benefit_samples(col, benefit))


def test_table_5_4_has_the_three_benefit_findings() -> None:
    assert len(T54.checks) == 3
    rng = np.random.default_rng(54)
    for k in range(3):
        for col in ("Greedy", "A*"):
            b = {w: rng.normal(5.0, 3.0, vs.SEEDS) for w in WORLDS}
            assert T54.checks[k](_benefit_samples(col, b)) == _t54(k, col, b)


def test_road_checks_are_the_orderings_of_each_row_then_of_each_column() -> None:
    spec = tables()["table-5.2"]
    rng = np.random.default_rng(52)
    noise = {key: rng.normal(0.0, 3.0, vs.SEEDS) for key in spec.cells}
    s = vs.samples(spec, lambda key, seed: {VIS_IS: 150.0 + noise[key][seed]})
    fresh = ch5._road_checks((PRED, NONE))
    assert len(fresh) == 2 + len(COLUMNS)
    assert [c(s) for c in fresh] == [c(s) for c in spec.checks]


@pytest.mark.parametrize("k,col", [(0, "Greedy"), (1, "A*")])
def test_benefit_complex_over_simple_both_ways(k: int, col: str) -> None:
    flat = np.full(vs.SEEDS, 10.0)
    d = vs.diffs(vs.JUST_BELOW)
    text, v = _t54(k, col, {"simple": flat, "medium": flat + 50.0, "complex": flat + d})
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    assert text == (f"{col}: prediction helps more on the complex network than on the simple "
                    f"one ({10.0 + d.mean():.2f} vs {10.0:.2f})")
    _, v = _t54(k, col, {"simple": flat + d, "medium": flat, "complex": flat})
    assert v.symbol == REVERSED
    _, v = _t54(k, col, {"simple": flat, "medium": flat - 50.0,
                         "complex": flat + vs.diffs(vs.JUST_ABOVE)})
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    # the benefit is no-prediction minus prediction: a larger benefit of the OTHER column
    # does not count, and the same benefit everywhere is exactly no difference
    other = "A*" if col == "Greedy" else "Greedy"
    _, v = _t54(k, other, {"simple": flat, "medium": flat, "complex": flat + d})
    assert v.symbol == UNCLEAR


def test_benefit_grows_with_complexity_both_ways_and_at_each_step() -> None:
    flat = np.full(vs.SEEDS, 10.0)
    strong = vs.diffs(1e-4)
    step2 = vs.diffs(vs.JUST_BELOW, noise=NOISE2)
    b = {"simple": flat, "medium": flat + strong, "complex": flat + strong + step2}
    text, v = _t54(2, "A*", b)
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    means = [float(np.mean(b[w])) for w in WORLDS]
    assert text == ("A*: the benefit of prediction grows with road complexity (simple "
                    f"{means[0]:.2f}, medium {means[1]:.2f}, complex {means[2]:.2f})")
    # the second step just above alpha: not significant, whatever the first step
    above2 = vs.diffs(vs.JUST_ABOVE, noise=NOISE2)
    _, v = _t54(2, "A*", {"simple": flat, "medium": flat + strong,
                          "complex": flat + strong + above2})
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    # the first step just above alpha, the second strong
    above1 = vs.diffs(vs.JUST_ABOVE)
    _, v = _t54(2, "A*", {"simple": flat, "medium": flat + above1,
                          "complex": flat + above1 + strong})
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    # either step reversed: reversed
    _, v = _t54(2, "A*", {"simple": flat, "medium": flat + strong,
                          "complex": flat + strong - step2})
    assert v.symbol == REVERSED
    _, v = _t54(2, "A*", {"simple": flat + strong, "medium": flat,
                          "complex": flat + strong + 5.0})
    assert v.symbol == REVERSED
    # Greedy's benefits do not decide A*'s finding
    _, v = _t54(2, "Greedy", b)
    assert v.symbol == UNCLEAR


def test_table_5_4_derived_rows_by_hand() -> None:
    """The derived section prints, per world, the thesis's printed benefit beside ours
    (no-prediction − prediction) and Greedy − A* beside the thesis's Tables 5.1–5.3."""
    benefit = {"simple": 12.5, "medium": 20.25, "complex": 31.0}
    gap = {"Greedy": 0.0, "A*": -4.0, "NMPC": 1.0, "LTV-MPC": 2.0}

    def value(key, s):
        world, kind = key[0].split(" · ")
        v = 100.0 + gap[key[1]] + (benefit[world.lower()] if kind == "no prediction" else 0)
        return {VIS_IS: v + 0.0 * s}
    text = T54.derive(vs.samples(T54, value))
    lines = text.splitlines()
    assert lines[0].startswith("Benefit of prediction, V_is(no prediction) − V_is(prediction)")
    # A* has the same benefit as Greedy here (its offset is the same in both rows)
    assert "| simple | 34.0 | 12.50 | 27.5 | 12.50 |" in lines
    assert "| medium | 50.5 | 20.25 | 64.9 | 20.25 |" in lines
    assert "| complex | 14.2 | 31.00 | 71.3 | 31.00 |" in lines
    # Greedy − A* = 0 − (−4) = 4 in both rows; thesis: 133.2 − 118.2 = 15.0, 167.2 − 145.7
    assert "| simple | 15.0 | 4.00 | 21.5 | 4.00 |" in lines
    assert "| medium | 12.0 | 4.00 | -0.4 | 4.00 |" in lines
    assert "| complex | 159.9 | 4.00 | 102.8 | 4.00 |" in lines
    assert lines[8] == "Greedy − A* score, derived from Tables 5.1–5.3 (what the caption says):"
    assert len(lines) == 4 + 3 + 5 + 3


def test_benefits_pair_the_seeds_each_world_ran() -> None:
    """A world whose no-prediction cell lacks seed 0 has benefits for seeds 1-4 only;
    the comparison of two worlds then pairs their benefit lists in order (the worlds
    differ, so the pairing is nominal) on the shorter length."""
    b_s = np.array([10.0, 11.0, 13.0, 12.0, 15.0])
    b_c = np.array([99.0, 20.0, 24.0, 21.0, 27.0])  # seed 0 will be missing
    recs = [r for r in vs.records(T54, _value_of("A*", {"simple": b_s, "medium": b_s + 5.0,
                                                        "complex": b_c}))
            if not (r["planner"] == "astar-none" and r["formulation"] == "ch5-road-complex"
                    and r["seed"] == 0)]
    text, v = _make54(1)(Samples(T54, recs))
    d = b_c[1:] - b_s[:4]
    assert v.n == 4 and v.diff == pytest.approx(float(d.mean()))
    assert v.p == pytest.approx(float(stats.ttest_1samp(d, 0.0).pvalue))
    # the statement's benefit is a difference of the cells' own means: the no-prediction
    # mean over seeds 1-4 carries their level 7·2.5 against the prediction cell's 7·2
    assert text.endswith(f"({b_c[1:].mean() + 7.0 * 0.5:.2f} vs {b_s.mean():.2f})")
    # the benefit of the world missing a seed is measured on the seeds it has: medium
    # (5 above simple on every seed, exact) then complex − medium on 4 pairs, which decides
    _, v = _make54(2)(Samples(T54, recs))
    d = b_c[1:] - (b_s[:4] + 5.0)
    assert v.n == 4 and v.diff == pytest.approx(float(d.mean()))


def test_table_5_4_derived_text_in_full() -> None:
    benefit = {"simple": 1.0, "medium": 2.0, "complex": 3.0}

    def value(key, s):
        world, kind = key[0].split(" · ")
        v = {"Greedy": 110.0, "A*": 100.0}.get(key[1], 0.0)
        return {VIS_IS: v + (benefit[world.lower()] if kind == "no prediction" else 0.0)}
    assert T54.derive(vs.samples(T54, value)) == "\n".join([
        "Benefit of prediction, V_is(no prediction) − V_is(prediction), thesis flags reading "
        "— what the thesis's Table 5.4 prints:", "",
        "| road network | Greedy thesis | Greedy ours | A* thesis | A* ours |",
        "|---|---|---|---|---|",
        "| simple | 34.0 | 1.00 | 27.5 | 1.00 |",
        "| medium | 50.5 | 2.00 | 64.9 | 2.00 |",
        "| complex | 14.2 | 3.00 | 71.3 | 3.00 |", "",
        "Greedy − A* score, derived from Tables 5.1–5.3 (what the caption says):", "",
        "| road network | with prediction thesis | ours | without prediction thesis | ours |",
        "|---|---|---|---|---|",
        "| simple | 15.0 | 10.00 | 21.5 | 10.00 |",
        "| medium | 12.0 | 10.00 | -0.4 | 10.00 |",
        "| complex | 159.9 | 10.00 | 102.8 | 10.00 |"])
