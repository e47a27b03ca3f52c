"""Pure Nash equilibria (thesis 6.5.3, eq. 6.17-6.18): exhaustive enumeration and the tabu
best-response search of Sureka & Wurman (AAMAS 2005) sketched in thesis 2.2.2.

``A[i, j]`` / ``B[i, j]``: the row and the column player's payoffs, both maximised.  The
tabu search has ONE implementation, :func:`tabu_search_lazy` on a payoff callable;
:func:`tabu_search` runs it over a matrix lookup (read vectorised, counted identically) and
:func:`tabu_pure_nash` / :func:`tabu_pure_nash_lazy` keep only the profile.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from mpctrack.games.solvers._checks import (
    Profile,
    argmax,
    as_pair,
    check_positive_int,
    check_profile,
    check_rng,
    check_shape,
)
from mpctrack.games.solvers.result import GameSolution

__all__ = [
    "TabuTables",
    "pure_nash_equilibria",
    "tabu_pure_nash",
    "tabu_pure_nash_lazy",
    "tabu_search",
    "tabu_search_lazy",
]

PayoffFn = Callable[[int, int], tuple[float, float]]
Fetch = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def pure_nash_equilibria(A: object, B: object) -> list[Profile]:
    """Thesis 6.5.3, eq. (6.17)-(6.18): ALL pure Nash equilibria, exhaustively.

    ``(i, j)`` is an equilibrium iff ``A[i, j] >= max_i' A[i', j]`` and
    ``B[i, j] >= max_j' B[i, j']``.  Vectorised; returned sorted row-major.
    """
    A_arr, B_arr = as_pair(A, B)
    row_best = A_arr >= A_arr.max(axis=0, keepdims=True)
    col_best = B_arr >= B_arr.max(axis=1, keepdims=True)
    return [(int(i), int(j)) for i, j in np.argwhere(row_best & col_best)]


# ------------------------------------------------------------------ payoff sources


class _MatrixLookup:
    """The payoff callable ``(i, j) -> (A[i, j], B[i, j])`` of two validated arrays; the
    cache reads it through :meth:`many`, vectorised, instead of cell by cell."""

    def __init__(self, A: np.ndarray, B: np.ndarray) -> None:
        self.A, self.B = A, B

    def __call__(self, i: int, j: int) -> tuple[float, float]:
        return float(self.A[i, j]), float(self.B[i, j])

    def many(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.A[rows, cols], self.B[rows, cols]


def _fetch_of(payoff: PayoffFn) -> Fetch:
    """Batched ``fetch(rows, cols)`` over a payoff callable (validated cell by cell)."""
    if isinstance(payoff, _MatrixLookup):
        return payoff.many  # already validated by as_pair

    def fetch(rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pairs = [payoff(int(i), int(j)) for i, j in zip(rows, cols, strict=True)]
        vals = np.asarray(pairs, dtype=float)
        if vals.shape != (rows.size, 2) or not np.all(np.isfinite(vals)):
            raise ValueError("payoff(i, j) must return a pair of finite numbers (a, b)")
        return vals[:, 0], vals[:, 1]

    return fetch


class _BudgetExhausted(Exception):
    """Internal: the payoff-evaluation budget would be exceeded."""


class _PayoffCache:
    """Lazily evaluated payoff entries; each cell is evaluated at most once.

    Counts evaluated cells and refuses (``_BudgetExhausted``) to go past ``max_evals``.
    """

    def __init__(self, shape: Profile, fetch: Fetch, max_evals: int | None) -> None:
        self.a = np.zeros(shape)
        self.b = np.zeros(shape)
        self.known = np.zeros(shape, dtype=bool)
        self.evaluations = 0
        self._fetch = fetch
        self._max_evals = max_evals

    def _ensure(self, rows: np.ndarray, cols: np.ndarray) -> None:
        missing = ~self.known[rows, cols]
        if not missing.any():
            return
        rows, cols = rows[missing], cols[missing]
        if self._max_evals is not None and self.evaluations + rows.size > self._max_evals:
            raise _BudgetExhausted
        a_vals, b_vals = self._fetch(rows, cols)
        self.a[rows, cols], self.b[rows, cols] = a_vals, b_vals
        self.known[rows, cols] = True
        self.evaluations += rows.size

    def column_a(self, j: int) -> np.ndarray:
        """Row player's payoffs ``A[:, j]`` (what it compares when deviating)."""
        m = self.a.shape[0]
        self._ensure(np.arange(m), np.full(m, j))
        return self.a[:, j]

    def row_b(self, i: int) -> np.ndarray:
        """Column player's payoffs ``B[i, :]`` (what it compares when deviating)."""
        n = self.b.shape[1]
        self._ensure(np.full(n, i), np.arange(n))
        return self.b[i, :]

    def gains(self, i: int, j: int) -> tuple[float, int, float, int]:
        """Evaluate ``A[:, j]`` and ``B[i, :]``; ``(gain_r, best_row, gain_c, best_col)``:
        each player's best-response gain at ``(i, j)`` and best response."""
        col, row = self.column_a(j), self.row_b(i)
        return col.max() - col[i], argmax(col), row.max() - row[j], argmax(row)

    def best_deviation(self, profile: Profile, tabu: deque) -> Profile | None:
        """:func:`_best_non_tabu_neighbour` on the evaluated column and row."""
        i, j = profile
        return _best_non_tabu_neighbour(self.column_a(j), self.row_b(i), profile, tabu)


