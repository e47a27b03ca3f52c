"""Known verdicts, both ways, for every chapter-6 finding (issue 27): each game rule above
the random test case, the thesis's best rule of each table, the escape guard against the
thesis's best figure and against every other rule, two pursuers against one, Pareto lower;
and the derived lines (the paired ranking, the Nash fallback shares) computed by hand.

The runs are constructed (tests/verdict_samples.py); which cells a claim compares is
written here from the thesis's claim."""

from __future__ import annotations

import numpy as np
import pytest
import verdict_samples as vs
from scipy import stats

from mpctrack.reproduce import ch6
from mpctrack.reproduce.spec import Samples, tables
from mpctrack.reproduce.stats import HOLDS, REVERSED, UNCLEAR, Verdict

VIS, LOSS = "visibility_ratio", "vis_loss_s"


@pytest.fixture(autouse=True)
def _no_game_solving(monkeypatch):
    """The derived section ends with the game solvers on the shipped games (reproduce/
    game_solvers.py, tested on its own): stubbed here, the ranking lines are the subject."""
    from mpctrack.reproduce import game_solvers

    monkeypatch.setattr(game_solvers, "section", lambda formulation, quick: "### games")
VARIANT = "tall buildings, committed evader"
RULES = ("Nash", "Minimax", "Utility max")
RANDOM = "Random (test case)"
SINGLE = {"table-6.1": ("low density", "Nash"), "table-6.2": ("high density", "Nash"),
          "table-6.3": ("medium density", "Minimax")}  # first row, the thesis's best rule
GUARD = "Escape guard (ours)"
GUARD_AMONG = ("Local minimax", "Utility max", "Nash", "Minimax", "Nash (mixed)",
               "Nash (mixed, BR)")
TEAM_ROW, ONE = "four occluders", "One pursuer (utility max)"


