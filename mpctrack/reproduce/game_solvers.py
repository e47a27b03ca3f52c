"""The "Solvers on identical games" section of the ch. 6 tables (issue 24 item 4).

The closed-loop visibility of a board planner mixes the game solver with the realisation
(6.7), the evader and the seed; what the *solvers* do is decided here, on the shipped
frozen games of the table's formulation (``instances/games-<formulation>.*``, made by
:func:`mpctrack.experiments.game_instances.freeze_games`): every game solver of the
package and Gambit's on the same games, as in ``mpctrack compare`` on a game set — how
often tabu search (6.5.3) finds a pure equilibrium when one exists, the regret (ε-Nash
gap) of what each rule plays, its time, and agreement with Gambit's exact answers.

A quick run uses the first :data:`QUICK_GAMES` games of each set; a full run all of them.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

INSTANCES = Path(__file__).resolve().parents[2] / "instances"  # the repository's shipped sets
QUICK_GAMES = 5


def game_sets(formulation: str) -> list[Path]:
    """The shipped game sets of ``formulation``."""
    return [d for d in sorted(INSTANCES.glob(f"games-{formulation}.*"))
            if (d / "manifest.json").is_file()]


def _f(v: Any) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3g}"


def section(formulation: str, quick: bool) -> str:
    """Markdown of the section for ``formulation``'s shipped game sets."""
    from mpctrack.experiments.game_compare import compare_games
    from mpctrack.experiments.game_report import agreement, pure_summary, solver_summary
    from mpctrack.experiments.report import markdown_table

    out = ["### Solvers on identical games", ""]
    sets = game_sets(formulation)
    if not sets:
        return "\n".join(out + [f"(no shipped game sets {INSTANCES}/games-{formulation}.*: "
                                f"run `mpctrack instances {formulation} --games`)", ""])
    with tempfile.TemporaryDirectory() as tmp:
        df, failed = compare_games(sets, Path(tmp), games=QUICK_GAMES if quick else None)
    solvers = list(dict.fromkeys(df["solver"]))
    n_games = df.drop_duplicates(["set", "game"]).groupby(["m", "n"]).size()
    sizes = ", ".join(f"{k} of {m} × {n}" for (m, n), k in n_games.items())
    out += [f"Every game solver on the same frozen games of `{formulation}` ({sizes} "
            "strategies; `instances/games-*`), each answer checked and its regret (ε-Nash "
            "gap of what it plays on the frozen A, B) measured; times are the solver call "
            "alone.", "",
            markdown_table(["solver", "games", "solved", "failed", "skipped", "regret mean",
                            "regret median", "regret max", "eq.", "time med ms",
                            "time p90 ms"], solver_summary(df, solvers)), ""]
    ps = pure_summary(df)
    if ps["with_pure"]:
        out.append(f"- tabu-nash found a pure equilibrium on {ps['tabu_found']} of the "
                   f"{ps['with_pure']} games that have one ({ps['reference']}; "
                   f"{ps['games']} games)")
    elif ps["games"]:
        out.append(f"- no pure equilibrium in any of the {ps['games']} games "
                   f"({ps['reference']})")
    ag = {r[0]: r for r in agreement(df, solvers)}
    if "gambit-enumpure" in solvers:
        pure = [ag[s] for s in ("tabu-nash", "pure-enum", "support-enum", "lemke-howson")
                if s in ag]
        bad = sum(int(r[3]) for r in pure)
        out.append(f"- {'✔' if pure and not bad else '✘'} every pure equilibrium the "
                   f"package reports is one of Gambit's enumpure ({sum(int(r[1]) for r in pure)}"
                   f" answers compared, {bad} not)")
        zs = [ag[s] for s in ("zero-sum-lp", "double-oracle") if s in ag]
        if zs:
            bad = sum(int(r[3]) for r in zs)
            out.append(f"- {'✘' if bad else '✔'} every zero-sum value equals Gambit's lp to "
                       f"1e-6 ({sum(int(r[1]) for r in zs)} compared, max abs Δ "
                       f"{max(r[4] for r in zs)})")
    else:
        out.append("- ≈ agreement with Gambit: not measured (pygambit is not installed)")
    if failed:
        counts = df[df["failed"].astype(bool)].groupby(["solver", "status"]).size()
        out.append("- failed solver tasks: " + "; ".join(f"{s} {st} on {k}"
                                                         for (s, st), k in counts.items()))
    return "\n".join([*out, ""])


def derive_games(formulation: str, quick_duration: float | None) -> Callable[[Any], str]:
    """A ``TableSpec.derive`` piece: the section over every shipped game of ``formulation``,
    or, when the table's runs were quick (every run lasted ``quick_duration``), one line
    saying it was left out (the quick main job's CPU budget)."""
    def derive(samples: Any) -> str:
        durations = {d for key in samples for d in samples.values(key, "duration_s") if d == d}
        if quick_duration is not None and durations == {quick_duration}:
            return ("### Solvers on identical games\n\nLeft out of quick runs (about a "
                    "minute of CPU per table): the full `mpctrack reproduce` runs it, and "
                    f"`mpctrack compare instances/games-{formulation}.nash` alone.\n")
        return section(formulation, False)
    return derive


__all__ = ["derive_games", "game_sets", "section"]
