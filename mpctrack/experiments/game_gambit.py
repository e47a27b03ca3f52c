"""Gambit (pygambit, optional) on a bimatrix game: the exact answers the package's game
solvers are compared with (issue 24 item 4). Payoffs enter Gambit as the shortest
decimals that round to our floats (``Game.from_arrays``), so equal floats stay equal and
the order of payoffs is kept: ``enumpure`` answers for our very matrices."""

from __future__ import annotations

from typing import Any

import numpy as np

METHODS = ("enumpure", "lp", "lcp", "enummixed")


def gambit_missing() -> str | None:
    """Why Gambit cannot run here (None when ``pygambit`` imports)."""
    try:
        import pygambit  # noqa: F401
    except ImportError as err:
        return f"pygambit is not installed ({err}); pip install pygambit"
    return None


def gambit_game(A: np.ndarray, B: np.ndarray) -> Any:
    """The Gambit strategic game of ``(A, B)``."""
    import pygambit as gbt

    return gbt.Game.from_arrays(A, B)


def gambit_equilibria(method: str, A: np.ndarray, B: np.ndarray, cache: dict[str, Any],
                      key: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The equilibria ``(x, y)`` Gambit's ``method`` finds in the game ``(A, B)`` (row
    player maximises A, column player B): ``enumpure`` every pure one, ``lp`` one of a
    constant-sum game, ``lcp`` one (``stop_after=1``), ``enummixed`` every extreme one;
    floating-point arithmetic for lp, lcp and enummixed. The Gambit game is built once per
    ``cache[key]`` (building it costs more than most solves)."""
    import pygambit as gbt

    if method not in METHODS:
        raise ValueError(f"unknown Gambit method {method!r} (known: {', '.join(METHODS)})")
    if key not in cache:
        cache[key] = gambit_game(A, B)
    game = cache[key]
    if method == "enumpure":
        res = gbt.nash.enumpure_solve(game)
    elif method == "lp":
        res = gbt.nash.lp_solve(game, rational=False)
    elif method == "lcp":
        res = gbt.nash.lcp_solve(game, rational=False, stop_after=1)
    else:
        res = gbt.nash.enummixed_solve(game, rational=False)
    p1, p2 = list(game.players)
    return [(np.array([float(eq[s]) for s in p1.strategies]),
             np.array([float(eq[s]) for s in p2.strategies])) for eq in res.equilibria]


__all__ = ["METHODS", "gambit_equilibria", "gambit_game", "gambit_missing"]
