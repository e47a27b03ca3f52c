"""User cost terms: registered functions added, weighted, to the UAV cost J_i^d (eq. 5.7).

A term is written once over the array namespace and so serves greedy and A* (numpy) and
NMPC and LTV-MPC (CasADi) alike::

    from mpctrack.problem.registry import register_cost_term

    @dataclass(frozen=True)
    class StandOffParams:
        d_star: float = option("wanted ground range, m", gt=0, default=60.0)

    @register_cost_term("stand-off", StandOffParams)
    def stand_off(xp, uav_xy, target_xy, scene, p):
        d = xp.sqrt((uav_xy[0] - target_xy[0]) ** 2 + (uav_xy[1] - target_xy[1]) ** 2)
        return (d - p.d_star) ** 2

and a planner variant uses it with ``[planners.<v>.cost.terms.stand-off]`` holding
``weight = 0.01`` and the params (``d_star = 70.0``). A term must be ≥ 0: A*'s heuristic
bounds only the thesis terms from below, so a non-negative addition keeps it admissible.
That is checked when the formulation loads, on 512 seeded random configurations in an
empty scene (a term that is negative there is refused with one error line).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from mpctrack.costs.scene import Scene
from mpctrack.dynamics.xp import NP, Namespace
from mpctrack.problem import registry
from mpctrack.problem.config import FormulationError, build, join

CHECK_SAMPLES = 512  # random configurations the ≥ 0 check evaluates (seeded: deterministic)
CHECK_SPAN_M = 2000.0  # they lie in a square of this half-side around the origin


@dataclass(frozen=True)
class CostTerm:
    """One configured user term: its registered ``name``, ``weight`` and ``params``."""

    name: str
    weight: float
    params: Any

    @property
    def fn(self) -> Callable[..., Any]:
        """The registered function."""
        return registry.cost_terms()[self.name].factory


class CostTerms(tuple):
    """The user terms of one cost (a tuple of :class:`CostTerm`), read from the table
    ``terms.<name> = {weight = …, <params>}``."""

    __toml_type__ = "table of registered cost terms: <name> = {weight, params}"

    @classmethod
    def __from_toml__(cls, value: Any, file: str, path: str) -> CostTerms:
        if not isinstance(value, Mapping):
            raise FormulationError(file, path, "expected a table of cost terms")
        known = registry.cost_terms()
        out = []
        for name in sorted(value):
            where = join(path, name)
            if name not in known:
                raise FormulationError(file, where, f"unknown cost term {name!r} (registered: "
                                                    f"{', '.join(known) or 'none'})")
            table = dict(value[name]) if isinstance(value[name], Mapping) else None
            if table is None:
                raise FormulationError(file, where, "expected a table with weight and params")
            weight = table.pop("weight", 1.0)
            if isinstance(weight, bool) or not isinstance(weight, int | float) or \
                    not np.isfinite(weight) or weight < 0:
                raise FormulationError(file, join(where, "weight"),
                                       f"must be a finite number >= 0, got {weight!r}")
            term = CostTerm(name, float(weight), build(known[name].options, table, file, where))
            _check_nonnegative(term, file, where)
            out.append(term)
        return cls(out)


def _check_nonnegative(term: CostTerm, file: str, where: str) -> None:
    rng = np.random.default_rng(0)
    ux, uy, tx, ty = rng.uniform(-CHECK_SPAN_M, CHECK_SPAN_M, (4, CHECK_SAMPLES))
    try:
        value = np.asarray(term.fn(NP, (ux, uy), (tx, ty), Scene(), term.params), float)
    except Exception as err:  # noqa: BLE001 - a broken user term is bad input
        raise FormulationError(file, where, f"the term fails on numpy arrays: "
                                            f"{type(err).__name__}: {err}") from None
    value = np.broadcast_to(value, ux.shape)
    bad = ~np.isfinite(value) | (value < 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise FormulationError(file, where, f"must be >= 0 and finite (A*'s heuristic assumes "
                                            f"it), got {value[k]:g} at uav ({ux[k]:.0f}, "
                                            f"{uy[k]:.0f}), target ({tx[k]:.0f}, {ty[k]:.0f})")


def user_terms_cost(x: Any, y: Any, tx: Any, ty: Any, scene: Scene, terms: CostTerms,
                    xp: Namespace = NP) -> Any:
    """Σ w_u f_u(xp, (x, y), (tx, ty), scene, params) over the configured user terms."""
    total: Any = 0.0
    for term in terms:
        total = total + term.weight * term.fn(xp, (x, y), (tx, ty), scene, term.params)
    return total
