"""The report layer (issue 18): the "ours" column is the mean ± 95% CI of the stored runs,
the thesis column never feeds it nor the findings, and the findings checks reach their
verdict both ways on inputs whose verdict is known. References computed here."""

from __future__ import annotations

import inspect
import math
import statistics

import numpy as np
import pytest

from mpctrack.reproduce.spec import Cell, Samples, TableSpec, paired_check, render_table, tables
from mpctrack.reproduce.stats import HOLDS, REVERSED, Verdict

T_975_2 = 4.302652729911275  # Student t quantile 0.975 with 2 degrees of freedom (tables)

ROWS, COLS = ("r1", "r2"), ("A", "B")


def _spec(thesis_scale: float = 1.0) -> TableSpec:
    cells = {(r, c): Cell(f"form-{r}", f"plan-{c}",
                          {"vis_loss_s": thesis_scale * 777.7, "visibility_ratio": 0.123})
             for r in ROWS for c in COLS}
    check = paired_check(("r1", "A"), ("r1", "B"), "vis_loss_s", "lower",
                         "A loses less ({ours:.1f} vs {theirs:.1f})")
    return TableSpec(name="t", title="t", thesis_ref="none", metrics=("vis_loss_s",
                     "visibility_ratio"), rows=ROWS, columns=COLS, cells=cells, seeds=3,
                     checks=(check,))


def _records(shift: float = 0.0) -> list[dict]:
    out = []
    for i, (r, c) in enumerate([(r, c) for r in ROWS for c in COLS]):
        for seed, v in enumerate((10.0, 14.0, 21.0)):
            loss = v + 5.0 * i + (shift if c == "A" else 0.0) + 0.1 * seed * (c == "A")
            out.append({"formulation": f"form-{r}", "planner": f"plan-{c}", "seed": seed,
                        "metrics": {"vis_loss_s": loss, "visibility_ratio": 0.5 + 0.01 * seed
                                    + 0.02 * i}})
    return out


