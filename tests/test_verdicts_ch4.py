"""Known verdicts, both ways, for every chapter-4 finding (issue 27): Table 4.1's "best at"
and "worst at" (paired against each other thesis row, deterministic runs), Table 4.2's
"visibility decreases with the SNR" and "SNR 0.4 loses over a quarter".

The runs are constructed (tests/verdict_samples.py); the rows and columns each claim
compares are written here from the thesis's claim."""

from __future__ import annotations

import numpy as np
import pytest
import verdict_samples as vs

from mpctrack.reproduce import ch4
from mpctrack.reproduce.spec import tables
from mpctrack.reproduce.stats import HOLDS, REVERSED, UNCLEAR, Verdict

VIS = "visibility_ratio"
T41, T42 = tables()["table-4.1"], tables()["table-4.2"]
SPIRAL, SPIRAL_IN = "Spiral (thesis)", "SpiralIn [Rysdyk 2003]"
TWO_ARCS, CIRCLE = "Two Arcs [Stolle & Rysdyk 2003]", "Circle [Stolle & Rysdyk; Quigley; Rafi]"
ROSE, AIM = "Rose loitering mode [Lee et al. 2003]", "Target aim (η* = 0)"
THESIS_ROWS = (SPIRAL, SPIRAL_IN, TWO_ARCS, CIRCLE, ROSE, AIM)
SHORT = {SPIRAL: "Spiral", SPIRAL_IN: "SpiralIn", TWO_ARCS: "Two Arcs", CIRCLE: "Circle",
         ROSE: "Rose loitering mode", AIM: "Target aim"}
NMPC = "NMPC, converged (fatrop), chapter-5 cost with J_f (ours)"
COLS = ("V_t = 0", "V_t = 0.5 V_d", "V_t = 0.9 V_d")
# (check index, kind, row, column): Table 4.1's findings as the thesis states them
T41_FINDINGS = ((0, "best", SPIRAL, COLS[0]), (1, "best", SPIRAL, COLS[1]),
                (2, "best", TWO_ARCS, COLS[2]), (3, "worst", AIM, COLS[0]),
                (4, "worst", AIM, COLS[1]), (5, "worst", AIM, COLS[2]))


def _fresh41(k: int):
    """Table 4.1's check ``k`` built afresh from its finding (a mutation test must reach
    the factory, which the table calls once at import)."""
    _, kind, row, col = T41_FINDINGS[k]
    return (ch4.best_at if kind == "best" else ch4.worst_at)(row, col)


