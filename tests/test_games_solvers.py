"""Tests for mpctrack.games.solvers against brute force, closed forms and a second LP."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.optimize import linprog

from mpctrack.games.solvers import (
    GameSolution,
    GameSolverError,
    argmax,
    cooperative_nash,
    double_oracle,
    double_oracle_search,
    hierarchical_utility_max,
    local_minimax,
    minimax_one_ply,
    pareto_joint,
    pure_nash_equilibria,
    sample_mixed,
    solve_zero_sum,
    tabu_pure_nash,
    tabu_pure_nash_lazy,
    tabu_search,
    tabu_search_lazy,
    utility_max,
)
from mpctrack.games.solvers import zero_sum as zs

SETTINGS = settings(max_examples=40, deadline=None)
TOL = 1e-6


# ------------------------------------------------------------------ helpers / fixtures


def small_int_matrix(max_side: int = 5, low: int = -2, high: int = 2):
    """Small integer matrices: plenty of ties."""
    shapes = st.tuples(st.integers(1, max_side), st.integers(1, max_side))
    return shapes.flatmap(
        lambda s: arrays(np.float64, s, elements=st.integers(low, high).map(float))
    )


def int_game(max_side: int = 5):
    """A bimatrix game (A, B) of small integer matrices with the same shape."""
    shapes = st.tuples(st.integers(1, max_side), st.integers(1, max_side))
    elem = st.integers(-2, 2).map(float)
    return shapes.flatmap(
        lambda s: st.tuples(
            arrays(np.float64, s, elements=elem), arrays(np.float64, s, elements=elem)
        )
    )


def brute_force_ne(A: np.ndarray, B: np.ndarray) -> list[tuple[int, int]]:
    m, n = A.shape
    out = []
    for i in range(m):
        for j in range(n):
            row_ok = all(A[i, j] >= A[k, j] for k in range(m))
            col_ok = all(B[i, j] >= B[i, k] for k in range(n))
            if row_ok and col_ok:
                out.append((i, j))
    return out


def linprog_value(A: np.ndarray) -> float:
    """Independent LP: the COLUMN player's problem min w s.t. A y <= w, sum y = 1."""
    m, n = A.shape
    c = np.append(np.zeros(n), 1.0)
    a_ub = np.hstack([A, -np.ones((m, 1))])
    a_eq = np.append(np.ones(n), 0.0)[None, :]
    res = linprog(
        c, a_ub, np.zeros(m), a_eq, [1.0], bounds=[(0, None)] * n + [(None, None)], method="highs"
    )
    assert res.status == 0
    return float(res.fun)


def assert_equilibrium(A: np.ndarray, x: np.ndarray, y: np.ndarray, value: float) -> None:
    """value = min_j (x^T A)_j = max_i (A y)_i, x and y distributions."""
    assert x.shape == (A.shape[0],) and y.shape == (A.shape[1],)
    assert np.all(x >= 0) and np.all(y >= 0)
    assert x.sum() == pytest.approx(1.0, abs=1e-12) and y.sum() == pytest.approx(1.0, abs=1e-12)
    scale = max(1.0, np.abs(A).max())
    assert abs((x @ A).min() - value) <= TOL * scale
    assert abs((A @ y).max() - value) <= TOL * scale


def board_game(side: int, seed: int = 0):
    """Board-like payoffs on a side x side grid (thesis 6.4): distances between cells and
    a 2-D line-of-sight shadow through random obstacle cells.

    Returns (A_zero_sum, A_pursuer, B_evader).  Zero-sum: the pursuer wants to be close
    and to see the evader.  General-sum: the evader values being in the pursuer's shadow
    (6.12) plus a pursuer-independent stealth term (6.8) that is highest under cover, so
    the stealthiest obstacle cell is a dominant hide-out and a pure NE exists.
    """
    rng = np.random.default_rng(seed)
    obstacles = rng.random((side, side)) < 0.15
    xy = np.stack(np.meshgrid(np.arange(side), np.arange(side), indexing="ij"), -1)
    xy = xy.reshape(-1, 2) + 0.5
    t = np.linspace(0.0, 1.0, 2 * side + 1)[1:]
    seg = xy[:, None, None, :] + t[None, None, :, None] * (
        xy[None, :, None, :] - xy[:, None, None, :]
    )
    idx = np.clip(np.floor(seg).astype(int), 0, side - 1)
    shadow = obstacles[idx[..., 0], idx[..., 1]].any(axis=2).astype(float)
    dist = np.linalg.norm(xy[:, None] - xy[None], axis=-1) / side
    stealth = 0.5 * obstacles.ravel() + 0.3 * rng.random(side * side)  # cover is stealthy
    zero_sum = -dist - shadow
    return zero_sum, zero_sum.copy(), shadow + stealth[None, :]


