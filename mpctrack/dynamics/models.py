"""Vehicle models of thesis chapter 3, written once over an array namespace.

* :func:`arc_step` — exact integration of a constant-speed, constant-turn-rate unicycle
  over one step (the arc the vehicle actually flies, not an Euler chord).
* :class:`DubinsAircraft` — the UAV of thesis 3.1.1 (eq. 2.1–2.3 / 3.1): steady speed
  ``v`` and altitude ``h``, bank angle φ ∈ [−φmax, φmax], ψ̇ = −(g/v)·tan φ (φ > 0 turns
  right), minimum turning radius ρ_min = v²/(g·tan φmax). In wind the model is
  air-relative: the ground velocity is the airspeed vector plus the wind (ẋ = v cos ψ +
  w_x, ẏ = v sin ψ + w_y), so one step is the air-relative arc plus the drift w·dt.
* :class:`DubinsCar` — the off-road target of thesis 3.2: ẋ = v cos θ, ẏ = v sin θ,
  |θ̇| ≤ θ̇max, v ∈ [v_min, v_max].
* :class:`RoadVehicle` — the on-road target of thesis 3.2: moves along the edges of the
  road graph (``World.roads``), choosing the next edge at each node through a callback.

The functions take state components, not packed arrays, so the very same code builds
CasADi expressions (``xp=CASADI``) for the NMPC planner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mpctrack.dynamics.xp import NP, Namespace, sinc, wrap_angle

G = 9.81  # m/s², standard gravity


def arc_step(
    x: Any, y: Any, psi: Any, omega: Any, v: Any, dt: float, xp: Namespace = NP
) -> tuple[Any, Any, Any]:
    """Advance a unicycle along its exact arc for ``dt`` at turn rate ``omega``.

    x' = x + v·dt·sinc(ω·dt/2)·cos(ψ + ω·dt/2), likewise for y; ψ' = ψ + ω·dt.
    This is the closed form of ẋ = v cos ψ, ẏ = v sin ψ, ψ̇ = ω with ω, v constant.
    """
    half = 0.5 * omega * dt
    chord = v * dt * sinc(half, xp)
    return x + chord * xp.cos(psi + half), y + chord * xp.sin(psi + half), psi + omega * dt


def turn_rate(bank: Any, v: Any, g: float = G, xp: Namespace = NP) -> Any:
    """Coordinated-turn yaw rate ψ̇ = −(g/v)·tan φ (thesis eq. 2.3; φ > 0 turns right)."""
    return -(g / v) * xp.tan(bank)


@dataclass(frozen=True)
class DubinsAircraft:
    """Fixed-wing UAV at steady speed and altitude (thesis 3.1.1, eq. 3.1).

    State ``(x, y, ψ, φ)``: position, heading (counter-clockwise from +x) and current bank.
    The bank command is clipped to ±``bank_max``; with ``bank_rate_max`` set, the bank
    moves towards the command by at most ``bank_rate_max·dt`` at the start of the step and
    is then held for the step, so that the arc is integrated exactly. ``wind`` is the wind
    the model assumes, ``(w_x, w_y)`` m/s held over a step (numbers or CasADi symbols;
    None: still air): the step adds the drift ``w·dt`` to the air-relative arc.
    """

    speed: float
    altitude: float
    bank_max: float
    bank_rate_max: float | None = None
    g: float = G
    wind: Any = None

    @property
    def rho_min(self) -> float:
        """Minimum turning radius ρ_min = v²/(g·tan φmax) (thesis 3.1.1)."""
        return self.speed**2 / (self.g * float(np.tan(self.bank_max)))

    @property
    def omega_max(self) -> float:
        """Largest yaw rate, reached at full bank."""
        return self.g / self.speed * float(np.tan(self.bank_max))

    def applied_bank(self, bank_now: Any, bank_cmd: Any, dt: float, xp: Namespace = NP) -> Any:
        """Bank actually held over the next step: command clipped to bounds and rate."""
        cmd = xp.fmin(xp.fmax(bank_cmd, -self.bank_max), self.bank_max)
        if self.bank_rate_max is None:
            return cmd
        step = self.bank_rate_max * dt
        return bank_now + xp.fmin(xp.fmax(cmd - bank_now, -step), step)

    def step(
        self, x: Any, y: Any, psi: Any, bank_now: Any, bank_cmd: Any, dt: float,
        xp: Namespace = NP, wind: Any = None,
    ) -> tuple[Any, Any, Any, Any]:
        """One exact step under a bank command; returns ``(x, y, ψ, φ)`` after ``dt``.
        ``wind`` ``(w_x, w_y)`` overrides the model's own :attr:`wind` for this step."""
        bank = self.applied_bank(bank_now, bank_cmd, dt, xp)
        x1, y1, psi1 = arc_step(x, y, psi, turn_rate(bank, self.speed, self.g, xp),
                                self.speed, dt, xp)
        w = self.wind if wind is None else wind
        if w is not None:  # still air adds nothing (not even 0.0: numbers stay bit-identical)
            x1, y1 = x1 + w[0] * dt, y1 + w[1] * dt
        return x1, y1, psi1, bank

    def step_array(self, state: np.ndarray, bank_cmd: np.ndarray, dt: float,
                   wind: Any = None) -> np.ndarray:
        """Numpy convenience: ``state`` (..., 4) rows ``(x, y, ψ, φ)`` → next states;
        ``wind`` (2,) or (..., 2) overrides the model's wind for this step."""
        w = None if wind is None else np.moveaxis(np.asarray(wind, float), -1, 0)
        x1, y1, psi1, bank = self.step(state[..., 0], state[..., 1], state[..., 2],
                                       state[..., 3], bank_cmd, dt, wind=w)
        return np.stack([x1, y1, wrap_angle(psi1), bank], axis=-1)


