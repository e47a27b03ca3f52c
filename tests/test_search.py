"""Greedy and A* (thesis 5.4.1) against brute force; planners and teams end to end."""

from __future__ import annotations

import itertools
import os

import numpy as np
import pytest

import mpctrack
from mpctrack.costs.thesis import CostOptions, Scene, depth_weights, overlap_cost, uav_stage_cost
from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.interfaces import Observation
from mpctrack.planners.search import (
    astar_search,
    bank_values,
    constant_bank_rollout,
    greedy_search,
    reach_heuristic,
    rollout,
)
from mpctrack.problem.load import find_formulation

AC = DubinsAircraft(speed=15.0, altitude=50.0, bank_max=np.radians(35.0))


def random_problem(seed: int, n: int, partner: bool = False):
    """A small scene where every cost term is active somewhere near the UAV."""
    rng = np.random.default_rng(seed)
    scene = Scene(nfz_centers=rng.uniform(-120, 120, (3, 2)), nfz_radii=rng.uniform(10, 30, 3),
                  occ_centers=rng.uniform(-100, 100, (5, 2)), occ_radii=np.full(5, 10.0),
                  nfz_margin=20.0)
    opts = CostOptions(r_min=20.0, r_max=70.0, eps=5.0, r_sh=30.0, w_o=2.0, w_f=0.5,
                       alpha=float(rng.uniform(0.7, 1.0)))
    state = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi), 0.0])
    t0 = rng.uniform(-80, 80, 2)
    targets = t0 + np.cumsum(rng.uniform(-12, 12, (n, 2)), axis=0)
    q = targets + rng.uniform(-60, 60, (n, 2)) if partner else None
    w_ov = 50.0 if partner else 0.0

    def stage(states: np.ndarray, i) -> np.ndarray:
        x, y, psi = states[..., 0], states[..., 1], states[..., 2]
        j = uav_stage_cost(x, y, psi, targets[i, 0], targets[i, 1], scene, opts, 0.4)
        if q is not None:
            j = j + w_ov * overlap_cost(x, y, q[i, 0], q[i, 1], targets[i, 0], targets[i, 1])
        return j

    weights = depth_weights(n, opts.alpha)
    h = reach_heuristic(opts, scene, targets, weights, AC.speed * 2.0,
                        [q] if q is not None else [], w_ov)
    return state, stage, weights, h


def exhaustive(state, banks, n, stage, weights, step_s=2.0) -> tuple[float, np.ndarray]:
    """Cost of every bank sequence of the tree: (min, all costs)."""
    seqs = np.array(list(itertools.product(range(len(banks)), repeat=n)))
    states = rollout(AC, state, banks[seqs], step_s)
    costs = stage(states, np.arange(n)) @ weights
    return float(costs.min()), costs


