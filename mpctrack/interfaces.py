"""The one interface every decision maker implements (docs/architecture.md).

A planner is built once per run by its registered factory ``factory(ctx, options)`` and
then asked, at every decision tick, ``decide(observation) -> Decision``. It never sees the
true target state when the target is hidden: the observation carries the last sighting.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from mpctrack.dynamics.camera import Camera
    from mpctrack.dynamics.models import DubinsAircraft
    from mpctrack.problem.schema import Formulation
    from mpctrack.world.world import World


@dataclass(frozen=True)
class Context:
    """What a planner factory gets: the problem, and which UAVs it commands."""

    formulation: Formulation
    world: World
    aircraft: tuple[DubinsAircraft, ...]  # one model per UAV of the formulation
    cameras: tuple[Camera, ...]
    rng: np.random.Generator  # this planner's own stream, seeded from the run seed
    uav_indices: tuple[int, ...] = (0,)  # the UAVs this planner commands

    @property
    def dt(self) -> float:
        """Simulation step, s."""
        return self.formulation.sim.dt

    @property
    def decision_period(self) -> float:
        """Time between two decisions, s."""
        return self.formulation.sim.dt * self.formulation.sim.decide_every

    @property
    def uav(self) -> int:
        """The (first) UAV this planner commands."""
        return self.uav_indices[0]


@dataclass(frozen=True)
class Observation:
    """What the team knows at time ``t`` (thesis 3.5).

    ``uavs`` (n, 4) rows ``(x, y, ψ, φ)`` for every UAV of the formulation: position in
    m (world frame, x east, y north), heading ψ in rad **counter-clockwise from +x**, bank
    φ in rad, **φ > 0 turning right** (ψ̇ = −(g/v)·tan φ, eq. 2.3). The target fields hold
    the latest sighting by any UAV (eq. 5.17): position m, heading rad (counter-clockwise
    from +x), speed m/s, time of the sighting s; when ``target_visible`` is True they are
    the current measurement. All units SI, angles radians (docs/conventions.md).
    """

    t: float  # s since the start of the run
    uavs: np.ndarray  # (n, 4) x m, y m, ψ rad (CCW from +x), φ rad (> 0 turns right)
    visible: np.ndarray  # (n,) bool, per UAV
    target_visible: bool
    target_xy: np.ndarray  # (2,) m
    target_heading: float  # rad, counter-clockwise from +x
    target_speed: float  # m/s
    target_seen_t: float  # s

    @property
    def target_age(self) -> float:
        """Seconds since the target was last seen (0 when visible)."""
        return self.t - self.target_seen_t

    @property
    def target_velocity(self) -> np.ndarray:
        """Last seen ground velocity (2,)."""
        return self.target_speed * np.array([np.cos(self.target_heading),
                                             np.sin(self.target_heading)])


@dataclass(frozen=True)
class Decision:
    """Bank commands for the planner's UAVs, plus diagnostics.

    ``bank`` is one commanded bank angle φ per UAV the planner commands (in the order of
    ``Context.uav_indices``; a float for one UAV), in rad: **φ > 0 turns right**
    (clockwise, ψ̇ = −(g/v)·tan φ, eq. 2.3), φ < 0 left; the aircraft reaches it at its
    roll-rate limit, clipped to ±φ_max. To turn toward a target to the left (bearing error
    ``atan2(dy, dx) − ψ`` > 0, ψ counter-clockwise from +x), command a negative bank.

    ``info`` may carry anything JSON-able; the simulator sums the integer counters
    ``solver_failures``, ``fallbacks`` and ``safety_overrides`` into the run metrics, and
    records ``status``, ``iterations`` and ``cost`` per decision when present. The run is
    judged by metrics whose directions are in docs/conventions.md: ``score`` (V_is,
    5.5.1) lower is better, ``visibility_ratio`` (τ_vis, 3.4.1) higher is better,
    ``nfz_incursions`` must be 0.
    """

    bank: np.ndarray | float  # rad, > 0 turns right
    info: Mapping[str, Any] = field(default_factory=dict)


class Planner(Protocol):
    """A decision maker: ``decide(observation) -> Decision``."""

    def decide(self, obs: Observation) -> Decision:
        """Bank command(s) for this decision period."""
        ...
