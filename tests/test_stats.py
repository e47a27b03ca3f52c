"""The paired verdict (issue 16, item 8) against closed forms and scipy's own paired test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from mpctrack.reproduce.stats import clip_interval, combine, paired_verdict, weakest


def test_clear_win_holds_and_matches_the_closed_form() -> None:
    ours = [0.80, 0.82, 0.79, 0.85, 0.81]
    theirs = [0.70, 0.71, 0.72, 0.74, 0.69]
    v = paired_verdict(ours, theirs, "higher")
    d = np.subtract(ours, theirs)
    t = d.mean() / (d.std(ddof=1) / math.sqrt(len(d)))
    half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / math.sqrt(len(d))
    assert v.symbol == "✔" and v.n == 5
    assert v.diff == pytest.approx(d.mean())
    assert (v.low, v.high) == pytest.approx((d.mean() - half, d.mean() + half))
    assert v.p == pytest.approx(2 * stats.t.sf(abs(t), len(d) - 1))
    assert v.p == pytest.approx(stats.ttest_rel(ours, theirs).pvalue)


def test_lower_is_better_flips_the_sign_and_a_reversal_is_a_cross() -> None:
    low_loss = [10.0, 12.0, 11.0, 9.0]
    high_loss = [20.0, 25.0, 21.0, 22.0]
    assert paired_verdict(low_loss, high_loss, "lower").symbol == "✔"
    rev = paired_verdict(high_loss, low_loss, "lower")
    assert rev.symbol == "✘" and rev.diff < 0 and rev.high < 0
    assert paired_verdict(low_loss, high_loss, "higher").symbol == "✘"


def test_pairing_matters_a_shift_hidden_by_seed_to_seed_spread() -> None:
    # seed k moves both methods alike: unpaired, the 1-point gain drowns in a 40-point
    # spread; paired, it is certain.
    base = np.array([10.0, 50.0, 30.0, 70.0, 20.0])
    ours, theirs = base + 1.0 + [0.1, -0.1, 0.05, 0.0, -0.05], base
    assert paired_verdict(ours, theirs, "higher").symbol == "✔"
    assert stats.ttest_ind(ours, theirs).pvalue > 0.5


def test_noise_without_a_difference_is_not_significant() -> None:
    v = paired_verdict([0.5, 0.9, 0.2, 0.7], [0.6, 0.7, 0.4, 0.6], "higher")
    assert v.symbol == "≈" and v.low < 0 < v.high


def test_deterministic_runs_give_exact_verdicts() -> None:
    assert paired_verdict([0.9] * 3, [0.8] * 3, "higher").method.startswith("exact")
    assert paired_verdict([0.9] * 3, [0.8] * 3, "higher").symbol == "✔"
    assert paired_verdict([0.8] * 3, [0.9] * 3, "higher").symbol == "✘"
    assert paired_verdict([0.8] * 3, [0.8] * 3, "higher").symbol == "≈"


def test_bad_input_and_missing_pairs() -> None:
    with pytest.raises(ValueError, match="unpaired"):
        paired_verdict([1.0], [1.0, 2.0], "higher")
    with pytest.raises(ValueError, match="better"):
        paired_verdict([1.0], [1.0], "more")  # type: ignore[arg-type]
    v = paired_verdict([1.0, math.nan, 3.0, 2.0], [0.0, 1.0, 1.0, 1.5], "higher")
    assert v.n == 3
    assert paired_verdict([], [], "higher").symbol == "≈"


def test_bootstrap_agrees_with_t_on_a_clear_case() -> None:
    rng = np.random.default_rng(1)
    theirs = rng.normal(0.0, 1.0, 20)
    ours = theirs + 0.8 + rng.normal(0.0, 0.3, 20)
    boot = paired_verdict(ours, theirs, "higher", method="bootstrap")
    assert boot.symbol == "✔" and boot.low > 0 and "bootstrap" in boot.method
    assert paired_verdict(theirs, ours, "higher", method="bootstrap").symbol == "✘"


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=2, max_size=12),
       st.lists(st.floats(-100, 100), min_size=12, max_size=12))
def test_swapping_the_sides_mirrors_the_verdict(a: list[float], b: list[float]) -> None:
    b = b[:len(a)]
    v, w = paired_verdict(a, b, "higher"), paired_verdict(b, a, "higher")
    mirror = {"✔": "✘", "✘": "✔", "≈": "≈"}
    assert w.symbol == mirror[v.symbol]
    assert w.diff == pytest.approx(-v.diff, abs=1e-9)


def test_combine_and_clip() -> None:
    hold = paired_verdict([2.0, 3.0, 2.5], [1.0, 1.1, 0.9], "higher")
    rev = paired_verdict([1.0, 1.1, 0.9], [2.0, 3.0, 2.5], "higher")
    unclear = paired_verdict([1.0, 2.0, 0.0], [1.1, 1.0, 0.5], "higher")
    assert combine([hold, hold]) == "✔"
    assert combine([hold, unclear]) == "≈"
    assert combine([hold, unclear, rev]) == "✘"
    assert clip_interval(0.98, 0.05, 0.0, 1.0) == pytest.approx((0.93, 1.0))
    assert clip_interval(0.02, 0.05, 0.0, None) == pytest.approx((0.0, 0.07))


def test_weakest_names_the_deciding_comparison() -> None:
    hold = paired_verdict([2.0, 3.0, 2.5], [1.0, 1.1, 0.9], "higher")
    rev = paired_verdict([1.0, 1.1, 0.9], [2.0, 3.0, 2.5], "higher")
    unclear = paired_verdict([1.0, 2.0, 0.0], [1.1, 1.0, 0.5], "higher")
    for group in ([hold], [hold, unclear], [hold, unclear, rev], [unclear, rev]):
        assert weakest(group).symbol == combine(group)
    assert weakest([hold, rev]) is rev


def test_one_pair_is_exact_only_for_deterministic_runs() -> None:
    assert paired_verdict([0.9], [0.8], "higher").symbol == "≈"
    v = paired_verdict([0.9], [0.8], "higher", deterministic=True)
    assert v.symbol == "✔" and v.method.startswith("exact")
