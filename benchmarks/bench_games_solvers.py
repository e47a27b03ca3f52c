"""Benchmark of mpctrack.games.solvers on board-like games (thesis chapter 6).

Run: ``python benchmarks/bench_games_solvers.py [--quick]`` from the repository root.

Game boards (documented here, built below): a ``side x side`` grid of cells
(10x10, 20x20, 30x30 -> 100 / 400 / 900 strategies per player), four rectangular
obstacle blocks at fixed fractional positions, and a 2-D line-of-sight shadow:
``shadow[i, j] = 1`` when the segment from pursuer cell ``i`` to evader cell ``j`` (its
own cell excluded, the evader's included) crosses an obstacle cell - the shadow map of
thesis Fig. 6.4; an evader on an obstacle cell (under cover) is hidden from everywhere.

* Zero-sum game (pursuer = row player): ``A[i, j] = -d(i, j) / side - shadow[i, j]``
  (proximity, eq. 6.4, and visibility, eq. 6.2).
* General-sum game for pure Nash equilibria: pursuer payoff as above plus a centre term
  ``0.2 * centre(i)`` (eq. 6.5); evader payoff
  ``B[i, j] = shadow[i, j] + 0.5 * stealth[j] / 9 + 0.2 * centre(j)`` with ``stealth`` the
  number of obstacle cells in the 3x3 block around ``j`` (indicator of stealthiness,
  thesis 6.8) and ``centre(k) = -|c_k - board centre| / side``.

Measured in one run: the full LP (``solve_zero_sum``, cvxpy + HiGHS; and, as a second,
stronger baseline, the same LP passed straight to scipy's HiGHS) vs the double oracle
(default: incremental warm-started HiGHS; also the scipy-linprog variant), and the tabu
best-response search vs exhaustive pure-NE enumeration.  Times are medians over repeats
(``time.perf_counter``).  Nothing is hard-coded: every figure printed is measured.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from scipy.optimize import linprog

from mpctrack.games.solvers import (
    double_oracle_search,
    pure_nash_equilibria,
    solve_zero_sum,
    tabu_search,
    tabu_search_lazy,
)

BLOCKS = [
    (0.2, 0.2, 0.5, 0.45),
    (0.55, 0.6, 0.85, 0.9),
    (0.6, 0.1, 0.7, 0.35),
    (0.1, 0.65, 0.3, 0.8),
]


class Board:
    """Cells, obstacles and the payoff ingredients of one side x side board."""

    def __init__(self, side: int) -> None:
        self.side = side
        grid = np.meshgrid(np.arange(side), np.arange(side), indexing="ij")
        self.xy = np.stack(grid, -1).reshape(-1, 2) + 0.5
        self.obstacles = np.zeros((side, side), dtype=bool)
        for r0, c0, r1, c1 in BLOCKS:
            rows = slice(int(r0 * side), max(int(r1 * side), int(r0 * side) + 1))
            cols = slice(int(c0 * side), max(int(c1 * side), int(c0 * side) + 1))
            self.obstacles[rows, cols] = True
        self.t = np.linspace(0.0, 1.0, 2 * side + 1)[1:]  # samples along a sight line
        padded = np.pad(self.obstacles, 1).astype(float)
        self.stealth = sum(
            padded[1 + dr : 1 + dr + side, 1 + dc : 1 + dc + side]
            for dr in (-1, 0, 1)
            for dc in (-1, 0, 1)
        ).ravel()
        self.centre = -np.linalg.norm(self.xy - side / 2, axis=1) / side

    def shadow_row(self, i: int, cols: np.ndarray | slice = slice(None)) -> np.ndarray:
        """shadow[i, cols]: sight line from pursuer cell i blocked by an obstacle."""
        ends = self.xy[cols]
        seg = self.xy[i] + self.t[None, :, None] * (ends[:, None, :] - self.xy[i])
        idx = np.clip(np.floor(seg).astype(int), 0, self.side - 1)
        return self.obstacles[idx[..., 0], idx[..., 1]].any(axis=1).astype(float)

    def zero_sum(self) -> np.ndarray:
        n = self.side**2
        shadow = np.stack([self.shadow_row(i) for i in range(n)])
        dist = np.linalg.norm(self.xy[:, None] - self.xy[None], axis=-1) / self.side
        return -dist - shadow

    def general_sum(self) -> tuple[np.ndarray, np.ndarray]:
        """Full payoff matrices: what exhaustive enumeration has to evaluate."""
        n = self.side**2
        shadow = np.stack([self.shadow_row(i) for i in range(n)])
        dist = np.linalg.norm(self.xy[:, None] - self.xy[None], axis=-1) / self.side
        A = -dist - shadow + 0.2 * self.centre[:, None]
        B = shadow + 0.5 * self.stealth[None, :] / 9 + 0.2 * self.centre[None, :]
        return A, B

    def payoff(self, i: int, j: int) -> tuple[float, float]:
        """One entry (A[i, j], B[i, j]) computed from scratch: the lazy evaluation."""
        shadow = float(self.shadow_row(i, np.array([j]))[0])
        dist = float(np.linalg.norm(self.xy[i] - self.xy[j])) / self.side
        a = -dist - shadow + 0.2 * self.centre[i]
        b = shadow + 0.5 * self.stealth[j] / 9 + 0.2 * self.centre[j]
        return a, b


def timed(fn, repeats: int):
    """(median seconds, last result) over ``repeats`` calls."""
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def full_lp_scipy(A: np.ndarray) -> float:
    """Second baseline: the same full LP straight to scipy's HiGHS (no cvxpy)."""
    m, n = A.shape
    c = np.append(np.zeros(m), -1.0)
    a_ub = np.hstack([-A.T, np.ones((n, 1))])
    a_eq = np.append(np.ones(m), 0.0)[None, :]
    bounds = [(0, None)] * m + [(None, None)]
    res = linprog(c, a_ub, np.zeros(n), a_eq, [1.0], bounds=bounds, method="highs")
    assert res.status == 0, res.message
    return -res.fun