# Seeds sized by count: the heuristic's admissibility on every node of the tree is cheap
# (one enumeration per seed), so it gets many seeds; an inadmissible bound on one term
# shows on a few percent of them (issue 18). MPCTRACK_SEARCH_SEEDS raises both counts.
ADMISSIBLE_SEEDS = int(os.environ.get("MPCTRACK_SEARCH_SEEDS", "300"))
OPTIMAL_SEEDS = max(24, ADMISSIBLE_SEEDS // 6)


def tree_costs_to_go(state, banks, n, stage, weights, step_s=2.0):
    """Every node of the depth-n tree: positions (per depth, (b**d, 2)) and the cheapest
    weighted cost from it to the end, by enumerating all b**n bank sequences."""
    b = len(banks)
    seqs = np.array(list(itertools.product(range(b), repeat=n)))  # lexicographic
    states = rollout(AC, state, banks[seqs], step_s)  # (b**n, n, 4)
    wj = stage(states, np.arange(n)) * weights  # (b**n, n)
    suffix = np.cumsum(wj[:, ::-1], axis=1)[:, ::-1]  # suffix[:, d] = sum_{j>=d} w_j J_j
    nodes, togo = [state[None, :2]], [np.array([suffix[:, 0].min()])]
    for d in range(1, n):
        per_prefix = suffix[:, d].reshape(b**d, b ** (n - d))
        togo.append(per_prefix.min(axis=1))
        nodes.append(states[:, d - 1, :2].reshape(b**d, b ** (n - d), 2)[:, 0])
    return nodes, togo, float(wj.sum(axis=1).min())


def test_reach_heuristic_is_admissible_at_every_node() -> None:
    """h(node) ≤ the true cheapest cost-to-go at every node of depth 0..N−1, on
    ``ADMISSIBLE_SEEDS`` random problems (every cost term active, half with a partner)."""
    b, n = 5, 4
    banks = bank_values(AC.bank_max, b)
    worst = []
    for seed in range(ADMISSIBLE_SEEDS):
        state, stage, weights, h = random_problem(seed, n, partner=seed % 2 == 1)
        nodes, togo, _ = tree_costs_to_go(state, banks, n, stage, weights)
        for d, (pos, cost) in enumerate(zip(nodes, togo, strict=True)):
            excess = h(pos, np.full(len(pos), d)) - cost
            if excess.max() > 1e-9:
                worst.append((seed, d, float(excess.max())))
    assert not worst, f"inadmissible (seed, depth, h − cost-to-go): {worst[:10]}"


def test_reach_heuristic_is_not_trivial() -> None:
    """Not vacuous: h is positive (so it prunes) at a good share of the nodes."""
    b, n = 5, 4
    banks = bank_values(AC.bank_max, b)
    positive = total = 0
    for seed in range(20):
        state, stage, weights, h = random_problem(seed, n, partner=seed % 2 == 1)
        nodes, _, _ = tree_costs_to_go(state, banks, n, stage, weights)
        for d, pos in enumerate(nodes):
            v = h(pos, np.full(len(pos), d))
            positive += int(np.sum(v > 1e-6))
            total += len(v)
    assert positive > 0.2 * total


@pytest.mark.parametrize("batch", [1, 16])
def test_astar_equals_exhaustive_enumeration(batch: int) -> None:
    """A* with the reach heuristic (and with none) finds the enumerated optimum on
    ``OPTIMAL_SEEDS`` random problems; the sequence and states it returns cost that much."""
    b, n = 5, 4
    banks = bank_values(AC.bank_max, b)
    wrong = []
    for seed in range(OPTIMAL_SEEDS):
        state, stage, weights, h = random_problem(seed, n, partner=seed % 2 == 1)
        _, _, best = tree_costs_to_go(state, banks, n, stage, weights)
        for heuristic in (h, None) if seed % 4 == 0 else (h,):
            seq, states, cost, expansions, status = astar_search(
                AC, state, banks, n, 2.0, stage, weights, heuristic, max_expansions=10_000,
                batch=batch)
            assert status == "optimal"
            if not cost == pytest.approx(best, rel=1e-12, abs=1e-9):
                wrong.append((seed, heuristic is not None, cost - best))
                continue
            again = rollout(AC, state, banks[np.array(seq)][None], 2.0)
            np.testing.assert_allclose(states, again[0])
            assert float(stage(again, np.arange(n))[0] @ weights) == pytest.approx(cost,
                                                                                  abs=1e-9)
            assert expansions <= sum(b**k for k in range(n))
    assert not wrong, f"A* not optimal (seed, with h, cost − optimum): {wrong}"


def test_budget_returns_the_incumbent_and_says_so() -> None:
    state, stage, weights, h = random_problem(3, 4, partner=True)
    banks = bank_values(AC.bank_max, 5)
    seq, _, cost, expansions, status = astar_search(AC, state, banks, 4, 2.0, stage, weights,
                                                    None, max_expansions=2)
    k, _, greedy_cost = greedy_search(AC, state, banks, 4, 2.0, stage, weights)
    assert status == "budget" and expansions == 2
    assert cost <= greedy_cost + 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_greedy_matches_a_plain_loop(seed: int) -> None:
    n = 6
    state, stage, weights, _ = random_problem(seed, n)
    banks = bank_values(AC.bank_max, 41)
    k, states, cost = greedy_search(AC, state, banks, n, 2.0, stage, weights)
    best_cost, best_k = np.inf, -1
    for i, bank in enumerate(banks):
        s, total = state.copy(), 0.0
        for step in range(n):
            x, y, psi, phi = AC.step(s[0], s[1], s[2], s[3], float(bank), 2.0)
            s = np.array([x, y, psi, phi])
            total += weights[step] * float(stage(s[None], step)[0])
        if total < best_cost - 1e-12:
            best_cost, best_k = total, i
    assert k == best_k
    assert cost == pytest.approx(best_cost, rel=1e-12)
    assert states.shape == (n, 4)


def test_constant_bank_arcs_match_stepping() -> None:
    state = np.array([10.0, -5.0, 2.5, 0.1])
    banks = bank_values(AC.bank_max, 9)
    stepped = rollout(AC, state, np.repeat(banks[:, None], 7, axis=1), 1.5)
    np.testing.assert_allclose(constant_bank_rollout(AC, state, banks, 7, 1.5), stepped,
                               atol=1e-9)


def test_ties_go_to_the_straightest_bank() -> None:
    banks = bank_values(AC.bank_max, 41)
    assert banks[0] == 0.0 and abs(banks[1]) == abs(banks[2])
    zero = lambda states, i: np.zeros(states.shape[:-1])  # noqa: E731
    k, _, cost = greedy_search(AC, np.zeros(4), banks, 3, 1.0, zero, np.ones(3))
    assert (k, cost) == (0, 0.0)


# ------------------------------------------------------------------ end to end
@pytest.fixture(scope="module")
def prelim():
    return mpctrack.load_formulation(find_formulation("ch5-prelim"))


@pytest.mark.parametrize("planner", ["greedy", "astar"])
def test_search_planners_run_clear_of_nfz(prelim, planner: str) -> None:
    res = mpctrack.simulate(prelim, planner, seed=0, duration=120.0)
    m = res.metrics
    assert m["nfz_incursions"] == 0
    assert m["visibility_ratio"] > 0.5
    assert np.all(np.isfinite(res.log.decision_cost))


def test_hierarchical_follower_plans_apart_from_the_leader() -> None:
    """No-overlap (5.6.1): with the leader's plan as partner, UAV II's plan changes and
    its no-overlap cost drops; and a short team run never enters a NFZ."""
    form = mpctrack.load_formulation(find_formulation("ch5-team-2uav"))
    from mpctrack.sim.loop import make_planners

    rngs = [np.random.default_rng(i) for i in range(4)]
    (team, idx), = make_planners(form, form.planner_spec("hierarchical"), rngs)
    assert idx == (0, 1)
    leader, follower = team.members
    uavs = np.array([[-60.0, -40.0, 0.3, 0.0], [-50.0, -30.0, 0.3, 0.0]])  # close together
    obs = Observation(0.0, uavs, np.array([True, True]), True, np.array([0.0, 0.0]), 0.0,
                      7.0, 0.0)
    lead = leader.plan(obs)
    alone = follower.plan(obs)
    paired = follower.plan(obs, [(lead.times, lead.path)])
    assert not np.allclose(alone.path, paired.path)

    def ov(path: np.ndarray) -> float:
        return float(np.sum(overlap_cost(path[:, 0], path[:, 1], lead.path[:, 0],
                                         lead.path[:, 1], 0.0, 0.0)))

    assert ov(paired.path) < ov(alone.path)
    res = mpctrack.simulate(form, "hierarchical", seed=0, duration=60.0)
    assert res.metrics["nfz_incursions"] == 0
    d = np.linalg.norm(res.log.uav[:, 0, :2] - res.log.uav[:, 1, :2], axis=1)
    assert d.max() > 10.0  # two UAVs, two places


def test_leader_random_runs() -> None:
    form = mpctrack.load_formulation(find_formulation("ch5-team-2uav"))
    res = mpctrack.simulate(form, "leader-random", seed=1, duration=60.0)
    assert res.metrics["nfz_incursions"] == 0
    assert res.log.bank_cmd.shape[1] == 2


# ------------------------------------------------------------------ chapter-5 tables
def test_ch5_tables_name_real_variants() -> None:
    from mpctrack.reproduce.spec import tables

    specs = [s for n, s in tables().items() if n.startswith(("table-5", "prelim-5"))]
    assert {s.name for s in specs} == {"prelim-5.5", "table-5.1", "table-5.2", "table-5.3",
                                       "table-5.4", "table-5.5"}
    forms = {}
    for spec in specs:
        for cell in spec.cells.values():
            if cell.formulation not in forms:
                forms[cell.formulation] = mpctrack.load_formulation(
                    find_formulation(cell.formulation))
            forms[cell.formulation].planner_spec(cell.planner)  # raises if unknown


def test_table_5_4_as_printed_is_the_benefit_of_prediction() -> None:
    """Fed the thesis's own Tables 5.1–5.3, the derivation gives its printed Table 5.4
    (bar medium A*: 206.1 − 143.2 = 62.9, printed 64.9)."""
    from mpctrack.reproduce import ch5

    means = {key: cell.thesis for key, cell in ch5._t54_cells().items()}
    for w, (g, a) in ch5.T54_PRINTED.items():
        assert ch5._benefit(means, w, "Greedy") == pytest.approx(g, abs=0.05)
        expected_a = 62.9 if w == "medium" else a
        assert ch5._benefit(means, w, "A*") == pytest.approx(expected_a, abs=0.05)
    text = ch5._t54_derive(means)
    assert "| complex | 14.2 | 14.20 | 71.3 | 71.30 |" in text