class TabuTables:
    """What every tabu search of one bimatrix game ``(A, B)`` reads (thesis 6.5.3),
    computed once: each column's and row's best response (the same maxima and
    first-index argmaxes as :class:`_PayoffCache` finds), their orders, and the walks
    already taken up to their first random draw.

    A walk from a given start is deterministic until it first restarts from a random
    profile (or ends), so :meth:`search` from a start met before resumes at that draw
    with the state the walk had there: the same answer, counts and draws as
    :func:`tabu_search` (``A``, ``B`` must not change while the tables are used)."""

    def __init__(self, A: object, B: object) -> None:
        self.a, self.b = as_pair(A, B)
        self.col_max, self.col_arg = self.a.max(axis=0).tolist(), self.a.argmax(axis=0).tolist()
        self.row_max, self.row_arg = self.b.max(axis=1).tolist(), self.b.argmax(axis=1).tolist()
        self.col_orders: dict[int, list[int]] = {}
        self.row_orders: dict[int, list[int]] = {}
        self.prefixes: dict[tuple, tuple] = {}

    def search(self, *, start: tuple[int, int] | None = None,
               rng: np.random.Generator | None = None, max_steps: int | None = None,
               max_evals: int | None = None, tabu_size: int = 32,
               restart_after: int | None = None) -> GameSolution:
        """:func:`tabu_search` of ``(A, B)`` with these options."""
        t0 = time.perf_counter()
        max_evals = None if max_evals is None else check_positive_int(max_evals, "max_evals")
        return _search(_MatrixSource(self, max_evals), self.a.shape, start, rng, max_steps,
                       tabu_size, restart_after, t0, self.prefixes)


class _MatrixSource:
    """The payoff source of :func:`tabu_search`: both matrices known (their best responses
    in :class:`TabuTables`), evaluations counted as the lazy cache counts them: the cells
    of the columns of ``A`` and rows of ``B`` read so far, budget included."""

    def __init__(self, tables: TabuTables, max_evals: int | None) -> None:
        self.a, self.b, self.tables = tables.a, tables.b, tables
        self.m, self.n = tables.a.shape
        self._col_max, self._col_arg = tables.col_max, tables.col_arg
        self._row_max, self._row_arg = tables.row_max, tables.row_arg
        self._cols: set[int] = set()
        self._rows: set[int] = set()
        self._col_orders, self._row_orders = tables.col_orders, tables.row_orders
        self.evaluations = 0
        self._max_evals = max_evals

    def _count(self, missing: int) -> None:
        if missing:
            if self._max_evals is not None and self.evaluations + missing > self._max_evals:
                raise _BudgetExhausted
            self.evaluations += missing

    def column_a(self, j: int) -> np.ndarray:
        return self.a[:, j]

    def row_b(self, i: int) -> np.ndarray:
        return self.b[i, :]

    def gains(self, i: int, j: int) -> tuple[float, int, float, int]:
        """As :meth:`_PayoffCache.gains` (column ``j`` of ``A`` counted first)."""
        if j not in self._cols:
            self._count(self.m - len(self._rows))  # its cells in rows read are known
            self._cols.add(j)
        if i not in self._rows:
            self._count(self.n - len(self._cols))
            self._rows.add(i)
        return (self._col_max[j] - self.a[i, j], self._col_arg[j],
                self._row_max[i] - self.b[i, j], self._row_arg[i])

    def _order(self, orders: dict[int, list[int]], k: int, column: bool) -> list[int]:
        """Column ``k`` of ``A`` (or row ``k`` of ``B``) by decreasing payoff, lower index
        first on ties (a stable sort), computed once."""
        if k not in orders:
            values = self.a[:, k] if column else self.b[k, :]
            orders[k] = np.argsort(-values, kind="stable").tolist()
        return orders[k]

    def best_deviation(self, profile: Profile, tabu: deque) -> Profile | None:
        """:func:`_best_non_tabu_neighbour`'s answer, read off the sorted column and row:
        the first strategy in decreasing order that is neither the current one nor tabu
        is the lowest-index maximiser of the allowed ones."""
        i, j = profile
        best: tuple[float, Profile] | None = None
        k = next((k for k in self._order(self._col_orders, j, True)
                  if k != i and (k, j) not in tabu), None)
        if k is not None:
            best = (self.a[k, j] - self.a[i, j], (k, j))
        k = next((k for k in self._order(self._row_orders, i, False)
                  if k != j and (i, k) not in tabu), None)
        if k is not None and (best is None or self.b[i, k] - self.b[i, j] > best[0]):
            best = (self.b[i, k] - self.b[i, j], (i, k))
        return None if best is None else best[1]