def bench_zero_sum(board: Board, repeats: int) -> dict:
    A = board.zero_sum()
    t_lp, (_, _, v_lp) = timed(lambda: solve_zero_sum(A), repeats)
    t_lp_sp, v_lp_sp = timed(lambda: full_lp_scipy(A), repeats)
    t_do, res = timed(lambda: double_oracle_search(A), repeats)
    t_sp, res_sp = timed(lambda: double_oracle_search(A, solver="scipy"), repeats)
    v_do, v_sp = res.values[0], res_sp.values[0]
    rows, cols = res.support
    return {
        "n": A.shape[0],
        "lp": t_lp,
        "lp_scipy": t_lp_sp,
        "do": t_do,
        "do_scipy": t_sp,
        "dv": max(abs(v_do - v_lp), abs(v_sp - v_lp), abs(v_lp_sp - v_lp)),
        "iters": res.iterations,
        "support": f"{len(rows)}x{len(cols)}",
        "value": v_lp,
    }


def bench_pure_nash(board: Board, repeats: int, starts: int) -> dict:
    t_build, (A, B) = timed(board.general_sum, 1)
    t_enum, ne = timed(lambda: pure_nash_equilibria(A, B), repeats)
    ne = set(ne)
    rng = np.random.default_rng(0)
    n = A.shape[0]
    evals, t_arr, t_lazy, valid = [], [], [], 0
    for _ in range(starts):
        start = (int(rng.integers(n)), int(rng.integers(n)))
        t, res = timed(lambda s=start: tabu_search(A, B, start=s, rng=np.random.default_rng(1)), 1)
        t_arr.append(t)
        t, lazy = timed(
            lambda s=start: tabu_search_lazy(
                board.payoff, A.shape, start=s, rng=np.random.default_rng(1)
            ),
            1,
        )
        t_lazy.append(t)
        assert lazy == res, "lazy and array tabu search must agree"
        evals.append(res.evaluations)
        valid += res.pure is not None and res.pure in ne
    return {
        "n": n,
        "n_ne": len(ne),
        "build": t_build,
        "enum": t_enum,
        "full_evals": A.size,
        "found": f"{valid}/{starts}",
        "evals": statistics.median(evals),
        "tabu_arr": statistics.median(t_arr),
        "tabu_lazy": statistics.median(t_lazy),
    }


def print_table(title: str, header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True)))
    for r in rows:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (CI smoke run)")
    args = parser.parse_args()
    repeats, starts = (1, 3) if args.quick else (5, 10)
    sides = (10, 20, 30)
    solve_zero_sum(np.eye(3))  # warm-up: cvxpy import, HiGHS load
    double_oracle_search(np.eye(3))
    boards = [Board(s) for s in sides]
    zs = [bench_zero_sum(b, repeats) for b in boards]
    pn = [bench_pure_nash(b, repeats, starts) for b in boards]

    print_table(
        f"Zero-sum mixed equilibrium (median of {repeats}; seconds)",
        ["N", "full LP cvxpy", "full LP scipy", "DO highspy", "DO scipy", "LP/DO",
         "LPscipy/DO", "|dv| max", "iters", "DO support", "value"],
        [
            [f"{r['n']}", f"{r['lp']:.4f}", f"{r['lp_scipy']:.4f}", f"{r['do']:.4f}",
             f"{r['do_scipy']:.4f}", f"{r['lp'] / r['do']:.1f}x",
             f"{r['lp_scipy'] / r['do']:.1f}x", f"{r['dv']:.1e}", f"{r['iters']}",
             r["support"], f"{r['value']:.6f}"]
            for r in zs
        ],
    )  # fmt: skip
    print_table(
        f"Pure Nash equilibria: tabu search (median over {starts} starts) vs exhaustive",
        ["N", "#PNE", "full evals", "build full s", "enum s", "tabu found", "tabu evals",
         "evals ratio", "tabu(arrays) s", "tabu(lazy fn) s"],
        [
            [f"{r['n']}", f"{r['n_ne']}", f"{r['full_evals']}", f"{r['build']:.4f}",
             f"{r['enum']:.5f}", r["found"], f"{r['evals']:.0f}",
             f"{r['full_evals'] / r['evals']:.0f}x", f"{r['tabu_arr']:.5f}",
             f"{r['tabu_lazy']:.4f}"]
            for r in pn
        ],
    )  # fmt: skip
    big = zs[-1]
    ratio, met = big["lp"] / big["do"], big["lp"] / big["do"] >= 10 and big["dv"] <= 1e-6
    print(
        f"\nGoal at N={big['n']}: double oracle >= 10x faster than the full LP (cvxpy) with the"
        f" same value to 1e-6 -> {'MET' if met else 'NOT MET'} ({ratio:.1f}x,"
        f" |dv| = {big['dv']:.1e}); vs the scipy full LP: {big['lp_scipy'] / big['do']:.1f}x"
    )
    print(
        "Exhaustive enumeration needs every payoff (build full + enum); the tabu search"
        " evaluates only the rows/columns it visits (its count includes verification)."
    )


if __name__ == "__main__":
    main()