# ------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros(3),
        np.zeros((0, 2)),
        np.array([[1.0, np.nan]]),
        np.array([[np.inf]]),
        np.zeros((2, 2, 2)),
    ],
)
def test_invalid_matrices_raise(bad):
    with pytest.raises(ValueError):
        pure_nash_equilibria(bad, bad)
    with pytest.raises(ValueError):
        solve_zero_sum(bad)
    with pytest.raises(ValueError):
        double_oracle(bad)
    with pytest.raises(ValueError):
        tabu_search(bad, bad)


def test_shape_and_index_validation():
    A, B = np.zeros((2, 3)), np.zeros((3, 2))
    for fn in (pure_nash_equilibria, pareto_joint, cooperative_nash):
        with pytest.raises(ValueError, match="same shape"):
            fn(A, B)
    with pytest.raises(ValueError):
        utility_max(A, 3)
    with pytest.raises(ValueError):
        utility_max(A, -1)
    with pytest.raises(ValueError):
        minimax_one_ply(A, A, 2, 0)
    with pytest.raises(ValueError):
        hierarchical_utility_max(A, 5)
    with pytest.raises(ValueError):
        tabu_search(A, A, start=(0, 3))
    with pytest.raises(ValueError):
        tabu_search(A, A, max_steps=0)
    with pytest.raises(ValueError):
        tabu_search_lazy(lambda i, j: (0.0, 0.0), (0, 3))
    with pytest.raises(ValueError):
        tabu_search_lazy(lambda i, j: (np.nan, 0.0), (2, 2))
    with pytest.raises(ValueError):
        solve_zero_sum(A, solver="NOT_A_SOLVER")


# -------------------------------------------------------- 6.5.1 / 6.5.2 simple rules


def test_argmax_ties_lowest_index():
    assert argmax([1.0, 3.0, 3.0, 2.0]) == 1
    assert argmax([5.0]) == 0
    with pytest.raises(ValueError):
        argmax([])
    with pytest.raises(ValueError):
        argmax([1.0, np.nan])


def test_utility_max_hand_worked():
    A = np.array([[1.0, 5.0], [4.0, 0.0], [4.0, 2.0]])
    assert utility_max(A, 0) == 1  # 4 at rows 1 and 2: lowest index
    assert utility_max(A, 1) == 0


def test_minimax_one_ply_hand_worked():
    # Pursuer (rows) at cell 0. Evader best reply to row 0: argmax B[0] -> column 2.
    # Pursuer best response to column 2: argmax A[:, 2] -> row 1.
    A = np.array([[0.0, 1.0, -3.0], [2.0, -1.0, 4.0], [1.0, 0.0, 3.0]])
    B = -A
    assert minimax_one_ply(A, B, 0, 1) == (1, 2)
    # From row 1 the evader's best reply is column 1, and the pursuer then picks row 0.
    assert minimax_one_ply(A, B, 1, 0) == (0, 1)


def grid_neighbours(side: int, blocked: set[tuple[int, int]]):
    def neighbours(cell):
        r, c = cell
        out = []
        for dr, dc in itertools.product((-1, 0, 1), repeat=2):
            q = (r + dr, c + dc)
            if 0 <= q[0] < side and 0 <= q[1] < side and q not in blocked:
                out.append(q)
        return out

    return neighbours


def plain_minimax(value_fn, p, e, neighbours, plies, pursuer_to_move):
    if plies == 0:
        return value_fn(p, e)
    mover = p if pursuer_to_move else e
    values = []
    for q in neighbours(mover):
        nxt = (q, e) if pursuer_to_move else (p, q)
        values.append(plain_minimax(value_fn, *nxt, neighbours, plies - 1, not pursuer_to_move))
    if not values:
        return value_fn(p, e)
    return max(values) if pursuer_to_move else min(values)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10**6), depth=st.integers(1, 4), ties=st.booleans())
