"""Predictive search planners of thesis 5.4.1: greedy and A* over bank-angle sequences.

Both optimise the path cost J_p = Σ_i w_i J_i^d (eq. 5.7, 5.8, 5.11–5.12, from
:mod:`mpctrack.costs.thesis`) over a horizon of N steps of δT, against the target positions a
predictor expects (:mod:`mpctrack.targets.prediction`, option ``predictor``), with the shared
:class:`~mpctrack.dynamics.models.DubinsAircraft` model. The first command of the best path passes
through the NFZ guard (overrides counted) and is flown for one decision period; then the
search starts again (receding horizon).

* ``greedy`` — D bank values, each held over the whole horizon (Fig. 5.7); the D paths
  are rolled out and costed in one vectorised pass.
* ``astar`` — A* over the tree of b bank values per step to depth N, with an imaginary end
  node joined to every leaf at zero cost (Fig. 5.8); see :func:`astar_search` for the
  admissible heuristic.

Each planner also offers ``plan(obs, partners)`` returning the whole :class:`Plan`, which
:mod:`mpctrack.planners.teams` uses to coordinate two UAVs (5.6).
"""

from __future__ import annotations

import dataclasses
import heapq
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from mpctrack.costs.thesis import CostOptions, Scene, depth_weights, overlap_cost, uav_stage_cost
from mpctrack.dynamics.models import arc_step, turn_rate
from mpctrack.dynamics.wind import ModelWind
from mpctrack.dynamics.xp import NP, wrap_angle
from mpctrack.interfaces import Decision, Observation
from mpctrack.planners.safety import GuardOptions, guarded, make_guard
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_planner
from mpctrack.targets.prediction import (
    PredictionOptions,
    PredictorName,
    known_predictors,
    make_predictor,
)

if TYPE_CHECKING:
    from mpctrack.dynamics.models import DubinsAircraft
    from mpctrack.interfaces import Context

StageFn = Callable[[np.ndarray, Any], np.ndarray]  # (states (..., 4), depth index) → J_i



# ------------------------------------------------------------------------- options
@dataclass(frozen=True)
class SearchOptions(GuardOptions):
    """What greedy and A* share (thesis 5.4.1); defaults are our choices."""

    horizon: int = option("N, steps in the horizon", ge=1, le=50, default=6)
    step_s: float = option("δT, time each bank is held, s", gt=0, default=2.0)
    predictor: PredictorName = option(
        "none | road-midpoint | road-path (ours) | offroad-greedy (5.4.2) | a registered "
        "predictor (mpctrack.problem.registry.register_predictor)", default="none")
    prediction: PredictionOptions = option("predictor settings", default_factory=PredictionOptions)
    cost: CostOptions = option("J_i^d weights (eq. 5.7)", default_factory=CostOptions)
    w_ov: float = option(
        "weight of the no-overlap term against partner plans (5.6; teams only)", ge=0, default=0.0)
    wind: Literal["ignored", "known", "estimated"] = option(
        "mean wind in the planner's own model: ignored (still air) | known (the "
        "formulation's mean wind) | estimated (from the UAV's ground track)", default="ignored")

    def __post_init__(self) -> None:
        if self.predictor not in known_predictors():
            raise ConfigValueError("predictor", f"unknown predictor {self.predictor!r} (known: "
                                                f"{', '.join(known_predictors())})")


@dataclass(frozen=True)
class GreedyOptions(SearchOptions):
    """Options of ``greedy`` (thesis 5.5.1: "around 40" bank values)."""

    bank_values: int = option("D, bank values in [−φmax, φmax]", ge=1, le=1001, default=41)


@dataclass(frozen=True)
class AStarOptions(SearchOptions):
    """Options of ``astar`` (thesis 5.5.1: branching "cropped to 6")."""

    branching: int = option("b, bank values per node", ge=1, le=101, default=6)
    heuristic: Literal["reach", "zero"] = option(
        "reach: admissible reachable-disc bound | zero: uniform-cost search", default="reach")
    max_expansions: int = option(
        "node budget; when hit the best complete path found is flown (counted as a "
        "fallback)",
        ge=1, default=20000)
    batch: int = option(
        "open nodes expanded per vectorised pass (1 = textbook A*; same optimum)", ge=1, le=4096,
        default=16)


