"""Table findings are decided by seed-paired verdicts (issue 16, item 8), through the
public spec: Samples, paired_check, render_table and the --seeds override."""

from __future__ import annotations

from mpctrack.reproduce.spec import (
    Cell,
    Samples,
    TableSpec,
    paired_check,
    render_table,
    table_jobs,
)


def _records(values: dict[str, list[float]]) -> list[dict]:
    return [{"formulation": "ch4-static", "planner": planner, "seed": seed,
             "metrics": {"visibility_ratio": v}}
            for planner, vals in values.items() for seed, v in enumerate(vals)]


def _spec(**kw) -> TableSpec:
    cells = {("r", "a"): Cell("ch4-static", "spiral"), ("r", "b"): Cell("ch4-static", "circle")}
    check = paired_check(("r", "a"), ("r", "b"), "visibility_ratio", "higher",
                         "a above b ({ours:.2f} vs {theirs:.2f})")
    return TableSpec(name="t", title="t", thesis_ref="-", metrics=("visibility_ratio",),
                     rows=("r",), columns=("a", "b"), cells=cells, checks=(check,), **kw)


def test_a_paired_win_holds_a_noisy_one_is_not_significant_a_loss_is_reversed() -> None:
    spec = _spec()
    win = _records({"spiral": [0.9, 0.5, 0.7, 0.3], "circle": [0.8, 0.42, 0.61, 0.2]})
    assert "- ✔ holds: a above b" in render_table(spec, win, quick=False)
    noisy = _records({"spiral": [0.9, 0.2, 0.7, 0.3], "circle": [0.5, 0.6, 0.4, 0.5]})
    assert "- ≈ not significant: a above b" in render_table(spec, noisy, quick=False)
    loss = _records({"spiral": [0.1, 0.2, 0.15], "circle": [0.8, 0.9, 0.85]})
    assert "- ✘ reversed: a above b" in render_table(spec, loss, quick=False)


def test_pairs_are_matched_by_seed_and_means_stay_readable() -> None:
    recs = _records({"spiral": [0.9, 0.5, 0.7], "circle": [0.8, 0.42]})  # seed 2 missing
    s = Samples(_spec(), recs)
    assert s.paired(("r", "a"), ("r", "b"), "visibility_ratio", "higher").n == 2
    assert abs(s[("r", "a")]["visibility_ratio"] - 0.7) < 1e-12
    assert s.seeds(("r", "a")) == [0, 1, 2]


def test_seeds_override_and_the_report_says_how_many() -> None:
    spec = _spec(seeds=5, quick_seeds=2)
    assert {j.seed for j in table_jobs(spec, quick=True, n_seeds=7)} == set(range(7))
    assert {j.seed for j in table_jobs(spec, quick=True)} == {0, 1}
    text = render_table(spec, _records({"spiral": [0.5] * 7, "circle": [0.4] * 7}), True, 7)
    assert "7 seeds per cell" in text


def test_interval_clipped_to_the_metric_range() -> None:
    recs = _records({"spiral": [1.0, 0.9, 1.0], "circle": [0.5, 0.5, 0.5]})
    text = render_table(_spec(), recs, quick=False)
    assert "96.7% [" in text and ", 100.0]" in text
