"""Nonlinear MPC of the chapter-5 objective (CasADi): the continuous counterpart of greedy/A*.

The same path cost as the search planners of thesis 5.4.1 — J_p = Σ_i w_i J_i^d
(eq. 5.7, 5.8, 5.11–5.12) from :mod:`mpctrack.costs`, against the same predicted target
positions (:mod:`mpctrack.prediction`), over the same horizon of N steps of δT with the
same :class:`~mpctrack.models.DubinsAircraft` — minimised over *continuous* bank
sequences instead of a discrete tree (DESIGN.md "NMPC: build once, solve many"):

* direct multiple shooting (:class:`Layout`): each interval δT is split into m =
  ``nfz_substeps`` exact sub-arcs with the bank held, every sub-arc end a shooting node
  X_j = (x, y, ψ, φ); gap constraints X_{j+1} − F(X_j, ·) = 0 with F the shared model's
  exact arc step (``xp=CASADI``); one bank command per interval; X_0 pinned to the
  measured state by its bounds;
* |φ_cmd| ≤ φmax as bounds; with a bank-rate limit (the aircraft's or the planner's
  ``bank_rate_max_deg``), |φ_cmd,k − φ_k| ≤ φ̇max·δT as stage constraints (φ is a state, so
  the problem keeps the stage structure fatrop and hpipm exploit);
* no-fly zones as hard constraints d_i ≥ R_i + ``nfz_margin`` at every node, optionally
  softened (``nfz_slack`` = w_s > 0) by a slack s ≥ 0 per node and zone costing
  w_s·(s + s²/2) — an exact penalty for w_s above the multipliers;
* parameters: the predicted target positions, stage by stage, the NFZ slots (centre,
  radius) and the occluder slots (centre) near the UAV; J_sh^d of eq. (5.5) is translation
  invariant, so each slot's term is :func:`~mpctrack.costs.shadow_cost` of the coordinates
  relative to the slot — the costs module's own term, not a copy. J_o of eq. (5.1) uses
  every NFZ of the world (they are few and fixed).

The NLP is built once per planner (an ``nlpsol`` Function); each decision only sets
parameters, bounds and the initial guess. The initial guess is the previous solution
shifted by the elapsed time (primal and dual), or — option ``greedy_init`` — the best
constant-bank path when that costs less on the exact J_p, or — option ``astar_init`` — the
A* plan of :func:`~mpctrack.planners.search.astar_search` over the same J_p when it costs
less still: the discrete global search chooses the basin, the NLP refines the bank sequence
within it (J_p is non-convex: a shadow or a no-fly zone splits it into basins, and a local
solver started from the shifted plan need not leave its own). Non-smooth hinges are replaced
by the smooth stand-in of :func:`mpctrack.costs.hinge` inside the optimiser (``smooth_m``);
the ``cost`` reported is the exact J_p of the flown-model rollout of the plan, the same
number greedy and A* report.

Solvers (option ``solver``, one planner): ``ipopt``; ``sqpmethod`` with a QP solver
(``qpsol``: ``qrqp``, ``osqp``, ``hpipm``); ``fatrop`` (structure detected); ``rti`` —
real-time iteration, one SQP step per decision from the shifted solution. Any failure
(exception, non-success status, NaN) flies the shifted previous plan, or — with none left
— the greedy planner of :mod:`mpctrack.planners.search` on the same costs; both count as
``solver_failures`` and ``fallbacks``. The command then passes the NFZ guard (overrides
counted): the hard constraints are the primary mechanism, the guard the last line of
defence. :class:`MPCProblem` holds what the LTV-MPC of :mod:`mpctrack.planners.ltv_mpc`
shares.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import casadi
import numpy as np

from mpctrack.config import ConfigValueError
from mpctrack.costs import Scene, depth_weights, overlap_cost, shadow_cost, uav_stage_cost
from mpctrack.planners.base import Decision, Observation
from mpctrack.planners.baselines import guarded, make_guard
from mpctrack.planners.search import (
    Greedy,
    GreedyOptions,
    Plan,
    SearchOptions,
    astar_search,
    bank_values,
    greedy_search,
    reach_heuristic,
    resample_path,
)
from mpctrack.prediction import make_predictor
from mpctrack.registry import register_planner
from mpctrack.xp import CASADI

if TYPE_CHECKING:
    from mpctrack.planners.base import Context

NLP_BANK_LIMIT = 1.5  # rad: the optimiser's model copy clips here, never active (|φ| ≤ φmax < 1.5)
FAR = 1.0e4  # m: where empty obstacle slots are parked (their terms are exactly 0)
RTI_OK = ("Solve_Succeeded", "Maximum_Iterations_Exceeded")


def _m(doc: str, **kw: Any) -> dict[str, Any]:
    return {"doc": doc, **kw}


# ------------------------------------------------------------------------- options
@dataclass(frozen=True)
class MPCOptions(SearchOptions):
    """What NMPC and LTV-MPC share on top of the search options (horizon N, step δT,
    predictor, cost weights, guard). Defaults are our choices; the thesis has no MPC."""

    smooth_m: float = field(default=1.0, metadata=_m(
        "μ of the smooth hinges inside the optimiser when cost.smooth_m = 0, m (the "
        "reported cost is always the exact J_p)", gt=0))
    nfz_margin: float = field(default=5.0, metadata=_m(
        "hard constraint d_i ≥ R_i + margin at the constraint points, m", ge=0))
    nfz_substeps: int = field(default=2, metadata=_m(
        "constraint points per interval (the last is the node)", ge=1, le=20))
    nfz_slots: int = field(default=4, metadata=_m(
        "NFZs constrained at once: the nearest within reach", ge=0, le=64))
    nfz_slack: float = field(default=0.0, metadata=_m(
        "weight w_s of the slack s ≥ 0 on the NFZ constraints: w_s·(s + s²/2), exact for "
        "w_s above the multipliers; 0: hard constraints, no slack", ge=0))
    occ_slots: int = field(default=8, metadata=_m(
        "occluders whose shadow term J_sh^d is optimised: the most relevant within reach",
        ge=0, le=256))
    bank_rate_max: float | None = field(default=None, metadata=_m(
        "bank-rate bound on the plan, per second (the aircraft's own limit applies too)",
        angle=True, gt=0))
    greedy_init: bool = field(default=True, metadata=_m(
        "start from the best constant-bank path when it beats the shifted plan on J_p"))
    astar_init: int = field(default=0, metadata=_m(
        "b > 0: also seed from the A* plan with b bank values per node (the search "
        "planners' tree on the same J_p) when it beats the other guesses on J_p; 0: off",
        ge=0, le=101))
    fallback_bank_values: int = field(default=41, metadata=_m(
        "D of the greedy fallback and of the greedy initial guess", ge=1, le=1001))
    max_iter: int = field(default=100, metadata=_m(
        "solver iteration limit (0 forces a failure, for tests)", ge=0, le=100000))


@dataclass(frozen=True)
class NMPCOptions(MPCOptions):
    """Options of ``nmpc``: which CasADi solver optimises the NLP."""

    solver: Literal["ipopt", "sqpmethod", "fatrop", "rti"] = field(default="ipopt", metadata=_m(
        "ipopt | sqpmethod | fatrop | rti (one SQP step per decision)"))
    qpsol: Literal["qrqp", "osqp", "hpipm"] = field(default="qrqp", metadata=_m(
        "QP solver of sqpmethod and rti"))
    convexify: Literal["eigen-reflect", "eigen-clip", "regularize"] = field(
        default="eigen-reflect", metadata=_m("sqpmethod/rti Hessian convexification"))
    tol: float = field(default=1e-6, metadata=_m(
        "tolerance: ipopt/fatrop tol; sqpmethod primal 10·tol (m), dual 100·tol", gt=0))
    warm_start: bool = field(default=True, metadata=_m(
        "shift the previous solution, primal and dual (false: every solve starts cold, "
        "holding the current bank with zero multipliers)"))


# ------------------------------------------------------------------- shared problem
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
    """One decision's data, from :meth:`MPCProblem.prepare` to the solver."""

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


