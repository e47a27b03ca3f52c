"""The statistics of ``mpctrack compare``'s summary (issue 24, item 3): the fastest solver at
a stated accuracy, and paired tests over the instances.

Every solver solves the same instances, so two solvers' results on instance k are a pair.

* :func:`fastest_at` — among the solvers that reach ``gap ≤ accuracy`` (and did not fail)
  on at least ``share`` of the instances, the one with the least **time sgm**, the shifted
  geometric mean of its solve times, exp(mean(log(t + s))) − s with s = ``TIME_SHIFT_MS``
  (1 ms; robust to a few slow solves, and a 0.01 ms solve does not dominate), then its
  runner-up and the factor between them (runner-up time sgm / fastest time sgm).
* :func:`paired` — the Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, two-sided,
  instances with a zero difference dropped: ``zero_method="wilcox"``) of solver A against
  solver B on gap (a failed solve ranks worst) or on log time; the verdict symbols are
  those of the tables (:mod:`mpctrack.reproduce.stats`): ✔ A significantly better (lower) at
  ``alpha``, ✘ significantly worse, ≈ not significant (or fewer than ``MIN_PAIRS``
  differing instances). Beside it, the counts of instances where A is better / worse /
  equal, and for time the geometric-mean ratio t_A / t_B.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

HOLDS, UNCLEAR, REVERSED = "✔", "≈", "✘"  # the tables' symbols (reproduce/stats.py)
WORDS = {HOLDS: "better", UNCLEAR: "not significant", REVERSED: "worse"}
MIN_PAIRS = 3  # a verdict stands on at least this many instances that differ
ALPHA = 0.05
TIME_SHIFT_MS = 1.0  # shift of the shifted geometric mean of solve times, ms
EQUAL_REL = 1e-12  # |a − b| below this, relative to 1 + |a| + |b|, counts as equal


def sgm(values: Sequence[float] | np.ndarray, shift: float) -> float:
    """Shifted geometric mean exp(mean(log(v + shift))) − shift (NaN when empty); a
    result within 1e-12·shift of 0 is 0 (no 3.5e-18 for a row of zeros)."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan
    out = float(np.exp(np.mean(np.log(v + shift))) - shift)
    return 0.0 if abs(out) <= 1e-12 * shift else out


@dataclass(frozen=True)
class Paired:
    """A against B over the instances both have: ``symbol`` (✔ A better, ✘ worse, ≈),
    ``p`` (two-sided Wilcoxon signed-rank), ``n`` pairs, of which ``better``/``worse``
    have A lower/higher and the rest equal; ``ratio`` = geometric-mean t_A / t_B (time)."""

    symbol: str
    p: float
    n: int
    better: int
    worse: int
    ratio: float = math.nan

    def describe(self) -> str:
        """``✔ better on 12, worse on 0, equal on 38 of 50, p 0.0005`` (+ the time ratio)."""
        p = "–" if not math.isfinite(self.p) else f"{self.p:.2g}"
        ratio = "" if not math.isfinite(self.ratio) else f", time ratio {self.ratio:.3g}×"
        equal = self.n - self.better - self.worse
        return (f"{self.symbol} better on {self.better}, worse on {self.worse}, equal on "
                f"{equal} of {self.n}{ratio}, p {p}")


def paired(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray,
           log: bool = False, alpha: float = ALPHA) -> Paired:
    """Is A lower than B, paired by index? ``log``: compare log values (times; both must be
    > 0). Non-finite values (failures) rank above every finite one; pairs where both are
    non-finite are equal."""
    from scipy import stats

    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"unpaired samples: {x.shape} vs {y.shape}")
    keep = ~(np.isnan(x) | np.isnan(y))
    x, y = x[keep], y[keep]
    ratio = math.nan
    if log:
        ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
        x, y = np.log(x[ok]), np.log(y[ok])
        ratio = float(np.exp(np.mean(x - y))) if x.size else math.nan
    else:  # a failure (inf) is worse than any finite value: rank it just above them all
        fin = np.concatenate([x[np.isfinite(x)], y[np.isfinite(y)], [0.0]])
        worst = float(np.max(np.abs(fin))) * 2 + 1.0
        x, y = np.where(np.isfinite(x), x, worst), np.where(np.isfinite(y), y, worst)
    d = x - y
    d[np.abs(d) <= EQUAL_REL * (1 + np.abs(x) + np.abs(y))] = 0.0
    n, better, worse = int(d.size), int(np.sum(d < 0)), int(np.sum(d > 0))
    if better + worse < MIN_PAIRS:
        return Paired(UNCLEAR, math.nan if better + worse else 1.0, n, better, worse, ratio)
    res = stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided")
    p = float(res.pvalue)
    nz = d[d != 0]
    ranks = stats.rankdata(np.abs(nz))
    lower = float(np.sum(ranks[nz < 0]) - np.sum(ranks[nz > 0]))  # > 0: A lower
    symbol = UNCLEAR if not p < alpha else HOLDS if lower > 0 else REVERSED
    return Paired(symbol, p, n, better, worse, ratio)


def reach(df: Any, accuracy: float) -> Any:
    """Per solver label: the share of its instances with gap ≤ ``accuracy`` and no failure."""
    ok = (df["gap"] <= accuracy) & ~df["failure"].astype(bool)
    return ok.groupby(df["solver"]).mean()


def time_sgm(df: Any) -> Any:
    """Per solver label: time sgm in ms (module docstring) over its measured solves."""
    return df.groupby("solver")["time_ms"].apply(
        lambda t: sgm(t.dropna().to_numpy(float), TIME_SHIFT_MS))


def fastest_at(df: Any, accuracy: float, share: float) -> list[dict[str, Any]]:
    """The solvers (labels in column ``solver``) of ``df`` (one cost variant, its sets
    pooled) reaching ``accuracy`` on at least ``share`` of their instances, fastest first:
    ``{"solver", "reach", "time_sgm_ms", "n"}``."""
    r, t, n = reach(df, accuracy), time_sgm(df), df.groupby("solver").size()
    rows = [{"solver": s, "reach": float(r[s]), "time_sgm_ms": float(t[s]), "n": int(n[s])}
            for s in r.index if r[s] >= share and math.isfinite(t[s])]
    return sorted(rows, key=lambda x: (x["time_sgm_ms"], x["solver"]))


def pivot(df: Any, value: str) -> Any:
    """Instances × solver labels of ``value`` (the pairing: set and instance)."""
    return df.pivot_table(index=["set_key", "instance"], columns="solver", values=value,
                          aggfunc="first", dropna=False)


__all__ = ["Paired", "TIME_SHIFT_MS", "fastest_at", "paired", "pivot", "reach", "sgm",
           "time_sgm"]
