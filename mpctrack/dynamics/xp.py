"""Array namespaces: one model or cost, two back-ends.

Every dynamics model (``models.py``) and every thesis cost term (``costs.py``) is written
once against the small function set below. ``NP`` evaluates it on numpy arrays (the
simulator, greedy and A* search, game payoffs); ``CASADI`` builds CasADi expressions from
the same code (NMPC). A test evaluates each function both ways and asserts they agree.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi
import numpy as np


@dataclass(frozen=True)
class Namespace:
    """The elementary functions a model or cost may use."""

    name: str
    sin: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    tan: Callable[[Any], Any]
    atan: Callable[[Any], Any]
    atan2: Callable[[Any, Any], Any]
    sqrt: Callable[[Any], Any]
    exp: Callable[[Any], Any]
    fabs: Callable[[Any], Any]
    fmax: Callable[[Any, Any], Any]
    fmin: Callable[[Any, Any], Any]
    where: Callable[[Any, Any, Any], Any]


NP = Namespace(
    name="numpy",
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    atan=np.arctan,
    atan2=np.arctan2,
    sqrt=np.sqrt,
    exp=np.exp,
    fabs=np.abs,
    fmax=np.maximum,
    fmin=np.minimum,
    where=np.where,
)

CASADI = Namespace(
    name="casadi",
    sin=casadi.sin,
    cos=casadi.cos,
    tan=casadi.tan,
    atan=casadi.atan,
    atan2=casadi.atan2,
    sqrt=casadi.sqrt,
    exp=casadi.exp,
    fabs=casadi.fabs,
    fmax=casadi.fmax,
    fmin=casadi.fmin,
    where=casadi.if_else,
)


def wrap_angle(a: Any, xp: Namespace = NP) -> Any:
    """Wrap an angle to (−π, π] (any namespace)."""
    return xp.atan2(xp.sin(a), xp.cos(a))


def sinc(u: Any, xp: Namespace = NP) -> Any:
    """sin(u)/u, smooth through u = 0 in both namespaces (Taylor series below 1e-4)."""
    small = xp.fabs(u) < 1e-4
    safe = xp.where(small, 1.0, u)
    return xp.where(small, 1.0 - u * u / 6.0, xp.sin(safe) / safe)
