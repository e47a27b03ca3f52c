"""Issue 26: the tabu walk (mpctrack.games.solvers.pure._search, thesis 6.5.3) against an
independent plain-loop reference of the search as its docstring states it - steps,
restarts, tabu list, budgets, random draws - and its bookkeeping: option errors, the
result's fields, and TabuTables resuming a walk at its first draw instead of re-walking."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

import mpctrack.games.solvers.pure as pure
from mpctrack.games.solvers.pure import TabuTables, tabu_search, tabu_search_lazy


def draw(rng: np.random.Generator, m: int, n: int, tabu: deque) -> tuple[int, int]:
    for _ in range(16):
        p = (int(rng.integers(m)), int(rng.integers(n)))
        if p not in tabu:
            return p
    return p


def reference(A: np.ndarray, B: np.ndarray, start: tuple[int, int] | None,
              rng: np.random.Generator, max_steps: int, max_evals: int | None,
              tabu_size: int, restart_after: int) -> tuple:
    """(status, profile, steps, evaluations), by loops over plain lists."""
    m, n = A.shape
    known: set[tuple[int, int]] = set()
    tabu: deque = deque(maxlen=tabu_size)
    profile = draw(rng, m, n, tabu) if start is None else start
    steps = since = 0
    while steps < max_steps:
        steps += 1
        i, j = profile
        need = {(k, j) for k in range(m)} | {(i, k) for k in range(n)}
        col_new = {(k, j) for k in range(m)} - known
        if max_evals is not None and col_new and len(known | col_new) > max_evals:
            return "budget", None, steps, len(known)
        known |= col_new
        if max_evals is not None and need - known and len(known | need) > max_evals:
            return "budget", None, steps, len(known)
        known |= need
        col, row = [A[k, j] for k in range(m)], [B[i, k] for k in range(n)]
        bi, bj = col.index(max(col)), row.index(max(row))
        gr, gc = col[bi] - col[i], row[bj] - row[j]
        if gr <= 0 and gc <= 0:
            return "nash", profile, steps, len(known)
        order = [(gr, (bi, j)), (gc, (i, bj))] if gr >= gc else [(gc, (i, bj)), (gr, (bi, j))]
        nxt = next((p for g, p in order if g > 0 and p not in tabu), None)
        if nxt is None:  # best non-tabu deviation, row player first on equal gains
            cands = [(col[k] - col[i], -0, (k, j)) for k in range(m)
                     if k != i and (k, j) not in tabu]
            cands += [(row[k] - row[j], -1, (i, k)) for k in range(n)
                      if k != j and (i, k) not in tabu]
            nxt = max(cands, key=lambda c: (c[0], c[1], -c[2][0], -c[2][1]))[2] \
                if cands else None
        tabu.append(profile)
        since += 1
        if nxt is None or since >= restart_after:
            nxt, since = draw(rng, m, n, tabu), 0
        profile = nxt
    return "budget", None, steps, len(known)


def result(sol, rng: np.random.Generator) -> tuple:  # noqa: ANN001
    return (sol.status, sol.pure, sol.iterations, sol.evaluations,
            rng.bit_generator.state["state"]["state"])


def test_the_walk_equals_the_plain_reference() -> None:
    rng = np.random.default_rng(2026)
    kinds: dict[str, int] = {"nash": 0, "budget": 0}
    for trial in range(250):
        m, n = int(rng.integers(2, 7)), int(rng.integers(2, 7))
        A = rng.integers(0, 3, (m, n)).astype(float)
        B = (-A if trial % 2 else rng.integers(0, 3, (m, n))) + rng.integers(0, 2, (m, n))
        start = None if trial % 5 == 0 else (int(rng.integers(m)), int(rng.integers(n)))
        kw = {"max_steps": int(rng.integers(1, 40)), "tabu_size": int(rng.integers(1, 6)),
              "restart_after": int(rng.integers(1, 5)),
              "max_evals": None if trial % 3 else int(rng.integers(1, m * n + 1))}
        seeds = [np.random.default_rng(trial) for _ in range(4)]
        want = reference(A, B, start, seeds[0], **kw)
        want = (*want, seeds[0].bit_generator.state["state"]["state"])
        tables = TabuTables(A, B)
        for sol, r in ((tabu_search(A, B, start=start, rng=seeds[1], **kw), seeds[1]),
                       (tabu_search_lazy(lambda i, j, A=A, B=B: (A[i, j], B[i, j]), A.shape,
                                         start=start, rng=seeds[2], **kw), seeds[2]),
                       (tables.search(start=start, rng=seeds[3], **kw), seeds[3])):
            assert result(sol, r) == want, (trial, kw)
        again = np.random.default_rng(trial)  # the tables' second walk from this start
        assert result(tables.search(start=start, rng=again, **kw), again) == want
        kinds[want[0]] += 1
    assert kinds["nash"] > 40 and kinds["budget"] > 40


def test_a_walk_met_before_resumes_at_its_first_draw(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(9)
    A = rng.normal(size=(12, 12))
    B = -A  # no pure equilibrium: the walk restarts after restart_after steps
    tables = TabuTables(A, B)
    moves = {"n": 0}
    move = pure._tabu_move

    def counting(*args):  # noqa: ANN002, ANN202
        moves["n"] += 1
        return move(*args)

    monkeypatch.setattr(pure, "_tabu_move", counting)
    first = tables.search(start=(1, 2), rng=np.random.default_rng(0), max_steps=60)
    assert moves["n"] == 60 and first.status == "budget"
    (record,) = tables.prefixes.values()
    assert record[0] == "draw" and record[1] == 24  # restart_after = m + n
    moves["n"] = 0
    second = tables.search(start=(1, 2), rng=np.random.default_rng(0), max_steps=60)
    assert moves["n"] == 60 - 24 and second.iterations == first.iterations == 60
    assert second.evaluations == first.evaluations


def test_results_and_option_errors() -> None:
    A = np.array([[1.0, 0.0], [0.0, 1.0]])
    nash = tabu_search(A, A, start=(0, 1))
    assert nash.status == "nash" and nash.iterations == 2 and 0 <= nash.time_s < 5
    budget = tabu_search(A, -A, start=(0, 0), max_steps=5)
    assert budget.status == "budget" and budget.iterations == 5
    assert budget.strategies == () and budget.values == () and 0 <= budget.time_s < 5
    for kw, field in (({"max_steps": 0}, "max_steps"), ({"tabu_size": 0}, "tabu_size"),
                      ({"restart_after": 0}, "restart_after"), ({"max_evals": 0}, "max_evals")):
        for run in (lambda kw=kw: tabu_search(A, -A, start=(0, 0), **kw),
                    lambda kw=kw: TabuTables(A, -A).search(start=(0, 0), **kw)):
            with pytest.raises(ValueError, match=f"^{field} must be a positive integer"):
                run()
