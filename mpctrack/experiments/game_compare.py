"""Every game solver on identical board games, against Gambit (issue 24 item 4).

:func:`compare_games` solves each frozen game (:mod:`.game_instances`) with every game
solver of the package and, when ``pygambit`` is importable, with Gambit's exact ones:

* ``tabu-nash``: tabu best-response search for a pure equilibrium (6.5.3) from both
  players' current cells, as ``board-nash`` (none within budget: its least-regret profile);
* ``pure-enum``: every pure equilibrium, exhaustively (eq. 6.17-6.18);
* ``zero-sum-lp`` (cvxpy) and ``double-oracle`` (HiGHS): the mixed equilibrium of the
  strategically equivalent zero-sum game Z = A - v(j)/c, when there is one;
* ``support-enum`` (small games only) and ``lemke-howson`` (nashpy);
* ``minimax``: one-ply minimax, evader first (Fig. 6.9), with the evader's row against the
  UAV's actual position as the planner has it; ``utility-max``: the best reply to the
  evader's current cell (6.5.1);
* ``gambit-enumpure`` (every pure equilibrium), ``gambit-lp`` (the value of Z),
  ``gambit-lcp`` (one equilibrium), ``gambit-enummixed`` (every extreme one; small games).

Every answer is checked before it is counted: its strategies are probability vectors of
the game's sizes, and its *regret* — the ε-Nash gap max(max_i (Ay)_i - xAy,
max_j (xB)_j - xBy) of what it plays — is measured on the frozen (A, B), whoever solved
it, Gambit included; an answer that claims an equilibrium with a regret above
1e-6·max(1, |A|, |B|) is a failure (``not-equilibrium``). Against Gambit: every pure
equilibrium a package solver reports must be one of ``enumpure``'s, and every zero-sum
value must equal ``lp``'s to 1e-6. A solver that raises, exceeds its time limit or returns
an invalid answer is that solver's failure on that game, recorded; every other result is
kept.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.experiments.game_checks import SolverTimeout, regret, regret_tol, time_limit
from mpctrack.experiments.game_gambit import gambit_equilibria, gambit_game, gambit_missing
from mpctrack.experiments.game_instances import GameSet, find_game_sets, load_games
from mpctrack.games import (
    double_oracle_search,
    lemke_howson,
    minimax_one_ply,
    pure_nash_equilibria,
    solve_zero_sum,
    support_enumeration,
    tabu_search,
    utility_max,
)
from mpctrack.games.solvers.bimatrix import MAX_SUPPORT_PAIRS, support_pairs
from mpctrack.games.solvers.strategic import least_regret_profile, zero_sum_equivalent
from mpctrack.problem.config import FormulationError

PACKAGE = ("tabu-nash", "pure-enum", "zero-sum-lp", "double-oracle", "support-enum",
           "lemke-howson", "minimax", "utility-max")
GAMBIT = ("gambit-enumpure", "gambit-lp", "gambit-lcp", "gambit-enummixed")
ZERO_SUM = ("zero-sum-lp", "double-oracle", "gambit-lp")
CLAIMS = ("nash", "optimal", "support_fallback")  # statuses that claim an equilibrium
VALUE_TOL = 1e-6  # zero-sum values agree with Gambit's to this (absolute), issue 24
TIME_LIMIT = 5.0  # s per solver call (a choice: nashpy's Lemke-Howson may not return)
ENUMMIXED_MAX = 12  # gambit-enummixed only when the smaller side has ≤ this many strategies
SUPPORT_MAX = 1 << 14  # support-enum only up to this many support pairs (a choice: about
#                        0.24 ms a pair measured, a 9 x 9 board game's 261 121 pairs take 63 s)


# ----------------------------------------------------------------- one game
@dataclass(frozen=True, eq=False)
class Problem:
    """One frozen game as the solvers see it."""

    A: np.ndarray
    B: np.ndarray
    i_now: int
    j_now: int
    evader_now: np.ndarray
    seed: tuple[int, ...]
    tabu_steps: int | None
    Z: np.ndarray | None  # the strategically equivalent zero-sum game, if any

    @classmethod
    def of(cls, gs: GameSet, k: int) -> Problem:
        a = gs.arrays
        A, B = (np.array(m, dtype=float) for m in gs.game(k))
        zs = zero_sum_equivalent(A, B)
        steps = gs.manifest["planner_options"].get("tabu_steps")
        return cls(A, B, int(a["i_now"][k]), int(a["j_now"][k]), np.array(a["evader_now"][k]),
                   (int(a["seed"][k]), int(a["play"][k])),
                   steps if isinstance(steps, int) else None, None if zs is None else zs[0])


@dataclass
class Answer:
    """What a solver plays (x, y) and what it reports."""

    x: np.ndarray
    y: np.ndarray
    status: str
    value: float | None = None  # the zero-sum game's value x Z y
    pure: list[tuple[int, int]] | None = None  # the pure equilibria it reports
    equilibria: int | None = None  # how many equilibria it reports
    extra: dict[str, Any] = field(default_factory=dict)


class Skip(Exception):
    """The solver does not apply to this game (not a failure)."""


def _one_hot(k: int, size: int) -> np.ndarray:
    e = np.zeros(size)
    e[k] = 1.0
    return e


def _pure(p: Problem, i: int, j: int, status: str, **kw: Any) -> Answer:
    m, n = p.A.shape
    return Answer(_one_hot(i, m), _one_hot(j, n), status, **kw)


def _zero_sum(p: Problem) -> np.ndarray:
    if p.Z is None:
        raise Skip("not strategically zero-sum")
    return p.Z


def _tabu(p: Problem) -> Answer:
    res = tabu_search(p.A, p.B, start=(p.i_now, p.j_now), rng=np.random.default_rng(p.seed),
                      max_steps=p.tabu_steps)
    extra = {"iterations": res.iterations, "evaluations": res.evaluations}
    if res.pure is not None:
        i, j = res.pure
        return _pure(p, i, j, "nash", pure=[(int(i), int(j))], extra=extra)
    i, j = least_regret_profile(p.A, p.B)  # board-nash's default fallback ("epsilon")
    return _pure(p, i, j, "fallback-least-regret", pure=[], extra=extra)


def _pure_enum(p: Problem) -> Answer:
    eqs = pure_nash_equilibria(p.A, p.B)
    i, j = eqs[0] if eqs else least_regret_profile(p.A, p.B)
    return _pure(p, i, j, "nash" if eqs else "none-least-regret", pure=eqs,
                 equilibria=len(eqs))


def _lp(p: Problem) -> Answer:
    Z = _zero_sum(p)
    x, y, value = solve_zero_sum(Z)
    return Answer(x, y, "optimal", value=float(value))


def _double_oracle(p: Problem) -> Answer:
    sol = double_oracle_search(_zero_sum(p))
    x, y = sol.strategies
    return Answer(x, y, sol.status, value=float(sol.values[0]),
                  extra={"iterations": sol.iterations,
                         "support": [len(s) for s in (sol.support or ())]})


def _pure_of(x: np.ndarray, y: np.ndarray) -> tuple[int, int] | None:
    if x.max() == 1.0 and y.max() == 1.0:
        return int(np.argmax(x)), int(np.argmax(y))
    return None


def _support_enum(p: Problem) -> Answer:
    pairs = support_pairs(p.A.shape)
    if pairs > SUPPORT_MAX:
        raise Skip(f"{pairs:.3g} support pairs > {SUPPORT_MAX} (exponential)")
    sols = support_enumeration(p.A, p.B, max_pairs=MAX_SUPPORT_PAIRS)
    if not sols:
        raise RuntimeError("support enumeration found no equilibrium")
    pure = [q for q in (_pure_of(*s.strategies) for s in sols) if q is not None]
    x, y = sols[0].strategies
    return Answer(x, y, "nash", pure=sorted(pure), equilibria=len(sols))


def _lemke_howson(p: Problem) -> Answer:
    sol = lemke_howson(p.A, p.B)
    x, y = sol.strategies
    q = _pure_of(x, y)
    return Answer(x, y, sol.status, pure=None if q is None else [q],
                  extra={"labels_tried": sol.iterations})


def _minimax(p: Problem) -> Answer:
    B = p.B.copy()
    B[p.i_now] = p.evader_now  # Fig. 6.9: the evader against the UAV where it is now
    i, j = minimax_one_ply(p.A, B, p.i_now, p.j_now)
    return _pure(p, i, j, "minimax")


def _utility(p: Problem) -> Answer:
    return _pure(p, utility_max(p.A, p.j_now), p.j_now, "utility")


# ------------------------------------------------------------------ Gambit
def _gambit(method: str) -> Callable[[Problem, dict[str, Any]], Answer]:
    def solve(p: Problem, cache: dict[str, Any]) -> Answer:
        if method == "lp":
            Z = _zero_sum(p)
            profiles = gambit_equilibria(method, Z, -Z, cache, "Z")
        else:
            if method == "enummixed" and min(p.A.shape) > ENUMMIXED_MAX:
                raise Skip(f"{p.A.shape} game: enummixed only up to {ENUMMIXED_MAX} "
                           "strategies a side")
            profiles = gambit_equilibria(method, p.A, p.B, cache, "AB")
        pure = sorted(q for q in (_pure_of(x, y) for x, y in profiles) if q is not None)
        if method == "enumpure":
            if len(pure) != len(profiles):
                raise RuntimeError("enumpure returned a mixed profile")
            i, j = pure[0] if pure else least_regret_profile(p.A, p.B)
            return _pure(p, i, j, "nash" if pure else "none-least-regret", pure=pure,
                         equilibria=len(pure))
        if not profiles:
            raise RuntimeError(f"gambit {method} returned no equilibrium")
        x, y = profiles[0]
        value = float(x @ p.Z @ y) if p.Z is not None else None
        return Answer(x, y, "nash", value=value, pure=pure if method == "enummixed" else None,
                      equilibria=len(profiles))
    return solve


def _wrap(fn: Callable[[Problem], Answer]) -> Callable[[Problem, dict[str, Any]], Answer]:
    return lambda p, cache: fn(p)


SOLVERS: dict[str, Callable[[Problem, dict[str, Any]], Answer]] = {
    "tabu-nash": _wrap(_tabu), "pure-enum": _wrap(_pure_enum), "zero-sum-lp": _wrap(_lp),
    "double-oracle": _wrap(_double_oracle), "support-enum": _wrap(_support_enum),
    "lemke-howson": _wrap(_lemke_howson), "minimax": _wrap(_minimax),
    "utility-max": _wrap(_utility), **{f"gambit-{m}": _gambit(m) for m in
                                       ("enumpure", "lp", "lcp", "enummixed")},
}


def _check(p: Problem, ans: Answer) -> str | None:
    """Why ``ans`` cannot be used (None when it can): probability vectors of the game's
    sizes, finite values, reported pure profiles inside the game."""
    m, n = p.A.shape
    for name, v, size in (("x", ans.x, m), ("y", ans.y, n)):
        v = np.asarray(v, dtype=float)
        if v.shape != (size,) or not np.all(np.isfinite(v)):
            return f"{name} is not a finite vector of {size} probabilities"
        if v.min() < -1e-9 or abs(v.sum() - 1.0) > 1e-6:
            return f"{name} is not a probability vector (min {v.min():.3g}, sum {v.sum():.9g})"
    if ans.value is not None and not math.isfinite(ans.value):
        return "non-finite value"
    for i, j in ans.pure or []:
        if not (0 <= i < m and 0 <= j < n):
            return f"pure profile {(i, j)} outside the {m}x{n} game"
    return None


def solve_game(p: Problem, solvers: Sequence[str], limit: float | None = TIME_LIMIT
               ) -> list[dict[str, Any]]:
    """One row per solver on ``p``; agreement with Gambit filled in when it ran."""
    rows, cache = [], {}
    tol = regret_tol(p.A, p.B)
    build_ms = None
    if any(s in GAMBIT for s in solvers):  # Gambit's games built once, outside the timing
        t0 = time.perf_counter()
        cache["AB"] = gambit_game(p.A, p.B)
        if p.Z is not None:
            cache["Z"] = gambit_game(p.Z, -p.Z)
        build_ms = 1e3 * (time.perf_counter() - t0)
    for name in solvers:
        row: dict[str, Any] = {"solver": name, "status": None, "failed": False,
                               "skipped": None, "error": None, "time_ms": math.nan,
                               "regret": math.nan, "value": None, "pure": None,
                               "equilibria": None, "agree_gambit": None,
                               "regret_tol": tol}
        t0 = time.perf_counter()
        try:
            with time_limit(limit):
                ans = SOLVERS[name](p, cache)
            row["time_ms"] = 1e3 * (time.perf_counter() - t0)
        except Skip as why:
            row.update(status="skipped", skipped=str(why))
            rows.append(row)
            continue
        except Exception as err:  # noqa: BLE001 - the solver's failure on this game
            row.update(status="timeout" if isinstance(err, SolverTimeout) else "failed",
                       failed=True, error=f"{type(err).__name__}: {err}",
                       time_ms=1e3 * (time.perf_counter() - t0))
            rows.append(row)
            continue
        bad = _check(p, ans)
        if bad is not None:
            row.update(status="invalid", failed=True, error=bad)
            rows.append(row)
            continue
        pure_ok = None if ans.pure is None else all(
            regret(p.A, p.B, _one_hot(i, p.A.shape[0]), _one_hot(j, p.A.shape[1])) <= tol
            for i, j in ans.pure)
        r = regret(p.A, p.B, ans.x, ans.y)
        if ans.status in CLAIMS and r > tol:  # it says equilibrium; it is not one
            row.update(status="not-equilibrium", failed=True, regret=r, value=ans.value,
                       error=f"{ans.status}: regret {r:.3g} > {tol:.3g}")
            rows.append(row)
            continue
        row.update(status=ans.status, regret=r, value=ans.value,
                   pure=None if ans.pure is None else [list(q) for q in ans.pure],
                   pure_verified=pure_ok, equilibria=ans.equilibria,
                   played=_pure_of(ans.x, ans.y), **ans.extra)
        if name in GAMBIT:
            row["gambit_build_ms"] = build_ms
        rows.append(row)
    _agreement(rows)
    return rows


def _agreement(rows: list[dict[str, Any]]) -> None:
    """Against Gambit's exact answers: every reported pure equilibrium is one of
    ``enumpure``'s (pure-enum and enummixed: the same set); every zero-sum value equals
    ``lp``'s to 1e-6."""
    by = {r["solver"]: r for r in rows if r["status"] not in ("skipped",) and not r["failed"]}
    exact = by.get("gambit-enumpure")
    lp = by.get("gambit-lp")
    for r in rows:
        if r["failed"] or r["status"] == "skipped" or r["solver"] in ("gambit-enumpure",
                                                                       "gambit-lp"):
            continue
        checks = []
        if exact is not None and r["pure"] is not None:
            gset = {tuple(q) for q in exact["pure"]}
            mine = {tuple(q) for q in r["pure"]}
            checks.append(mine == gset if r["solver"] in ("pure-enum", "gambit-enummixed")
                          else mine <= gset)
        if lp is not None and r["value"] is not None and r["solver"] in ZERO_SUM + (
                "gambit-lcp", "gambit-enummixed"):
            r["value_diff"] = abs(r["value"] - lp["value"])
            checks.append(r["value_diff"] <= VALUE_TOL)
        if checks:
            r["agree_gambit"] = all(checks)