def _ours(text: str, metric_header: str) -> list[list[str]]:
    """The table of ``metric_header``: the rows' cells, thesis and ours alternating."""
    lines = text.splitlines()
    start = next(i for i, x in enumerate(lines) if x.startswith(f"| {metric_header} |"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def test_ours_is_the_mean_and_interval_of_the_stored_runs() -> None:
    records = _records()
    text = render_table(_spec(), records, quick=False)
    for row in _ours(text, "loss (s)"):
        r = row[0]
        for j, c in enumerate(COLS):
            vals = [x["metrics"]["vis_loss_s"] for x in records
                    if x["formulation"] == f"form-{r}" and x["planner"] == f"plan-{c}"]
            mean = statistics.fmean(vals)
            half = T_975_2 * statistics.stdev(vals) / math.sqrt(3)
            assert row[1 + 2 * j] == "777.7"  # the thesis column
            assert row[2 + 2 * j] == f"{mean:.1f} ± {half:.1f}"
    for row in _ours(text, "τ_vis"):
        r = row[0]
        for j, c in enumerate(COLS):
            vals = [x["metrics"]["visibility_ratio"] for x in records
                    if x["formulation"] == f"form-{r}" and x["planner"] == f"plan-{c}"]
            mean = statistics.fmean(vals)
            half = T_975_2 * statistics.stdev(vals) / math.sqrt(3)
            assert row[1 + 2 * j] == "12.3%"
            assert row[2 + 2 * j] == f"{100 * mean:.1f}% ± {100 * half:.1f}"


def test_the_thesis_column_feeds_neither_ours_nor_the_findings() -> None:
    records = _records()
    a = render_table(_spec(1.0), records, quick=False)
    b = render_table(_spec(0.5), records, quick=False)
    ours_a = [row[2::2] for row in _ours(a, "loss (s)")]
    ours_b = [row[2::2] for row in _ours(b, "loss (s)")]
    assert ours_a == ours_b
    assert [row[1::2] for row in _ours(b, "loss (s)")][0] == ["388.9", "388.9"]
    findings = lambda t: [x for x in t.splitlines() if x.startswith("- ")]  # noqa: E731
    assert findings(a) == findings(b) and findings(a)


def test_the_findings_line_follows_the_runs_both_ways() -> None:
    """A clearly better cell A gives ✔, a clearly worse one ✘ (paired over the seeds)."""
    better = render_table(_spec(), _records(shift=-20.0), quick=False)
    worse = render_table(_spec(), _records(shift=+20.0), quick=False)
    line = lambda t: next(x for x in t.splitlines() if "A loses less" in x)  # noqa: E731
    assert line(better).startswith(f"- {HOLDS}")
    assert line(worse).startswith(f"- {REVERSED}")


def _paired_checks():
    for name, spec in tables().items():
        for k, check in enumerate(spec.checks):
            cv = inspect.getclosurevars(check).nonlocals
            if {"ours", "theirs", "metric", "better"} <= set(cv):
                yield pytest.param(spec, check, cv, id=f"{name}-{k}")


@pytest.mark.parametrize("spec,check,cv", list(_paired_checks()))
def test_every_paired_finding_reaches_both_verdicts(spec, check, cv) -> None:
    """Each registered paired finding, fed runs where ``ours`` is clearly better on its
    metric (and then clearly worse) on every seed, holds (and then is reversed)."""
    def samples(sign: float) -> Samples:
        recs = []
        for key, cell in spec.cells.items():
            for seed in range(4):
                base = 50.0 + 3.0 * seed
                if key == cv["ours"]:
                    step = 10.0 + seed if cv["better"] == "higher" else -10.0 - seed
                    base += sign * step
                recs.append({"formulation": cell.formulation, "planner": cell.planner,
                             "seed": seed, "metrics": {cv["metric"]: base}})
        return Samples(spec, recs)

    _, holds = check(samples(+1.0))
    _, reversed_ = check(samples(-1.0))
    assert isinstance(holds, Verdict) and holds.symbol == HOLDS
    assert isinstance(reversed_, Verdict) and reversed_.symbol == REVERSED


# ------------------------------------------- the findings checks that are not paired_check
# Each kind of ch4/ch6 finding gets inputs whose verdict is known, written from the claim
# the thesis makes (not from the check's code): the claim clearly true on every seed (✔),
# clearly false (✘), and true against all but one comparison (✘: "best" means best of
# all). Per-seed values vary, so the paired tests see a spread.
SEEDS = 4
VIS, LOSS = "visibility_ratio", "vis_loss_s"


def _base(seed: int) -> dict[str, float]:
    return {VIS: 0.5 + 0.02 * seed, LOSS: 60.0 + 2.0 * seed}


def _gap(seed: int) -> float:
    return 0.2 + 0.01 * seed


def _best_at(cv: dict, case: str) -> dict:
    """ch4 best_at(row, col): row has the highest visibility of the thesis's rows in col."""
    from mpctrack.reproduce.ch4 import THESIS_ROWS

    row, col = cv["row"], cv["col"]
    sign = -1.0 if case == "reversed" else 1.0
    out = {(row, col): lambda s: {VIS: _base(s)[VIS] + sign * _gap(s)}}
    if case == "partial":  # one other row higher still
        other = next(r for r in THESIS_ROWS if r != row)
        out[(other, col)] = lambda s: {VIS: _base(s)[VIS] + 1.5 * _gap(s)}
    return out


def _worst_at(cv: dict, case: str) -> dict:
    """ch4 worst_at(row, col): row has the lowest visibility of the thesis's rows in col."""
    from mpctrack.reproduce.ch4 import THESIS_ROWS

    row, col = cv["row"], cv["col"]
    sign = -1.0 if case == "reversed" else 1.0
    out = {(row, col): lambda s: {VIS: _base(s)[VIS] - sign * _gap(s)}}
    if case == "partial":
        other = next(r for r in THESIS_ROWS if r != row)
        out[(other, col)] = lambda s: {VIS: _base(s)[VIS] - 1.5 * _gap(s)}
    return out


def _decreasing(cv: dict, case: str) -> dict:
    """ch4 decreasing(row): visibility falls at every step down the thesis's SNR columns."""
    row, cols = cv["row"], cv["cols"]
    sign = -1.0 if case == "reversed" else 1.0
    out = {}
    for k, c in enumerate(cols):
        step = -1.0 if case == "partial" and k == len(cols) - 1 else 1.0  # last step rises
        level = 0.5 + sign * 0.1 * (len(cols) / 2 - k) + (0.2 if step < 0 else 0.0)
        out[(row, c)] = lambda s, level=level, k=k: {VIS: level + 0.004 * s * (k + 1)}
    return out


def _below_one_collapses(cv: dict, case: str) -> dict:
    """ch4 below_one_collapses(row): at SNR 0.4 more than a quarter of the noise-free
    visibility is lost: 0.70 of it holds, 0.80 of it is reversed."""
    if case == "partial":
        return {}
    row = cv["row"]
    kept = 0.70 if case == "holds" else 0.80

    def clean(s: int) -> float:
        return 0.8 + 0.02 * s
    return {(row, "none"): lambda s: {VIS: clean(s)},
            (row, "0.4"): lambda s: {VIS: kept * clean(s) + 0.001 * s * s}}


def _above_random(cv: dict, case: str) -> dict:
    """ch6 _above_random(row, col): col sees the evader more than the random test case."""
    if case == "partial":
        return {}
    sign = -1.0 if case == "reversed" else 1.0
    return {(cv["row"], cv["col"]): lambda s: {VIS: _base(s)[VIS] + sign * _gap(s)}}


def _best(cv: dict, case: str) -> dict:
    """ch6 _best(row, col, among): col beats each other column of among."""
    row, col, among = cv["row"], cv["col"], cv["among"]
    sign = -1.0 if case == "reversed" else 1.0
    out = {(row, col): lambda s: {VIS: _base(s)[VIS] + sign * _gap(s)}}
    if case == "partial":
        other = next(c for c in among if c != col)
        out[(row, other)] = lambda s: {VIS: _base(s)[VIS] + 1.5 * _gap(s)}
    return out


def _fewer_losses(cv: dict, case: str) -> dict:
    """ch6 _fewer_losses(col): two pursuers lose the evader for less time than one."""
    from mpctrack.reproduce.ch6 import TEAM_ROW

    if case == "partial":
        return {}
    sign = -1.0 if case == "reversed" else 1.0
    return {(TEAM_ROW, cv["col"]): lambda s: {LOSS: _base(s)[LOSS] - sign * (20.0 + s)}}


def _pareto_lower(cv: dict, case: str) -> dict:
    """ch6 _pareto_lower: Pareto scores lower than both other team rules."""
    from mpctrack.reproduce.ch6 import TEAM_ROW

    sign = -1.0 if case == "reversed" else 1.0
    out = {(TEAM_ROW, "Pareto"): lambda s: {VIS: _base(s)[VIS] - sign * _gap(s)}}
    if case == "partial":  # lower than one, not the other
        out[(TEAM_ROW, "Cooperative Nash")] = lambda s: {VIS: _base(s)[VIS] - 1.5 * _gap(s)}
    return out


def _beats_thesis(cv: dict, case: str) -> dict:
    """ch6 _beats(...) vs_thesis: col sees the evader more than the thesis's best figure
    (each seed against that number)."""
    if case == "partial":
        return {}
    t = cv["thesis"]
    if case == "holds":
        return {(cv["row"], cv["col"]): lambda s: {VIS: t + (1 - t) * (0.3 + 0.1 * s)}}
    return {(cv["row"], cv["col"]): lambda s: {VIS: t - 0.1 - 0.01 * s}}


def _beats_ours(cv: dict, case: str) -> dict:
    """ch6 _beats(...) vs_ours: col beats each of our columns ``among``."""
    row, col, among = cv["row"], cv["col"], cv["among"]
    sign = -1.0 if case == "reversed" else 1.0
    out = {(row, col): lambda s: {VIS: _base(s)[VIS] + sign * _gap(s)}}
    if case == "partial":
        out[(row, among[-1])] = lambda s: {VIS: _base(s)[VIS] + 1.5 * _gap(s)}
    return out


KNOWN = {"best_at": _best_at, "worst_at": _worst_at, "decreasing": _decreasing,
         "below_one_collapses": _below_one_collapses, "_above_random": _above_random,
         "_best": _best, "_fewer_losses": _fewer_losses, "_pareto_lower": _pareto_lower,
         "_beats.vs_thesis": _beats_thesis, "_beats.vs_ours": _beats_ours}


def _kind(check) -> str:
    """``best_at`` for best_at's ``check`` closure, ``_beats.vs_ours`` for a named one."""
    return check.__qualname__.replace(".<locals>.check", "").replace(".<locals>.", ".")


def _known_samples(spec: TableSpec, overrides: dict) -> Samples:
    """Runs of every cell on SEEDS seeds: the base values, with ``overrides[key](seed)``
    on the cells named (two keys that share a run share its values)."""
    runs: dict[tuple[str, str], dict[int, dict[str, float]]] = {}
    for key, cell in spec.cells.items():
        run = runs.setdefault((cell.formulation, cell.planner),
                              {s: _base(s) for s in range(SEEDS)})
        if key in overrides:
            for s in range(SEEDS):
                run[s] = {**run[s], **overrides[key](s)}
    return Samples(spec, [{"formulation": f, "planner": p, "seed": s, "metrics": m}
                          for (f, p), by_seed in runs.items() for s, m in by_seed.items()])


def _unpaired_checks():
    for name, spec in tables().items():
        for k, check in enumerate(spec.checks):
            if check.__module__.rsplit(".", 1)[-1] not in ("ch4", "ch6"):
                continue
            if {"ours", "theirs", "metric", "better"} <= set(
                    inspect.getclosurevars(check).nonlocals):
                continue  # a paired_check: test_every_paired_finding_reaches_both_verdicts
            yield pytest.param(spec, check, id=f"{name}-{k}-{_kind(check)}")


def test_the_unpaired_findings_are_the_known_kinds() -> None:
    """Every ch4/ch6 finding that is not a paired_check is one of the kinds given
    known-verdict inputs here (a new kind needs its own)."""
    kinds = {_kind(p.values[1]) for p in _unpaired_checks()}
    assert kinds and kinds <= set(KNOWN), kinds - set(KNOWN)


@pytest.mark.parametrize("spec,check", list(_unpaired_checks()))
def test_every_unpaired_finding_reaches_both_verdicts(spec, check) -> None:
    """Fed runs where the thesis's claim clearly holds on every seed, the finding holds;
    where it is clearly false, or true against all but one comparison, it is reversed."""
    build = KNOWN[_kind(check)]
    cv = inspect.getclosurevars(check).nonlocals
    for case, expected in (("holds", HOLDS), ("reversed", REVERSED), ("partial", REVERSED)):
        overrides = build(cv, case)
        if not overrides:
            continue  # a single comparison: no partial case
        text, verdict = check(_known_samples(spec, overrides))
        assert isinstance(verdict, Verdict) and verdict.symbol == expected, (case, text,
                                                                               verdict)
        assert isinstance(text, str) and text


# ------------------------------------------------------------------- the report cells
T_975_1 = 12.706204736174707  # Student t quantile 0.975 with 1 degree of freedom (tables)


def test_mean_ci_over_zero_one_and_two_finite_values() -> None:
    """Non-finite and missing values are dropped; none: NaN, NaN, 0; one: the value and
    no interval; two: mean ± t(0.975, 1)·s/√2."""
    from mpctrack.experiments.report import mean_ci

    m, h, n = mean_ci([None, math.nan, math.inf])
    assert math.isnan(m) and math.isnan(h) and n == 0
    m, h, n = mean_ci([None, 4.0, math.nan])
    assert (m, n) == (4.0, 1) and math.isnan(h)
    m, h, n = mean_ci([3.0, None, 7.0])
    assert (m, n) == (5.0, 2)
    assert h == pytest.approx(T_975_1 * statistics.stdev([3.0, 7.0]) / math.sqrt(2))


def test_cell_text_of_known_and_unknown_metrics() -> None:
    """Percentages with their interval in points; a metric the table does not know is
    printed with two decimals; a missing value is a dash."""
    from mpctrack.experiments.report import fmt

    assert fmt("visibility_ratio", 0.5, 0.5) == "50.0% ± 50.0"
    assert fmt("visibility_ratio", 0.25) == "25.0%"
    assert fmt("vis_loss_s", 12.345, 1.25) == "12.3 ± 1.2"
    assert fmt("someone_elses_metric", 1.23456, 0.5) == "1.23 ± 0.50"
    assert fmt("someone_elses_metric", 2.0) == "2.00"
    for missing in (None, math.nan, math.inf):
        assert fmt("vis_loss_s", missing) == "–"


def test_the_safety_columns_total_the_stored_runs() -> None:
    """The compute-cost table's counts are the totals over the cell's runs (planner and
    simulator guard overrides together; a missing count is 0), its clearance the least
    over the runs that have one; a cell without runs shows dashes."""
    records = []
    for i, (r, c) in enumerate([(r, c) for r in ROWS for c in COLS][:3]):  # r2/B: no runs
        for seed in range(3):
            m = {"vis_loss_s": 10.0 + seed, "visibility_ratio": 0.5,
                 "nfz_incursions": (i + seed) % 3, "safety_overrides": 2 * seed + i,
                 "guard_overrides": seed, "solver_failures": i * seed,
                 "fallbacks": 5 - seed - i, "min_nfz_clearance_m": 30.0 - 7.5 * seed + i}
            if seed == 1:
                del m["fallbacks"]  # not recorded by this run
                m["min_nfz_clearance_m"] = None
            records.append({"formulation": f"form-{r}", "planner": f"plan-{c}", "seed": seed,
                            "metrics": m})
    text = render_table(_spec(), records, quick=False)
    lines = text.splitlines()
    start = next(i for i, x in enumerate(lines) if x.startswith("| cell |"))
    table = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        table[cells[0]] = cells
    for r in ROWS:
        for c in COLS:
            runs = [x["metrics"] for x in records
                    if x["formulation"] == f"form-{r}" and x["planner"] == f"plan-{c}"]
            row = table[f"{r} / {c}"]
            if not runs:
                assert row[2] == "0" and row[6:] == ["–"] * 5
                continue

            def total(*names: str, runs: list = runs) -> str:
                count = 0
                for run in runs:
                    for name in names:
                        count += run.get(name) or 0
                return str(count)

            clear = [run["min_nfz_clearance_m"] for run in runs
                     if run["min_nfz_clearance_m"] is not None]
            assert row[2] == str(len(runs))
            assert row[6] == total("nfz_incursions")
            assert row[7] == f"{min(clear):.1f}"
            assert row[8] == total("safety_overrides", "guard_overrides")
            assert row[9] == total("solver_failures")
            assert row[10] == total("fallbacks")


def test_paired_verdict_numbers_both_directions_and_without_data() -> None:
    """Δ, its interval and p are those of the paired t-test on the differences, the
    differences taken the way the finding points (theirs − ours when lower is better);
    with no finite pair every number is missing and n is 0."""
    from mpctrack.reproduce.stats import UNCLEAR, paired_verdict

    ours, theirs = [1.0, 2.0, 4.5], [3.0, 5.0, 6.0]
    for better, d in (("lower", [t - o for o, t in zip(ours, theirs, strict=True)]),
                      ("higher", [o - t for o, t in zip(ours, theirs, strict=True)])):
        v = paired_verdict(ours, theirs, better)
        mean, half = statistics.fmean(d), T_975_2 * statistics.stdev(d) / math.sqrt(3)
        assert v.diff == pytest.approx(mean) and v.n == 3
        assert (v.low, v.high) == (pytest.approx(mean - half), pytest.approx(mean + half))
    none = paired_verdict([math.nan, 1.0], [2.0, math.inf], "higher")
    assert none.symbol == UNCLEAR and none.n == 0 and none.method == "no data"
    for x in (none.diff, none.low, none.high, none.p):
        assert isinstance(x, float) and math.isnan(x)


def test_paired_verdict_methods_at_the_edges() -> None:
    """One pair (not deterministic): no test, ≈; two unequal pairs: the t-test; equal
    differences (within 1e-9 relative, 1e-12 absolute) are exact, p 0 (or 1 at Δ = 0);
    differences 1e-6 apart or 1e-9 from zero are not "equal"."""
    from mpctrack.reproduce.stats import UNCLEAR, paired_verdict

    one = paired_verdict([2.0], [1.0], "higher")
    assert (one.symbol, one.diff, one.n, one.method) == (UNCLEAR, 1.0, 1, "one pair")
    assert all(math.isnan(x) for x in (one.low, one.high, one.p))
    two = paired_verdict([1.0, 1.1], [0.0, 0.0], "higher")  # t = 21 with 1 dof: p ≈ 0.03
    assert (two.symbol, two.method, two.n) == (HOLDS, "paired t", 2)
    assert two.p == pytest.approx(0.0303, abs=1e-3)
    exact = paired_verdict([3.0, 4.0], [1.0, 2.0], "higher")
    assert (exact.symbol, exact.method, exact.n, exact.p) == (HOLDS, "exact (all pairs equal)",
                                                              2, 0.0)
    assert (exact.low, exact.high) == (2.0, 2.0)
    tie = paired_verdict([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], "lower")
    assert (tie.symbol, tie.p, tie.method) == (UNCLEAR, 1.0, "exact (all pairs equal)")
    near = paired_verdict([1.0, 1.000001, 1.000002], [0.0, 0.0, 0.0], "higher")
    assert (near.symbol, near.method) == (HOLDS, "paired t")
    tiny = paired_verdict([0.0, 1e-9], [0.0, 0.0], "higher")
    assert (tiny.symbol, tiny.method) == (UNCLEAR, "paired t")


def test_paired_verdict_bootstrap_is_the_documented_one() -> None:
    """method="bootstrap": BCa over 9999 resamples from a fixed generator (seed 0), at the
    1 − alpha level, significant when the interval excludes 0, the p-value the two-sided
    share of resamples beyond 0 (at most 1); the same numbers on every call."""
    from scipy import stats as st

    from mpctrack.reproduce.stats import UNCLEAR, paired_verdict

    rng = np.random.default_rng(18)
    ours = rng.normal(0.3, 0.2, 14)
    theirs = np.zeros(14)
    for alpha in (0.05, 0.2):
        v = paired_verdict(ours, theirs, "higher", alpha=alpha, method="bootstrap")
        ref = st.bootstrap((ours,), np.mean, confidence_level=1 - alpha, n_resamples=9999,
                           method="BCa", rng=np.random.default_rng(0))
        dist = ref.bootstrap_distribution
        p = min(1.0, 2 * min(np.mean(dist <= 0), np.mean(dist >= 0)))
        assert (v.low, v.high) == (pytest.approx(ref.confidence_interval.low, rel=1e-12),
                                   pytest.approx(ref.confidence_interval.high, rel=1e-12))
        assert v.p == pytest.approx(p) and v.method == "paired bootstrap (BCa)"
        assert v.symbol == HOLDS
        again = paired_verdict(ours, theirs, "higher", alpha=alpha, method="bootstrap")
        assert (again.low, again.high, again.p) == (v.low, v.high, v.p)
    small = rng.normal(0.0, 0.05, 14)
    noise = paired_verdict(small, np.zeros(14), "higher",
                           method="bootstrap")  # an interval about 0, well inside ±1
    assert noise.symbol == UNCLEAR and -1 < noise.low < 0 < noise.high < 1
    dist = st.bootstrap((small,), np.mean, n_resamples=9999, method="BCa",
                        rng=np.random.default_rng(0)).bootstrap_distribution
    share = min(np.mean(dist <= 0), np.mean(dist >= 0))
    assert 0.05 < share < 0.45 and noise.p == pytest.approx(2 * share)
    with pytest.raises(ValueError, match="^method must be 't' or 'bootstrap', not 'z'$"):
        paired_verdict([1.0, 2.0], [0.0, 0.0], "higher", method="z")
    ties = paired_verdict([0.0] * 8 + [1.0, -1.0], [0.0] * 10, "higher", method="bootstrap")
    assert ties.p == 1.0  # most resampled means are exactly 0: both shares exceed one half