# ------------------------------------------------------------------ one tabu step


def _tabu_move(cache: _PayoffCache | _MatrixSource, profile: Profile, tabu: deque
               ) -> tuple[Profile | None, bool]:
    """One step of tabu best-response search from ``profile``.

    Returns ``(next_profile, is_equilibrium)``.  Best-response moves (largest gain first,
    row player on ties) are preferred; if all are tabu, the best non-tabu unilateral
    deviation is taken even if it lowers the deviator's payoff; ``None`` if every
    neighbour is tabu.
    """
    i, j = profile
    gain_r, best_i, gain_c, best_j = cache.gains(i, j)
    if gain_r <= 0 and gain_c <= 0:
        return profile, True  # verified: the full column and row were evaluated
    moves = [(gain_r, (best_i, j)), (gain_c, (i, best_j))]
    moves.sort(key=lambda gm: -gm[0])  # stable: row player first on equal gains
    for gain, nxt in moves:
        if gain > 0 and nxt not in tabu:
            return nxt, False
    return cache.best_deviation(profile, tabu), False


def _best_non_tabu_neighbour(
    col: np.ndarray, row: np.ndarray, profile: Profile, tabu: deque
) -> Profile | None:
    """Best unilateral deviation (by the deviator's gain) that is not tabu."""
    i, j = profile
    col_ok = np.ones(col.size, dtype=bool)
    row_ok = np.ones(row.size, dtype=bool)
    col_ok[i], row_ok[j] = False, False
    for ti, tj in tabu:
        if tj == j:
            col_ok[ti] = False
        if ti == i:
            row_ok[tj] = False
    best: tuple[float, Profile] | None = None
    if col_ok.any():
        k = int(np.flatnonzero(col_ok)[np.argmax(col[col_ok])])
        best = (col[k] - col[i], (k, j))
    if row_ok.any():
        k = int(np.flatnonzero(row_ok)[np.argmax(row[row_ok])])
        if best is None or row[k] - row[j] > best[0]:
            best = (row[k] - row[j], (i, k))
    return None if best is None else best[1]


def _random_profile(rng: np.random.Generator, shape: Profile, tabu: deque) -> Profile:
    """A uniformly random profile, avoiding the tabu list when possible (a few draws)."""
    for _ in range(16):
        p = (int(rng.integers(shape[0])), int(rng.integers(shape[1])))
        if p not in tabu:
            return p
    return p


# ------------------------------------------------------------------ the search


def tabu_search_lazy(
    payoff: PayoffFn,
    shape: tuple[int, int],
    *,
    start: tuple[int, int] | None = None,
    rng: np.random.Generator | None = None,
    max_steps: int | None = None,
    max_evals: int | None = None,
    tabu_size: int = 32,
    restart_after: int | None = None,
) -> GameSolution:
    """Thesis 6.5.3: tabu best-response search for a pure Nash equilibrium (Sureka &
    Wurman 2005), evaluating payoffs only as needed.

    ``payoff(i, j) -> (a, b)`` gives both players' payoffs at profile ``(i, j)`` of an
    ``shape = (m, n)`` game; every entry is evaluated at most once (cached) and counted.

    From ``start`` (the agents' current cells, as the thesis recommends; random from
    ``rng`` if ``None``) each step evaluates the current profile's column of ``A`` and row
    of ``B``.  If neither player can gain, the profile IS a Nash equilibrium (eq. 6.17-6.18
    checked against the full row and column - so verification is part of the count) and is
    returned.  Otherwise the profile is made tabu and the search moves to a best response
    (larger gain first); if every best-response move is tabu it takes the best non-tabu
    unilateral deviation, which breaks best-response cycles.  It restarts from a random
    profile drawn from ``rng`` when all neighbours are tabu or after ``restart_after``
    steps (default ``m + n``) without success.

    Budgets: at most ``max_steps`` steps (default ``10 * (m + n)``) and ``max_evals``
    payoff evaluations (default: no limit other than ``m * n``); a step that would exceed
    ``max_evals`` is not taken.  The cache is dense (two ``m x n`` float arrays).
    ``rng=None`` uses ``numpy.random.default_rng(0)``.

    Returns a :class:`GameSolution`: ``status="nash"``, ``pure=(i, j)`` and
    ``values=(A[i, j], B[i, j])`` for a verified equilibrium, else ``status="budget"``,
    ``pure=None``; ``iterations`` counts steps and ``evaluations`` payoff cells.
    """
    t0 = time.perf_counter()
    if not callable(payoff):
        raise ValueError("payoff must be a callable payoff(i, j) -> (a, b)")
    shape = check_shape(shape)
    max_evals = None if max_evals is None else check_positive_int(max_evals, "max_evals")
    cache = _PayoffCache(shape, _fetch_of(payoff), max_evals)
    return _search(cache, shape, start, rng, max_steps, tabu_size, restart_after, t0)


