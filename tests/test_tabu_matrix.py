"""Issue 26: tabu_search over matrices (its best responses computed once per column and row,
mpctrack.games.solvers.pure._MatrixSource) walks exactly as tabu_search_lazy over a payoff
callable (the lazy cache, cell by cell): the same answer, steps, evaluation count, budget
stops and random draws, on games with many ties, with and without pure equilibria; and
so do the searches of one TabuTables that resume walks met before at their first draw."""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np

from mpctrack.games.solvers.pure import (
    TabuTables,
    _best_non_tabu_neighbour,
    _MatrixSource,
    pure_nash_equilibria,
    tabu_search,
    tabu_search_lazy,
)


def outcome(sol, rng: np.random.Generator) -> tuple:  # noqa: ANN001
    return (sol.status, sol.pure, sol.iterations, sol.evaluations,
            tuple(float(v) for v in sol.values), rng.bit_generator.state["state"]["state"])


def both(A: np.ndarray, B: np.ndarray, seed: int, **kw: object) -> tuple[tuple, tuple]:
    r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
    fast = tabu_search(A, B, rng=r1, **kw)
    lazy = tabu_search_lazy(lambda i, j: (float(A[i, j]), float(B[i, j])), A.shape, rng=r2,
                            **kw)
    return outcome(fast, r1), outcome(lazy, r2)


def test_matrix_walk_equals_the_lazy_walk() -> None:
    rng = np.random.default_rng(26)
    seen = {"nash": 0, "budget": 0, "evals": 0, "restarts": 0}
    for trial in range(300):
        m, n = int(rng.integers(1, 9)), int(rng.integers(1, 9))
        levels = int(rng.integers(2, 6))  # few payoff values: many ties
        A = rng.integers(0, levels, (m, n)).astype(float)
        B = rng.integers(0, levels, (m, n)).astype(float)
        if trial % 3 == 0:  # a zero-sum-like game, often without a pure equilibrium
            B = -A + rng.integers(0, 2, (m, n))
        kw: dict = {"tabu_size": int(rng.integers(1, 12)),
                    "max_steps": int(rng.integers(1, 60))}
        if trial % 2:
            kw["start"] = (int(rng.integers(m)), int(rng.integers(n)))
        if trial % 4 == 1:
            kw["max_evals"] = int(rng.integers(1, m * n + 2))
        if trial % 5 == 2:
            kw["restart_after"] = int(rng.integers(1, 6))
        fast, lazy = both(A, B, trial, **kw)
        assert fast == lazy, (trial, A, B, kw)
        seen[fast[0]] += 1
        seen["evals"] += "max_evals" in kw and fast[3] < m * n
        if fast[0] == "nash":
            assert fast[1] in pure_nash_equilibria(A, B)
    assert seen["nash"] > 50 and seen["budget"] > 50 and seen["evals"] > 10


def test_matrix_walk_on_a_board_sized_game_without_equilibrium() -> None:
    rng = np.random.default_rng(5)
    A = rng.normal(size=(40, 40))
    B = -A  # zero-sum with a continuous payoff: (almost surely) no pure equilibrium
    assert pure_nash_equilibria(A, B) == []
    fast, lazy = both(A, B, 1, start=(3, 4))
    assert fast == lazy
    assert fast[0] == "budget" and fast[2] == 800 and 80 <= fast[3] <= 1600


def test_fast_best_deviation_equals_the_array_rule() -> None:
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(400):
        m, n = int(rng.integers(1, 7)), int(rng.integers(1, 7))
        A = rng.integers(-2, 3, (m, n)).astype(float)
        B = rng.integers(-2, 3, (m, n)).astype(float)
        src = _MatrixSource(TabuTables(A, B), None)
        profiles = list(itertools.product(range(m), range(n)))
        i, j = profiles[int(rng.integers(len(profiles)))]
        k = int(rng.integers(0, len(profiles) + 1))
        tabu = deque(profiles[t] for t in rng.permutation(len(profiles))[:k])
        want = _best_non_tabu_neighbour(A[:, j], B[i, :], (i, j), tabu)
        assert src.best_deviation((i, j), tabu) == want
        checked += want is None
    assert checked > 5  # every deviation tabu, some of the time


def test_tables_resume_walks_exactly() -> None:
    rng = np.random.default_rng(4)
    resumed = ended = 0
    for game in range(40):
        m, n = int(rng.integers(2, 9)), int(rng.integers(2, 9))
        A = rng.integers(0, 4, (m, n)).astype(float)
        B = -A + rng.integers(0, 2 + game % 3, (m, n))
        tables = TabuTables(A, B)
        starts = [(int(rng.integers(m)), int(rng.integers(n))) for _ in range(3)]
        for call in range(12):  # starts and options recur, the random streams do not
            kw: dict = {"start": starts[call % 3], "max_steps": [40, 7, 300][game % 3],
                        "tabu_size": [3, 32][call % 2], "restart_after": [None, 4][game % 2]}
            if call % 4 == 3:
                kw["max_evals"] = m * n - 1
            before = len(tables.prefixes)
            r1, r2 = (np.random.default_rng([game, call]) for _ in range(2))
            got = outcome(tables.search(rng=r1, **kw), r1)
            lazy = tabu_search_lazy(lambda i, j, A=A, B=B: (float(A[i, j]), float(B[i, j])),
                                    A.shape, rng=r2, **kw)
            assert got == outcome(lazy, r2), (game, call, kw)
            if len(tables.prefixes) == before:
                kind = tables.prefixes[(kw["start"], kw["max_steps"], kw.get("max_evals"),
                                        kw["tabu_size"], kw["restart_after"] or m + n)][0]
                resumed += kind == "draw"
                ended += kind == "end"
    assert resumed > 50 and ended > 20