def _fresh42(k: int):
    return (ch4.decreasing, ch4.below_one_collapses)[k % 2](T42.rows[k // 2])


def test_every_table_4_1_and_4_2_finding_has_a_case() -> None:
    assert len(T41.checks) == len(T41_FINDINGS)
    assert len(T42.checks) == 2 * len(T42.rows)
    rng = np.random.default_rng(4)
    for spec, fresh in ((T41, _fresh41), (T42, _fresh42)):
        noise = {key: rng.normal(0.0, 0.05, vs.SEEDS) for key in spec.cells}
        s = vs.samples(spec, lambda key, seed, noise=noise: {VIS: 0.5 + noise[key][seed]})
        for k, check in enumerate(spec.checks):
            assert check(s) == fresh(k)(s), (spec.name, k)


def _t41(k: int, col: str, offsets: dict[str, float | np.ndarray]) -> tuple[str, Verdict]:
    """Check ``k`` on runs where, in column ``col``, each row sees base(seed) + its offset
    (rows not named: 0; every other column: base(seed))."""
    def value(key, s):
        v = vs.base(s)
        if key[1] == col and key[0] in offsets:
            off = offsets[key[0]]
            v += float(off[s]) if isinstance(off, np.ndarray) else float(off)
        return {VIS: v}
    statement, verdict = _fresh41(k)(vs.samples(T41, value))
    assert isinstance(verdict, Verdict)
    return statement, verdict


def _ladder(row: str, close: str, sign: float, d: np.ndarray | float) -> dict:
    """``row`` 0.3 above (sign +1) or below (−1) every other thesis row, ``close`` the
    nearest, at ``row``'s offset ∓ ``d``; the others spread 0.05 apart; NMPC (not a thesis
    row) far beyond ``row``, so it must not count."""
    offs: dict[str, float | np.ndarray] = {}
    rest = [r for r in THESIS_ROWS if r not in (row, close)]
    for j, r in enumerate(rest):
        offs[r] = sign * (-0.05 * j)
    offs[row] = sign * 0.3
    offs[close] = sign * 0.3 - sign * d
    offs[NMPC] = sign * 0.45
    return offs


@pytest.mark.parametrize("k,kind,row,col", T41_FINDINGS)
def test_table_4_1_finding_holds_just_below_alpha_and_not_just_above(k, kind, row, col
                                                                     ) -> None:
    sign = 1.0 if kind == "best" else -1.0
    close = CIRCLE if row != CIRCLE else ROSE
    statement, v = _t41(k, col, _ladder(row, close, sign, vs.diffs(vs.JUST_BELOW)))
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    assert v.method == "paired t" and v.n == vs.SEEDS
    assert statement.endswith(f"; deciding: vs {close.split(' [')[0]})")
    _, v = _t41(k, col, _ladder(row, close, sign, vs.diffs(vs.JUST_ABOVE)))
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    # the nearest row past it: reversed, and that row decides
    statement, v = _t41(k, col, _ladder(row, close, sign, -vs.diffs(vs.JUST_BELOW)))
    assert v.symbol == REVERSED
    assert statement.endswith(f"; deciding: vs {close.split(' [')[0]})")


@pytest.mark.parametrize("k,kind,row,col", T41_FINDINGS)
def test_table_4_1_deterministic_runs_are_decided_exactly(k, kind, row, col) -> None:
    """Equal differences on every seed (Table 4.1 has no noise): an exact verdict."""
    sign = 1.0 if kind == "best" else -1.0
    _, v = _t41(k, col, {row: sign * 0.2})
    assert (v.symbol, v.method) == (HOLDS, "exact (deterministic runs)")
    assert v.diff == pytest.approx(0.2)
    _, v = _t41(k, col, {row: -sign * 0.2})
    assert v.symbol == REVERSED
    # the claim is about its own column: the row best (worst) elsewhere does not count
    other = next(c for c in COLS if c != col)
    _, v = _t41(k, other, {row: sign * 0.2})
    assert v.symbol == UNCLEAR


def test_best_and_worst_statements_list_the_thesis_rows_by_visibility() -> None:
    offs = {SPIRAL: 0.4, SPIRAL_IN: 0.3, TWO_ARCS: 0.2, CIRCLE: 0.1, ROSE: 0.05, AIM: 0.0,
            NMPC: 0.45}
    m = float(np.mean([vs.base(s) for s in range(vs.SEEDS)]))
    listing = "; ".join(f"{SHORT[r]} {m + offs[r]:.1%}" for r in THESIS_ROWS)
    text, v = _t41(0, COLS[0], offs)
    assert v.symbol == HOLDS
    # every comparison is exact (p 0), so the weakest is the smallest difference
    assert text == f"Spiral (thesis) best at {COLS[0]} ({listing}; deciding: vs SpiralIn)"
    assert v.diff == pytest.approx(0.1)
    last = "; ".join(f"{SHORT[r]} {m + offs[r]:.1%}" for r in (ROSE, AIM))
    text, v = _t41(3, COLS[0], offs)
    assert text == (f"{AIM} worst at {COLS[0]} (last: {last}; deciding: vs Rose loitering "
                    "mode)")
    assert v.symbol == HOLDS and v.diff == pytest.approx(0.05)


# ------------------------------------------------------------------ Table 4.2
SNR_COLS = ("none", "25.8", "0.7", "0.4")  # the thesis's columns, in the order of the claim


def _run_of(key: tuple[str, str]) -> tuple[str, str]:
    cell = T42.cells[key]
    return cell.formulation, cell.planner


def _t42(k: int, levels: dict[str, float | np.ndarray], row: str | None = None
         ) -> tuple[str, Verdict]:
    """Check ``k``; in ``row`` (default: check k's row) column c sees base(seed) +
    levels[c] (columns not named: +1, above all, so that they would spoil a claim that
    read them)."""
    row = row or T42.rows[k // 2]
    # by run, not by cell: the two 0.5 V_d rows share their noise-free run
    mine = {_run_of((row, c)): c for c in T42.columns}

    def value(key, s):
        v = vs.base(s)
        if _run_of(key) in mine:
            off = levels.get(mine[_run_of(key)], 1.0)
            v += float(off[s]) if isinstance(off, np.ndarray) else float(off)
        return {VIS: v}
    statement, verdict = _fresh42(k)(vs.samples(T42, value))
    assert isinstance(verdict, Verdict)
    return statement, verdict


def _staircase(step: int, d: np.ndarray | float) -> dict[str, float | np.ndarray]:
    """0.3, 0.2, 0.1, 0.0 down the thesis's columns, step ``step`` replaced by ``d``."""
    drops = [0.1, 0.1, 0.1]
    drops[step] = d  # type: ignore[call-overload]
    out: dict[str, float | np.ndarray] = {"none": 0.3}
    level: float | np.ndarray = 0.3
    for c, drop in zip(SNR_COLS[1:], drops, strict=True):
        level = level - drop
        out[c] = level
    return out


@pytest.mark.parametrize("k", range(0, 6, 2))
@pytest.mark.parametrize("step", range(3))
def test_decreasing_with_the_snr_at_every_step(k: int, step: int) -> None:
    row = T42.rows[k // 2]
    text, v = _t42(k, _staircase(step, vs.diffs(vs.JUST_BELOW)))
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    assert text.endswith(f"; deciding step: {SNR_COLS[step]} → {SNR_COLS[step + 1]})")
    _, v = _t42(k, _staircase(step, vs.diffs(vs.JUST_ABOVE)))
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    text, v = _t42(k, _staircase(step, -vs.diffs(vs.JUST_BELOW)))
    assert v.symbol == REVERSED
    assert text.endswith(f"; deciding step: {SNR_COLS[step]} → {SNR_COLS[step + 1]})")
    # another row's decrease does not decide this row's finding
    other = T42.rows[2] if k // 2 != 2 else T42.rows[0]  # a row sharing no run
    _, v = _t42(k, _staircase(step, 0.1), row=other)
    assert v.symbol == UNCLEAR
    assert row != other


def test_decreasing_statement_by_hand() -> None:
    m = float(np.mean([vs.base(s) for s in range(vs.SEEDS)]))
    text, v = _t42(0, _staircase(1, 0.05))
    vals = ", ".join(f"SNR {c}: {m + lv:.1%}" for c, lv in
                     zip(SNR_COLS, (0.3, 0.2, 0.15, 0.05), strict=True))
    assert text == (f"spiral, V_t = 0.5 V_d, uniform noise: visibility decreases with the SNR "
                    f"at every step ({vals}; deciding step: 25.8 → 0.7)")
    assert v.symbol == HOLDS and v.diff == pytest.approx(0.05)


def _collapse(k: int, noisy: np.ndarray | float) -> tuple[str, Verdict]:
    """Row k's SNR-0.4 cell at ``noisy`` + 0.75·clean(seed), clean = 0.3 + base(seed)."""
    row = T42.rows[k // 2]

    def value(key, s):
        clean = 0.3 + vs.base(s)
        v = vs.base(s)
        if _run_of(key) == _run_of((row, "none")):
            v = clean
        elif _run_of(key) == _run_of((row, "0.4")):
            v = 0.75 * clean + (float(noisy[s]) if isinstance(noisy, np.ndarray) else noisy)
        return {VIS: v}
    statement, verdict = _fresh42(k)(vs.samples(T42, value))
    assert isinstance(verdict, Verdict)
    return statement, verdict


@pytest.mark.parametrize("k", range(1, 6, 2))
def test_snr_below_one_loses_more_than_a_quarter_both_ways(k: int) -> None:
    row = T42.rows[k // 2]
    text, v = _collapse(k, -vs.diffs(vs.JUST_BELOW))
    assert v.symbol == HOLDS and v.p == pytest.approx(vs.JUST_BELOW, rel=1e-6)
    clean = 0.3 + float(np.mean([vs.base(s) for s in range(vs.SEEDS)]))
    worst = 0.75 * clean - float(vs.diffs(vs.JUST_BELOW).mean())
    assert text == (f"{row.split(' (')[0]}: SNR 0.4 loses more than a quarter of the "
                    f"noise-free visibility ({worst:.1%} vs {clean:.1%}; Δ = 0.75·clean − "
                    "noisy)")
    _, v = _collapse(k, -vs.diffs(vs.JUST_ABOVE))
    assert v.symbol == UNCLEAR and v.p == pytest.approx(vs.JUST_ABOVE, rel=1e-6)
    _, v = _collapse(k, vs.diffs(vs.JUST_BELOW))
    assert v.symbol == REVERSED
    # losing a fifth (0.8·clean on every seed) is not losing a quarter: exactly reversed
    text, v = _collapse(k, np.array([0.05 * (0.3 + vs.base(s)) for s in range(vs.SEEDS)]))
    assert v.symbol == REVERSED