@dataclass(frozen=True)
class Plan:
    """A planned path: first command (after the guard), the path and its diagnostics."""

    bank: float
    times: np.ndarray  # (N,) s after obs.t
    path: np.ndarray  # (N, 2) planned UAV positions
    cost: float
    info: dict[str, Any]


# ------------------------------------------------------------------------ rollouts
def bank_values(bank_max: float, n: int) -> np.ndarray:
    """``n`` banks evenly spread over [−φmax, φmax], ordered by |φ| (ties → straightest)."""
    b = np.linspace(-bank_max, bank_max, n) if n > 1 else np.zeros(1)
    return b[np.argsort(np.abs(b), kind="stable")]


def rollout(model: DubinsAircraft, state: np.ndarray, banks: np.ndarray,
            step_s: float) -> np.ndarray:
    """States after each step of bank sequences ``banks`` (P, N): (P, N, 4)."""
    p, n = banks.shape
    out = np.empty((p, n, 4))
    s = np.repeat(np.asarray(state, float)[None], p, axis=0)
    for i in range(n):
        s = model.step_array(s, banks[:, i], step_s)
        out[:, i] = s
    return out


def constant_bank_rollout(model: DubinsAircraft, state: np.ndarray, banks: np.ndarray, n: int,
                          step_s: float) -> np.ndarray:
    """States after each of ``n`` steps holding each bank of ``banks`` (D,): (D, N, 4).

    Without a bank-rate limit a constant bank is one exact arc, evaluated at all N times
    at once; with one, :func:`rollout` steps it.
    """
    if model.bank_rate_max is not None:
        return rollout(model, state, np.repeat(banks[:, None], n, axis=1), step_s)
    tau = step_s * np.arange(1, n + 1)[None, :]
    bank = np.clip(banks, -model.bank_max, model.bank_max)[:, None]
    omega = turn_rate(bank, model.speed, model.g)
    x, y, psi = arc_step(state[0], state[1], state[2], omega, model.speed, tau)
    if model.wind is not None:  # air-relative arc plus the drift
        x, y = x + model.wind[0] * tau, y + model.wind[1] * tau
    out = np.empty(np.broadcast_shapes(x.shape, bank.shape) + (4,))  # columns broadcast in
    out[..., 0], out[..., 1], out[..., 2], out[..., 3] = x, y, wrap_angle(psi), bank
    return out


def greedy_search(model: DubinsAircraft, state: np.ndarray, banks: np.ndarray, n: int,
                  step_s: float, stage: StageFn, weights: np.ndarray
                  ) -> tuple[int, np.ndarray, float]:
    """Constant-bank paths (Fig. 5.7): ``(index of the best bank, its states (N, 4), cost)``.

    All ``len(banks)`` paths are rolled out, then costed in one call of ``stage`` over
    the (D, N) grid; ties go to the earliest bank (order ``banks`` by |φ|).
    """
    states = constant_bank_rollout(model, state, banks, n, step_s)
    j = stage(states, np.arange(n)) @ weights
    best = int(np.argmin(j))
    return best, states[best], float(j[best])


