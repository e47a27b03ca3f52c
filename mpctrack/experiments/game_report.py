"""The report of :func:`mpctrack.experiments.game_compare.compare_games` (issue 24 item 4):
the tabu search's hit rate on pure equilibria (6.5.3), each solver's regret (ε-Nash gap)
and time against the board size, and agreement with Gambit's exact answers."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mpctrack.experiments.report import markdown_table

VALUE_TOL = 1e-6


def _f(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{v:.{digits}g}"


def _ok(df: Any) -> Any:
    return df[(~df["failed"].astype(bool)) & (df["status"] != "skipped")]


def pure_summary(df: Any) -> dict[str, Any]:
    """Games with a pure equilibrium (by Gambit's enumpure when it ran, else the package's
    exhaustive enumeration) and how often tabu search found one there."""
    ok = _ok(df)
    exact = "gambit-enumpure" if (ok["solver"] == "gambit-enumpure").any() else "pure-enum"
    ex = ok[ok["solver"] == exact].set_index(["set", "game"])["equilibria"]
    tabu = ok[ok["solver"] == "tabu-nash"].set_index(["set", "game"])
    both = ex.index.intersection(tabu.index)
    has = [key for key in both if ex[key] > 0]
    found = [key for key in has if tabu.loc[key, "status"] == "nash"]
    false_claims = [key for key in both if ex[key] == 0 and tabu.loc[key, "status"] == "nash"]
    return {"reference": exact, "games": len(both), "with_pure": len(has),
            "tabu_found": len(found), "tabu_false": len(false_claims),
            "mean_pure": float(ex[both].mean()) if len(both) else math.nan}


def solver_summary(df: Any, solvers: Sequence[str]) -> list[list[str]]:
    rows = []
    for s in solvers:
        g = df[df["solver"] == s]
        ok = _ok(g)
        r = ok["regret"].astype(float)
        eq = r <= ok["regret_tol"].astype(float)
        rows.append([s, str(len(g)), str(len(ok)), str(int(g["failed"].sum())),
                     str(int((g["status"] == "skipped").sum())), _f(r.mean()),
                     _f(r.median()), _f(r.max()),
                     f"{100 * eq.mean():.0f} %" if len(ok) else "–",
                     _f(ok["time_ms"].median()), _f(ok["time_ms"].quantile(0.9))])
    return rows


def time_by_size(df: Any, solvers: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """Median ms of each solver by game size ``m × n``, games solved in brackets."""
    ok = _ok(df)
    sizes = sorted({(int(m), int(n)) for m, n in df[["m", "n"]].dropna().itertuples(
        index=False)})
    rows = []
    for s in solvers:
        g = ok[ok["solver"] == s]
        cells = []
        for m, n in sizes:
            t = g[(g["m"] == m) & (g["n"] == n)]["time_ms"]
            cells.append(f"{_f(t.median())} ({len(t)})" if len(t) else "–")
        rows.append([s, *cells])
    return [f"{m} × {n}" for m, n in sizes], rows


def agreement(df: Any, solvers: Sequence[str]) -> list[list[str]]:
    rows = []
    for s in solvers:
        g = _ok(df[df["solver"] == s])
        if "agree_gambit" not in g:
            continue
        a = g["agree_gambit"].dropna()
        if not len(a):
            continue
        diff = g["value_diff"].dropna().astype(float) if "value_diff" in g else []
        rows.append([s, str(len(a)), str(int(a.astype(bool).sum())),
                     str(int((~a.astype(bool)).sum())),
                     _f(float(np.max(diff)), 2) if len(diff) else "–"])
    return rows


def report(df: Any, sets: Sequence[Any], solvers: Sequence[str], gambit_missing: str | None
           ) -> str:
    """Markdown of the whole comparison."""
    out = ["# Solvers on identical board games", ""]
    out += [markdown_table(
        ["set", "formulation", "planner", "games", "strategies", "zero-sum factor c",
         "formulation hash"],
        [[gs.name, gs.manifest["formulation"], gs.manifest["planner"], str(gs.n),
          f"{gs.shape[0]} × {gs.shape[1]}", _f(gs.manifest["zero_sum_factor"]),
          gs.manifest["formulation_hash"][:12]] for gs in sets]), ""]
    if gambit_missing:
        out += [f"Gambit not run: {gambit_missing}.", ""]
    else:
        import pygambit

        out += [f"Gambit {pygambit.__version__} (pygambit): enumpure (every pure "
                "equilibrium), lp (the zero-sum value, floating point), lcp (one "
                "equilibrium), enummixed (every extreme equilibrium; small games only).", ""]
    if not len(df):
        return "\n".join(out + ["(no games)"])
    ps = pure_summary(df)
    out += ["## Pure equilibria (6.5.3) and the tabu search", ""]
    if ps["games"]:
        share = ps["tabu_found"] / ps["with_pure"] if ps["with_pure"] else math.nan
        out += [f"- games with at least one pure equilibrium ({ps['reference']}): "
                f"{ps['with_pure']} of {ps['games']} (mean {_f(ps['mean_pure'])} pure "
                "equilibria a game)",
                f"- tabu-nash found one on {ps['tabu_found']} of those {ps['with_pure']} "
                f"({_f(100 * share, 3)} %), from both players' current cells with the "
                "planner's step budget; on the others it plays the least-regret profile",
                f"- tabu-nash claims on games without any: {ps['tabu_false']}", ""]
    out += ["## Regret of what each solver plays", "",
            "Regret = ε-Nash gap of the profile a solver plays, max(max_i (Ay)_i − xAy, "
            "max_j (xB)_j − xBy) on the frozen (A, B): 0 at a Nash equilibrium. "
            "*eq.* = share of its answers with regret ≤ 1e-6·max(1, |A|, |B|). Solved = "
            "answers that passed the checks (probability vectors, finite values); failed = "
            "raised, timed out, invalid, or claimed an equilibrium with a regret above "
            "that tolerance (not-equilibrium); skipped = does not apply (not zero-sum, too "
            "large). Times: wall ms of the solver call alone (median, 90th percentile), "
            "after one untimed warm-up per process.", "",
            markdown_table(["solver", "games", "solved", "failed", "skipped", "regret mean",
                            "regret median", "regret max", "eq.", "time med ms",
                            "time p90 ms"], solver_summary(df, solvers)), ""]
    if "gambit_build_ms" in df and df["gambit_build_ms"].notna().any():
        b = df[df["gambit_build_ms"].notna()].drop_duplicates(["set", "game"])[
            "gambit_build_ms"].astype(float)
        out += [f"Gambit's games (A, B) and (Z, −Z) are built once a game, outside its "
                f"timings: median {_f(b.median())} ms, max {_f(b.max())} ms a game.", ""]
    head, rows = time_by_size(df, solvers)
    out += ["## Time against board size", "",
            "Median wall ms of each solver's call by game size (pursuer × evader "
            "strategies = board cells²), games solved in brackets.", "",
            markdown_table(["solver", *head], rows), ""]
    ag = agreement(df, solvers)
    out += ["## Agreement with Gambit", ""]
    if ag:
        out += ["Checked = answers compared with Gambit's on the same game: every pure "
                "equilibrium the solver reports is one of enumpure's (pure-enum and "
                "enummixed: the same set), and every zero-sum value x·Z·y equals lp's to "
                f"{VALUE_TOL:g}; max abs Δ value is the largest difference seen.", "",
                markdown_table(["solver", "checked", "agree", "disagree", "max abs Δ value"],
                               ag), ""]
    else:
        out += ["(Gambit did not run, or no answer could be compared.)", ""]
    bad = df[df["failed"].astype(bool)]
    out += ["## Failures", ""]
    if len(bad):
        counts = bad.groupby(["solver", "status"]).size()
        out += [f"- {s} {st}: {n} game(s)" for (s, st), n in counts.items()]
        first = bad.drop_duplicates("solver")
        out += [f"  - e.g. {r.solver}, game {r.game}: {r.error}" for r in first.itertuples()]
    else:
        out += ["None."]
    skipped = df[df["status"] == "skipped"]
    if len(skipped):
        out += ["", "Skipped (not applicable):", ""]
        out += [f"- {s}: {n} game(s), {why}" for (s, why), n in
                skipped.groupby(["solver", "skipped"]).size().items()]
    return "\n".join(out)


__all__ = ["agreement", "pure_summary", "report", "solver_summary", "time_by_size"]
