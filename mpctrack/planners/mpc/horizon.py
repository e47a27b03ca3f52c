"""Receding-horizon bookkeeping of the MPC planners (:mod:`mpctrack.planners.mpc.core`):
stable obstacle slots, the shifted plan, the stored plan and one decision's data."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def assign_slots(previous: list[int | None], wanted: Sequence[int]) -> list[int | None]:
    """Stable slot assignment: obstacles already in a slot keep it, new ones fill free
    slots in the order given (most relevant first); ``None`` marks an empty slot."""
    keep = set(wanted)
    slots = [s if s in keep else None for s in previous]
    placed = {s for s in slots if s is not None}
    free = [i for i, s in enumerate(slots) if s is None]
    for obj in wanted:
        if not free:
            break
        if obj not in placed:
            slots[free.pop(0)] = obj
    return slots


def shift_plan(u: np.ndarray, stages: int) -> np.ndarray | None:
    """A bank plan advanced by ``stages`` steps, the last bank held (None if exhausted)."""
    n = len(u)
    if stages >= n:
        return None
    return np.concatenate([u[stages:], np.full(stages, u[-1])])


@dataclass
class Stored:
    """The last accepted plan: when it was made, its banks and (NMPC) its multipliers."""

    t: float
    u: np.ndarray
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


@dataclass
class Step:
    """One decision's data, from :meth:`~mpctrack.planners.mpc.core.MPCProblem.prepare` to
    the solver."""

    t: float
    state: np.ndarray  # (4,) x, y, ψ, φ
    targets: np.ndarray  # (N, 2) predicted target positions
    stage: Any  # exact numpy J_i^d of the search planners (depth index → cost)
    p: np.ndarray  # NLP parameters
    nfz: np.ndarray  # (3, Kn) slot centres and radii
    active: np.ndarray  # (Kn,) slot holds a real NFZ
    occ: np.ndarray  # (2, Ko) occluder slot centres
    partners: list[np.ndarray]  # partner paths (N, 2)
    counts: dict[str, int]
    shift: int = 0  # whole intervals elapsed since the stored plan
    shifted: np.ndarray | None = None  # the stored plan shifted (None: none or exhausted)
    duals: tuple[np.ndarray, np.ndarray] | None = None
    init: str = "shift"  # shift | hold | greedy
    guess_u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    guess_x: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))


__all__ = ["Step", "Stored", "assign_slots", "shift_plan"]
