"""Findings decided by paired statistics (issue 16, item 8).

Every method of a table runs on the same seeds, and a seed fixes every random stream of a
run (target, world, noise), so run ``k`` of one method and run ``k`` of another share their
random numbers (common random numbers). A finding "ours is better than theirs" is decided on
the paired differences ``d_k = ours_k − theirs_k`` (sign-flipped when lower is better):

* **method "t"** (default): the paired Student t-test (``scipy.stats.ttest_1samp`` on the
  differences, which is ``ttest_rel``), two-sided, and its ``1 − alpha`` confidence
  interval of the mean difference;
* **method "bootstrap"**: ``scipy.stats.bootstrap`` (BCa, 9999 resamples, fixed generator)
  of the mean paired difference; the finding is significant when the interval excludes 0.
  Needs about 10 seeds or more to be meaningful; with fewer, use "t".

The verdict is ``✔`` (holds and significant at ``alpha``), ``✘`` (significantly reversed)
or ``≈`` (not significant at this sample size). When two or more paired differences are
all the same number (deterministic runs: the seed changes nothing), or the caller states
that the runs are ``deterministic``, the difference is exact: ``✔``/``✘`` by its sign, ``≈``
when it is 0, with ``method = "exact (…)"``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import stats

HOLDS, UNCLEAR, REVERSED = "✔", "≈", "✘"
WORDS = {HOLDS: "holds", UNCLEAR: "not significant", REVERSED: "reversed"}
# a verdict stands on at least this many paired seeds, unless the runs are deterministic
# (issue 25: "✘ reversed … p 0, n 1" read as significant)
MIN_PAIRS = 3
DETERMINISTIC = "exact (deterministic runs)"


@dataclass(frozen=True)
class Verdict:
    """A paired comparison: ``diff`` = mean of (ours − theirs), in the metric's units,
    positive when ours is better (sign flipped for ``better="lower"``); ``low``/``high``
    the interval of that mean; ``p`` the two-sided p-value; ``n`` the number of pairs."""

    symbol: str
    diff: float
    low: float
    high: float
    n: int
    p: float
    method: str

    @property
    def word(self) -> str:
        """"holds", "not significant" or "reversed"."""
        return WORDS[self.symbol]

    @property
    def decided(self) -> bool:
        """Whether the verdict may be printed: at least :data:`MIN_PAIRS` pairs, or
        deterministic runs (one run is the answer)."""
        return self.method == DETERMINISTIC or self.n >= MIN_PAIRS

    def describe(self, scale: float = 1.0, unit: str = "") -> str:
        """``Δ +3.1 [+1.2, +5.0], p 0.01, n 5, paired t`` with values times ``scale``;
        deterministic runs: ``deterministic: one run is the answer, Δ +3.1`` (no p-value);
        too few pairs: ``too small to decide (n = 2), Δ +3.1`` (no p-value)."""
        def f(x: float) -> str:
            return "–" if not math.isfinite(x) else f"{scale * x:+.3g}{unit}"
        if self.method == DETERMINISTIC:
            return f"deterministic: one run is the answer, Δ {f(self.diff)}"
        if not self.decided:
            return f"too small to decide (n = {self.n}), Δ {f(self.diff)}"
        p = "–" if not math.isfinite(self.p) else f"{self.p:.2g}"
        return f"Δ {f(self.diff)} [{f(self.low)}, {f(self.high)}], p {p}, n {self.n}, " \
               f"{self.method}"


def paired_verdict(ours: Sequence[float], theirs: Sequence[float],
                   better: Literal["higher", "lower"], alpha: float = 0.05,
                   method: Literal["t", "bootstrap"] = "t", deterministic: bool = False
                   ) -> Verdict:
    """Is ``ours`` better than ``theirs``? The sequences are paired by seed (index k of
    both came from seed k); pairs with a non-finite member are dropped. ``deterministic``:
    the runs do not depend on the seed, so one pair is exact. See the module docstring
    for the tests."""
    if better not in ("higher", "lower"):
        raise ValueError(f"better must be 'higher' or 'lower', not {better!r}")
    if len(ours) != len(theirs):
        raise ValueError(f"unpaired samples: {len(ours)} vs {len(theirs)} values")
    a = np.asarray(ours, dtype=float)
    b = np.asarray(theirs, dtype=float)
    keep = np.isfinite(a) & np.isfinite(b)
    d = (a - b)[keep] * (1.0 if better == "higher" else -1.0)
    n = int(d.size)
    if n == 0:
        return Verdict(UNCLEAR, math.nan, math.nan, math.nan, 0, math.nan, "no data")
    mean = float(d.mean())
    if (n >= 2 or deterministic) and np.allclose(d, d[0], rtol=1e-9, atol=1e-12):
        symbol = HOLDS if mean > 0 else REVERSED if mean < 0 else UNCLEAR
        return Verdict(symbol, mean, mean, mean, n, 0.0 if mean else 1.0,
                       DETERMINISTIC if deterministic else
                       "exact (all pairs equal)")
    if n < 2:
        return Verdict(UNCLEAR, mean, math.nan, math.nan, n, math.nan, "one pair")
    if method == "t":
        res = stats.ttest_1samp(d, 0.0)  # the paired t-test on the differences
        ci = res.confidence_interval(1.0 - alpha)
        low, high, p = float(ci.low), float(ci.high), float(res.pvalue)
        significant = p < alpha
        name = "paired t"
    elif method == "bootstrap":
        res = stats.bootstrap((d,), np.mean, confidence_level=1.0 - alpha, n_resamples=9999,
                              method="BCa", rng=np.random.default_rng(0))
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
        significant = low > 0 or high < 0
        # a bootstrap p-value (share of resamples on the other side of 0, two-sided)
        dist = res.bootstrap_distribution
        p = float(min(1.0, 2 * min(np.mean(dist <= 0), np.mean(dist >= 0))))
        name = "paired bootstrap (BCa)"
    else:
        raise ValueError(f"method must be 't' or 'bootstrap', not {method!r}")
    symbol = UNCLEAR if not significant else HOLDS if mean > 0 else REVERSED
    return Verdict(symbol, mean, low, high, n, p, name)


def combine(verdicts: Iterable[Verdict]) -> str:
    """The symbol of a finding made of several comparisons that must all hold ("A best":
    A better than each other row; "decreasing": each step down): ✘ if any is reversed,
    ✔ if all hold, ≈ otherwise."""
    symbols = [v.symbol for v in verdicts]
    if REVERSED in symbols:
        return REVERSED
    if symbols and all(s == HOLDS for s in symbols):
        return HOLDS
    return UNCLEAR


def weakest(verdicts: Sequence[Verdict]) -> Verdict:
    """The comparison that decides :func:`combine`: a reversed one if any (the most
    significant), else the least significant one; its symbol is :func:`combine`'s."""
    if not verdicts:
        return Verdict(UNCLEAR, math.nan, math.nan, math.nan, 0, math.nan, "no data")
    reversed_ = [v for v in verdicts if v.symbol == REVERSED]
    if reversed_:
        return min(reversed_, key=lambda v: (v.p, v.diff))
    unclear = [v for v in verdicts if v.symbol == UNCLEAR]
    pool = unclear or list(verdicts)
    return max(pool, key=lambda v: (v.p if math.isfinite(v.p) else 2.0, -v.diff))


def clip_interval(mean: float, half: float, low: float | None, high: float | None
                  ) -> tuple[float, float]:
    """``(mean − half, mean + half)`` clipped to a metric's range ``[low, high]`` (None:
    unbounded), e.g. a visibility ratio's interval to [0, 1]."""
    lo, hi = mean - half, mean + half
    if low is not None:
        lo = max(lo, low)
    if high is not None:
        hi = min(hi, high)
    return lo, hi