def astar_search(model: DubinsAircraft, state: np.ndarray, banks: np.ndarray, n: int,
                 step_s: float, stage: StageFn, weights: np.ndarray,
                 heuristic: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 max_expansions: int = 20000, batch: int = 1
                 ) -> tuple[list[int], np.ndarray, float, int, str]:
    """A* over bank sequences (thesis 5.4.1 "Informed search", Fig. 5.8).

    The tree: the root is the current state; every node has ``len(banks)`` children, one
    per bank held for ``step_s``; an edge into a node at depth i costs w_i·J_i(node); the
    leaves (depth N) join an imaginary end node at zero cost, so the cheapest root → end
    path is the cheapest bank sequence. f = g + h; a leaf's f is its g (h = 0 at depth N).

    Optimality. ``heuristic(positions (B, 2), depths (B,))`` must be *admissible*: never
    above the cheapest cost from that node to the end. Then A* as a tree search (no state
    is reached twice) pops the end node at the optimal cost (Russell & Norvig; thesis
    5.4.1 asks for a heuristic "more optimistic than the actual cost"). The incumbent —
    the best leaf generated so far, seeded with the constant-bank paths of the same tree —
    prunes children whose f cannot beat it; that loses nothing because f lower-bounds
    every path through a node, and the search stops when no open node has f below the
    incumbent, which is then optimal. ``batch`` > 1 pops up to that many open nodes with
    f below the incumbent and expands them in one vectorised pass: the same optimum (the
    stopping rule is unchanged), perhaps a few more expansions, far less Python overhead.
    With ``max_expansions`` reached, the incumbent is returned with status ``"budget"``
    (no longer guaranteed optimal).

    Returns ``(bank indices (N,), states (N, 4), cost, expansions, status)``.
    """
    b = len(banks)
    # incumbent: the b constant-bank leaves of this very tree
    best_k, best_states, best_cost = greedy_search(model, state, banks, n, step_s, stage,
                                                   weights)
    best_seq: list[int] = [best_k] * n
    improved = False
    root_h = 0.0 if heuristic is None else float(heuristic(state[None, :2], np.zeros(1, int))[0])
    # node store (grown as needed); heap of (f, −depth, tie, node id)
    cap = 1024
    st = np.empty((cap, 4))
    g = np.empty(cap)
    depth = np.empty(cap, int)
    parent = np.empty(cap, int)
    via = np.empty(cap, int)
    st[0], g[0], depth[0], parent[0], via[0] = state, 0.0, 0, -1, -1
    size = 1
    heap: list[tuple[float, int, int]] = [(root_h, 0, 0)]
    expansions = 0
    status = "optimal"
    while heap and heap[0][0] < best_cost:
        if expansions >= max_expansions:
            status = "budget"
            break
        take = min(batch, max_expansions - expansions)
        nodes = []
        while heap and len(nodes) < take and heap[0][0] < best_cost:
            nodes.append(heapq.heappop(heap)[2])
        nodes_a = np.array(nodes)
        expansions += len(nodes)
        m = len(nodes)
        d = np.repeat(depth[nodes_a], b)  # (m·b,) depth index of the parents
        children = model.step_array(np.repeat(st[nodes_a], b, axis=0), np.tile(banks, m),
                                    step_s)
        g_child = np.repeat(g[nodes_a], b) + weights[d] * stage(children, d)
        leaf = d + 1 == n
        if leaf.any():  # leaves: joined to the end node at zero cost
            k = int(np.argmin(np.where(leaf, g_child, np.inf)))
            if g_child[k] < best_cost:
                best_cost = float(g_child[k])
                seq, node = [k % b], int(nodes_a[k // b])
                while node > 0:
                    seq.append(int(via[node]))
                    node = int(parent[node])
                best_seq = seq[::-1]
                improved = True
        inner = ~leaf
        h = np.zeros(len(d))
        if heuristic is not None and inner.any():
            h[inner] = heuristic(children[inner, :2], d[inner] + 1)
        f_child = g_child + h
        keep = np.flatnonzero(inner & (f_child < best_cost))
        if size + len(keep) > cap:
            cap = max(2 * cap, size + len(keep))
            st, g, depth, parent, via = (np.resize(a, (cap, *a.shape[1:])) for a in
                                         (st, g, depth, parent, via))
        ids = np.arange(size, size + len(keep))
        st[ids], g[ids], depth[ids] = children[keep], g_child[keep], d[keep] + 1
        parent[ids], via[ids] = nodes_a[keep // b], keep % b
        size += len(keep)
        for i, f in zip(ids.tolist(), f_child[keep].tolist(), strict=True):
            heapq.heappush(heap, (f, -int(depth[i]), i))
    if improved:
        best_states = rollout(model, state, banks[np.array(best_seq)][None], step_s)[0]
    return best_seq, best_states, float(best_cost), expansions, status


# ----------------------------------------------------------------------- heuristic
def reach_heuristic(opts: CostOptions, scene: Scene, targets: np.ndarray, weights: np.ndarray,
                    reach_step: float, partners: Sequence[np.ndarray] = (), w_ov: float = 0.0
                    ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """An admissible relaxed cost-to-go for A* (the "relaxed criteria" of 5.4.1).

    Relax the dynamics, keep the criteria: a UAV at p at depth d is, at depth j > d,
    somewhere in the disc of radius r = v·(j − d)·δT around p (it flies at speed v). Each
    term is bounded below over that disc — the target distance changes by at most r,
    an NFZ distance by at most r, and a shadow centre (eq. 5.4) by at most r/c1:

        J_e ≥ max(R_min − |p − t_j| − r, 0) + max(|p − t_j| − r − R_max + ε, 0)
        J_o ≥ Σ_i max(R_cr + R_i − |p − c_i| − r, 0)²
        J_sh ≥ Σ_i max(R_sh − |t_j − s_i(p)| − r/c1, 0)²,   J_f ≥ 0,
        J_ov ≥ ((1 + cos min(γ + asin(r/|p − t_j|), π))/2)²  (0 if r ≥ |p − t_j|),

    γ being the angle at the target between p and the partner's planned position (the
    bearing from the target to a point of the disc is within asin(r/|p − t_j|) of p's, and
    J_ov decreases with the angle). A sum of per-term minima never exceeds the minimum of
    the sum, so h = Σ_{j>d} w_j·(w_e·J_e,lb + w_o·J_o,lb + w_sh·J_sh,lb + w_ov·J_ov,lb) ≤
    the true cost-to-go. (The
    smooth hinge, when enabled, lies above the exact one, so the bound still holds.)
    The thesis's own heuristic — greedy on fewer criteria — is not admissible in general:
    a constant-bank path is one particular path, an upper bound, not a lower one.
    """
    n = len(weights)
    r_cr = scene.nfz_margin if opts.r_cr is None else opts.r_cr
    k_sh = (opts.c1 + 1.0) / opts.c1

    def h(pos: np.ndarray, d: np.ndarray) -> np.ndarray:
        d = np.asarray(d, int)
        j = np.arange(n)[None, :]  # (1, N) depth indices (0-based); those ≥ d remain
        ahead = (j >= d[:, None]).astype(float) * weights[None]  # (B, N) w_j or 0
        r = reach_step * np.maximum(j - d[:, None] + 1, 0)  # (B, N) reach radius
        p = pos[:, None, :]  # (B, 1, 2)
        dist = np.linalg.norm(p - targets[None], axis=2)  # (B, N)
        lb = opts.w_e * (np.maximum(opts.r_min - dist - r, 0.0)
                         + np.maximum(dist - r - opts.r_max + opts.eps, 0.0))
        if opts.w_track > 0:  # |d − d*| ≥ max(|dist − d*| − r, 0) over the disc
            lb = lb + opts.w_track * np.maximum(np.abs(dist - opts.track_distance) - r, 0.0)
        if opts.w_o > 0 and len(scene.nfz_radii):
            dc = np.linalg.norm(pos[:, None] - scene.nfz_centers[None], axis=2)  # (B, k)
            pen = np.maximum(r_cr + scene.nfz_radii[None, None] - dc[:, None, :]
                             - r[:, :, None], 0.0)
            lb = lb + opts.w_o * np.sum(pen * pen, axis=2)
        if opts.w_sh > 0 and len(scene.occ_radii):
            s = k_sh * scene.occ_centers[None] - pos[:, None] / opts.c1  # (B, k, 2)
            ds = np.linalg.norm(targets[None, :, None] - s[:, None], axis=3)  # (B, N, k)
            pen = np.maximum(opts.r_sh - ds - (r / opts.c1)[:, :, None], 0.0)
            lb = lb + opts.w_sh * np.sum(pen * pen, axis=2)
        if w_ov > 0:
            a = p - targets[None]  # (B, N, 2) target → this UAV
            na = np.linalg.norm(a, axis=2)
            spread = np.arcsin(np.minimum(r / np.maximum(na, 1e-12), 1.0))
            for q in partners:
                bq = q - targets  # (N, 2) target → partner
                cos = np.sum(a * bq[None], axis=2) / np.maximum(
                    na * np.linalg.norm(bq, axis=1)[None], 1e-12)
                gamma = np.minimum(np.arccos(np.clip(cos, -1.0, 1.0)) + spread, np.pi)
                c = np.where(r >= na, 0.0, 0.5 * (1.0 + np.cos(gamma)))
                lb = lb + w_ov * np.maximum(c * c - 1e-9, 0.0)
        return np.sum(lb * ahead, axis=1)

    return h


# ------------------------------------------------------------------------ planners
def resample_path(times: np.ndarray, src_t: np.ndarray, src_xy: np.ndarray) -> np.ndarray:
    """A partner path at our times (linear, held at its ends)."""
    return np.stack([np.interp(times, src_t, src_xy[:, 0]),
                     np.interp(times, src_t, src_xy[:, 1])], axis=1)


class SearchPlanner:
    """Common machinery of greedy and A*: prediction, costs, guard (see module doc)."""

    def __init__(self, ctx: Context, opts: SearchOptions) -> None:
        self.k = ctx.uav
        self.ac = ctx.aircraft[self.k]
        self.opts = opts
        self.scene = Scene.from_world(ctx.world)
        self.predictor = make_predictor(opts.predictor, ctx, opts.prediction)
        self.guard = make_guard(ctx, opts)
        self.wind = ModelWind(opts.wind, ctx.formulation.wind.mean, self.ac)
        self.model = self.ac  # the rollouts' model: the aircraft with the assumed wind
        cam = ctx.cameras[self.k].cfg
        self.pan = 0.0 if cam.kind == "poor-sideways" else cam.pan
        self.times = opts.step_s * np.arange(1, opts.horizon + 1)
        self.weights = depth_weights(opts.horizon, opts.cost.alpha)
        self.reach_step = self.ac.speed * opts.step_s

    def stage_fn(self, targets: np.ndarray, scene: Scene,
                 partners: Sequence[np.ndarray] = ()) -> StageFn:
        """J_i^d at depth index i against target ``targets[i]`` (+ no-overlap, 5.6)."""
        o, pan = self.opts, self.pan

        def stage(states: np.ndarray, i: Any) -> np.ndarray:
            tx, ty = targets[i, 0], targets[i, 1]  # i: an int or an array of depth indices
            x, y, psi = states[..., 0], states[..., 1], states[..., 2]
            j = uav_stage_cost(x, y, psi, tx, ty, scene, o.cost, pan)
            for q in partners:
                j = j + o.w_ov * overlap_cost(x, y, q[i, 0], q[i, 1], tx, ty)
            return j

        return stage

    def _search(self, state: np.ndarray, stage: StageFn, scene: Scene, targets: np.ndarray,
                partners: Sequence[np.ndarray]) -> tuple[float, np.ndarray, float, dict[str, Any]]:
        raise NotImplementedError

    def plan(self, obs: Observation, partners: Sequence[tuple[np.ndarray, np.ndarray]] = ()
             ) -> Plan:
        """Search from ``obs``; ``partners``: other UAVs' plans ``(times, path)`` (5.6)."""
        state = np.asarray(obs.uavs[self.k], float)
        targets = self.predictor.predict(obs, self.times)
        o = self.opts
        r_cr = self.scene.nfz_margin if o.cost.r_cr is None else o.cost.r_cr
        scene = self.scene.near(state[:2], self.reach_step * o.horizon, targets, r_cr,
                                o.cost.r_sh, o.cost.c1)
        paths = [resample_path(self.times, t, xy) for t, xy in partners] if o.w_ov > 0 else []
        stage = self.stage_fn(targets, scene, paths)
        w = self.wind.update(obs.t, state)
        self.model = self.ac if w is None else dataclasses.replace(self.ac, wind=w)
        bank, states, cost, info = self._search(state, stage, scene, targets, paths)
        bank, over = guarded(self.guard, state, bank)
        self.wind.commanded(bank)
        info = {**info, "cost": cost, "safety_overrides": over}
        return Plan(bank, self.times, states[:, :2], cost, info)

    def decide(self, obs: Observation) -> Decision:
        p = self.plan(obs)
        return Decision(p.bank, p.info)


class Greedy(SearchPlanner):
    """Greedy search, thesis 5.4.1 (Fig. 5.7)."""

    def __init__(self, ctx: Context, opts: GreedyOptions) -> None:
        super().__init__(ctx, opts)
        self.banks = bank_values(self.ac.bank_max, opts.bank_values)

    def _search(self, state, stage, scene, targets, partners):  # type: ignore[no-untyped-def]
        k, states, cost = greedy_search(self.model, state, self.banks, self.opts.horizon,
                                        self.opts.step_s, stage, self.weights)
        return float(self.banks[k]), states, cost, {"iterations": len(self.banks)}


class AStar(SearchPlanner):
    """A* search over bank sequences, thesis 5.4.1 (Fig. 5.8)."""

    def __init__(self, ctx: Context, opts: AStarOptions) -> None:
        super().__init__(ctx, opts)
        self.banks = bank_values(self.ac.bank_max, opts.branching)

    def _search(self, state, stage, scene, targets, partners):  # type: ignore[no-untyped-def]
        o: AStarOptions = self.opts  # type: ignore[assignment]
        h = None
        if o.heuristic == "reach":
            h = reach_heuristic(o.cost, scene, targets, self.weights, self.reach_step,
                                partners, o.w_ov)
        negative = [0.0]
        if o.cost.terms:  # user terms are checked where A* evaluates them (its bound needs ≥ 0)
            stage = _watch_terms(stage, targets, scene, o.cost.terms, negative)
        seq, states, cost, expanded, status = astar_search(
            self.model, state, self.banks, o.horizon, o.step_s, stage, self.weights, h,
            o.max_expansions, o.batch)
        info = {"iterations": expanded, "status": status,
                "fallbacks": int(status == "budget"),
                "cost_term_negative": int(negative[0] < 0)}
        if negative[0] < 0:
            info["status"] = "cost_term_negative"
        return float(self.banks[seq[0]]), states, cost, info


def _watch_terms(stage: StageFn, targets: np.ndarray, scene: Scene, terms: Any,
                 least: list[float]) -> StageFn:
    """``stage`` that also records in ``least[0]`` the least value any user cost term takes
    at the nodes it is evaluated on. A* is optimal only while every term is ≥ 0 (its
    heuristic bounds the thesis terms, eq. 5.7, from below), and the load-time check samples
    random points only: a term negative near the target passes it, so A* counts a decision
    where a term went negative as a ``cost_term_negative`` failure (its plan stands, its
    optimality does not)."""

    def watched(states: np.ndarray, i: Any) -> np.ndarray:
        tx, ty = targets[i, 0], targets[i, 1]
        x, y = states[..., 0], states[..., 1]
        for term in terms:
            if term.weight > 0:
                v = np.min(term.fn(NP, (x, y), (tx, ty), scene, term.params))
                least[0] = min(least[0], float(v))
        return stage(states, i)

    return watched


@register_planner("greedy", GreedyOptions)
def _greedy(ctx: Context, opts: GreedyOptions) -> Greedy:
    """Greedy search: D constant-bank paths, least J_p (thesis 5.4.1)."""
    return Greedy(ctx, opts)


@register_planner("astar", AStarOptions)
def _astar(ctx: Context, opts: AStarOptions) -> AStar:
    """A* over bank sequences with an admissible heuristic (thesis 5.4.1)."""
    return AStar(ctx, opts)
