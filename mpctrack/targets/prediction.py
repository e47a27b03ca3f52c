"""Target prediction of thesis 5.4.2: what the UAV expects the target to do.

A predictor turns an :class:`~mpctrack.interfaces.Observation` (last sighting of the
target, all UAV states) into the target positions the planner costs its candidate paths
against: ``predict(obs, times) -> (N, 2)``, ``times`` (N,) seconds after ``obs.t``.

* ``none`` (:class:`LastSeen`) — "no knowledge exists apart from its current (estimated)
  position": the last seen position at every step;

Dead reckoning (option ``dead_reckon``, ours). The thesis's UAV was given "the actual
target position" (5.5.1); ours only knows the last sighting (docs/architecture.md), so a target lost
behind an obstacle may never be found again if the sighting is used as is. With
``dead_reckon`` the predictors first estimate where a hidden target is now from its last
seen velocity — straight on for ``none``, along the roads for the road predictors (the
off-road greedy prediction always ages its sighting).
* ``road-midpoint`` (:class:`RoadMidpoint`) — midpoint rendez-vous with waypoint
  switching (Fig. 5.9): the point halfway between the target and its following waypoint;
  when the target comes within a margin of that waypoint the next one is fetched, chosen
  at decision waypoints by the stealthy rule the target is assumed to follow (eq. 5.13,
  the "game-theoretically rational player" of 5.4.2). No speed estimate is needed;
* ``road-path`` (:class:`RoadPath`, ours) — the target driven on along the roads at its
  last seen speed, turning as eq. (5.13) assumes: a position for every step;
* ``offroad-greedy`` (:class:`OffroadGreedy`) — the off-road target predicted "using the
  same greedy iteration mechanism as the UAV" on its own cost J_i^t (eq. 5.9) over M
  steps (5.4.2 III, 5.4.3).

The two target models — :func:`stealthy_choice` and :func:`target_greedy` — are also what
the evasive targets of :mod:`mpctrack.targets.evasive` do: the rational-player assumption.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import networkx as nx
import numpy as np

from mpctrack.costs.thesis import Scene, TargetCostOptions, target_stage_cost
from mpctrack.dynamics.models import DubinsCar, RoadVehicle, arc_step
from mpctrack.problem import registry
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.world.geometry import point_segment_distance

if TYPE_CHECKING:
    from mpctrack.interfaces import Context, Observation

PREDICTORS = ("none", "road-midpoint", "road-path", "offroad-greedy")
PredictorName = str  # one of known_predictors(): PREDICTORS or a registered one



@dataclass(frozen=True)
class PredictionOptions:
    """Settings of the predictors (the search planners' ``[...prediction]`` table).

    The thesis gives no numbers; the defaults are our choices.
    """

    waypoint_margin: float = option(
        "road-midpoint: switch waypoint when the target is this close to it, m", gt=0, default=15.0)
    waypoint_spacing: float | None = option(
        "road-midpoint: the roads discretised into waypoints this far apart, m (None: the "
        "graph nodes only)",
        gt=0, default=50.0)
    dead_reckon: bool = option(
        "while the target is hidden, estimate where it is now from the sighting and its "
        "velocity: along the roads (road predictors), straight on (none) (ours; false = "
        "the thesis)",
        default=False)
    dead_reckon_s: float | None = option(
        "dead reckoning stops this long after the sighting, s (default: never)", gt=0, default=None)
    lookahead_m: float | None = option(
        "stealthy rule: compare UAV distances to the point this far along each onward road "
        "(default: the next waypoint itself, eq. 5.13)",
        gt=0, default=None)
    steps: int = option("offroad-greedy: M, prediction steps", ge=1, le=1000, default=10)
    step_s: float = option("offroad-greedy: step δT, s", gt=0, default=1.0)
    turn_values: int = option(
        "offroad-greedy: D_t, turn-rate values tried", ge=1, le=1001, default=9)
    target_cost: TargetCostOptions = option(
        "J_i^t weights the UAV assumes for the target (eq. 5.9)", default_factory=TargetCostOptions)


class Predictor(Protocol):
    """Predicted target positions ``(N, 2)`` at ``obs.t + times``."""

    def predict(self, obs: Observation, times: np.ndarray) -> np.ndarray: ...


# ------------------------------------------------------------------- target models
def stealthy_choice(candidates: list[int], points: np.ndarray, uav_xy: np.ndarray) -> int:
    """Stealthy navigation, eq. (5.13): the onward road most distant from the UAV(s).

    ``points`` (c, 2): where each candidate road is judged (its next waypoint, or a point
    along it); ``uav_xy`` (n, 2). With several UAVs the distance is to the nearest one.
    Ties go to the first candidate.
    """
    d = np.linalg.norm(points[:, None, :] - np.asarray(uav_xy, float)[None, :, :2], axis=2)
    return candidates[int(np.argmax(d.min(axis=1)))]


def road_points(pos: np.ndarray, node: int, candidates: list[int],
                lookahead: float | None) -> np.ndarray:
    """The point of each onward road from ``node`` at which eq. (5.13) judges it."""
    ends = pos[candidates]
    if lookahead is None:
        return ends
    vec = ends - pos[node]
    length = np.linalg.norm(vec, axis=1, keepdims=True)
    return pos[node] + vec * np.minimum(1.0, lookahead / np.maximum(length, 1e-9))


def target_greedy(state: np.ndarray, uav_xy: np.ndarray, scene: Scene,
                  cost: TargetCostOptions, model: DubinsCar, steps: int, step_s: float,
                  turn_values: int) -> tuple[float, np.ndarray, float]:
    """Greedy on the target cost J_i^t (eq. 5.9–5.10, 5.4.2 III).

    Tries ``turn_values`` turn rates in [−θ̇max, θ̇max], each held over ``steps`` steps of
    ``step_s`` at the state's speed, costs all paths in one pass and returns
    ``(turn rate, path (steps, 2), cost)`` of the cheapest (ties: the straightest).
    With several UAVs the target hides from the nearest one (our choice: the thesis's
    evader faces one UAV; hiding from a far one that cannot see it anyway is pointless).
    """
    x, y, th, v = (float(s) for s in state)
    uav_xy = np.asarray(uav_xy, float).reshape(-1, 2)
    uav_xy = uav_xy[[int(np.argmin(np.hypot(uav_xy[:, 0] - x, uav_xy[:, 1] - y)))]]
    omegas = np.linspace(-model.turn_rate_max, model.turn_rate_max, turn_values)
    omegas = omegas[np.argsort(np.abs(omegas), kind="stable")]
    tau = step_s * np.arange(1, steps + 1)
    # exact arcs, all candidates × all steps at once: (D, M)
    px, py, pth = arc_step(x, y, th, omegas[:, None], v, tau[None, :])
    prev = np.concatenate([np.full((len(omegas), 1), th), pth[:, :-1]], axis=1)
    j = target_stage_cost(px, py, pth, prev, uav_xy, scene, cost)
    total = j.sum(axis=1)
    best = int(np.argmin(total))
    return float(omegas[best]), np.stack([px[best], py[best]], axis=1), float(total[best])


# -------------------------------------------------------------------- predictors
class LastSeen:
    """No prediction: the target's current (estimated) position at every step (5.4.2 I).

    The estimate is the last sighting; with ``dead_reckon`` (ours) a stale sighting is
    first moved straight on at its last seen velocity for the time since it was seen,
    kept inside the world ``bounds`` (the target cannot leave them).
    """

    def __init__(self, dead_reckon: bool = False, bounds: np.ndarray | None = None,
                 max_age: float | None = None) -> None:
        self.dead_reckon = dead_reckon
        self.bounds = None if bounds is None else np.asarray(bounds, float)
        self.max_age = np.inf if max_age is None else max_age

    def predict(self, obs: Observation, times: np.ndarray) -> np.ndarray:
        xy = np.asarray(obs.target_xy, float)
        if self.dead_reckon and obs.target_age > 0:
            xy = xy + obs.target_velocity * min(obs.target_age, self.max_age)
            if self.bounds is not None:
                xy = np.clip(xy, self.bounds[:2], self.bounds[2:])
        return np.tile(xy, (len(times), 1))


class RoadModel:
    """The road network as the UAV sees it: where the target is, where it will turn.

    :meth:`locate` places a sighting on the edge that best matches its position and
    heading; :meth:`choose` is the target's assumed rule at a node — the single onward road
    at a simple waypoint, the stealthy choice (eq. 5.13) at a decision waypoint; choices
    are remembered until the target is seen on another edge, so a prediction does not
    flip-flop as the UAV moves.
    """

    def __init__(self, graph: nx.Graph, pos: np.ndarray, lookahead: float | None = None
                 ) -> None:
        self.graph = graph
        self.pos = np.asarray(pos, float)
        self.lookahead = lookahead
        edges = np.array(sorted((min(a, b), max(a, b)) for a, b in graph.edges()), int)
        self.edges = edges
        self.seg_a, self.seg_b = self.pos[edges[:, 0]], self.pos[edges[:, 1]]
        self._choices: dict[tuple[int, int], int] = {}
        self._edge: tuple[int, int] | None = None

    def locate(self, xy: np.ndarray, heading: float) -> tuple[int, int, float]:
        """``(previous, forward, metres along)`` of the edge the target drives along.

        Distance to the edge plus a heading-mismatch penalty (which settles the tie at a
        node, where every incident edge is at distance 0).
        """
        xy = np.asarray(xy, float)
        d = point_segment_distance(xy, self.seg_a, self.seg_b)
        vec = self.seg_b - self.seg_a
        cos = np.cos(np.arctan2(vec[:, 1], vec[:, 0]) - heading)
        k = int(np.argmin(d + 10.0 * (1.0 - np.abs(cos))))
        a, b = (int(n) for n in self.edges[k])
        prev, fwd = (a, b) if cos[k] >= 0 else (b, a)
        if self._edge != (prev, fwd):  # seen on another edge: forget the old guesses
            self._edge, self._choices = (prev, fwd), {}
        e = self.pos[fwd] - self.pos[prev]
        length = float(np.linalg.norm(e))
        along = float(np.clip(np.dot(xy - self.pos[prev], e) / max(length, 1e-9), 0, length))
        return prev, fwd, along

    def choose(self, node: int, previous: int, uav_xy: np.ndarray) -> int:
        """The road the target is assumed to take at ``node`` coming from ``previous``."""
        nbrs = sorted(self.graph.neighbors(node))
        onward = [n for n in nbrs if n != previous] or nbrs
        if len(onward) == 1:
            return onward[0]
        key = (node, previous)
        if key not in self._choices:
            pts = road_points(self.pos, node, onward, self.lookahead)
            self._choices[key] = stealthy_choice(onward, pts, uav_xy)
        return self._choices[key]

    def vehicle(self, obs: Observation) -> RoadVehicle:
        """A road vehicle at the sighting of ``obs``."""
        prev, fwd, along = self.locate(obs.target_xy, obs.target_heading)
        return RoadVehicle(self.pos, prev, fwd, along)


class RoadMidpoint:
    """Midpoint rendez-vous on the road graph with waypoint switching (Fig. 5.9).

    The road network "is known a priori and can be discretized in a series of waypoints"
    (5.4.2 II): every ``spacing`` metres along each road, plus the graph nodes. The
    target's following waypoint is the first one ahead of it by more than ``margin``
    ("when the target gets closer than a certain margin distance from a waypoint", the
    next one is fetched); past the end of its road it lies on the road the target is
    assumed to take (:meth:`RoadModel.choose`, eq. 5.13). The aim point, at every step of
    the horizon, is halfway between the target and that waypoint: no speed estimate.

    ``dead_reckon`` (ours; off = the thesis exactly): while the target is hidden, first
    move the last sighting along the roads at the last seen speed for the time since it
    was seen, so that the rendez-vous does not stay stuck at a stale sighting.
    """

    def __init__(self, road: RoadModel, margin: float, spacing: float | None = None,
                 dead_reckon: bool = False, max_age: float | None = None) -> None:
        self.road = road
        self.margin = margin
        self.spacing = spacing
        self.dead_reckon = dead_reckon
        self.max_age = np.inf if max_age is None else max_age

    def _waypoint_on(self, a: int, b: int, beyond: float) -> np.ndarray | None:
        """First waypoint of edge a → b more than ``beyond`` metres from a (None: none)."""
        pos = self.road.pos
        vec = pos[b] - pos[a]
        length = float(np.linalg.norm(vec))
        if beyond >= length:
            return None
        if self.spacing is None:
            return pos[b].copy()
        s = min(length, (np.floor(beyond / self.spacing) + 1.0) * self.spacing)
        return pos[a] + vec * (s / length)

    def target_now(self, obs: Observation) -> RoadVehicle:
        """Where the target is taken to be: the sighting, dead-reckoned if enabled."""
        car = self.road.vehicle(obs)
        if self.dead_reckon and obs.target_age > 0:
            uav_xy = obs.uavs[:, :2]
            car.advance(obs.target_speed * min(obs.target_age, self.max_age),
                        lambda n, p: self.road.choose(n, p, uav_xy))
        return car

    def following_waypoint(self, car: RoadVehicle, uav_xy: np.ndarray) -> np.ndarray:
        """The waypoint the target heads for (Fig. 5.9), after switching."""
        prev, fwd, along = car.node_from, car.node_to, car.s
        wp = self._waypoint_on(prev, fwd, along + self.margin)
        if wp is not None:
            return wp
        nxt = self.road.choose(fwd, prev, uav_xy)
        wp = self._waypoint_on(fwd, nxt, along + self.margin - car.edge_length)
        return self.road.pos[nxt].copy() if wp is None else wp

    def aim_point(self, obs: Observation) -> np.ndarray:
        """The midpoint between the target and its following waypoint (Fig. 5.9)."""
        car = self.target_now(obs)
        return 0.5 * (car.xy + self.following_waypoint(car, obs.uavs[:, :2]))

    def predict(self, obs: Observation, times: np.ndarray) -> np.ndarray:
        return np.tile(self.aim_point(obs), (len(times), 1))


class RoadPath:
    """Road dead reckoning over the horizon (ours, beyond the thesis).

    The target drives on from its sighting at its last seen speed, turning at nodes as
    :meth:`RoadModel.choose` assumes (eq. 5.13); the prediction is where it is at each
    step of the horizon (the time since the sighting included).
    """

    def __init__(self, road: RoadModel) -> None:
        self.road = road

    def predict(self, obs: Observation, times: np.ndarray) -> np.ndarray:
        car = self.road.vehicle(obs)
        uav_xy = obs.uavs[:, :2]
        out = np.empty((len(times), 2))
        t_prev = -obs.target_age
        for i, t in enumerate(np.asarray(times, float)):
            car.advance(max(obs.target_speed * (t - t_prev), 0.0),
                        lambda n, p: self.road.choose(n, p, uav_xy))
            out[i] = car.xy
            t_prev = t
        return out


class OffroadGreedy:
    """Greedy prediction of an off-road target over M steps (5.4.2 III, eq. 5.9).

    From the last sighting ``(x, y, θ, v)``, the turn rate that minimises J_i^t against the
    UAVs' current positions is held along an exact arc; the position at each requested
    time (counted from the sighting, so a stale sighting is aged) is read off that arc,
    held at its end beyond the M-step prediction horizon.
    """

    def __init__(self, scene: Scene, model: DubinsCar, opts: PredictionOptions) -> None:
        self.scene = scene
        self.model = model
        self.opts = opts

    def predict(self, obs: Observation, times: np.ndarray) -> np.ndarray:
        o = self.opts
        state = np.array([*obs.target_xy, obs.target_heading, obs.target_speed], float)
        omega, _, _ = target_greedy(state, obs.uavs[:, :2], self.scene, o.target_cost,
                                    self.model, o.steps, o.step_s, o.turn_values)
        tau = np.clip(obs.target_age + np.asarray(times, float), 0.0, o.steps * o.step_s)
        x, y, _ = arc_step(state[0], state[1], state[2], omega, state[3], tau)
        return np.stack([x, y], axis=1)


def make_predictor(name: str, ctx: Context, opts: PredictionOptions) -> Predictor:
    """The predictor ``name`` (one of :func:`known_predictors`) for the world of ``ctx``."""
    if name == "none":
        return LastSeen(opts.dead_reckon, ctx.world.bounds, opts.dead_reckon_s)
    if name in ("road-midpoint", "road-path"):
        if ctx.world.roads is None:
            raise ConfigValueError("predictor", f"{name} needs a road network")
        road = RoadModel(ctx.world.roads, ctx.world.road_positions(), opts.lookahead_m)
        if name == "road-path":
            return RoadPath(road)
        return RoadMidpoint(road, opts.waypoint_margin, opts.waypoint_spacing,
                            opts.dead_reckon, opts.dead_reckon_s)
    if name == "offroad-greedy":
        cfg = ctx.formulation.target
        model = DubinsCar(cfg.speed_min, cfg.v_max, cfg.turn_rate_max)
        return OffroadGreedy(Scene.from_world(ctx.world), model, opts)
    entries = registry.predictors()
    if name in entries:
        return entries[name].factory(ctx, opts)
    raise ConfigValueError("predictor", f"unknown predictor {name!r} (known: "
                                        f"{', '.join(known_predictors())})")


def known_predictors() -> tuple[str, ...]:
    """The built-in predictors and those registered with
    :func:`mpctrack.problem.registry.register_predictor`."""
    return (*PREDICTORS, *registry.predictors())


__all__ = ["PREDICTORS", "known_predictors", "LastSeen", "OffroadGreedy", "PredictionOptions",
           "Predictor", "RoadMidpoint", "RoadModel", "RoadPath", "make_predictor", "road_points",
           "stealthy_choice", "target_greedy"]