def test_local_minimax_equals_unpruned_brute_force(seed, depth, ties):
    rng = np.random.default_rng(seed)
    side = 4
    cells = [(r, c) for r in range(side) for c in range(side)]
    blocked = {cells[k] for k in rng.choice(len(cells), size=3, replace=False)}
    free = [c for c in cells if c not in blocked]
    table = rng.integers(0, 3, (side,) * 4) if ties else rng.normal(size=(side,) * 4)

    def value_fn(p, e):
        return float(table[p[0], p[1], e[0], e[1]])

    nb = grid_neighbours(side, blocked)
    p0, e0 = free[0], free[-1]
    pruned = local_minimax(value_fn, p0, e0, nb, depth)
    full = local_minimax(value_fn, p0, e0, nb, depth, prune=False)
    # brute force: the first root move (in neighbour order) reaching the max value
    root_values = [plain_minimax(value_fn, q, e0, nb, depth - 1, False) for q in nb(p0)]
    best = max(root_values)
    assert pruned.values[0] == pytest.approx(best) and full.values[0] == pytest.approx(best)
    assert pruned.pure == full.pure == (nb(p0)[root_values.index(best)],)
    assert pruned.iterations <= full.iterations


def test_local_minimax_counts_every_node_without_pruning():
    # 1-D line of 3 cells, everyone may stay or step: full tree size is checkable by hand.
    def nb(c):
        return [q for q in (c - 1, c, c + 1) if 0 <= q <= 2]

    res = local_minimax(lambda p, e: -abs(p - e), 0, 2, nb, 2, prune=False)
    # root, 2 pursuer moves, each followed by 2 evader moves (evader at 2: {1, 2})
    assert res.iterations == 1 + 2 + 2 * 2
    assert res.pure == (1,) and res.values == (-1.0,) and res.status == "minimax"
    with pytest.raises(ValueError):
        local_minimax(lambda p, e: 0.0, 0, 0, nb, 0)


# ----------------------------------------------------------- 6.5.3 pure equilibria


@SETTINGS
@given(game=int_game())
def test_pure_nash_equals_brute_force(game):
    A, B = game
    assert pure_nash_equilibria(A, B) == brute_force_ne(A, B)


def test_pure_nash_prisoners_dilemma():
    # Thesis Fig. 2.13 (payoffs as negative years): Betray-Betray is the only NE.
    A = np.array([[-1.0, -10.0], [0.0, -5.0]])
    assert pure_nash_equilibria(A, A.T) == [(1, 1)]


@SETTINGS
@given(game=int_game(6), seed=st.integers(0, 10**6))
def test_tabu_returns_only_true_equilibria(game, seed):
    A, B = game
    ne = set(brute_force_ne(A, B))
    rng = np.random.default_rng(seed)
    start = (int(rng.integers(A.shape[0])), int(rng.integers(A.shape[1])))
    res = tabu_search(A, B, start=start, rng=rng)
    assert res.pure is None or res.pure in ne
    assert res.evaluations <= A.size


def random_games_with_pure_ne(count: int, shape: tuple[int, int], seed: int):
    rng = np.random.default_rng(seed)
    while count:
        A, B = rng.random(shape), rng.random(shape)
        if brute_force_ne(A, B):
            count -= 1
            yield A, B


def test_tabu_hit_rate_on_random_games():
    """Hit rate over 200 random 10x10 games (uniform payoffs) that HAVE a pure NE.

    Floor 0.95.  Justification: the search is incomplete (budget 10 (m + n) steps), so 1.0
    is not guaranteed; measured 1.00 at this seed (and 0.995-1.00 at other seeds and at
    20x20), whereas plain best-response dynamics (tabu list of one, no restarts) reaches
    only ~0.6-0.75 on the same games - that gap is what the tabu list and restarts buy.
    """
    rng = np.random.default_rng(1)
    hits = plain_hits = 0
    for A, B in random_games_with_pure_ne(200, (10, 10), seed=0):
        ne = set(brute_force_ne(A, B))
        res = tabu_search(A, B, rng=rng)
        assert res.pure is None or res.pure in ne
        hits += res.pure is not None
        plain = tabu_search(A, B, rng=rng, tabu_size=1, restart_after=10**9)
        plain_hits += plain.pure is not None
    print(f"\ntabu hit rate {hits / 200:.3f} vs plain best response {plain_hits / 200:.3f}")
    assert hits / 200 >= 0.95
    assert hits > plain_hits


