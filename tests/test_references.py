"""The two sides of compare's references (issue 24, item 2): the branch-and-bound lower
bound is below every plan (brute force on a fine grid, random bank sequences, solvers) and
meets the optimum of a closed-form case."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest

from mpctrack.experiments.bounds import BoundProblem, lower_bound
from mpctrack.experiments.compare import CompareOptions, run_solver
from mpctrack.experiments.instances import InstanceOptions, build_set, load_set
from mpctrack.experiments.references import Evaluator, bound_columns, certify, gap_bound, reference
from mpctrack.planners.search import bank_values
from mpctrack.sim.build import load_formulation

TOML = """
extends = "ch5-road-simple"
name = "tiny-bounds"
[planners.a3]
kind = "astar"
horizon = 3
step_s = 2.0
branching = 3
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
[planners.g5]
kind = "greedy"
horizon = 3
step_s = 2.0
bank_values = 5
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
"""


@pytest.fixture(scope="module")
def sets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("refs")
    (root / "tiny.toml").write_text(TOML)
    form = load_formulation(root / "tiny.toml")
    return {d.name: d for d in build_set(form, "a3", root / "sets",
                                         InstanceOptions(count=4, sequences=2, duration=12.0))}


def _grid_min(ev: Evaluator, i: int, b: int) -> float:
    """Least J_p over the b^N bank sequences, each flown on its own (independent of the
    enumeration and of the bound)."""
    banks = bank_values(ev.ac.bank_max, b)
    return min(ev.cost_of_banks(i, banks[list(seq)])[0]
               for seq in itertools.product(range(b), repeat=ev.iset.horizon))


@pytest.mark.parametrize("cost", ["thesis", "nonflat"])
def test_bound_below_brute_force_and_random_plans(sets: dict[str, Path], cost: str) -> None:
    ev = Evaluator(load_set(sets[cost]))
    rng = np.random.default_rng(0)
    for i in range(ev.iset.n):
        best = _grid_min(ev, i, 9)
        res = lower_bound(BoundProblem(ev, i), best, tol=1e-3, max_boxes=3000)
        assert res.lb <= best + 1e-9 and res.lb <= res.ub <= best
        # not vacuous: it meets a plan the search found (the continuous optimum lies
        # between; here often well below the grid's)
        assert res.status == "tol" and res.ub - res.lb <= 1e-3 * max(res.ub, 1.0)
        if res.banks is not None:
            assert ev.cost_of_banks(i, res.banks)[0] == pytest.approx(res.ub, abs=1e-12)
        u = rng.uniform(-ev.ac.bank_max, ev.ac.bank_max, (200, ev.iset.horizon))
        assert min(ev.cost_of_banks(i, b)[0] for b in u) >= res.lb - 1e-9


def test_box_bound_below_every_plan_in_the_box(sets: dict[str, Path]) -> None:
    """The per-box bound itself (the enclosures and both stage bounds): random boxes,
    random bank sequences inside each."""
    ev = Evaluator(load_set(sets["nonflat"]))
    rng = np.random.default_rng(1)
    worst = np.inf
    for i in range(ev.iset.n):
        bp = BoundProblem(ev, i)
        lo0, hi0 = bp.root
        for _ in range(30):
            a, b = rng.uniform(lo0, hi0), rng.uniform(lo0, hi0)
            lo = np.minimum(a, b)
            hi = lo + rng.uniform(0, 1) ** 4 * (np.maximum(a, b) - lo)
            lb, _, _ = bp.bound(lo[None], hi[None])
            om = rng.uniform(lo, hi, (40, len(lo)))
            om[0], om[1] = lo, hi  # corners too
            j = min(ev.cost_of_banks(i, bp.banks_of(o))[0] for o in om)
            worst = min(worst, j - lb[0])
    assert worst >= -1e-9


def test_bound_meets_the_closed_form_one_step_optimum(sets: dict[str, Path]) -> None:
    """One step, the target far ahead on the nose, only the range term: J(φ) = |p_1 − t| −
    R_max + ε is least flying straight, J* = L − v·δT − R_max + ε."""
    iset = load_set(sets["thesis"])
    state = np.array([[0.0, 0.0, 0.0, 0.0]])
    big = 600.0
    one = dataclasses.replace(
        iset, manifest={**iset.manifest, "horizon": 1},
        arrays={**iset.arrays, "state": state, "targets": np.array([[[big, 0.0]]])},
        cost=dataclasses.replace(iset.cost, w_o=0.0, w_sh=0.0))
    ev = Evaluator(one)
    c = one.cost
    exact = big - ev.ac.speed * one.step_s - c.r_max + c.eps
    assert ev.cost_of_banks(0, np.zeros(1))[0] == pytest.approx(exact, abs=1e-9)
    res = lower_bound(BoundProblem(ev, 0), exact + 1.0, tol=1e-9, max_boxes=4000)
    assert res.lb <= exact + 1e-9
    assert res.lb >= exact - 1e-6
    assert res.ub == pytest.approx(exact, abs=1e-6)


def test_reference_records_and_solvers_above_the_bound(sets: dict[str, Path]) -> None:
    iset = load_set(sets["nonflat"])
    opts = CompareOptions(repeats=1, enum_budget=125, astar_b_max=7, multistart=3)
    refs = reference(iset, opts)
    assert len(refs) == iset.n
    for r in refs:
        lb, ref = r["lower_bound"], r["ref"]
        knowns = [r[k] for k in ("enum", "astar", "multistart") if r[k] is not None]
        assert lb <= ref <= min(knowns) + 1e-12
        assert r["certified"] == certify(ref, lb, opts.gap_shift)
        assert r["certified"] == (ref - lb <= 0.01 * max(abs(ref), opts.gap_shift))
        assert r["ref_method"] and r["lb_method"].startswith("bnb(")
    lbs = {r["instance"]: r["lower_bound"] for r in refs}
    solved = [r for lab in ("g5", "a3") for r in run_solver(iset, lab, "cold", opts)]
    assert all(r["cost"] >= lbs[r["instance"]] - 1e-9 * max(1.0, abs(r["cost"]))
               for r in solved)
    assert len(solved) == 2 * iset.n and all(r["cost"] is not None for r in solved)
    assert sum(r["certified"] for r in refs) >= len(refs) // 2


def test_certify_and_gap_bound_definitions() -> None:
    assert certify(100.0, 99.0) and not certify(100.0, 98.9)
    assert certify(0.005, 0.0) and not certify(0.02, 0.0)  # shift 1: absolute below 1
    assert not certify(1.0, None)
    assert gap_bound(3.0, 2.0) == pytest.approx(0.5)
    assert gap_bound(0.5, 0.0) == pytest.approx(0.5)  # max(|lb|, shift)
    assert gap_bound(None, 1.0) == float("inf")
    row = bound_columns({"lower_bound": 2.0, "lb_method": "bnb(tol, 9 boxes)"}, 2.5, 2.01)
    assert row == {"lower_bound": 2.0, "lb_method": "bnb(tol, 9 boxes)", "gap_bound": 0.25,
                   "certified": True, "below_lower_bound": False}
    assert bound_columns({"lower_bound": 2.0}, 1.9, 1.9)["below_lower_bound"]
    assert bound_columns(None, 1.0, 1.0)["certified"] is False


@pytest.mark.parametrize("form", ["thesis", "one-sided"])
def test_fov_bound_below_every_plan(sets: dict[str, Path], form: str) -> None:
    """With the heading-dependent J_f (eq. 5.6) switched on, the bound stays below the plans
    in random boxes, and below the grid optimum."""
    iset = load_set(sets["thesis"])
    iset = dataclasses.replace(iset, cost=dataclasses.replace(iset.cost, w_f=30.0,
                                                              fov_form=form))
    ev = Evaluator(iset)
    plain = Evaluator(dataclasses.replace(iset, cost=dataclasses.replace(iset.cost, w_f=0.0)))
    rng = np.random.default_rng(2)
    worst, positive = np.inf, 0
    for i in range(iset.n):
        bp, bp0 = BoundProblem(ev, i), BoundProblem(plain, i)
        lo0, hi0 = bp.root
        for _ in range(15):
            a, b = rng.uniform(lo0, hi0), rng.uniform(lo0, hi0)
            lo = np.minimum(a, b)
            hi = lo + rng.uniform(0, 1, len(lo)) ** 3 * (np.maximum(a, b) - lo)
            lb, _, _ = bp.bound(lo[None], hi[None])
            om = rng.uniform(lo, hi, (40, len(lo)))
            j = min(ev.cost_of_banks(i, bp.banks_of(o))[0] for o in om)
            worst = min(worst, j - lb[0])
            positive += lb[0] > bp0.bound(lo[None], hi[None])[0][0] + 1e-9  # J_f counted
        best = _grid_min(ev, i, 5)
        res = lower_bound(bp, best, tol=1e-3, max_boxes=2000)
        assert res.lb <= best + 1e-9
    assert worst >= -1e-9 and positive > 0


class _StubNLP:
    """Answers every start with the same banks (to test what the multistart accepts)."""

    def __init__(self, ev: Evaluator, answer: np.ndarray, ok: bool = True) -> None:
        from types import SimpleNamespace

        self.ac, self.answer, self.ok = ev.ac, answer, ok
        self.predictor = SimpleNamespace(targets=None)
        self.stored = None

    def prepare(self, obs: object) -> object:
        from types import SimpleNamespace

        return SimpleNamespace(state=None)

    def rollout(self, state: object, u: np.ndarray) -> tuple[None, None]:
        return None, None

    def solve(self, step: object) -> tuple[bool, np.ndarray, dict, None]:
        return self.ok, self.answer.copy(), {}, None


def test_multistart_checks_the_answers(sets: dict[str, Path]) -> None:
    """A bank past ±φmax by IPOPT's bound relaxation (1e-8) is flown clipped and counted,
    at the clipped plan's exact J_p; a larger excess, a NaN or a failed solve is not."""
    from mpctrack.experiments.references import _multistart

    iset = load_set(sets["nonflat"])
    ev = Evaluator(iset)
    bmax, n = ev.ac.bank_max, iset.horizon
    edge = np.full(n, bmax * (1 + 1e-8))
    got = _multistart(_StubNLP(ev, edge), iset, ev, 0, [], 2)
    assert got is not None and np.all(got[1] == bmax)
    assert got[0] == pytest.approx(ev.cost_of_banks(0, np.full(n, bmax))[0], abs=1e-12)
    assert _multistart(_StubNLP(ev, np.full(n, bmax + 1e-3)), iset, ev, 0, [], 2) is None
    assert _multistart(_StubNLP(ev, np.full(n, np.nan)), iset, ev, 0, [], 2) is None
    assert _multistart(_StubNLP(ev, np.zeros(n), ok=False), iset, ev, 0, [], 2) is None
