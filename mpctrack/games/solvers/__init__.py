"""Matrix-game solvers on plain numpy arrays (Theodorakopoulos 2009, chapter 6).

Conventions (any bimatrix game, not only game boards): ``A[i, j]`` is the row player's
payoff and ``B[i, j]`` the column player's when the row player plays ``i`` and the column
player ``j``; both MAXIMISE.  In the thesis the row player is the pursuer P (strategy
kappa) and the column player the evader E (strategy lambda), each strategy a board cell
(6.5.3).  A zero-sum game is ``A`` alone: the row player maximises ``x^T A y``.  Ties go to
the lowest index (row-major for profiles), so every solver is deterministic unless it takes
a ``numpy.random.Generator``.  Invalid inputs raise ``ValueError``, LP failures
:class:`GameSolverError`; every solver that reports more than a profile returns a
:class:`GameSolution`.

One algorithm family per module, in the order of the thesis:

* ``team``: utility maximisation (6.5.1, 6.6.2) and two pursuers (6.6, eq. 6.19-6.21);
* ``minimax``: adversarial search (6.5.2, Fig. 6.9);
* ``pure``: pure Nash equilibria (6.5.3, eq. 6.17-6.18), exhaustive and tabu search;
* ``zero_sum``: mixed strategies of zero-sum games (6.5.2), LP and double oracle;
* ``bimatrix``: mixed Nash equilibria of general-sum games (beyond 6.5.3), support
  enumeration and Lemke-Howson from nashpy;
* ``result``: :class:`GameSolution` and :class:`GameSolverError`.
"""

from mpctrack.games.solvers.bimatrix import equilibrium_gaps, lemke_howson, support_enumeration
from mpctrack.games.solvers.minimax import local_minimax, minimax_one_ply
from mpctrack.games.solvers.pure import (
    pure_nash_equilibria,
    tabu_pure_nash,
    tabu_pure_nash_lazy,
    tabu_search,
    tabu_search_lazy,
)
from mpctrack.games.solvers.result import GameSolution, GameSolverError
from mpctrack.games.solvers.team import (
    argmax,
    cooperative_nash,
    hierarchical_utility_max,
    pareto_joint,
    utility_max,
)
from mpctrack.games.solvers.zero_sum import (
    double_oracle,
    double_oracle_search,
    sample_mixed,
    solve_zero_sum,
)

__all__ = [
    "GameSolution",
    "GameSolverError",
    "argmax",
    "cooperative_nash",
    "double_oracle",
    "double_oracle_search",
    "equilibrium_gaps",
    "hierarchical_utility_max",
    "lemke_howson",
    "local_minimax",
    "minimax_one_ply",
    "pareto_joint",
    "pure_nash_equilibria",
    "sample_mixed",
    "solve_zero_sum",
    "support_enumeration",
    "tabu_pure_nash",
    "tabu_pure_nash_lazy",
    "tabu_search",
    "tabu_search_lazy",
    "utility_max",
]