def test_tabu_finds_equilibrium_at_start_with_one_row_and_column():
    A = np.array([[3.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    res = tabu_search(A, A, start=(0, 0))
    assert res.pure == (0, 0) and res.iterations == 1 and res.status == "nash"
    assert res.values == (3.0, 3.0)
    assert res.evaluations == A.shape[0] + A.shape[1] - 1  # column 0 of A and row 0 of B


def test_tabu_none_without_pure_equilibrium_and_budgets_respected():
    A = np.array([[1.0, -1.0], [-1.0, 1.0]])  # matching pennies: no pure NE
    res = tabu_search(A, -A, rng=np.random.default_rng(0), max_steps=50)
    assert res.pure is None and res.iterations == 50 and res.status == "budget"
    assert tabu_pure_nash(A, -A, max_steps=50) is None
    rng = np.random.default_rng(3)
    A, B = rng.random((30, 30)), rng.random((30, 30))
    res = tabu_search(A, B, rng=rng, max_evals=100)
    assert res.evaluations <= 100
    res = tabu_search(A, B, rng=rng, max_steps=3)
    assert res.iterations <= 3


def test_tabu_lazy_matches_array_version_and_counts_calls():
    rng = np.random.default_rng(5)
    A, B = rng.integers(0, 4, (12, 9)).astype(float), rng.integers(0, 4, (12, 9)).astype(float)
    calls: list[tuple[int, int]] = []

    def payoff(i, j):
        calls.append((i, j))
        return A[i, j], B[i, j]

    lazy = tabu_search_lazy(payoff, A.shape, start=(2, 3), rng=np.random.default_rng(7))
    eager = tabu_search(A, B, start=(2, 3), rng=np.random.default_rng(7))
    assert lazy == eager
    assert len(calls) == len(set(calls)) == lazy.evaluations  # cached: each cell once
    found = tabu_pure_nash_lazy(payoff, A.shape, start=(2, 3), rng=np.random.default_rng(7))
    assert found == eager.pure


@SETTINGS
@given(game=int_game(6), seed=st.integers(0, 10**6), max_evals=st.none() | st.integers(1, 40))
def test_tabu_on_arrays_is_the_lazy_search_over_a_matrix_lookup(game, seed, max_evals):
    """tabu_search reads the arrays vectorised; it must take exactly the lazy search's path
    (same profile, steps, evaluation count and status), budgets included."""
    A, B = game
    calls: list[tuple[int, int]] = []

    def payoff(i, j):
        calls.append((i, j))
        return A[i, j], B[i, j]

    lazy = tabu_search_lazy(payoff, A.shape, rng=np.random.default_rng(seed), max_evals=max_evals)
    eager = tabu_search(A, B, rng=np.random.default_rng(seed), max_evals=max_evals)
    assert isinstance(eager, GameSolution) and lazy == eager
    assert len(calls) == eager.evaluations
    if eager.pure is not None:
        i, j = eager.pure
        assert eager.values == (A[i, j], B[i, j]) and eager.status == "nash"
        assert [int(np.argmax(x)) for x in eager.strategies] == [i, j]
    else:
        assert eager.status == "budget" and eager.strategies == () == eager.values


def test_tabu_lazy_on_board_game_evaluates_far_less_than_full_matrix():
    _, A, B = board_game(10)  # 100 x 100 strategies
    ne = set(pure_nash_equilibria(A, B))
    assert ne, "the board-like game is built to have a pure equilibrium"
    rng = np.random.default_rng(0)
    for _ in range(5):
        start = (int(rng.integers(100)), int(rng.integers(100)))
        res = tabu_search_lazy(lambda i, j: (A[i, j], B[i, j]), A.shape, start=start, rng=rng)
        assert res.pure in ne
        assert res.evaluations < A.size // 4


# ---------------------------------------------------------------- zero-sum by LP


@pytest.mark.parametrize("solver", ["HIGHS", "CLARABEL"])
def test_matching_pennies(solver):
    A = np.array([[1.0, -1.0], [-1.0, 1.0]])
    x, y, v = solve_zero_sum(A, solver=solver)
    np.testing.assert_allclose(x, [0.5, 0.5], atol=TOL)
    np.testing.assert_allclose(y, [0.5, 0.5], atol=TOL)
    assert v == pytest.approx(0.0, abs=TOL)


@SETTINGS
@given(abcd=arrays(np.float64, 4, elements=st.floats(-10, 10)))
def test_two_by_two_closed_form(abcd):
    a, b, c, d = abcd
    A = np.array([[a, b], [c, d]])
    x, y, v = solve_zero_sum(A)
    lower, upper = A.min(axis=1).max(), A.max(axis=0).min()  # pure maximin, minimax
    if upper - lower <= 1e-9:  # saddle point: value is the pure maximin
        assert v == pytest.approx(lower, abs=TOL)
    else:  # no saddle point: the classical formulas
        den = a - b - c + d
        assert v == pytest.approx((a * d - b * c) / den, abs=1e-5)
        if upper - lower > 1e-2:  # strategies well conditioned (|den| not tiny)
            assert x[0] == pytest.approx((d - c) / den, abs=1e-5)
            assert y[0] == pytest.approx((d - b) / den, abs=1e-5)
    assert_equilibrium(A, x, y, v)


def test_saddle_point_game_pure_strategies():
    A = np.array([[3.0, 5.0, 4.0], [1.0, 0.0, 2.0], [2.0, 6.0, 1.0]])  # saddle at (0, 0)
    x, y, v = solve_zero_sum(A)
    assert v == pytest.approx(3.0, abs=TOL)
    np.testing.assert_allclose(x, [1, 0, 0], atol=TOL)
    np.testing.assert_allclose(y, [1, 0, 0], atol=TOL)


@SETTINGS
@given(A=small_int_matrix(6, -5, 5), solver=st.sampled_from(["HIGHS", "CLARABEL"]))
def test_solve_zero_sum_matches_independent_lp(A, solver):
    x, y, v = solve_zero_sum(A, solver=solver)
    assert v == pytest.approx(linprog_value(A), abs=TOL)
    assert_equilibrium(A, x, y, v)


def test_solve_zero_sum_rejects_non_equilibrium(monkeypatch):
    A = np.array([[2.0, -1.0], [-1.0, 1.0]])

    def garbage(M, solver):
        return np.array([1.0, 0.0]), np.array([1.0, 0.0]), 0.0

    monkeypatch.setattr(zs, "_cvxpy_row_lp", garbage)
    with pytest.raises(GameSolverError):
        solve_zero_sum(A)


def test_solve_zero_sum_falls_back_to_column_lp_when_duals_are_bad(monkeypatch):
    A = np.array([[2.0, -1.0], [-1.0, 1.0]])
    real, calls = zs._cvxpy_row_lp, []

    def bad_duals_first(M, solver):
        x, y, v = real(M, solver)
        calls.append(M.shape)
        return (x, np.array([1.0, 0.0]), v) if len(calls) == 1 else (x, y, v)

    monkeypatch.setattr(zs, "_cvxpy_row_lp", bad_duals_first)
    x, y, v = solve_zero_sum(A)
    assert len(calls) == 2  # the column player's LP was solved explicitly
    assert v == pytest.approx(0.2, abs=TOL)  # (ad - bc) / (a - b - c + d) = 1 / 5
    assert_equilibrium(A, x, y, v)


# ---------------------------------------------------------------- double oracle


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10**6), m=st.integers(1, 40), n=st.integers(1, 40))
def test_double_oracle_matches_full_lp_random(seed, m, n):
    A = np.random.default_rng(seed).normal(size=(m, n))
    _, _, v_full = solve_zero_sum(A)
    x, y, v = double_oracle(A)
    assert v == pytest.approx(v_full, abs=TOL)
    assert_equilibrium(A, x, y, v)


@pytest.mark.parametrize("solver", [None, "scipy", "CLARABEL"])
def test_double_oracle_matches_full_lp_structured(solver):
    A, _, _ = board_game(8, seed=2)  # 64 x 64
    _, _, v_full = solve_zero_sum(A)
    res = double_oracle_search(A, solver=solver)
    (x, y), (v, v_col) = res.strategies, res.values
    assert res.status == "optimal" and v_col == -v and res.pure is None
    assert v == pytest.approx(v_full, abs=TOL)
    assert_equilibrium(A, x, y, v)
    rows, cols = res.support
    assert len(rows) < A.shape[0] and len(cols) < A.shape[1]
    assert np.all(x[np.setdiff1d(np.arange(A.shape[0]), rows)] == 0.0)
    x2, y2, v2 = double_oracle(A, solver=solver)  # the same search, the (x, y, value) view
    np.testing.assert_array_equal(x2, x)
    np.testing.assert_array_equal(y2, y)
    assert v2 == v


def test_double_oracle_budget_error():
    A = np.random.default_rng(0).normal(size=(30, 30))
    with pytest.raises(GameSolverError):
        double_oracle(A, max_iter=1)


# ------------------------------------------------------------------- sampling


def test_sample_mixed():
    rng = np.random.default_rng(0)
    x = np.array([0.2, 0.0, 0.5, 0.3])
    draws = np.array([sample_mixed(x, rng) for _ in range(20000)])
    freq = np.bincount(draws, minlength=4) / draws.size
    np.testing.assert_allclose(freq, x, atol=0.015)
    assert sample_mixed([0.0, 1.0], rng) == 1
    for bad in ([0.5, 0.6], [-0.1, 1.1], [], [[1.0]]):
        with pytest.raises(ValueError):
            sample_mixed(bad, rng)
    with pytest.raises(ValueError):
        sample_mixed([1.0], None)


# ------------------------------------------------------------------ 6.6 two pursuers


@SETTINGS
@given(game=int_game())
def test_pareto_joint_vs_brute_force(game):
    U1, U2 = game
    m, n = U1.shape
    best, best_sum = None, -np.inf
    for i in range(m):
        for j in range(n):
            if U1[i, j] + U2[i, j] > best_sum:
                best, best_sum = (i, j), U1[i, j] + U2[i, j]
    profile, pareto = pareto_joint(U1, U2)
    assert profile == best and pareto
    i, j = profile
    dominated = any(
        U1[a, b] >= U1[i, j]
        and U2[a, b] >= U2[i, j]
        and (U1[a, b] > U1[i, j] or U2[a, b] > U2[i, j])
        for a in range(m)
        for b in range(n)
    )
    assert not dominated


@SETTINGS
@given(T=small_int_matrix(), data=st.data())
def test_hierarchical_vs_brute_force(T, data):
    leader = data.draw(st.integers(0, T.shape[0] - 1))
    best = max(range(T.shape[1]), key=lambda k: (T[leader, k], -k))
    assert hierarchical_utility_max(T, leader) == best


@SETTINGS
@given(game=int_game(), seed=st.integers(0, 10**6))
def test_cooperative_nash_vs_brute_force(game, seed):
    U1, U2 = game
    res = cooperative_nash(U1, U2, rng=np.random.default_rng(seed))
    i, j = res.pure
    assert res.values == (U1[i, j], U2[i, j])
    if res.status == "nash":
        assert res.pure in brute_force_ne(U1, U2)
    else:
        assert res.status == "best_joint" and res.pure == pareto_joint(U1, U2)[0]


def test_cooperative_nash_fallback_when_no_pure_equilibrium():
    U1 = np.array([[1.0, 0.0], [0.0, 1.0]])
    U2 = 1.0 - U1  # matching pennies between the two pursuers: no pure NE
    res = cooperative_nash(U1, U2, start=(0, 0), max_steps=20)
    assert res.status == "best_joint" and res.iterations == 20
    assert res.pure == (0, 0)  # all sums equal 1: first in row-major order
    coordination = np.array([[2.0, 0.0], [0.0, 1.0]])
    res = cooperative_nash(coordination, coordination, start=(1, 1))
    assert res.status == "nash" and res.pure == (1, 1)  # started at an equilibrium
