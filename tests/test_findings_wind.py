"""Known-verdict inputs for the wind tables' findings (issue 18, item 3): the robustness and
flight-test checks that are not ``paired_check``s, each fed runs where its claim clearly
holds and where it clearly fails, written from the claim (not from the check's code)."""

from __future__ import annotations

import inspect
from collections.abc import Callable

import pytest

from mpctrack.reproduce.spec import Samples, tables
from mpctrack.reproduce.stats import HOLDS, REVERSED, Verdict

VIS, INC = "visibility_ratio", "nfz_incursions"
SEEDS = 4


def _samples(spec, value: Callable[[tuple[str, str], int], dict[str, float]]) -> Samples:
    """Runs of every cell on SEEDS seeds with the metrics ``value(cell key, seed)``."""
    recs, seen = [], set()
    for key, cell in spec.cells.items():
        if (cell.formulation, cell.planner) in seen:
            continue
        seen.add((cell.formulation, cell.planner))
        recs += [{"formulation": cell.formulation, "planner": cell.planner, "seed": s,
                  "metrics": value(key, s)} for s in range(SEEDS)]
    return Samples(spec, recs)


def _base(seed: int) -> dict[str, float]:
    return {VIS: 0.5 + 0.02 * seed, INC: 0.0}


def _checks(kind: str):
    for name in ("robustness", "table-4.4.3-flight-test"):
        spec = tables()[name]
        for k, check in enumerate(spec.checks):
            if check.__qualname__.split(".")[0] == kind:
                yield pytest.param(spec, check, id=f"{name}-{k}")


def _verdict_with(spec, check, cell: tuple[str, str], shift: float) -> str:
    """The check's verdict on runs where ``cell`` sees ``shift`` (+ 0.01 per seed) more."""
    def value(key, s):
        v = _base(s)
        if key == cell:
            v[VIS] += shift + 0.01 * s * (1 if shift > 0 else -1)
        return v
    _, verdict = check(_samples(spec, value))
    assert isinstance(verdict, Verdict)
    return verdict.symbol


@pytest.mark.parametrize("spec,check", list(_checks("costs_visibility")))
def test_a_harsher_condition_costs_visibility_both_ways(spec, check) -> None:
    cv = inspect.getclosurevars(check).nonlocals
    harsh = (cv["row"], cv["harsh"])
    assert _verdict_with(spec, check, harsh, -0.2) == HOLDS
    assert _verdict_with(spec, check, harsh, +0.2) == REVERSED


@pytest.mark.parametrize("spec,check", list(_checks("knowing_helps")))
def test_knowing_the_wind_helps_both_ways(spec, check) -> None:
    cv = inspect.getclosurevars(check).nonlocals
    aware = (cv["aware"], cv["col"])
    assert _verdict_with(spec, check, aware, +0.2) == HOLDS
    assert _verdict_with(spec, check, aware, -0.2) == REVERSED


@pytest.mark.parametrize("spec,check", list(_checks("_spiral_near_70")))
@pytest.mark.parametrize("best,expected", [(0.70, True), (0.62, True), (0.9, False),
                                           (0.5, False)])
def test_the_spiral_in_wind_reaches_up_to_70_percent(spec, check, best, expected) -> None:
    """Thesis 4.4.3: visibility "up to 70 %" in wind: the best windy spiral cell near 70 %."""
    spiral = spec.rows[0]

    def value(key, s):
        v = _base(s)
        if key[0] == spiral and key[1] != "0 m/s":
            v[VIS] = best - (0.1 if key[1] != "7 m/s" else 0.0)
        if key == (spiral, "0 m/s"):
            v[VIS] = 0.97  # the calm cell does not count
        return v
    _, ok = check(_samples(spec, value))
    assert ok is expected


@pytest.mark.parametrize("spec,check", list(_checks("_no_incursion")))
def test_one_incursion_anywhere_fails_the_safety_finding(spec, check) -> None:
    _, ok = check(_samples(spec, lambda key, s: _base(s)))
    assert ok is True
    last = list(spec.cells)[-1]
    _, ok = check(_samples(spec, lambda key, s: {**_base(s), INC: float(key == last and s == 3)}))
    assert ok is False
