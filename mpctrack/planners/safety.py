"""A no-fly-zone guard any planner can put in front of its bank command.

Thesis 3.3.1: "no autonomous drone should ever enter into such a zone"; Fig. 5.2: the
safety blanket R_cr is sized so that the UAV "can perform a 180°-turn when facing any
obstacle configuration". :class:`NFZGuard` makes that an invariant rather than a hope:
a command is accepted only if, after holding it for one decision period, the aircraft
can still enter a full-bank *escape circle* (left or right) that stays clear of every NFZ.
Because holding full bank along that circle is itself always an admissible next command,
a run that starts with a clear escape circle keeps one forever (recursive feasibility),
whatever the planner asks for. When the planner's command fails the check, the guard
picks the admissible bank closest to it and counts an override.

Rollouts use the shared :class:`~mpctrack.dynamics.models.DubinsAircraft` model (exact arcs); the
clearance is checked at sample points, and the bound is tightened by half the sample
spacing, so that a sampled clearance ≥ ``buffer + spacing/2`` proves a true clearance
≥ ``buffer`` between samples.

Planners put the guard in front of their command with :class:`GuardOptions` (their options
inherit it), :func:`make_guard` and :func:`guarded`.

In wind (``[wind]`` of the formulation) the guard assumes the stated worst case: the mean
wind ``w̄`` plus gusts of at most ``gust_max`` (the world clips its gusts to that bound).
Heading and bank do not depend on the wind, so the true position at time τ of a rollout is
the air-relative path plus ``w̄·τ`` plus a gust drift of norm ≤ ``gust_max·τ``: a sample
is accepted when its clearance exceeds the margin by ``gust_max·τ``, and the sample
spacing uses the worst-case ground speed v + |w̄| + gust_max. Without the recursive
guarantee of still air (an escape circle drifts downwind), this is a check over the
guard's horizon, re-made at every decision; tests/test_wind.py checks it in random worlds.
In a mean wind the escapes also include turning into the wind and holding that heading
(left or right about): an escape circle drifts |w̄|·T_loop downwind (about 100 m for a
15 m/s aircraft in 7 m/s), so near a zone downwind every circle fails, while the upwind
leg gains ground at v − |w̄| − gust_max (issue 17: without it a 15 m/s aircraft in 7 m/s
wind with 3 m/s gusts entered a zone by 37 m in a random world).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.problem.config import option
from mpctrack.world.world import World

if TYPE_CHECKING:
    from mpctrack.interfaces import Context


class NFZGuard:
    """Filter bank commands so that an escape circle always remains (see module doc)."""

    def __init__(self, world: World, aircraft: DubinsAircraft, hold: float, dt: float,
                 buffer: float = 2.0, n_candidates: int = 9,
                 wind: tuple[float, float] | None = None, gust_max: float = 0.0) -> None:
        self.world = world
        self.ac = aircraft if wind is None else dataclasses.replace(aircraft, wind=tuple(wind))
        self.gust_max = gust_max
        self.dt = dt
        self.n_hold = max(1, int(round(hold / dt)))
        self.buffer = buffer
        self.candidates = np.linspace(-aircraft.bank_max, aircraft.bank_max, n_candidates)
        v = aircraft.speed
        # reach of hold + transition + loop: no NFZ farther than this can matter
        t_roll = 0.0 if aircraft.bank_rate_max is None else \
            2 * aircraft.bank_max / aircraft.bank_rate_max
        self.reach = v * (hold + t_roll) + 2 * aircraft.rho_min + buffer + v * dt
        self.n_roll = int(math.ceil(t_roll / dt)) if t_roll else 0
        n_loop = 24
        self.loop_dt = 2 * math.pi / aircraft.omega_max / n_loop
        self.n_loop = n_loop
        if wind is not None or gust_max > 0:  # the stated worst-case wind and ground speed
            w = math.hypot(*(wind or (0.0, 0.0))) + gust_max
            horizon = hold + t_roll + dt + n_loop * self.loop_dt
            self.reach += w * horizon + gust_max * horizon
            v = v + w
        self.margin = buffer + 0.5 * max(v * dt, v * self.loop_dt * 1.0)
        # the heading into the mean wind, for the upwind escapes (None in still air)
        wx, wy = wind or (0.0, 0.0)
        self.upwind = math.atan2(-wy, -wx) if math.hypot(wx, wy) > 0 else None
        if self.upwind is not None:  # a straight upwind leg reaches past the circle's 2ρ
            self.reach += aircraft.speed * n_loop * self.loop_dt - 2 * aircraft.rho_min

    def _min_clearance(self, state: np.ndarray, hold_banks: np.ndarray) -> np.ndarray:
        """For each hold bank (c,), min clearance over hold then the best escape circle."""
        ac, dt = self.ac, self.dt
        c = len(hold_banks)
        s = np.repeat(state[None], c, axis=0)
        gust = self.gust_max  # clearance owed to the worst gust drift, per second ahead
        # the rollouts step one sample at a time; their clearances are taken in one call
        # per phase (the same numbers: each point's distance and the least over samples
        # are computed element by element either way)
        hold_xy, owed = [], []
        for j in range(self.n_hold):
            s = ac.step_array(s, hold_banks, dt)
            hold_xy.append(s[:, :2])
            owed.append(gust * (j + 1) * dt)
        worst_hold = self._least(hold_xy, owed)
        t_hold = self.n_hold * dt
        # both sides in one (2c,) batch, rows [:c] left (−φ_max), [c:] right (+φ_max): numpy
        # works element by element, so each row's numbers equal a one-side rollout's
        e = np.concatenate([s, s])
        cmd = np.repeat([-ac.bank_max, ac.bank_max], c)
        esc_xy, owed = [], []
        for j in range(self.n_roll):
            e = ac.step_array(e, cmd, dt)
            esc_xy.append(e[:, :2])
            owed.append(gust * (t_hold + (j + 1) * dt))
        t_roll = t_hold + self.n_roll * dt
        for j in range(self.n_loop):
            e = ac.step_array(e, cmd, self.loop_dt)
            esc_xy.append(e[:, :2])
            owed.append(gust * (t_roll + (j + 1) * self.loop_dt))
        worst = self._least(esc_xy, owed)
        best_escape = np.maximum(worst[:c], worst[c:])
        if self.upwind is not None:
            up = self._upwind_escape(np.concatenate([s, s]), np.repeat([-1.0, 1.0], c), t_hold)
            best_escape = np.maximum(best_escape, np.maximum(up[:c], up[c:]))
        return np.minimum(worst_hold, best_escape)

    def _least(self, xy: list[np.ndarray], owed: list[float]) -> np.ndarray:
        """min over samples j of clearance(xy[j]) − owed[j], per row (every phase has a
        sample: n_hold ≥ 1, n_loop = 24)."""
        clear = self.world.nfz_clearance(np.stack(xy)) - np.array(owed)[:, None]
        return clear.min(axis=0)

    def _upwind_escape(self, s: np.ndarray, side: np.ndarray, t_hold: float) -> np.ndarray:
        """Min clearance of the escape that rolls to ``side``·φ_max (one side ±1 per row),
        turns that way until it heads into the mean wind, then holds that heading (a bank
        that nulls the heading error within one sample), over the same time as the circle
        escapes."""
        ac, dt, gust = self.ac, self.dt, self.gust_max
        e = s.copy()
        turning = np.ones(len(s), bool)
        t = t_hold
        steps = [dt] * self.n_roll + [self.loop_dt] * self.n_loop
        xy, owed = [], []
        for h in steps:
            err = np.remainder(self.upwind - e[:, 2] + math.pi, 2 * math.pi) - math.pi
            # done turning once the heading error is within one sample's full-bank turn
            turning &= np.abs(err) > ac.omega_max * h
            # ψ̇ = −(g/v)·tan φ (eq. 2.3): the bank that turns by err in one sample
            hold = np.clip(np.arctan(-ac.speed * err / (h * ac.g)), -ac.bank_max, ac.bank_max)
            e = ac.step_array(e, np.where(turning, side * ac.bank_max, hold), h)
            t += h
            xy.append(e[:, :2])
            owed.append(gust * t)
        return self._least(xy, owed)

    def filter(self, state: np.ndarray, bank_cmd: float) -> tuple[float, bool]:
        """The command to fly and whether it differs from ``bank_cmd``."""
        bank_cmd = float(np.clip(bank_cmd, -self.ac.bank_max, self.ac.bank_max))
        if not self.world.has_nfz:
            return bank_cmd, False
        if float(self.world.nfz_clearance(state[:2])) > self.reach + self.margin:
            return bank_cmd, False
        order = np.argsort(np.abs(self.candidates - bank_cmd), kind="stable")
        banks = np.concatenate([[bank_cmd], self.candidates[order]])
        clear = self._min_clearance(np.asarray(state, float), banks)
        ok = np.flatnonzero(clear >= self.margin)
        if len(ok):
            k = int(ok[0])
            return float(banks[k]), k != 0
        return float(banks[int(np.argmax(clear))]), True


@dataclass(frozen=True)
class GuardOptions:
    """NFZ guard settings shared by reactive planners."""

    guard: bool = option("filter commands through NFZGuard", default=True)
    guard_buffer: float = option("guard clearance, m", ge=0, default=2.0)


def guard_wind(wind_cfg: Any) -> dict[str, Any]:
    """The guard's stated worst-case wind from the formulation's ``[wind]`` table: keyword
    arguments ``wind`` (mean, or None in still air) and ``gust_max`` of :class:`NFZGuard`."""
    if wind_cfg is None or not wind_cfg.active:
        return {}
    return {"wind": wind_cfg.mean, "gust_max": wind_cfg.gust_max if wind_cfg.turbulence else 0.0}


def make_guard(ctx: Context, opts: GuardOptions, uav: int | None = None) -> NFZGuard | None:
    """The NFZ guard for one UAV of ``ctx`` (None when disabled), assuming the
    formulation's stated worst-case wind (:func:`guard_wind`)."""
    if not opts.guard:
        return None
    k = ctx.uav if uav is None else uav
    return NFZGuard(ctx.world, ctx.aircraft[k], ctx.decision_period, ctx.dt, opts.guard_buffer,
                    **guard_wind(getattr(ctx.formulation, "wind", None)))


def guarded(guard: NFZGuard | None, state: np.ndarray, bank: float) -> tuple[float, int]:
    """Apply the guard if any: ``(bank, overrides)``."""
    if guard is None:
        return float(bank), 0
    bank, overridden = guard.filter(state, bank)
    return bank, int(overridden)