# ----------------------------------------------------------------- the runs
_WARM: set[str] = set()
WARM_UP = ("zero-sum-lp", "double-oracle", "support-enum", "lemke-howson", *GAMBIT)


def _warm_up(solvers: Sequence[str], limit: float | None) -> None:
    """One untimed solve on a 2x2 game per process of each solver that imports a library
    on first use (cvxpy, highspy, nashpy, pygambit), so its first game is timed fairly."""
    todo = [s for s in solvers if s in WARM_UP and s not in _WARM]
    if not todo:
        return
    A = np.array([[1.0, -1.0], [-1.0, 1.0]])
    p = Problem(A, -A, 0, 0, -A[0], (0, 0), None, A)
    with contextlib.suppress(Exception):
        solve_game(p, todo, limit)
    _WARM.update(todo)


@functools.lru_cache(maxsize=8)
def _load(path: str) -> GameSet:
    return load_games(path)


def run_task(path: str, k: int, solvers: tuple[str, ...], limit: float | None
             ) -> list[dict[str, Any]]:
    """Every solver on game ``k`` of the set at ``path`` (in a worker)."""
    gs = _load(path)
    _warm_up(solvers, limit)
    a, man = gs.arrays, gs.manifest
    base = {"set": gs.name, "set_dir": path, "formulation": man["formulation"],
            "planner": man["planner"], "game": k, "seed": int(a["seed"][k]),
            "t": float(a["t"][k]), "m": gs.shape[0], "n": gs.shape[1]}
    return [base | r for r in solve_game(Problem.of(gs, k), solvers, limit)]