def _fresh(name: str, k: int):
    """Check ``k`` of table ``name`` built afresh from its finding (the tables call the
    factories once, at import: a mutation test must reach them)."""
    if name == "table-6.4":
        cols = ("Cooperative Nash", "Hierarchical utility max")
        return ch6._fewer_losses(cols[k]) if k < 2 else ch6._pareto_lower
    row, best = SINGLE[name]
    rows = (row, VARIANT)
    if k < 2 * len(RULES):
        return ch6._above_random(rows[k // len(RULES)], RULES[k % len(RULES)])
    if k < 2 * len(RULES) + 2:
        return ch6._best(rows[k - 2 * len(RULES)], best, RULES)
    return ch6._beats(row, GUARD, "Nash", 0.98, GUARD_AMONG)[k - 2 * len(RULES) - 2]


@pytest.mark.parametrize("name", [*sorted(SINGLE), "table-6.4"])
def test_the_tables_run_the_checks_their_findings_name(name: str) -> None:
    spec = tables()[name]
    rng = np.random.default_rng(6)
    noise = {key: rng.normal(0.0, 0.05, vs.SEEDS) for key in spec.cells}
    s = vs.samples(spec, lambda key, seed: {VIS: 0.5 + noise[key][seed],
                                            LOSS: 30.0 + 100 * noise[key][seed]})
    for k, check in enumerate(spec.checks):
        assert check(s) == _fresh(name, k)(s), k


def _verdict(name: str, k: int, moves: dict, metric: str = VIS,
             level=vs.base) -> tuple[str, Verdict]:
    spec = tables()[name]
    statement, v = _fresh(name, k)(vs.samples(spec, vs.shifted(metric, moves, level=level)))
    assert isinstance(v, Verdict)
    return statement, v


def _mean(level=vs.base) -> float:
    return float(np.mean([level(s) for s in range(vs.SEEDS)]))


@pytest.mark.parametrize("name", sorted(SINGLE))
def test_the_single_pursuer_tables_have_their_findings(name: str) -> None:
    extra = 2 if name == "table-6.2" else 0
    assert len(tables()[name].checks) == 2 * len(RULES) + 2 + extra


def _above_random_cases():
    for name, (row, _) in sorted(SINGLE.items()):
        for r_i, r in enumerate((row, VARIANT)):
            for c_i, c in enumerate(RULES):
                yield pytest.param(name, r_i * len(RULES) + c_i, r, c, id=f"{name}-{r}-{c}")


@pytest.mark.parametrize("name,k,row,col", list(_above_random_cases()))
def test_a_rule_above_the_random_test_case_both_ways(name, k, row, col) -> None:
    d = vs.diffs(vs.JUST_BELOW)
    text, v = _verdict(name, k, {(row, col): d})
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    m = _mean()
    assert text == (f"{row}: {col} sees the evader more than the random test case "
                    f"({m + d.mean():.1%} vs {m:.1%})")
    _, v = _verdict(name, k, {(row, RANDOM): d})
    assert v.symbol == REVERSED
    _, v = _verdict(name, k, {(row, col): vs.diffs(vs.JUST_ABOVE)})
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    # the other row's rule does not count
    other = VARIANT if row != VARIANT else SINGLE[name][0]
    _, v = _verdict(name, k, {(other, col): d})
    assert v.symbol == UNCLEAR


def _best_cases():
    for name, (row, best) in sorted(SINGLE.items()):
        for r_i, r in enumerate((row, VARIANT)):
            yield pytest.param(name, 2 * len(RULES) + r_i, r, best, id=f"{name}-{r}")


@pytest.mark.parametrize("name,k,row,best", list(_best_cases()))
def test_the_thesis_best_rule_both_ways_and_the_deciding_pair(name, k, row, best) -> None:
    others = [c for c in RULES if c != best]
    for close in others:
        far = next(c for c in others if c != close)
        moves = {(row, best): 0.2, (row, close): 0.2 - vs.diffs(vs.JUST_BELOW), (row, far): 0.0,
                 (row, RANDOM): 0.5}  # the random case, far above, is not one of the rules
        text, v = _verdict(name, k, moves)
        assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
        assert text.endswith(f"; deciding pair: {best} vs {close})")
        m = _mean()
        vals = ", ".join(f"{c} {m + float(np.mean(moves[(row, c)])):.1%}" for c in RULES)
        assert text == (f"{row}: thesis, {best} is the best of {', '.join(RULES)} ({vals}; "
                        f"deciding pair: {best} vs {close})")
        moves[(row, close)] = 0.2 - vs.diffs(vs.JUST_ABOVE)
        _, v = _verdict(name, k, moves)
        assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
        moves[(row, close)] = 0.2 + vs.diffs(vs.JUST_BELOW)
        text, v = _verdict(name, k, moves)
        assert v.symbol == REVERSED and text.endswith(f"vs {close})")


def test_the_escape_guard_against_the_thesis_figure_both_ways() -> None:
    """One-sample test of each seed's visibility against the thesis's 98 %."""
    row = "high density"

    def at(x: float):  # every cell at x (+ the guard's move)
        return lambda s: x
    d = vs.diffs(vs.JUST_BELOW)
    text, v = _verdict("table-6.2", 8, {(row, GUARD): d}, level=at(0.98))
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    assert v.diff == pytest.approx(float(d.mean()), rel=1e-6)
    assert text == (f"{row}: {GUARD} sees the evader more than the thesis's best (Nash 98%; "
                    f"ours {0.98 + d.mean():.1%}; each seed against the thesis's figure)")
    _, v = _verdict("table-6.2", 8, {(row, GUARD): -d}, level=at(0.98))
    assert v.symbol == REVERSED
    _, v = _verdict("table-6.2", 8, {(row, GUARD): vs.diffs(vs.JUST_ABOVE)}, level=at(0.98))
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    # our other columns far above 98 % do not make the guard beat the thesis
    _, v = _verdict("table-6.2", 8, {(row, GUARD): -d, (row, "Nash"): 0.5}, level=at(0.98))
    assert v.symbol == REVERSED


@pytest.mark.parametrize("close", GUARD_AMONG)
def test_the_escape_guard_beats_every_other_rule_both_ways(close: str) -> None:
    row = "high density"
    moves = {(row, c): -0.1 for c in GUARD_AMONG}
    moves[(row, close)] = -vs.diffs(vs.JUST_BELOW)
    moves[(row, RANDOM)] = 0.3  # not one of the rules it is claimed to beat
    text, v = _verdict("table-6.2", 9, moves)
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    m = _mean()
    shown = ", ".join(f"{c} {m + float(np.mean(moves.get((row, c), 0.0))):.1%}"
                      for c in (GUARD, *GUARD_AMONG))
    assert text == (f"{row}: {GUARD} beats every other rule of this row ({shown}; deciding "
                    f"pair: {GUARD} vs {close})")
    moves[(row, close)] = -vs.diffs(vs.JUST_ABOVE)
    _, v = _verdict("table-6.2", 9, moves)
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    moves[(row, close)] = vs.diffs(vs.JUST_BELOW)
    _, v = _verdict("table-6.2", 9, moves)
    assert v.symbol == REVERSED


@pytest.mark.parametrize("k,col", [(0, "Cooperative Nash"), (1, "Hierarchical utility max")])
def test_two_pursuers_lose_the_evader_for_less_time_both_ways(k: int, col: str) -> None:
    def level(s):
        return 20.0 + 3.0 * s
    d = vs.diffs(vs.JUST_BELOW)
    text, v = _verdict("table-6.4", k, {(TEAM_ROW, col): -d}, LOSS, level)
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    m = _mean(level)
    assert text == (f"{col} (two pursuers) loses the evader for less time than one pursuer "
                    f"({m - d.mean():.1f} s vs {m:.1f} s)")
    _, v = _verdict("table-6.4", k, {(TEAM_ROW, col): d}, LOSS, level)
    assert v.symbol == REVERSED
    _, v = _verdict("table-6.4", k, {(TEAM_ROW, ONE): vs.diffs(vs.JUST_ABOVE)}, LOSS, level)
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)


@pytest.mark.parametrize("close", ["Cooperative Nash", "Hierarchical utility max"])
def test_pareto_scores_lower_both_ways(close: str) -> None:
    far = "Hierarchical utility max" if close == "Cooperative Nash" else "Cooperative Nash"
    moves = {(TEAM_ROW, far): 0.2, (TEAM_ROW, close): vs.diffs(vs.JUST_BELOW),
             (TEAM_ROW, "Team utility (6.19)"): -0.3}  # not compared
    text, v = _verdict("table-6.4", 2, moves)
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    m = _mean()
    assert text == (f"thesis: Pareto scores lower ({m:.1%}; Cooperative Nash "
                    f"{m + float(np.mean(moves[(TEAM_ROW, 'Cooperative Nash')])):.1%}, "
                    "Hierarchical utility max "
                    f"{m + float(np.mean(moves[(TEAM_ROW, 'Hierarchical utility max')])):.1%})")
    moves[(TEAM_ROW, close)] = vs.diffs(vs.JUST_ABOVE)
    _, v = _verdict("table-6.4", 2, moves)
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    moves[(TEAM_ROW, close)] = -vs.diffs(vs.JUST_BELOW)
    _, v = _verdict("table-6.4", 2, moves)
    assert v.symbol == REVERSED


# ------------------------------------------------------------------ derived lines
def test_ranking_and_fallback_shares_by_hand() -> None:
    """table-6.1's derived section: each row's columns by mean visibility, each step a
    paired verdict (> significant, ≈ not), and each Nash cell's fallback share."""
    spec = tables()["table-6.1"]
    row = "low density"
    p_nm, p_mu = 0.046, 0.054  # either side of 5 %, clear of rounding at 2 digits
    d = vs.diffs(p_nm)
    up = {"Nash": 0.3, "Minimax": 0.3 - d, "Utility max": 0.3 - d - vs.diffs(p_mu)}
    recs = vs.records(spec, vs.shifted(VIS, {(row, c): v for c, v in up.items()}))
    statuses = {("ch6-light", "nash"): {"nash-pure": 6, "nash-fallback-regret": 2, "x": 9},
                ("ch6-light-tall", "nash"): {"nash-pure": 3, "nash-fallback-regret": 1}}
    for r in recs:
        st = statuses.get((r["formulation"], r["planner"]))
        if st and r["seed"] < 2:  # two seeds of counts: summed
            r["statuses"] = st
    text = spec.derive(Samples(spec, recs))
    lines = text.splitlines()
    m = _mean()
    means = {c: m + float(np.mean(v)) for c, v in up.items()}
    # the columns at the base level tie: a stable sort keeps the table's order
    rest = [c for c in spec.columns if c not in up]
    p_ur = stats.ttest_1samp(np.asarray(up["Utility max"]), 0.0).pvalue  # vs the base level
    expect = (f"- Ranking, {row}: Nash {means['Nash']:.1%} > Minimax {means['Minimax']:.1%} "
              f"(p {p_nm:.2g}) ≈ Utility max {means['Utility max']:.1%} (p {p_mu:.2g}) > "
              f"{rest[0]} {m:.1%} (p {p_ur:.2g})")
    assert lines[0].startswith(expect)
    assert f"≈ {rest[1]} {m:.1%} (p 1)" in lines[0]
    assert lines[1].startswith(f"- Ranking, {VARIANT}: ")
    assert lines[2] == ("- Nash fallback share (game decisions with no pure equilibrium "
                        "found, played as the least-regret profile): low density / Nash: 25% "
                        f"of 16; {VARIANT} / Nash: 25% of 8")
    assert lines[3:] == ["", "### games"]  # then the solvers on identical games


def test_a_ranking_step_reversed_on_the_common_seeds_is_marked() -> None:
    """Means over each cell's own seeds, verdicts over the seeds both ran: a column ahead
    on its mean but behind on the shared seeds is printed '<'."""
    spec = tables()["table-6.3"]
    row = "medium density"
    recs = vs.records(spec, vs.shifted(VIS, {(row, "Nash"): -vs.diffs(vs.JUST_BELOW)}))
    recs.append({"formulation": "ch6-medium", "planner": "nash", "seed": 9,
                 "metrics": {VIS: 50.0}})  # one extra run lifts Nash's mean to the top
    line = spec.derive(Samples(spec, recs)).splitlines()[0]
    assert line.startswith(f"- Ranking, {row}: Nash ")
    assert f" < {spec.columns[1]} " in line


def test_no_nash_plays_no_fallback_line() -> None:
    spec = tables()["table-6.1"]
    lines = spec.derive(vs.samples(spec, vs.shifted(VIS, {}))).splitlines()
    assert [x[:10] for x in lines[:2]] == ["- Ranking,"] * 2
    assert not any(x.startswith("- Nash fallback share") for x in lines)
    assert lines[2:] == ["", "", "### games"]  # an empty fallback line, then the games


def test_a_ranking_on_too_few_seeds_is_by_means_only() -> None:
    """A step on under 3 paired seeds is not decided ('·', no p-value) and the line is then
    a ranking by means, with the fewest pairs of any step; decided steps keep their sign."""
    spec = tables()["table-6.3"]
    row = "medium density"
    up = {"Minimax": 0.3, "Nash": 0.2, "Utility max": 0.1}
    recs = vs.records(spec, vs.shifted(VIS, {(row, c): v for c, v in up.items()}), seeds=3)
    recs = [r for r in recs if not (r["formulation"] == "ch6-medium" and r["planner"] == "nash"
                                    and r["seed"] == 2)]  # Nash: 2 seeds
    line = spec.derive(Samples(spec, recs)).splitlines()[0]
    m3 = float(np.mean([vs.base(s) for s in range(3)]))
    m2 = float(np.mean([vs.base(s) for s in range(2)]))
    rest = [c for c in spec.columns if c not in up]
    assert line == (f"- Ranking by means, {row} (too small to decide, n = 2): Minimax "
                    f"{m3 + 0.3:.1%} · Nash {m2 + 0.2:.1%} · Utility max {m3 + 0.1:.1%} > "
                    f"{rest[0]} {m3:.1%} (p 0) "
                    + " ".join(f"≈ {c} {m3:.1%} (p 1)" for c in rest[1:]))
