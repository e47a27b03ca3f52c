"""Target behaviours (thesis 3.2, 4.1, 5.4.2–5.4.3).

A behaviour owns one simulated ground vehicle. Each tick the simulator calls
``act(t, uav_states)`` (the target decides, seeing the UAVs as they are now) and then
``advance(dt)``; ``state`` is ``(x, y, θ, v)``. Neutral behaviours live here:

* ``static`` — does not move (Table 4.1, V_t = 0);
* ``line`` — straight line at constant speed (thesis 4.4.1, Table 4.1);
* ``circle`` — a large circle at constant speed, ignoring the UAV (5.5.1 preliminary run);
* ``road-random`` — drives the road network, choosing at random at crossroads.

Evasive behaviours (stealthy road navigation eq. 5.13, off-road greedy on eq. 5.9) and
the board-game evader register themselves from their own modules.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from mpctrack.dynamics.models import DubinsCar, RoadVehicle
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_target

if TYPE_CHECKING:
    from mpctrack.interfaces import Context


class TargetBehaviour(Protocol):
    """One ground vehicle and the way it decides."""

    state: np.ndarray  # (4,) x, y, θ, v

    def act(self, t: float, uav_states: np.ndarray) -> None:
        """Decide this tick's control, seeing the UAV states (n, 4)."""
        ...

    def advance(self, dt: float) -> None:
        """Move for ``dt`` seconds under the decided control."""
        ...


class CarTarget:
    """A behaviour driving a :class:`~mpctrack.dynamics.models.DubinsCar` (off-road, thesis 3.2).

    Subclasses set ``self.v_cmd`` and ``self.omega_cmd`` in :meth:`act`.
    """

    def __init__(self, ctx: Context) -> None:
        cfg = ctx.formulation.target
        self.ctx = ctx
        self.model = DubinsCar(cfg.speed_min, cfg.v_max, cfg.turn_rate_max)
        self.state = np.array([*cfg.position, cfg.heading, cfg.speed], dtype=float)
        self.v_cmd, self.omega_cmd = cfg.speed, 0.0

    def act(self, t: float, uav_states: np.ndarray) -> None:
        pass

    def advance(self, dt: float) -> None:
        x, y, th, v = self.model.step(*self.state[:3], self.v_cmd, self.omega_cmd, dt)
        self.state = np.array([x, y, np.arctan2(np.sin(th), np.cos(th)), v])


class RoadTarget:
    """A behaviour driving a :class:`~mpctrack.dynamics.models.RoadVehicle` on the road graph.

    Subclasses override :meth:`choose` (the decision at each node) and may set
    ``self.speed`` in :meth:`act`.
    """

    def __init__(self, ctx: Context, start_node: int | None = None) -> None:
        cfg = ctx.formulation.target
        world = ctx.world
        self.ctx = ctx
        self.rng = ctx.rng
        self.graph = world.roads
        pos = world.road_positions()
        if start_node is None:
            ref = np.array(cfg.position if cfg.position is not None else pos[0])
            start_node = int(np.argmin(np.linalg.norm(pos - ref, axis=1)))
        if not (0 <= start_node < len(pos)) or self.graph.degree(start_node) == 0:
            raise ConfigValueError("start_node", f"no road node {start_node} with a road "
                                                 f"(nodes 0..{len(pos) - 1})")
        nbrs = sorted(self.graph.neighbors(start_node))
        first = nbrs[int(self.rng.integers(len(nbrs)))]
        self.vehicle = RoadVehicle(pos, start_node, first)
        self.speed = cfg.speed
        self.uavs = np.zeros((0, 4))
        self.state = np.array([*self.vehicle.xy, self.vehicle.heading, self.speed])

    def successors(self, node: int, previous: int) -> list[int]:
        """Onward nodes from ``node`` (a U-turn only at a dead end)."""
        nbrs = sorted(self.graph.neighbors(node))
        onward = [n for n in nbrs if n != previous]
        return onward or nbrs

    def choose(self, node: int, previous: int) -> int:
        succ = self.successors(node, previous)
        return succ[int(self.rng.integers(len(succ)))]

    def act(self, t: float, uav_states: np.ndarray) -> None:
        self.uavs = uav_states

    def advance(self, dt: float) -> None:
        self.vehicle.advance(self.speed * dt, self.choose)
        self.state = np.array([*self.vehicle.xy, self.vehicle.heading, self.speed])


@dataclass(frozen=True)
class NoOptions:
    """This behaviour takes no options."""


@register_target("static", NoOptions)
def _static(ctx: Context, opts: NoOptions) -> CarTarget:
    """A target that does not move (Table 4.1, V_t = 0)."""
    t = CarTarget(ctx)
    t.v_cmd = 0.0
    t.state[3] = 0.0
    t.model = DubinsCar(0.0, max(t.model.speed_max, 0.0), t.model.turn_rate_max)
    return t


@register_target("line", NoOptions)
def _line(ctx: Context, opts: NoOptions) -> CarTarget:
    """Straight line at constant speed (thesis 4.4.1, Table 4.1)."""
    return CarTarget(ctx)


@dataclass(frozen=True)
class CircleOptions:
    """Options of the ``circle`` target (thesis 5.5.1 preliminary run)."""

    radius: float = option("circle radius, m", gt=0, default=300.0)
    clockwise: bool = option("turn direction", default=False)


class CircleTarget(CarTarget):
    """Constant speed on a large circle, ignoring the UAV (thesis 5.5.1)."""

    def __init__(self, ctx: Context, opts: CircleOptions) -> None:
        super().__init__(ctx)
        w = self.v_cmd / opts.radius
        self.omega_cmd = -w if opts.clockwise else w
        self.model = DubinsCar(self.model.speed_min, self.model.speed_max,
                               max(self.model.turn_rate_max, abs(self.omega_cmd)))


@register_target("circle", CircleOptions)
def _circle(ctx: Context, opts: CircleOptions) -> CircleTarget:
    """A large circle at constant speed, ignoring the UAV (thesis 5.5.1)."""
    return CircleTarget(ctx, opts)


@dataclass(frozen=True)
class RoadOptions:
    """Options of road behaviours."""

    start_node: int | None = option(
        "start node (default: nearest to target.position, else node 0)", ge=0, default=None)


@register_target("road-random", RoadOptions, requires_roads=True)
def _road_random(ctx: Context, opts: RoadOptions) -> RoadTarget:
    """Drives the road network, choosing at random at crossroads (neutral)."""
    return RoadTarget(ctx, opts.start_node)