class MPCProblem:
    """The chapter-5 OCP shared by NMPC and LTV-MPC (see the module docstring).

    Holds the model, the costs (exact for scoring, smooth for the optimiser), the
    predictor, the obstacle slots, the guard and the greedy fallback, and the receding
    horizon bookkeeping: :meth:`plan` predicts, chooses the initial guess, calls the
    subclass's :meth:`solve` and falls back on failure.
    """

    def __init__(self, ctx: Context, opts: MPCOptions) -> None:
        self.ctx, self.opts = ctx, opts
        self.k = ctx.uav
        self.ac = ctx.aircraft[self.k]
        self.N, self.dT = opts.horizon, opts.step_s
        self.m = opts.nfz_substeps
        self.model = dataclasses.replace(self.ac, bank_max=NLP_BANK_LIMIT, bank_rate_max=None)
        rates = [r for r in (self.ac.bank_rate_max, opts.bank_rate_max) if r is not None]
        self.rate = min(rates) if rates else None
        self.weights = depth_weights(self.N, opts.cost.alpha)
        self.times = self.dT * np.arange(1, self.N + 1)
        self.scene = Scene.from_world(ctx.world)
        self.r_cr = self.scene.nfz_margin if opts.cost.r_cr is None else opts.cost.r_cr
        self.cost_opt = (opts.cost if opts.cost.smooth_m > 0 else
                         dataclasses.replace(opts.cost, smooth_m=opts.smooth_m))
        cam = ctx.cameras[self.k].cfg
        self.pan = 0.0 if cam.kind == "poor-sideways" else cam.pan
        self.predictor = make_predictor(opts.predictor, ctx, opts.prediction)
        self.guard = make_guard(ctx, opts)
        base = {f.name: getattr(opts, f.name) for f in dataclasses.fields(SearchOptions)}
        self.fallback = Greedy(ctx, GreedyOptions(**base, bank_values=opts.fallback_bank_values))
        self.astar_banks = (bank_values(self.ac.bank_max, opts.astar_init)
                            if opts.astar_init else None)
        self.Kn = min(opts.nfz_slots, len(self.scene.nfz_radii))
        self.Ko = min(opts.occ_slots, len(self.scene.occ_radii)) if opts.cost.w_sh > 0 else 0
        self.slack = self.Kn > 0 and opts.nfz_slack > 0
        self.n_partners = len(ctx.formulation.uavs) - 1 if opts.w_ov > 0 else 0
        self.reach = self.ac.speed * self.dT * self.N
        self.nfz_slot_ids: list[int | None] = [None] * self.Kn
        self.occ_slot_ids: list[int | None] = [None] * self.Ko
        self.stored: Stored | None = None
        self.nfz_only = dataclasses.replace(self.scene, occ_centers=np.zeros((0, 2)),
                                            occ_radii=np.zeros(0))

    # ------------------------------------------------------------ symbolic pieces
    def n_params(self) -> int:
        return 2 * self.N + 3 * self.Kn + 2 * self.Ko + self.n_partners * (2 * self.N + 1)

    def split_params(self, p: Any) -> tuple[Any, Any, Any, list[tuple[Any, Any]]]:
        """``p`` → targets (2, N), NFZ slots (3, Kn), occluder slots (2, Ko), partners."""
        N, i = self.N, 0
        tgt = casadi.reshape(p[i:i + 2 * N], 2, N)
        i += 2 * N
        nfz = casadi.reshape(p[i:i + 3 * self.Kn], 3, self.Kn)
        i += 3 * self.Kn
        occ = casadi.reshape(p[i:i + 2 * self.Ko], 2, self.Ko)
        i += 2 * self.Ko
        partners = []
        for _ in range(self.n_partners):
            partners.append((casadi.reshape(p[i:i + 2 * N], 2, N), p[i + 2 * N]))
            i += 2 * N + 1
        return tgt, nfz, occ, partners

    def stage_cost(self, x: Any, y: Any, psi: Any, tx: Any, ty: Any, occ: Any,
                   partner_xy: Sequence[tuple[Any, Any, Any]] = ()) -> Any:
        """w-less J_i^d (eq. 5.7) in CasADi: every term from :mod:`mpctrack.costs`.

        Distances there are floored at 1 µm (``costs.DIST_FLOOR``): a straight initial guess
        often runs exactly through a target dead ahead, where √ has no derivative (fatrop
        hung on the NaN before the floor).
        """
        o = self.cost_opt
        j = uav_stage_cost(x, y, psi, tx, ty, self.nfz_only, o, self.pan, CASADI)
        origin = np.zeros((1, 2))
        for s in range(occ.shape[1]):  # eq. (5.5), one slot each, relative coordinates
            ox, oy = occ[0, s], occ[1, s]
            j = j + o.w_sh * shadow_cost(x - ox, y - oy, tx - ox, ty - oy, origin, o.r_sh,
                                         o.c1, o.smooth_m, CASADI)
        for px, py, on in partner_xy:  # no-overlap, thesis 5.6.1
            j = j + self.opts.w_ov * on * overlap_cost(x, y, px, py, tx, ty, CASADI)
        return j

    def substep_positions(self, xk: Any, u: Any) -> list[tuple[Any, Any]]:
        """Positions at the constraint points j·δT/m, j = 1 … m, of interval k."""
        out = []
        for j in range(1, self.m + 1):
            x1, y1, _, _ = self.model.step(xk[0], xk[1], xk[2], xk[3], u, self.dT * j / self.m,
                                           CASADI)
            out.append((x1, y1))
        return out

    # ------------------------------------------------------------ numeric pieces
    def rollout(self, state: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Feasible banks (bounds, rate) and the states X_0 … X_N they fly (unwrapped ψ)."""
        u = np.clip(np.asarray(u, float), -self.ac.bank_max, self.ac.bank_max)
        xs = np.empty((self.N + 1, 4))
        xs[0] = state
        for k in range(self.N):
            if self.rate is not None:
                step = self.rate * self.dT
                u[k] = np.clip(u[k], xs[k, 3] - step, xs[k, 3] + step)
            xs[k + 1] = self.model.step(*xs[k], u[k], self.dT)
        return u, xs

    def sub_states(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """States at the N·m+1 shooting nodes of feasible banks ``u`` (exact sub-arcs)."""
        h = self.dT / self.m
        out = np.empty((self.N * self.m + 1, 4))
        out[0] = state
        for j in range(self.N * self.m):
            bank = u[j // self.m] if j % self.m == 0 else out[j, 3]
            out[j + 1] = self.model.step(*out[j], bank, h)
        return out

    def select(self, state: np.ndarray, targets: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
        """Fill the slots: ``(nfz (3, Kn), nfz_active (Kn,), occ (2, Ko), counts)``.

        NFZs within reach + R_i + margin, nearest first; occluders by the exactness test
        of :meth:`Scene.near` (the rest contribute exactly 0), most relevant first. With
        more candidates than slots the least relevant are left out (counted).
        """
        p = state[:2]
        park = p + FAR
        sc, o = self.scene, self.opts
        nfz = np.tile(np.array([[park[0]], [park[1]], [0.0]]), (1, self.Kn))
        active = np.zeros(self.Kn, bool)
        dropped_n = dropped_o = 0
        if self.Kn:
            clear = np.linalg.norm(sc.nfz_centers - p, axis=1) - sc.nfz_radii
            want = np.flatnonzero(clear < self.reach + max(o.nfz_margin, self.r_cr))
            want = want[np.argsort(clear[want], kind="stable")]
            dropped_n = max(0, len(want) - self.Kn)
            self.nfz_slot_ids = assign_slots(self.nfz_slot_ids, list(want[:self.Kn]))
            for s, i in enumerate(self.nfz_slot_ids):
                if i is not None:
                    nfz[:, s] = [*sc.nfz_centers[i], sc.nfz_radii[i]]
                    active[s] = True
        occ = np.tile(park[:, None], (1, self.Ko))
        if self.Ko:
            c1, r_sh = o.cost.c1, o.cost.r_sh
            d_ot = np.linalg.norm(sc.occ_centers[:, None] - targets[None], axis=2).min(axis=1)
            d_op = np.linalg.norm(sc.occ_centers - p, axis=1)
            slackness = d_ot - (d_op + self.reach) / c1  # < R_sh: may contribute
            want = np.flatnonzero(slackness < r_sh)
            want = want[np.argsort(slackness[want], kind="stable")]
            dropped_o = max(0, len(want) - self.Ko)
            self.occ_slot_ids = assign_slots(self.occ_slot_ids, list(want[:self.Ko]))
            for s, i in enumerate(self.occ_slot_ids):
                if i is not None:
                    occ[:, s] = sc.occ_centers[i]
        return nfz, active, occ, {"nfz_dropped": dropped_n, "occ_dropped": dropped_o}

    def params(self, targets: np.ndarray, nfz: np.ndarray, occ: np.ndarray,
               partners: Sequence[np.ndarray]) -> np.ndarray:
        parts = [targets.reshape(-1), nfz.T.reshape(-1), occ.T.reshape(-1)]
        for q in range(self.n_partners):
            if q < len(partners):
                parts += [partners[q].reshape(-1), [1.0]]
            else:
                parts += [np.zeros(2 * self.N), [0.0]]
        return np.concatenate(parts)

    def exact_cost(self, xs: np.ndarray, stage: Any) -> float:
        """Exact J_p (eq. 5.11) of states X_1 … X_N with the search planners' stage cost."""
        return float(stage(xs[None, 1:], np.arange(self.N))[0] @ self.weights)

    def greedy_guess(self, state: np.ndarray, stage: Any) -> tuple[np.ndarray, float]:
        """The best constant-bank path of the greedy fallback: ``(banks (N,), J_p)``."""
        k, _, cost = greedy_search(self.ac, state, self.fallback.banks, self.N, self.dT, stage,
                                   self.weights)
        return np.full(self.N, self.fallback.banks[k]), cost

    def astar_guess(self, state: np.ndarray, stage: Any, near: Scene,
                    targets: np.ndarray, paths: Sequence[np.ndarray]) -> tuple[np.ndarray, float]:
        """The A* plan over the same J_p (b = ``astar_init``, admissible reach
        heuristic, thesis 5.4.1): ``(banks (N,), J_p)``."""
        assert self.astar_banks is not None
        h = reach_heuristic(self.opts.cost, near, targets, self.weights, self.ac.speed * self.dT,
                            paths, self.opts.w_ov)
        seq, _, cost, _, _ = astar_search(self.ac, state, self.astar_banks, self.N, self.dT,
                                          stage, self.weights, h, batch=16)
        return self.astar_banks[np.asarray(seq)], cost

    # ------------------------------------------------------------- receding horizon
    def solve(self, step: Step) -> tuple[bool, np.ndarray, dict[str, Any], Stored | None]:
        """Subclass: ``(ok, banks (N,), info, plan to store or None)``."""
        raise NotImplementedError

    def prepare(self, obs: Observation, partners: Sequence[tuple[np.ndarray, np.ndarray]] = ()
                ) -> Step:
        """Everything one decision needs: prediction, slots, parameters, initial guess."""
        state = np.asarray(obs.uavs[self.k], float)
        targets = self.predictor.predict(obs, self.times)
        o = self.opts
        near = self.scene.near(state[:2], self.reach, targets, self.r_cr, o.cost.r_sh, o.cost.c1)
        paths = [resample_path(self.times, t, xy) for t, xy in partners] if o.w_ov > 0 else []
        stage = self.fallback.stage_fn(targets, near, paths)
        nfz, active, occ, counts = self.select(state, targets)
        step = Step(obs.t, state, targets, stage, self.params(targets, nfz, occ, paths), nfz,
                    active, occ, paths, counts)
        if self.stored is not None:
            step.shift = int(math.floor((obs.t - self.stored.t) / self.dT + 1e-9))
            step.shifted = shift_plan(self.stored.u, step.shift)
        guess = step.shifted
        if guess is not None and getattr(o, "warm_start", True):
            if self.stored.lam_x is not None:
                step.duals = (self.stored.lam_x, self.stored.lam_g)
        else:
            step.init, guess = "hold", np.full(self.N, state[3])
        step.guess_u, step.guess_x = self.rollout(state, guess)
        seeds = []
        if o.greedy_init:
            seeds.append(("greedy", *self.greedy_guess(state, stage)))
        if self.astar_banks is not None:
            seeds.append(("astar", *self.astar_guess(state, stage, near, targets, paths)))
        best = self.exact_cost(step.guess_x, stage)
        for name, u, cost in seeds:
            if cost < best:
                best, step.init, step.duals = cost, name, None
                step.guess_u, step.guess_x = self.rollout(state, u)
        return step

    def plan(self, obs: Observation, partners: Sequence[tuple[np.ndarray, np.ndarray]] = ()
             ) -> Plan:
        """One decision: prepare, solve, fall back if needed, guard (module docstring)."""
        step = self.prepare(obs, partners)
        state = step.state
        t0 = time.perf_counter()
        try:
            ok, u, info, stored = self.solve(step)
        except Exception as err:  # a solver fault must never end the flight
            msg = str(err).strip().splitlines()
            ok, u, stored = False, step.guess_u, None
            info = {"status": f"exception:{type(err).__name__}", "iterations": 0,
                    "error": msg[-1][:300] if msg else ""}
        solve_ms = (time.perf_counter() - t0) * 1e3
        if ok and not np.all(np.isfinite(u)):
            ok, info = False, {**info, "status": "nan"}
        info = {**info, **step.counts, "init": step.init, "solve_ms": solve_ms,
                "solver_failures": int(not ok), "fallbacks": int(not ok)}
        if ok:
            u, xs = self.rollout(state, u)
            self.stored = stored or Stored(obs.t, u)
            self.stored.t, self.stored.u = obs.t, u
        elif step.shifted is not None:
            info["fallback"] = "shifted"
            u, xs = self.rollout(state, step.shifted)
        else:
            info["fallback"] = "greedy"
            u, _ = self.greedy_guess(state, step.stage)
            u, xs = self.rollout(state, u)
            self.stored = Stored(obs.t, u)
        cost = self.exact_cost(xs, step.stage)
        bank, over = guarded(self.guard, state, float(u[0]))
        info.update(cost=cost, safety_overrides=over)
        return Plan(bank, self.times, xs[1:, :2], cost, info)

    def decide(self, obs: Observation) -> Decision:
        p = self.plan(obs)
        return Decision(p.bank, p.info)


# --------------------------------------------------------------------------- NMPC
@dataclass
class Layout:
    """Where each stage's variables and constraints sit in the NLP vectors.

    Shooting nodes j = 0 … N·m (m = ``nfz_substeps``), every interval δT split in m exact
    sub-arcs with the bank held, so that every NFZ constraint bears on a state variable
    (CasADi's sqpmethod convexification fails on constraints composed with the dynamics).
    Stage j holds ``[X_j, bank_k if j = k·m, slacks_j if j ≥ 1]``; its constraints are
    ``[rate, NFZ rows, gap X_{j+1} − F(X_j, ·)]`` (fatrop/hpipm stage order).
    """

    nw: int = 0
    ng: int = 0
    x: list[np.ndarray] = field(default_factory=list)  # per node: 4 indices
    bank: list[int] = field(default_factory=list)  # per interval k
    slack: list[np.ndarray] = field(default_factory=list)  # per node (empty at j = 0)
    g_rate: list[int] = field(default_factory=list)
    g_nfz: list[np.ndarray] = field(default_factory=list)  # per node (empty at j = 0)
    g_gap: list[np.ndarray] = field(default_factory=list)  # per interval j < N·m
    equality: list[bool] = field(default_factory=list)

    def add_w(self, n: int) -> np.ndarray:
        idx = np.arange(self.nw, self.nw + n)
        self.nw += n
        return idx

    def add_g(self, n: int, eq: bool) -> np.ndarray:
        idx = np.arange(self.ng, self.ng + n)
        self.ng += n
        self.equality += [eq] * n
        return idx


class NMPC(MPCProblem):
    """CasADi NMPC of the chapter-5 objective (see the module docstring)."""

    def __init__(self, ctx: Context, opts: NMPCOptions) -> None:
        super().__init__(ctx, opts)
        t0 = time.perf_counter()
        nlp, self.lay = self._build_nlp()
        self.solver = casadi.nlpsol("nmpc", *self._plugin(opts), nlp, self._solver_opts(opts))
        self.build_s = time.perf_counter() - t0
        self.lbx, self.ubx = self._bounds()
        self.last: dict[str, np.ndarray] | None = None

    # ------------------------------------------------------------------- building
    def _build_nlp(self) -> tuple[dict[str, Any], Layout]:
        """The multiple-shooting NLP, stage by stage (see :class:`Layout`)."""
        N, m, Kn = self.N, self.m, self.Kn
        h = self.dT / m
        p = casadi.SX.sym("p", self.n_params())
        tgt, nfz, occ, partners = self.split_params(p)
        lay = Layout()
        xs = [casadi.SX.sym(f"X_{j}", 4) for j in range(N * m + 1)]
        w, g = [], []
        cost = 0
        for j in range(N * m + 1):
            xj = xs[j]
            w.append(xj)
            lay.x.append(lay.add_w(4))
            bank = xj[3]  # held bank inside an interval
            if j % m == 0 and j < N * m:
                bank = casadi.SX.sym(f"U_{j // m}")
                w.append(bank)
                lay.bank.append(int(lay.add_w(1)[0]))
            sj = None
            if j >= 1 and self.slack:
                sj = casadi.SX.sym(f"S_{j}", Kn)
                w.append(sj)
                lay.slack.append(lay.add_w(Kn))
                cost = cost + self.opts.nfz_slack * (casadi.sum1(sj) + 0.5 * casadi.sumsqr(sj))
            else:
                lay.slack.append(np.zeros(0, int))
            if j < N * m:
                x1, y1, psi1, b1 = self.model.step(xj[0], xj[1], xj[2], xj[3], bank, h, CASADI)
                g.append(xs[j + 1] - casadi.vertcat(x1, y1, psi1, b1))
                lay.g_gap.append(lay.add_g(4, True))
            if j % m == 0 and j < N * m and self.rate is not None:
                g.append(bank - xj[3])
                lay.g_rate.append(int(lay.add_g(1, False)[0]))
            if j >= 1 and Kn:
                for s in range(Kn):  # d_i + slack ≥ R_i + margin (margin in lbg)
                    d = casadi.sqrt((xj[0] - nfz[0, s]) ** 2 + (xj[1] - nfz[1, s]) ** 2 + 1e-6)
                    g.append(d - nfz[2, s] + (sj[s] if sj is not None else 0))
                lay.g_nfz.append(lay.add_g(Kn, False))
            else:
                lay.g_nfz.append(np.zeros(0, int))
            if j >= 1 and j % m == 0:  # J_i^d at node k + 1 = j / m, eq. (5.7), (5.11)
                k = j // m - 1
                pxy = [(q[0, k], q[1, k], on) for q, on in partners]
                cost = cost + self.weights[k] * self.stage_cost(xj[0], xj[1], xj[2], tgt[0, k],
                                                                tgt[1, k], occ, pxy)
        nlp = {"x": casadi.vertcat(*w), "p": p, "f": cost, "g": casadi.vertcat(*g)}
        return nlp, lay

    @staticmethod
    def _plugin(opts: NMPCOptions) -> tuple[str]:
        return ("sqpmethod",) if opts.solver == "rti" else (opts.solver,)

    def _solver_opts(self, opts: NMPCOptions) -> dict[str, Any]:
        common: dict[str, Any] = {"print_time": False}
        if opts.solver == "ipopt":
            ip = {"print_level": 0, "sb": "yes", "max_iter": opts.max_iter, "tol": opts.tol}
            if opts.warm_start:
                ip.update(warm_start_init_point="yes", warm_start_bound_push=1e-6,
                          warm_start_mult_bound_push=1e-6, mu_init=1e-3)
            return {**common, "ipopt": ip}
        if opts.solver == "fatrop":
            return {**common, "structure_detection": "auto", "equality": self.lay.equality,
                    "fatrop": {"print_level": 0, "max_iter": opts.max_iter, "tol": opts.tol}}
        qp: dict[str, Any] = {"error_on_fail": False}
        if opts.qpsol == "qrqp":
            qp.update(print_iter=False, print_header=False, print_info=False)
        elif opts.qpsol == "osqp":
            qp["osqp"] = {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True,
                          "max_iter": 10000}
        max_iter = min(opts.max_iter, 1) if opts.solver == "rti" else opts.max_iter
        return {**common, "qpsol": opts.qpsol, "qpsol_options": qp, "max_iter": max_iter,
                "convexify_strategy": opts.convexify, "tol_pr": 10 * opts.tol,
                "tol_du": 100 * opts.tol, "print_header": False, "print_iteration": False,
                "print_status": False, "error_on_fail": False}

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lbx = np.full(self.lay.nw, -np.inf)
        ubx = np.full(self.lay.nw, np.inf)
        lbx[self.lay.bank], ubx[self.lay.bank] = -self.ac.bank_max, self.ac.bank_max
        for idx in self.lay.slack:
            lbx[idx] = 0.0
        return lbx, ubx

    def constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """lbg, ubg (empty NFZ slots are parked far away and stay satisfied)."""
        lbg, ubg = np.zeros(self.lay.ng), np.zeros(self.lay.ng)
        if self.rate is not None:
            lbg[self.lay.g_rate], ubg[self.lay.g_rate] = -self.rate * self.dT, self.rate * self.dT
        for idx in self.lay.g_nfz:
            lbg[idx], ubg[idx] = self.opts.nfz_margin, np.inf
        return lbg, ubg

    # ------------------------------------------------------------------- solving
    def pack(self, sub: np.ndarray, u: np.ndarray, nfz: np.ndarray) -> np.ndarray:
        """Decision vector from sub-node states (N·m+1, 4), banks (N,) and NFZ slots; the
        slacks are set to the least that makes the guess feasible."""
        w = np.zeros(self.lay.nw)
        w[np.stack(self.lay.x)] = sub
        w[self.lay.bank] = u
        if self.slack:
            d = np.linalg.norm(sub[:, None, :2] - nfz[:2].T[None], axis=2)  # (nodes, Kn)
            need = np.maximum(nfz[2][None] + self.opts.nfz_margin - d, 0.0)
            for j, idx in enumerate(self.lay.slack):
                if len(idx):
                    w[idx] = need[j]
        return w

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(sub-node states (N·m+1, 4), banks (N,))`` of a decision vector."""
        w = np.asarray(w, float).ravel()
        return w[np.stack(self.lay.x)], w[self.lay.bank]

    def _shift_duals(self, duals: tuple[np.ndarray, np.ndarray], shift: int
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Multipliers of the plan ``shift`` intervals ago, moved to the new stages."""
        lam_x, lam_g = (np.array(d, float) for d in duals)
        lay, jm = self.lay, shift * self.m
        if shift > 0:
            nodes = len(lay.x)
            src = np.minimum(np.arange(nodes) + jm, nodes - 1)
            new_x, new_g = np.zeros_like(lam_x), np.zeros_like(lam_g)
            for groups, lam, new in ((lay.slack, lam_x, new_x), (lay.g_nfz, lam_g, new_g)):
                for j in range(1, nodes):
                    new[groups[j]] = lam[groups[src[j]]]
            ints = np.minimum(np.arange(self.N) + shift, self.N - 1)
            new_x[lay.bank] = lam_x[np.asarray(lay.bank)[ints]]
            if lay.g_rate:
                new_g[lay.g_rate] = lam_g[np.asarray(lay.g_rate)[ints]]
            gaps = np.stack(lay.g_gap)
            new_g[gaps] = lam_g[gaps[np.minimum(np.arange(len(gaps)) + jm, len(gaps) - 1)]]
            lam_x, lam_g = new_x, new_g
        lam_x[lay.x[0]] = 0.0  # X_0 is pinned: its multipliers are new
        return lam_x, lam_g

    def solve(self, step: Step) -> tuple[bool, np.ndarray, dict[str, Any], Stored | None]:
        state = step.state
        w0 = self.pack(self.sub_states(state, step.guess_u), step.guess_u, step.nfz)
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        lbx[self.lay.x[0]] = ubx[self.lay.x[0]] = state
        lbg, ubg = self.constraint_bounds()
        args: dict[str, Any] = dict(x0=w0, p=step.p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if step.duals is not None and self.opts.warm_start:
            args["lam_x0"], args["lam_g0"] = self._shift_duals(step.duals, step.shift)
        sol = self.solver(**args)
        try:
            st = self.solver.stats()
        except RuntimeError:  # CasADi leaves no status when an internal step fails
            st = {"return_status": "internal_failure", "success": False}
        w = np.asarray(sol["x"], float).ravel()
        status = str(st.get("return_status", st.get("success")))
        iters = int(st.get("iter_count", -1))
        if self.opts.solver == "rti":  # one SQP step by design; 0 steps is a failure
            ok = status == "Solve_Succeeded" or (status == RTI_OK[1] and iters >= 1)
        else:
            ok = bool(st.get("success", False))
        if self.opts.solver == "fatrop":  # fatrop reports an integer code
            status = "Solve_Succeeded" if ok else f"fatrop_{status}"
        ok = ok and bool(np.all(np.isfinite(w)))
        _, u = self.unpack(w)
        self.last = {"w": w, "g": np.asarray(sol["g"], float).ravel(), "lbg": lbg, "ubg": ubg,
                     "lbx": lbx, "ubx": ubx}
        info = {"status": status, "iterations": iters, "nlp_cost": float(sol["f"])}
        if self.slack:
            info["slack_max_m"] = float(np.max(w[np.concatenate(self.lay.slack)], initial=0.0))
        stored = Stored(0.0, u.copy(), np.asarray(sol["lam_x"], float).ravel(),
                        np.asarray(sol["lam_g"], float).ravel())
        return ok, u.copy(), info, stored


@register_planner("nmpc", NMPCOptions)
def _nmpc(ctx: Context, opts: NMPCOptions) -> NMPC:
    """CasADi NMPC of the chapter-5 cost (ipopt | sqpmethod | fatrop | rti)."""
    if opts.solver == "fatrop" and not casadi.has_nlpsol("fatrop"):
        raise ConfigValueError("solver", "the installed CasADi has no fatrop plugin")
    if opts.solver in ("sqpmethod", "rti") and not casadi.has_conic(opts.qpsol):
        raise ConfigValueError("qpsol", f"the installed CasADi has no {opts.qpsol} plugin")
    if opts.solver in ("sqpmethod", "rti") and opts.qpsol == "hpipm" and opts.nfz_slack > 0:
        raise ConfigValueError("nfz_slack", "CasADi's hpipm interface mis-solves the QPs with "
                                            "NFZ slacks (measured); use qrqp or nfz_slack = 0")
    return NMPC(ctx, opts)


__all__ = ["Layout", "MPCOptions", "MPCProblem", "NMPC", "NMPCOptions", "Step", "Stored",
           "assign_slots", "shift_plan"]
