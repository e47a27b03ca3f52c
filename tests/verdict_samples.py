"""Constructed runs for known-verdict tests of the tables' findings (issue 27).

A finding reads a :class:`~mpctrack.reproduce.spec.Samples` built from result records; here
the records are made up: every cell of a table gets, on seeds 0…N−1, a base value that
varies with the seed (the same for every cell, so it cancels in a paired difference), plus
whatever a test adds to chosen cells. :func:`shift_for_p` gives the mean shift that puts
the paired Student t-test of ``shift + NOISE`` exactly at a p-value, from the closed form
of the t distribution (not from the code under test), so a test can sit just above or just
below the 5 % threshold.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from scipy import stats

from mpctrack.reproduce.spec import Samples, TableSpec

SEEDS = 5  # >= 5 paired seeds: a verdict is a test, never a single pair
ALPHA = 0.05
# zero-mean, unequal pattern of paired differences (its sample sd fixes the t-statistic)
NOISE = np.array([0.006, -0.004, 0.001, -0.005, 0.002])
assert abs(NOISE.sum()) < 1e-15


def base(seed: int) -> float:
    """Seed-to-seed spread shared by every cell (cancels in a paired difference)."""
    return 0.5 + 0.03 * seed


def shift_for_p(p: float, noise: np.ndarray = NOISE) -> float:
    """The mean ``c`` for which the two-sided one-sample t-test of ``c + noise`` against 0
    has p-value ``p``: t = c·√n / s, s the sample sd of ``noise``, p = 2·sf(|t|, n − 1)."""
    n = len(noise)
    t = stats.t.isf(p / 2.0, n - 1)
    return float(t * np.std(noise, ddof=1) / np.sqrt(n))


JUST_BELOW, JUST_ABOVE = ALPHA * 0.97, ALPHA * 1.03  # p-values either side of alpha


def diffs(p: float | None = None, shift: float | None = None,
          noise: np.ndarray = NOISE) -> np.ndarray:
    """Paired differences with p-value ``p`` (or mean ``shift``), one per seed."""
    c = shift_for_p(p, noise) if p is not None else float(shift)  # type: ignore[arg-type]
    return c + noise


Value = Callable[[tuple[str, str], int], Mapping[str, float]]


def records(spec: TableSpec, value: Value, seeds: int = SEEDS) -> list[dict]:
    """One record per distinct (formulation, planner) of ``spec`` and seed, with the
    metrics ``value(cell key, seed)`` (the first cell naming a run decides its values)."""
    recs, seen = [], set()
    for key, cell in spec.cells.items():
        if (cell.formulation, cell.planner) in seen:
            continue
        seen.add((cell.formulation, cell.planner))
        recs += [{"formulation": cell.formulation, "planner": cell.planner, "seed": s,
                  "metrics": dict(value(key, s))} for s in range(seeds)]
    return recs


def samples(spec: TableSpec, value: Value, seeds: int = SEEDS) -> Samples:
    """:class:`Samples` of :func:`records`."""
    return Samples(spec, records(spec, value, seeds))


def shifted(metric: str, moves: Mapping[tuple[str, str], np.ndarray | float],
            extra: Mapping[str, float] | None = None,
            level: Callable[[int], float] = base) -> Value:
    """Every cell at ``level(seed)`` on ``metric``, plus ``moves[cell][seed]`` (an array
    per seed or one number) on the cells named; ``extra`` metrics as they are."""
    def value(key: tuple[str, str], s: int) -> dict[str, float]:
        v = level(s)
        if key in moves:
            m = moves[key]
            v += float(m[s]) if isinstance(m, np.ndarray) else float(m)
        return {metric: v, **(extra or {})}
    return value
