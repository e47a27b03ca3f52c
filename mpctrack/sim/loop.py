"""The closed loop shared by every planner (docs/architecture.md, "One run").

Each tick of ``dt``: (1) sense — camera capture zone ∧ exact line of sight, per UAV, the
team seeing the target if any UAV does (eq. 5.17); (2) the target acts; (3) every
planner decides (every ``decide_every`` ticks; wall time recorded); (4) UAVs and target
advance on their exact arcs; (5) the preallocated log records the tick. The minimum NFZ
clearance is taken along each flown arc (sampled every ≤ 0.5 m), not only at the ticks.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mpctrack.dynamics.models import DubinsAircraft, arc_step, turn_rate
from mpctrack.interfaces import Decision, Observation
from mpctrack.planners.safety import NFZGuard, guard_wind
from mpctrack.problem.config import to_plain
from mpctrack.problem.schema import Formulation, PlannerSpec
from mpctrack.sim.build import aircraft_of, built, cameras_of, make_planners, make_target
from mpctrack.sim.metrics import compute_metrics, estimation_metrics, team_metrics
from mpctrack.sim.perception import Perception, extra_streams, make_wind

# summed from Decision.info: answer_violations, a solver answer that failed the MPC core's
# check (bounds, dynamics, NFZ); cost_term_negative, a user cost term < 0 at a node A* evaluated
COUNTERS = ("solver_failures", "fallbacks", "safety_overrides", "answer_violations",
            "cost_term_negative")
ARC_SAMPLE_M = 0.5  # clearance sample spacing along flown arcs, m
ARC_CHUNK = 2048  # arcs per batch of _arc_clearances (memory bound)


@dataclass
class Log:
    """Per-tick arrays of one run (preallocated; K ticks, n UAVs, D decisions)."""

    t: np.ndarray  # (K,)
    uav: np.ndarray  # (K, n, 4) x, y, ψ, φ at the start of the tick
    target: np.ndarray  # (K, 4) x, y, θ, v
    visible: np.ndarray  # (K, n) bool
    team_visible: np.ndarray  # (K,) bool
    bank_cmd: np.ndarray  # (K, n)
    clearance: np.ndarray  # (K, n) min NFZ clearance over the tick's arc, m
    seen_xy: np.ndarray  # (K, 2) last seen target position known to the planners
    decision_t: np.ndarray  # (D,)
    decision_ms: np.ndarray  # (D,) wall time of each planner call
    decision_iter: np.ndarray  # (D,) solver iterations when reported, else NaN
    decision_cost: np.ndarray  # (D,) planner's optimal cost when reported, else NaN
    # None only in logs read back from files saved before they existed
    detected: np.ndarray | None = None  # (K,) bool: the planners were told "seen"
    est_xy: np.ndarray | None = None  # (K, 2) the estimate of the target position now
    wind: np.ndarray | None = None  # (K, n, 2) wind flown through (0 in still air)
    # (K, n) ground distance to the nearest occluder, m (thesis-reading V_is flags, 5.5.1)
    obstacle_clearance: np.ndarray | None = None

    @classmethod
    def allocate(cls, k: int, n: int, d: int) -> Log:
        return cls(
            t=np.zeros(k), uav=np.zeros((k, n, 4)), target=np.zeros((k, 4)),
            visible=np.zeros((k, n), bool), team_visible=np.zeros(k, bool),
            bank_cmd=np.zeros((k, n)), clearance=np.full((k, n), np.inf),
            obstacle_clearance=np.full((k, n), np.inf),
            seen_xy=np.zeros((k, 2)), decision_t=np.zeros(d), decision_ms=np.zeros(d),
            decision_iter=np.full(d, np.nan), decision_cost=np.full(d, np.nan),
            detected=np.zeros(k, bool), est_xy=np.zeros((k, 2)), wind=np.zeros((k, n, 2)),
        )

    def truncate(self, d: int) -> None:
        for name in ("decision_t", "decision_ms", "decision_iter", "decision_cost"):
            setattr(self, name, getattr(self, name)[:d])

    def to_frame(self, decisions: bool = False) -> Any:
        """A pandas DataFrame of the log. Ticks (default): one row per tick and UAV —
        ``t`` s, ``uav`` index, its state ``x``, ``y`` m, ``psi`` rad (counter-clockwise
        from +x), ``phi`` rad (bank, > 0 turns right, eq. 2.3), ``bank_cmd`` rad,
        ``visible`` (this UAV sees the target), ``clearance`` m (least NFZ clearance over
        the tick's arc, inf without NFZs), then the tick's ``team_visible``, the target's
        ``target_x``, ``target_y`` m, ``target_theta`` rad, ``target_v`` m/s and the
        planners' last sighting ``seen_x``, ``seen_y`` m. ``decisions=True``: one row per
        planner call — ``t``, ``ms`` (wall time), ``iterations``, ``cost`` (NaN when not
        reported)."""
        import pandas as pd

        if decisions:
            return pd.DataFrame({"t": self.decision_t, "ms": self.decision_ms,
                                 "iterations": self.decision_iter, "cost": self.decision_cost})
        k, n = self.visible.shape
        tick = np.repeat(np.arange(k), n)
        cols: dict[str, Any] = {"t": self.t[tick], "uav": np.tile(np.arange(n), k)}
        for j, name in enumerate(("x", "y", "psi", "phi")):
            cols[name] = self.uav[:, :, j].ravel()
        cols |= {"bank_cmd": self.bank_cmd.ravel(), "visible": self.visible.ravel(),
                 "clearance": self.clearance.ravel(), "team_visible": self.team_visible[tick]}
        for j, name in enumerate(("target_x", "target_y", "target_theta", "target_v")):
            cols[name] = self.target[tick, j]
        cols |= {"seen_x": self.seen_xy[tick, 0], "seen_y": self.seen_xy[tick, 1]}
        return pd.DataFrame(cols)


@dataclass
class RunResult:
    """A finished run: its log, its metrics and what produced them."""

    formulation: Formulation
    planner: PlannerSpec
    seed: int
    log: Log
    metrics: dict[str, Any]
    statuses: dict[str, int] = field(default_factory=dict)

    def record(self) -> dict[str, Any]:
        """The JSON-lines record of this run (the public contract in README.md)."""
        return {
            "formulation": self.formulation.name,
            "formulation_hash": self.formulation.content_hash,
            "formulation_path": self.formulation.path,
            "planner": self.planner.name,
            "kind": self.planner.kind,
            "options": to_plain(self.planner.options),
            "seed": self.seed,
            "duration_s": self.formulation.sim.duration,
            "guard": self.formulation.sim.guard,
            **({} if self.formulation.sim.guard else {"unsafe": True}),
            "metrics": self.metrics,
            "statuses": self.statuses,
        }


def _guards(form: Formulation, aircraft: tuple[DubinsAircraft, ...]) -> list[NFZGuard]:
    """One simulator-level NFZ guard per UAV (none when ``sim.guard`` is off): the command
    a planner returns is held for one decision period, so the guard checks that hold
    (thesis 3.3.1, "no autonomous drone should ever enter into such a zone")."""
    if not form.sim.guard:
        return []
    hold = form.sim.dt * form.sim.decide_every
    return [NFZGuard(form.world, ac, hold, form.sim.dt, form.sim.guard_buffer,
                     **guard_wind(form.wind)) for ac in aircraft]


def _streams(seed: int, n_uav: int) -> list[np.random.Generator]:
    """Independent generators: [target, spare, planner for UAV 0, …] from the run seed."""
    seqs = np.random.SeedSequence(int(seed)).spawn(2 + n_uav)
    return [np.random.default_rng(s) for s in seqs]


def _as_banks(decision: Decision, idx: tuple[int, ...]) -> np.ndarray:
    bank = np.atleast_1d(np.asarray(decision.bank, dtype=float))
    if bank.shape != (len(idx),):
        raise ValueError(f"planner returned bank of shape {bank.shape} for {len(idx)} UAV(s)")
    return bank


def _arc_clearances(world: Any, uav: np.ndarray, banks: np.ndarray,
                    aircraft: tuple[DubinsAircraft, ...], dt: float,
                    wind: np.ndarray | None = None) -> np.ndarray:
    """Least NFZ clearance along every flown arc (K, n): ``uav`` (K, n, 4) the states at
    the start of each tick, ``banks`` (K, n) the banks held over it, ``wind`` (K, n, 2).

    Each arc is sampled every ≤ ``ARC_SAMPLE_M`` of its ground path; the simulator calls
    this once after the loop (no decision reads a clearance) with the ticks of one sample
    count in (K', m + 1) batches: numpy computes each sample element by element, so the
    numbers are those of one arc at a time."""
    k_steps, n = banks.shape
    out = np.empty((k_steps, n))
    for i, ac in enumerate(aircraft):
        speed = (np.full(k_steps, ac.speed) if wind is None else
                 ac.speed + np.hypot(wind[:, i, 0], wind[:, i, 1]))
        counts = np.maximum(1, np.ceil(speed * dt / ARC_SAMPLE_M)).astype(int)
        for m in np.unique(counts):
            ticks = np.flatnonzero(counts == m)
            frac = np.linspace(0.0, 1.0, m + 1)
            tau = dt * frac
            for lo in range(0, len(ticks), ARC_CHUNK):
                sel = ticks[lo:lo + ARC_CHUNK]
                s = uav[sel, i]
                omega = turn_rate(banks[sel, i], ac.speed, ac.g)[:, None]
                x, y, _ = arc_step(s[:, 0, None], s[:, 1, None], s[:, 2, None], omega,
                                   ac.speed, tau[None, :])
                if wind is not None:  # air-relative arc plus the drift
                    x = x + wind[sel, i, 0, None] * dt * frac
                    y = y + wind[sel, i, 1, None] * dt * frac
                out[sel, i] = world.nfz_clearance(np.stack([x, y], axis=-1)).min(axis=1)
    return out


def simulate(formulation: Formulation, planner: str | PlannerSpec | None = None, seed: int = 0,
             duration: float | None = None) -> RunResult:
    """Run one closed-loop simulation; see the module docstring.

    ``planner`` names a variant of the formulation or a registered planner (default: the
    formulation's ``planner``); ``duration`` overrides ``sim.duration``.
    """
    form = built(formulation if duration is None else formulation.with_duration(duration))
    spec = planner if isinstance(planner, PlannerSpec) else form.planner_spec(planner)
    world = form.world
    n = len(form.uavs)
    dt, every = form.sim.dt, form.sim.decide_every
    k_steps = form.n_steps
    rngs = _streams(seed, n)
    aircraft = aircraft_of(form)
    cameras = cameras_of(form)
    altitude = np.array([u.altitude for u in form.uavs])
    target = make_target(form, rngs[0])
    planners = make_planners(form, spec, rngs)
    guards = _guards(form, aircraft)
    wind_rng, detect_rng = extra_streams(seed, n)
    wind = make_wind(form, aircraft, wind_rng)
    perception = (None if form.detection.estimator == "full" else
                  Perception(form, cameras, target.state, detect_rng))

    states = np.array([[*u.position, u.heading, u.bank] for u in form.uavs], dtype=float)
    bank_cmd = states[:, 3].copy()
    seen = target.state.copy()
    seen_t = 0.0
    log = Log.allocate(k_steps, n, len(planners) * (k_steps // every + 1))
    counters: Counter[str] = Counter()
    statuses: Counter[str] = Counter()
    d = 0
    has_nfz = world.has_nfz
    flown = np.zeros((k_steps, n))  # the bank held over each tick
    has_occluders = world.n_occluders > 0
    observers = np.empty((n, 3))
    observers[:, 2] = altitude
    wall0 = time.perf_counter()
    for k in range(k_steps):
        t = k * dt
        tstate = target.state
        # 1 sense
        vis = np.array([cam.sees(states[i], altitude[i], tstate[:2]) for i, cam in
                        enumerate(cameras)], dtype=bool)
        if has_occluders and vis.any():  # the line of sight of the UAVs whose camera sees
            observers[:, :2] = states[:, :2]
            vis[vis] = world.line_of_sight(observers[vis], tstate[None, :2])
        team = bool(vis.any())
        if perception is None:  # full information (the thesis's assumption, 5.1)
            told_vis, told = vis, team
            if team:
                seen, seen_t = tstate.copy(), t
        else:  # noisy detections through the estimator
            told_vis, told, seen, seen_t = perception.sense(t, states[:, :2], vis, tstate[:2])
        # 2 target acts
        target.act(t, states.copy())
        # 3 decide
        if k % every == 0:
            obs = Observation(t, states.copy(), told_vis.copy(), told, seen[:2].copy(),
                              float(seen[2]), float(seen[3]), seen_t)
            for pl, idx in planners:
                t0 = time.perf_counter()
                dec = pl.decide(obs)
                log.decision_ms[d] = (time.perf_counter() - t0) * 1e3
                log.decision_t[d] = t
                bank_cmd[list(idx)] = _as_banks(dec, idx)
                info = dec.info
                for key in COUNTERS:
                    counters[key] += int(info.get(key, 0))
                if "status" in info:
                    statuses[str(info["status"])] += 1
                if "iterations" in info:
                    log.decision_iter[d] = float(info["iterations"])
                if "cost" in info:
                    log.decision_cost[d] = float(info["cost"])
                d += 1
            # 3b safety by construction: every command passes the simulator's NFZ guard
            # (an override is counted when the flown bank differs from the command clipped
            # to ±φmax; where no candidate is clear the guard keeps the clearest one, which
            # may be the command itself)
            for i, guard in enumerate(guards):
                asked = float(np.clip(bank_cmd[i], -aircraft[i].bank_max, aircraft[i].bank_max))
                bank_cmd[i], _ = guard.filter(states[i], bank_cmd[i])
                counters["guard_overrides"] += int(bank_cmd[i] != asked)
        # 4 advance
        applied = np.array([ac.applied_bank(states[i, 3], bank_cmd[i], dt)
                            for i, ac in enumerate(aircraft)])
        w = None if wind is None else wind.sample(states)
        flown[k] = applied  # the arcs' clearances are taken after the loop
        log.t[k] = t
        log.uav[k] = states
        log.target[k] = tstate
        log.visible[k] = vis
        log.team_visible[k] = team
        log.bank_cmd[k] = bank_cmd
        log.seen_xy[k] = seen[:2]
        log.detected[k] = told
        log.est_xy[k] = seen[:2] if perception is None else perception.current()
        if w is not None:
            log.wind[k] = w
        for i, ac in enumerate(aircraft):
            states[i] = ac.step_array(states[i], bank_cmd[i], dt, None if w is None else w[i])
        target.advance(dt)
    # 4b the least NFZ clearance along each flown arc, and the occluder clearance at
    # each tick (the V_is flags, 5.5.1), from the logged states: all ticks at once
    if has_nfz:
        log.clearance[:] = _arc_clearances(world, log.uav, flown, aircraft, dt,
                                           None if wind is None else log.wind)
    if has_occluders and log.obstacle_clearance is not None:
        for lo in range(0, k_steps, ARC_CHUNK):
            log.obstacle_clearance[lo:lo + ARC_CHUNK] = world.occluder_clearance(
                log.uav[lo:lo + ARC_CHUNK, :, :2])
    wall = time.perf_counter() - wall0
    log.truncate(d)
    metrics = compute_metrics(log.team_visible, log.clearance, log.decision_ms, dt,
                              form.flag_margin, wall,
                              {c: counters[c] for c in (*COUNTERS, "guard_overrides")},
                              obstacle_clearance=log.obstacle_clearance)
    metrics.update(estimation_metrics(log.team_visible, log.detected, log.est_xy,
                                      log.target[:, :2], dt, form.detection.loss_after))
    metrics.update(team_metrics(log.visible, log.uav[:, :, :2], log.target[:, :2], dt))
    metrics["wall_s"] = wall
    return RunResult(form, spec, int(seed), log, metrics, dict(sorted(statuses.items())))


def replace_options(spec: PlannerSpec, **changes: Any) -> PlannerSpec:
    """A planner variant with some options changed (for sweeps from Python)."""
    return PlannerSpec(spec.name, spec.kind, dataclasses.replace(spec.options, **changes))
