"""Issue 27: the branch-and-bound of compare's lower bound (mpctrack.experiments.bounds)
on problems small enough to follow by hand: the search (:func:`lower_bound`: pruning,
incumbent, stopping rule, budget, the reported bound and status), the root box of turn
rates (bank and bank-rate limits, eq. 2.3), the per-term bounds from distance intervals
(eqs. 5.1–5.5) and the interval helpers against brute force.
(tests/test_references.py checks the bound of real instances against brute force.)"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from mpctrack.costs.thesis import DIST_FLOOR
from mpctrack.dynamics.models import turn_rate
from mpctrack.experiments import bounds
from mpctrack.experiments.bounds import Bounded, BoundProblem, lower_bound


class Quadratic:
    """One turn rate ω ∈ [−1, 1], J(ω) = (ω − a)²; the box bound is the exact minimum over
    the box (0 when a lies in it) and the centre cost is J at the centre (minus ``screen``,
    an optimistic screen the exact re-costing corrects). banks_of is the identity."""

    def __init__(self, a: float, exact: bool = True, screen: float = 0.0) -> None:
        self.a, self.exact_centres, self.screen = a, exact, screen
        self.root = (np.array([-1.0]), np.array([1.0]))
        self.i = 7
        self.calls: list[int] = []
        self.ev = SimpleNamespace(cost_of_banks=self.cost)

    def cost(self, i: int, banks: np.ndarray) -> tuple[float, None]:
        assert i == 7
        return float((banks[0] - self.a) ** 2), None

    def bound(self, lo: np.ndarray, hi: np.ndarray):  # noqa: ANN201
        self.calls.append(len(lo))
        lo, hi = lo[:, 0], hi[:, 0]
        near = np.clip(self.a, lo, hi)
        c = 0.5 * (lo + hi)
        return (near - self.a) ** 2, (c - self.a) ** 2 - self.screen, np.zeros(len(lo), int)

    def banks_of(self, om: np.ndarray) -> np.ndarray:
        return om.copy()


def test_search_by_hand_stops_at_the_tolerance() -> None:
    # root [−1, 1]: LB 0, centre 0 → J = 0.09 (incumbent). Split: [−1, 0] LB 0.09 (pruned,
    # not below 0.04), centre 0.5 of [0, 1] → J = 0.04; split [0, 1]: [0, 0.5] LB 0,
    # centre 0.25 → J = 0.0025; [0.5, 1] LB 0.04, pruned. 0 ≥ 0.0025 − 0.01·max(0.0025, 1):
    # stop, 5 boxes, the bound min(U, least open LB) = 0
    pb = Quadratic(0.3)
    res = lower_bound(pb, 1.0, shift=1.0, tol=0.01)
    assert isinstance(res, Bounded)
    assert (res.lb, res.ub, res.boxes, res.status) == (0.0, pytest.approx(0.0025, abs=1e-15),
                                                       5, "tol")
    assert res.banks is not None and res.banks.tolist() == [0.25]
    assert pb.calls == [1, 2, 2]


def test_search_default_shift_is_one() -> None:
    # tol 0.025: after 3 boxes U = 0.04 and 0 < 0.04 − 0.025·max(0.04, 1) goes on (with a
    # shift of 2 it would stop there); after 5 boxes U = 0.0025 stops
    res = lower_bound(Quadratic(0.3), 1.0, tol=0.025)
    assert (res.boxes, res.status) == (5, "tol") and res.ub == pytest.approx(0.0025)


def test_search_stops_at_once_within_a_loose_tolerance() -> None:
    pb = Quadratic(0.3)
    res = lower_bound(pb, 1.0, shift=1.0, tol=0.1)  # 0.09 − 0 ≤ 0.1·1
    assert (res.lb, res.ub, res.boxes, res.status) == (0.0, pytest.approx(0.09), 1, "tol")
    assert res.banks.tolist() == [0.0] and pb.calls == [1]
    # the tolerance is relative to max(|U|, shift): shift 10 stops at 0.09 − 0 ≤ 0.01·10
    res = lower_bound(Quadratic(0.3), 1.0, shift=10.0, tol=0.01)
    assert res.boxes == 1 and res.status == "tol"
    # ... and relative to |U| when that is larger: a = 5 outside the box, root LB 16 and
    # U = 16.1 (the centre's 25 is no better): 0.1 ≤ 0.01·16.1, where 0.01·1 would not stop
    res = lower_bound(Quadratic(5.0), 16.1, shift=1.0, tol=0.01)
    assert (res.lb, res.ub, res.boxes, res.status) == (16.0, 16.1, 1, "tol")
    res = lower_bound(Quadratic(5.0), 16.1, shift=1.0, tol=0.006, max_boxes=1)
    assert res.status == "budget" and res.lb == 16.0


def test_search_budget_and_its_status() -> None:
    res = lower_bound(Quadratic(0.3), 1.0, shift=1.0, tol=1e-9, max_boxes=3)
    assert (res.lb, res.ub, res.boxes, res.status) == (0.0, pytest.approx(0.04), 3, "budget")
    assert res.banks.tolist() == [0.5]
    res = lower_bound(Quadratic(0.3), 1.0, shift=1.0, tol=1e-9, max_boxes=1)
    assert res.boxes == 1 and res.status == "budget" and res.ub == pytest.approx(0.09)


def test_search_empties_the_heap_and_the_bounds_meet() -> None:
    # a = 0.5: root centre 0 → 0.25; split: [0, 1]'s centre is the optimum (J = 0), both
    # children's LB (0.25, 0) are not below U = 0: nothing left open, LB = U = 0
    res = lower_bound(Quadratic(0.5), 1.0, tol=0.0)
    assert (res.lb, res.ub, res.boxes, res.status) == (0.0, 0.0, 3, "tol")
    assert res.banks.tolist() == [0.5]


def test_incumbent_only_from_exact_centres_and_exact_costs() -> None:
    # no exact centres (a bank-rate limit): U stays the given one, no banks
    res = lower_bound(Quadratic(0.3, exact=False), 1.0, tol=0.5)
    assert res.ub == 1.0 and res.banks is None and res.lb == 0.0
    # an optimistic screen: the centre's exact cost 0.09 is not below U = 0.05, kept
    pb = Quadratic(0.3, screen=0.08)
    res = lower_bound(pb, 0.05, tol=0.9, max_boxes=1)
    assert res.ub == 0.05 and res.banks is None
    pb = Quadratic(0.3, screen=0.08)
    res = lower_bound(pb, 0.095, tol=0.9, max_boxes=1)
    assert res.ub == pytest.approx(0.09) and res.banks.tolist() == [0.0]
    # the exact cost equal to U is no improvement (no banks returned)
    res = lower_bound(Quadratic(0.3, screen=0.01), (0.0 - 0.3) ** 2, tol=0.9, max_boxes=1)
    assert res.banks is None
    # a pessimistic screen equal to U is not re-costed (though the exact cost is lower)
    res = lower_bound(Quadratic(0.3, screen=-0.01), (0.0 - 0.3) ** 2 - (-0.01), tol=1e-9,
                      max_boxes=1)
    assert res.banks is None and res.ub == (0.0 - 0.3) ** 2 - (-0.01)
    # the screen itself not below U: not re-costed
    res = lower_bound(Quadratic(0.3), 0.09, tol=0.9)
    assert res.ub == 0.09 and res.banks is None


def test_search_batches_boxes_in_order_of_their_bound() -> None:
    # a = 0: the root's two children both hold LB 0 at the boundary; with batch 1 one box
    # is refined per round, with the default both at once (same bound, fewer rounds)
    one = Quadratic(0.3)
    a = lower_bound(one, 1.0, tol=1e-3, batch=1)
    many = Quadratic(0.3)
    b = lower_bound(many, 1.0, tol=1e-3)
    assert a.status == b.status == "tol" and a.lb <= 0.0 and b.lb <= 0.0
    assert a.ub - a.lb <= 1e-3 and b.ub - b.lb <= 1e-3
    assert all(n == 2 for n in one.calls[1:]) and one.calls[0] == 1
    assert a.boxes == 1 + 2 * (len(one.calls) - 1)
    assert b.boxes == sum(many.calls)


class Step:
    """One turn rate; LB 0 on the boxes holding ω = 0.75, else 16; no incumbent (centre
    cost 100, not exact centres). U = 32 and tol 0.5: the threshold U − tol·U is 16."""

    exact_centres = False
    root = (np.array([-1.0]), np.array([1.0]))
    i = 0

    def __init__(self) -> None:
        self.calls: list[int] = []

    def bound(self, lo: np.ndarray, hi: np.ndarray):  # noqa: ANN201
        self.calls.append(len(lo))
        inside = (lo[:, 0] <= 0.75) & (0.75 <= hi[:, 0])
        return np.where(inside, 0.0, 16.0), np.full(len(lo), 100.0), np.zeros(len(lo), int)


def test_boxes_at_the_threshold_are_not_refined() -> None:
    # root (LB 0) → [−1, 0] (LB 16 = the threshold: kept open, not refined) and [0, 1]
    # (LB 0: refined) → 5 boxes; the bound is the least open LB, 0
    pb = Step()
    res = lower_bound(pb, 32.0, tol=0.5, max_boxes=5)
    assert pb.calls == [1, 2, 2] and (res.boxes, res.lb, res.status) == (5, 0.0, "budget")
    # a root bound exactly at the threshold: nothing refined, and U − LB = tol·U is "tol"
    flat = Quadratic(5.0, exact=False)  # LB of the root (1 − 5)² = 16; U stays 32
    res = lower_bound(flat, 32.0, tol=0.5)
    assert (res.boxes, res.lb, res.ub, res.status) == (1, 16.0, 32.0, "tol")


class Flat:
    """Two turn rates, LB 0 everywhere (nothing is ever pruned), no incumbent; splits the
    second turn rate. Records every box it bounds."""

    exact_centres = False
    root = (np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    i = 0

    def __init__(self) -> None:
        self.calls: list[int] = []
        self.boxes: list[tuple[list[float], list[float]]] = []

    def bound(self, lo: np.ndarray, hi: np.ndarray):  # noqa: ANN201
        self.calls.append(len(lo))
        self.boxes += [(a.tolist(), b.tolist()) for a, b in zip(lo, hi, strict=True)]
        return np.zeros(len(lo)), np.ones(len(lo)), np.ones(len(lo), int)


def test_batches_of_at_most_128_boxes_split_where_the_bound_says() -> None:
    pb = Flat()
    res = lower_bound(pb, 1.0, tol=1e-9, max_boxes=1000)
    # the open boxes double each round until 256 are open; then 128 are taken per round
    assert pb.calls == [1, 2, 4, 8, 16, 32, 64, 128, 256, 256, 256]
    assert res.boxes == 1023 and res.status == "budget" and res.lb == 0.0
    # the root is split at its second turn rate (the index the bound returned)
    assert pb.boxes[1:3] == [([-1.0, -1.0], [1.0, 0.0]), ([-1.0, 0.0], [1.0, 1.0])]
    pb = Flat()
    lower_bound(pb, 1.0, tol=1e-9, max_boxes=20, batch=3)
    assert pb.calls == [1, 2, 4, 6, 6, 6]


# ------------------------------------------------------------------ the root box
G = 10.0  # not the models' default 9.81: the box must use the aircraft's own g
OM = G / 20.0 * math.tan(0.5)  # ωmax at 20 m/s and φmax 0.5


def fake_ev(state, rate=None, wind=None, horizon=3, step=2.0, w_o=0.0, w_sh=0.0):  # noqa: ANN001, ANN201
    ac = SimpleNamespace(speed=20.0, g=G, bank_max=0.5, bank_rate_max=rate, wind=wind,
                         omega_max=OM)
    cost = SimpleNamespace(r_cr=None, w_sh=w_sh, w_o=w_o, c1=2.0)
    scene = SimpleNamespace(occ_centers=np.array([[10.0, 0.0]]),
                            nfz_centers=np.array([[0.0, 50.0], [5.0, 5.0]]),
                            nfz_radii=np.array([20.0, 3.0]))
    iset = SimpleNamespace(horizon=horizon, step_s=step,
                           arrays={"state": np.array([state], float),
                                   "targets": np.array([[[100.0, 0.0]] * horizon])})
    return SimpleNamespace(iset=iset, ac=ac, cost=cost, stage=lambda i: ("stage of", i),
                           weights=np.array([1.0, 0.5, 0.25])[:horizon],
                           near=lambda i: {0: scene}[i], scene=SimpleNamespace(nfz_margin=7.0))


def test_root_box_is_the_turn_rate_box_without_a_rate_limit() -> None:
    ev = fake_ev([0, 0, 0, 0.25])
    bp = BoundProblem(ev, 0)
    assert bp.root[0].tolist() == [-OM] * 3 and bp.root[1].tolist() == [OM] * 3
    assert bp.stage == ("stage of", 0) and bp.c is ev.cost and bp.ev is ev and bp.i == 0
    assert bp.state.tolist() == [0.0, 0.0, 0.0, 0.25]
    assert bp.exact_centres and bp.n == 3 and bp.dt == 2.0 and bp.v == 20.0
    assert bp.drift.tolist() == [0.0, 0.0]
    assert bp.r_cr == 7.0 and bp.n_nfz == 0 and bp.n_occ == 0
    assert bp.anchors.shape == (3, 1, 2) and bp.anchors[:, 0].tolist() == [[100.0, 0.0]] * 3
    # the Lipschitz weights k − j − ½ of step j at stage k (0 for j ≥ k)
    assert bp.lip.tolist() == [[0.5, 0, 0], [1.5, 0.5, 0], [2.5, 1.5, 0.5]]
    assert bp.sens.tolist() == [0.5 + 0.75 + 0.625, 0.25 + 0.375, 0.125]


def test_root_box_narrowed_by_the_bank_rate_limit() -> None:
    # bank 0.25, rate 0.05 rad/s over 2 s steps: reachable banks after k steps
    # [0.25 − 0.1k, 0.25 + 0.1k] within ±0.5 → φ ∈ [0.15, 0.35], [0.05, 0.45], [−0.05, 0.5]
    bp = BoundProblem(fake_ev([0, 0, 0, 0.25], rate=0.05, wind=[1.0, -2.0]), 0)
    lo, hi = bp.root
    b_lo, b_hi = np.array([0.15, 0.05, -0.05]), np.array([0.35, 0.45, 0.5])
    assert lo == pytest.approx(turn_rate(b_hi, 20.0, G), abs=1e-15)
    assert hi == pytest.approx(turn_rate(b_lo, 20.0, G), abs=1e-15)
    assert np.all(lo < hi) and not bp.exact_centres
    assert bp.drift.tolist() == [2.0, -4.0]  # the wind times δT
    # a wind given as any array of two numbers
    bp = BoundProblem(fake_ev([0, 0, 0, 0.25], wind=np.array([[1.0], [-2.0]])), 0)
    assert bp.drift.tolist() == [2.0, -4.0]


def test_root_box_obstacle_anchors() -> None:
    ev = fake_ev([0, 0, 0, 0], w_o=1.0, w_sh=1.0)
    bp = BoundProblem(ev, 0)
    assert bp.n_nfz == 2 and bp.n_occ == 1 and bp.nfz_r.tolist() == [20.0, 3.0]
    # target, the two NFZ centres, the shadow anchor (c1 + 1)·o − c1·t = 3·(10, 0) − 2·(100, 0)
    assert bp.anchors[0].tolist() == [[100.0, 0.0], [0.0, 50.0], [5.0, 5.0], [-170.0, 0.0]]
    ev.cost.r_cr = 4.0
    assert BoundProblem(ev, 0).r_cr == 4.0


def test_root_refuses_a_turn_beyond_half_a_circle_per_step() -> None:
    ev = fake_ev([0, 0, 0, 0], step=2 * math.pi / OM)
    with pytest.raises(ValueError) as err:
        BoundProblem(ev, 0)
    assert str(err.value) == "ωmax·δT/2 ≥ π: chord length not monotone (no bound)"
    ev = fake_ev([0, 0, 0, 0], step=0.999 * 2 * math.pi / OM)
    assert BoundProblem(ev, 0).n == 3


def test_banks_of_inverts_the_turn_rate() -> None:
    bp = BoundProblem(fake_ev([0, 0, 0, 0]), 0)
    b = np.array([-0.5, -0.1, 0.0, 0.3])
    assert bp.banks_of(turn_rate(b, 20.0, G)) == pytest.approx(b, abs=1e-15)


# ------------------------------------------------------------ per-term bounds
def term_problem(w_track: float = 0.0, n_nfz: int = 0, n_occ: int = 0) -> BoundProblem:
    bp = BoundProblem.__new__(BoundProblem)
    bp.c = SimpleNamespace(w_e=2.0, r_min=20.0, r_max=120.0, eps=10.0, w_track=w_track,
                           track_distance=60.0, w_o=3.0, w_sh=5.0, r_sh=4.0, c1=2.0)
    bp.n_nfz, bp.n_occ, bp.r_cr, bp.nfz_r = n_nfz, n_occ, 7.0, np.array([20.0] * n_nfz)
    return bp


def floor(d: float) -> float:
    return math.sqrt(d * d + DIST_FLOOR * DIST_FLOOR)


@pytest.mark.parametrize("dmin, dmax, want", [
    (130.0, 140.0, 2.0 * (floor(130.0) - 110.0)),  # beyond R_max − ε: the near end
    (5.0, 10.0, 2.0 * (20.0 - floor(10.0))),  # inside R_min: the far end
    (30.0, 100.0, 0.0), (0.0, 200.0, 0.0),  # the range holds the band
    (110.0, 110.0, 2.0 * (floor(110.0) - 110.0)),  # at the edge: the floor alone
])
def test_target_term_bound(dmin: float, dmax: float, want: float) -> None:
    got = term_problem()._term_lb(np.array([[[dmin]]]), np.array([[[dmax]]]))
    assert got.shape == (1, 1, 1) and got[0, 0, 0] == pytest.approx(want, abs=1e-15)


@pytest.mark.parametrize("dmin, dmax, want", [
    (70.0, 80.0, 0.5 * (floor(70.0) - 60.0)), (30.0, 40.0, 0.5 * (60.0 - floor(40.0))),
    (50.0, 70.0, 0.0)])
def test_tracking_term_bound(dmin: float, dmax: float, want: float) -> None:
    got = term_problem(w_track=0.5)._term_lb(np.array([[[dmin]]]), np.array([[[dmax]]]))
    assert got[0, 0, 0] == pytest.approx(want, abs=1e-15)


def test_nfz_and_shadow_term_bounds_from_the_far_distance() -> None:
    bp = term_problem(n_nfz=2, n_occ=1)
    dmin = np.array([[[50.0, 0.0, 0.0, 0.0]]])
    # NFZ: w_o·max(r_cr + R − d_max, 0)² = 3·(27 − 22)², 0 beyond 27 m; shadow:
    # w_sh·max(R_sh − d_max/c1, 0)² = 5·(4 − 3)²
    dmax = np.array([[[60.0, 22.0, 30.0, 6.0]]])
    got = bp._term_lb(dmin, dmax)[0, 0]
    assert got[0] == 0.0
    assert got[1] == pytest.approx(3.0 * (27.0 - floor(22.0)) ** 2, abs=1e-12)
    assert got[2] == 0.0
    assert got[3] == pytest.approx(5.0 * (4.0 - math.sqrt(9.0 + DIST_FLOOR ** 2)) ** 2,
                                   abs=1e-12)


def test_two_nfz_and_two_shadow_terms_each_in_its_column() -> None:
    bp = term_problem(n_nfz=2, n_occ=2)
    bp.nfz_r = np.array([20.0, 10.0])
    dmin = np.zeros((1, 1, 5))
    dmax = np.array([[[60.0, 22.0, 12.0, 6.0, 4.0]]])
    got = bp._term_lb(dmin, dmax)[0, 0]
    assert got[1] == pytest.approx(3.0 * (27.0 - floor(22.0)) ** 2, abs=1e-12)
    assert got[2] == pytest.approx(3.0 * (17.0 - floor(12.0)) ** 2, abs=1e-12)
    assert got[3] == pytest.approx(5.0 * (4.0 - floor(3.0)) ** 2, abs=1e-12)
    assert got[4] == pytest.approx(5.0 * (4.0 - floor(2.0)) ** 2, abs=1e-12)


def test_target_piece_and_slope() -> None:
    bp = term_problem()
    d = np.array([10.0, 20.0, 50.0, 110.0, 130.0])
    f = 2.0 * DIST_FLOOR
    assert bp._piece(d) == pytest.approx([20.0 - f, -f, -f, -f, 40.0 - f], abs=1e-15)
    assert bp._slope(d).tolist() == [-2.0, 0.0, 0.0, 0.0, 2.0]
    bt = term_problem(w_track=0.5)
    f = 2.5 * DIST_FLOOR
    assert bt._piece(d) == pytest.approx([45.0 - f, 20.0 - f, 5.0 - f, 25.0 - f, 75.0 - f],
                                         abs=1e-15)
    assert bt._slope(np.array([10.0, 59.0, 60.0, 61.0, 111.0])).tolist() == [
        -2.5, -0.5, 0.0, 0.5, 2.5]


# ------------------------------------------------------------------- helpers
def test_cos_range_is_exact_against_a_fine_grid() -> None:
    rng = np.random.default_rng(4)
    lo = rng.uniform(-12.0, 12.0, 400)
    hi = lo + rng.uniform(0.0, 4.0, 400) ** 2
    c_lo, c_hi = bounds._cos_range(lo, hi)
    for a, b, mn, mx in zip(lo, hi, c_lo, c_hi, strict=True):
        grid = np.cos(np.linspace(a, b, 20001))
        assert mn <= grid.min() + 1e-12 and mx >= grid.max() - 1e-12
        assert mn >= grid.min() - 1e-7 and mx <= grid.max() + 1e-7


@pytest.mark.parametrize("lo, hi, mn, mx", [
    (0.0, 0.5, math.cos(0.5), 1.0), (-0.5, 0.25, math.cos(0.5), 1.0),
    (0.5, 1.0, math.cos(1.0), math.cos(0.5)), (3.0, 3.5, -1.0, math.cos(3.5)),
    (-3.5, -3.0, -1.0, math.cos(3.5)), (2 * math.pi - 0.1, 2 * math.pi + 0.1,
                                         math.cos(0.1), 1.0),
    (1.0, 1.0, math.cos(1.0), math.cos(1.0)), (-7.0, 0.0, -1.0, 1.0)])
def test_cos_range_cases(lo: float, hi: float, mn: float, mx: float) -> None:
    got = bounds._cos_range(np.array([lo]), np.array([hi]))
    assert got[0][0] == pytest.approx(mn, abs=1e-14) and got[1][0] == pytest.approx(mx, abs=1e-14)


def test_product_and_square_ranges_against_brute_force() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        l_lo = rng.uniform(0.1, 5.0)
        l_hi = l_lo + rng.uniform(0.0, 5.0)
        c = rng.uniform(-1.0, 1.0)
        ls = np.linspace(l_lo, l_hi, 101)
        assert bounds._prod_lo(l_lo, l_hi, c) == pytest.approx(np.min(ls * c), abs=1e-12)
        assert bounds._prod_hi(l_lo, l_hi, c) == pytest.approx(np.max(ls * c), abs=1e-12)
        a = rng.uniform(-3.0, 3.0)
        b = a + rng.uniform(0.0, 3.0)
        xs = np.linspace(a, b, 3001)
        assert bounds._sq_min(np.array(a), np.array(b)) == pytest.approx(
            np.min(xs * xs), abs=1e-5)
    assert bounds._prod_lo(1.0, 2.0, 0.0) == 0.0 and bounds._prod_hi(1.0, 2.0, 0.0) == 0.0
    assert bounds._sq_min(np.array(0.0), np.array(2.0)) == 0.0
    assert bounds._sq_min(np.array(-2.0), np.array(0.0)) == 0.0
    assert bounds._sq_min(np.array(-3.0), np.array(-2.0)) == 4.0
    assert bounds._sq_min(np.array(2.0), np.array(3.0)) == 4.0


def test_sinc_is_sin_u_over_u() -> None:
    u = np.array([0.0, 0.5, math.pi / 2, math.pi])
    assert bounds._sinc(u) == pytest.approx([1.0, math.sin(0.5) / 0.5, 2 / math.pi, 0.0],
                                            abs=1e-15)
