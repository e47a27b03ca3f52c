"""The one result type of every matrix-game solver, and the solvers' error."""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["GameSolution", "GameSolverError"]


class GameSolverError(RuntimeError):
    """An LP solver failed or returned a solution that is not an equilibrium."""


@dataclass(frozen=True, eq=False)
class GameSolution:
    """What a game solver found, one entry per player it decides for (row player first).

    * ``strategies`` - each player's mixed strategy (a pure strategy is one-hot); empty
      when nothing was found (a tabu search that ran out of budget).
    * ``values`` - each player's expected payoff under ``strategies`` (zero-sum: the row
      player's value ``x^T A y`` and its negation); empty when nothing was found.
    * ``status`` - ``"optimal"`` (an LP equilibrium), ``"nash"`` (a verified Nash
      equilibrium: pure, eq. 6.17-6.18 / 6.20-6.21, or mixed from
      :mod:`~mpctrack.games.solvers.bimatrix`), ``"support_fallback"`` (Lemke-Howson
      failed, the enumeration's first equilibrium), ``"best_joint"`` (the 6.6.4 fallback of
      :func:`~mpctrack.games.solvers.team.cooperative_nash`), ``"minimax"`` or
      ``"budget"`` (search budget exhausted, nothing verified).
    * ``iterations`` - double-oracle iterations, tabu steps or minimax tree nodes.
    * ``time_s`` - wall time of the call (``time.perf_counter``); ignored by ``==``.
    * ``pure`` - the pure profile, one strategy per player: indices into the payoff
      matrices, or for :func:`~mpctrack.games.solvers.minimax.local_minimax` the pursuer's
      chosen move itself (any hashable cell); ``None`` for a mixed solution.
    * ``evaluations`` - distinct payoff cells the tabu search evaluated (verification
      included); ``None`` when the solver reads the whole matrix.
    * ``support`` - the double oracle's final restricted strategy sets, one per player.
    """

    strategies: tuple[np.ndarray, ...]
    values: tuple[float, ...]
    status: str
    iterations: int
    time_s: float
    pure: tuple[Hashable, ...] | None = None
    evaluations: int | None = None
    support: tuple[tuple[int, ...], ...] | None = None

    @classmethod
    def of_pure(
        cls,
        profile: Sequence[Hashable],
        sizes: Sequence[int],
        values: Sequence[float],
        *,
        status: str,
        iterations: int,
        time_s: float,
        evaluations: int | None = None,
        indices: Sequence[int] | None = None,
    ) -> GameSolution:
        """A pure solution: one-hot strategies at ``indices`` (default: ``profile``, the
        strategy indices themselves) over ``sizes`` strategies per player."""
        strategies = []
        for k, size in zip(profile if indices is None else indices, sizes, strict=True):
            x = np.zeros(size)
            x[k] = 1.0
            strategies.append(x)
        return cls(
            tuple(strategies),
            tuple(float(v) for v in values),
            status,
            iterations,
            time_s,
            pure=tuple(profile),
            evaluations=evaluations,
        )

    def __eq__(self, other: object) -> bool:
        """Field-wise equality (strategies element-wise), except the timing ``time_s``."""
        if not isinstance(other, GameSolution):
            return NotImplemented
        if len(self.strategies) != len(other.strategies) or not all(
            np.array_equal(a, b) for a, b in zip(self.strategies, other.strategies, strict=False)
        ):
            return False
        skip = {"strategies", "time_s"}
        return all(
            getattr(self, f.name) == getattr(other, f.name)
            for f in fields(self)
            if f.name not in skip
        )

    __hash__ = None  # type: ignore[assignment]  # holds numpy arrays