def _execute(tasks: list[tuple[str, int]], solvers: tuple[str, ...], workers: int,
             limit: float | None) -> Iterator[tuple[tuple[str, int], Any]]:
    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            try:
                yield t, run_task(*t, solvers, limit)
            except Exception as err:  # noqa: BLE001 - recorded
                yield t, err
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
        futs = [(t, pool.submit(run_task, *t, solvers, limit)) for t in tasks]
        for t, fut in futs:
            try:
                yield t, fut.result()
            except Exception as err:  # noqa: BLE001 - a crashed worker: recorded
                yield t, err


def compare_games(sets: Sequence[Path], out: Path, solvers: Sequence[str] | None = None,
                  workers: int = 1, time_limit_s: float | None = TIME_LIMIT,
                  games: int | None = None) -> tuple[Any, int]:
    """Solve every game of ``sets`` (set directories, or directories holding sets) with
    ``solvers`` (default: every package solver, and Gambit's when pygambit imports); write
    ``out/results.jsonl`` and ``out/report.md``. ``games`` keeps the first games of each
    set. Returns the per-(game, solver) frame and the number of solver tasks that raised
    (timeouts and answers that fail their check are counted in the frame and the report)."""
    import pandas as pd

    from mpctrack.experiments.game_report import report

    paths = find_game_sets(list(sets))
    loaded = [load_games(p) for p in paths]  # every set validated before any work
    missing = gambit_missing()
    if solvers is None:
        chosen = list(PACKAGE) + ([] if missing else list(GAMBIT))
        if missing:
            print(f"mpctrack: skipping Gambit: {missing}", file=sys.stderr)
    else:
        chosen = list(dict.fromkeys(solvers))
        unknown = [s for s in chosen if s not in SOLVERS]
        if unknown:
            raise FormulationError("<command line>", "--solvers", f"unknown game solver "
                                   f"{unknown[0]!r} (known: {', '.join(SOLVERS)})")
        if missing and any(s in GAMBIT for s in chosen):
            print(f"mpctrack: skipping Gambit: {missing}", file=sys.stderr)
            chosen = [s for s in chosen if s not in GAMBIT]
    tasks = [(str(gs.path), k) for gs in loaded for k in range(gs.n if games is None
                                                                 else min(games, gs.n))]
    rows: list[dict[str, Any]] = []
    for (path, k), res in _execute(tasks, tuple(chosen), workers, time_limit_s):
        if isinstance(res, Exception):
            msg = f"{type(res).__name__}: {res}"
            rows += [{"set_dir": path, "game": k, "solver": s, "status": "failed",
                      "failed": True, "error": msg} for s in chosen]
        else:
            rows += res
    df = pd.DataFrame(rows)
    # the run's health: tasks that raised or lost their worker. A timeout or an answer that
    # fails its check is that solver's recorded (and reported) failure on that game, as a
    # failed solve is in compare's decision points: the run itself did not fail.
    failed = int((df["status"] == "failed").sum()) if len(df) else 0
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.jsonl", "w", encoding="utf-8") as fh:
        for r in rows:
            fh.write(json.dumps(_plain(r), sort_keys=True) + "\n")
    (out / "report.md").write_text(report(df, loaded, chosen, missing) + "\n",
                                   encoding="utf-8")
    return df, failed


def _plain(row: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in row.items():
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        elif isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, tuple):
            v = list(v)
        out[k] = v
    return out


__all__ = ["GAMBIT", "PACKAGE", "SOLVERS", "Problem", "compare_games", "gambit_missing",
           "regret", "run_task", "solve_game"]