@dataclass(frozen=True)
class DubinsCar:
    """Off-road ground vehicle (thesis 3.2): bounded turn rate and speed range.

    State ``(x, y, θ, v)``. Controls ``(v_cmd, ω_cmd)`` are clipped to
    [speed_min, speed_max] and ±turn_rate_max, then integrated exactly over the step.
    """

    speed_min: float
    speed_max: float
    turn_rate_max: float

    def step(
        self, x: Any, y: Any, theta: Any, v_cmd: Any, omega_cmd: Any, dt: float,
        xp: Namespace = NP,
    ) -> tuple[Any, Any, Any, Any]:
        """One exact step; returns ``(x, y, θ, v)``."""
        v = xp.fmin(xp.fmax(v_cmd, self.speed_min), self.speed_max)
        omega = xp.fmin(xp.fmax(omega_cmd, -self.turn_rate_max), self.turn_rate_max)
        x1, y1, th1 = arc_step(x, y, theta, omega, v, dt, xp)
        return x1, y1, th1, v


@dataclass
class RoadVehicle:
    """On-road target (thesis 3.2): moves along the road graph's straight edges.

    ``choose(node, previous_node) -> next_node`` is called on reaching each node (the
    decision waypoints of thesis 5.4.2 are the nodes of degree ≥ 3). Mutable by design:
    it is the *state* of one simulated vehicle, owned by one target behaviour.
    """

    positions: np.ndarray  # (n_nodes, 2) road node coordinates
    node_from: int
    node_to: int
    s: float = 0.0  # distance travelled along the current edge, m

    @property
    def edge_length(self) -> float:
        return float(np.linalg.norm(self.positions[self.node_to] - self.positions[self.node_from]))

    @property
    def xy(self) -> np.ndarray:
        a, b = self.positions[self.node_from], self.positions[self.node_to]
        length = self.edge_length
        return a + (b - a) * (self.s / length if length > 0 else 0.0)

    @property
    def heading(self) -> float:
        d = self.positions[self.node_to] - self.positions[self.node_from]
        return float(np.arctan2(d[1], d[0]))

    def advance(self, distance: float, choose: Callable[[int, int], int]) -> None:
        """Drive ``distance`` metres, turning at nodes as ``choose`` decides."""
        remaining = float(distance)
        for _ in range(10_000):  # bounded: a step never crosses this many edges
            left = self.edge_length - self.s
            if remaining < left:
                self.s += remaining
                return
            remaining -= left
            nxt = choose(self.node_to, self.node_from)
            self.node_from, self.node_to, self.s = self.node_to, int(nxt), 0.0
        raise RuntimeError("RoadVehicle.advance crossed too many edges in one step")