def _search(cache: _PayoffCache | _MatrixSource, shape: Profile, start: object,
            rng: np.random.Generator | None, max_steps: int | None, tabu_size: int,
            restart_after: int | None, t0: float,
            prefixes: dict[tuple, tuple] | None = None) -> GameSolution:
    """The walk of :func:`tabu_search_lazy` over a payoff source (its options checked
    here, ``shape`` and ``max_evals`` by the caller). ``prefixes``: the walks of a
    :class:`TabuTables`, by start and options, up to their first random draw — the
    walk's state there (``("draw", steps, tabu, columns, rows, evaluations)``), or its
    answer when it ended first (``("end", status, profile, steps, evaluations)``)."""
    m, n = shape
    profile = None if start is None else check_profile(start, shape)
    rng = check_rng(rng)
    max_steps = check_positive_int(10 * (m + n) if max_steps is None else max_steps, "max_steps")
    tabu: deque = deque(maxlen=check_positive_int(tabu_size, "tabu_size"))
    restart_after = check_positive_int(
        m + n if restart_after is None else restart_after, "restart_after"
    )

    key = None
    if profile is None:
        profile = _random_profile(rng, shape, tabu)
    elif prefixes is not None:
        key = (profile, max_steps, cache._max_evals, tabu.maxlen, restart_after)
    record = None if key is None else prefixes.get(key)  # type: ignore[union-attr]
    status, steps, since_restart = "budget", 0, 0
    if record is not None and record[0] == "end":
        _, status, profile, steps, cache.evaluations = record
    else:
        if record is not None:  # resume at the walk's first random draw
            _, steps, kept, cols, rows, cache.evaluations = record
            tabu.extend(kept)
            cache._cols, cache._rows = set(cols), set(rows)
            profile = _random_profile(rng, shape, tabu)
        fresh = key is not None and record is None  # keep this walk's prefix
        try:
            while steps < max_steps:
                steps += 1
                nxt, is_ne = _tabu_move(cache, profile, tabu)
                if is_ne:
                    status = "nash"
                    break
                tabu.append(profile)
                since_restart += 1
                if nxt is None or since_restart >= restart_after:
                    if fresh:
                        prefixes[key] = ("draw", steps, tuple(tabu), tuple(cache._cols),
                                         tuple(cache._rows), cache.evaluations)
                        fresh = False
                    nxt, since_restart = _random_profile(rng, shape, tabu), 0
                profile = nxt
        except _BudgetExhausted:
            pass
        if fresh:
            prefixes[key] = ("end", status, profile, steps, cache.evaluations)
    if status == "nash":
        i, j = profile
        return GameSolution.of_pure(profile, shape, (cache.a[i, j], cache.b[i, j]),
                                    status="nash", iterations=steps,
                                    time_s=time.perf_counter() - t0,
                                    evaluations=cache.evaluations)
    return GameSolution(
        (), (), "budget", steps, time.perf_counter() - t0, evaluations=cache.evaluations
    )


def tabu_search(A: object, B: object, **options: Any) -> GameSolution:
    """:func:`tabu_search_lazy` over the payoff arrays ``A``, ``B`` (thesis 6.5.3);
    ``options`` as there.  The same walk, answer, random draws and counts as through a
    callable: each column's and row's best response is computed once, vectorised
    (:class:`_MatrixSource`), instead of re-reading the column and the row at every step
    (measured on 100 searches of ch6-medium boards, 300 steps each: 12-19 ms -> 2.3 ms)."""
    return TabuTables(A, B).search(**options)


def tabu_pure_nash(A: object, B: object, **options: Any) -> Profile | None:
    """Thesis 6.5.3: a verified pure Nash equilibrium ``(i, j)`` found by
    :func:`tabu_search` (same ``options``), or ``None``."""
    return tabu_search(A, B, **options).pure  # type: ignore[return-value]


def tabu_pure_nash_lazy(payoff: PayoffFn, shape: tuple[int, int], **options: Any) -> Profile | None:
    """:func:`tabu_pure_nash` on a payoff callable; arguments as :func:`tabu_search_lazy`."""
    return tabu_search_lazy(payoff, shape, **options).pure  # type: ignore[return-value]
