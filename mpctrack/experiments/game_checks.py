"""What every answer of :mod:`.game_compare` goes through: its regret (the ε-Nash gap of
what it plays) and a time limit on the call."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np

from mpctrack.games import equilibrium_gaps


def regret_tol(A: np.ndarray, B: np.ndarray) -> float:
    """What counts as an equilibrium: regret ≤ 1e-6 of the payoffs' scale."""
    return 1e-6 * max(1.0, float(np.abs(A).max()), float(np.abs(B).max()))


def regret(A: np.ndarray, B: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """ε-Nash gap of the mixed profile (x, y): the larger of the two players' best
    gains by a unilateral deviation (0 exactly at a Nash equilibrium, eq. 6.17-6.18 for a
    pure profile)."""
    return max(equilibrium_gaps(A, B, x, y))


class SolverTimeout(Exception):
    """A solver call ran past its time limit."""


@contextlib.contextmanager
def time_limit(seconds: float | None) -> Iterator[None]:
    """Raise :class:`SolverTimeout` in the block after ``seconds`` (SIGALRM; only in the
    main thread, elsewhere no limit). A C call is interrupted when it returns."""
    main = threading.current_thread() is threading.main_thread()
    if not seconds or not main or not hasattr(signal, "setitimer"):
        yield
        return

    def expire(signum: int, frame: Any) -> None:
        raise SolverTimeout(f"over the {seconds:g} s time limit")

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


__all__ = ["SolverTimeout", "regret", "regret_tol", "time_limit"]
