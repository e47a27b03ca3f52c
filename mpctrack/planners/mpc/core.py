"""The chapter-5 optimal-control problem that the NMPC and the LTV-MPC share.

The same path cost as the search planners of thesis 5.4.1 — J_p = Σ_i w_i J_i^d
(eq. 5.7, 5.8, 5.11–5.12) from :mod:`mpctrack.costs.thesis`, against the same predicted target
positions (:mod:`mpctrack.targets.prediction`), over the same horizon of N steps of δT with the
same :class:`~mpctrack.dynamics.models.DubinsAircraft` — minimised over *continuous* bank
sequences instead of a discrete tree (docs/architecture.md). :class:`MPCProblem` holds:

* the obstacle slots near the UAV: NFZs (centre, radius) and occluders (centre), kept
  stable by :func:`assign_slots`, empty slots parked ``FAR`` away; J_sh^d of eq. (5.5) is
  translation invariant, so each slot's term is :func:`~mpctrack.costs.thesis.shadow_cost`
  of the coordinates relative to the slot — the costs module's own term, not a copy. J_o
  of eq. (5.1) uses every NFZ of the world (they are few and fixed);
* the parameters: the predicted target positions stage by stage, the slots, the partners'
  paths (no-overlap, thesis 5.6.1);
* the initial guess: the previous plan shifted by the elapsed time (:func:`shift_plan`),
  or — option ``greedy_init`` — the best constant-bank path when that costs less on the
  exact J_p, or — option ``astar_init`` — the A* plan of
  :func:`~mpctrack.planners.search.astar_search` over the same J_p when it costs less
  still: the discrete global search chooses the basin, the optimiser refines the bank
  sequence within it (J_p is non-convex: a shadow or a no-fly zone splits it into basins,
  and a local solver started from the shifted plan need not leave its own);
* the costs: non-smooth hinges replaced by the smooth stand-in of
  :func:`mpctrack.costs.thesis.hinge` inside the optimiser (``smooth_m``); the ``cost``
  reported is the exact J_p of the flown-model rollout of the plan, the same number greedy
  and A* report;
* the receding horizon: every answer of the subclass's solver is checked
  (:mod:`mpctrack.planners.mpc.checks`: finite, bank bounds and rate, dynamics defects,
  NFZ constraints, tolerances ``check_*_tol``); any failure (exception, non-success
  status, an answer that fails a check — counted also as ``answer_violations``) flies the
  shifted previous plan, or — with none left — the greedy planner of
  :mod:`mpctrack.planners.search` on the same costs; both count as ``solver_failures``
  and ``fallbacks``. The command then passes the NFZ guard
  (overrides counted): the hard constraints are the primary mechanism, the guard the last
  line of defence.

The solvers are :mod:`mpctrack.planners.mpc.nmpc` (CasADi) and
:mod:`mpctrack.planners.mpc.ltv` (OSQP).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import casadi
import numpy as np

from mpctrack.costs.residuals import (
    Residual,
    overlap_residual,
    shadow_residuals,
    uav_stage_residuals,
)
from mpctrack.costs.thesis import (
    Scene,
    cost_weights,
    depth_weights,
    fov_cost,
    overlap_cost,
    shadow_cost,
    uav_stage_cost,
)
from mpctrack.dynamics.xp import CASADI
from mpctrack.interfaces import Decision, Observation
from mpctrack.planners.mpc import adaptive
from mpctrack.planners.mpc.buffered import Buffered
from mpctrack.planners.mpc.checks import Answer, check_answer
from mpctrack.planners.mpc.codegen import compiled_functions
from mpctrack.planners.mpc.horizon import Step, Stored, assign_slots, shift_plan
from mpctrack.planners.mpc.options import MPCOptions
from mpctrack.planners.safety import guarded, make_guard
from mpctrack.planners.search import (
    Greedy,
    GreedyOptions,
    Plan,
    SearchOptions,
    astar_search,
    bank_values,
    constant_bank_rollout,
    greedy_search,
    reach_heuristic,
    resample_path,
)
from mpctrack.problem.config import ConfigValueError
from mpctrack.targets.prediction import make_predictor
from mpctrack.world.geometry import distances, nearest_distances

if TYPE_CHECKING:
    from mpctrack.interfaces import Context

NLP_BANK_LIMIT = 1.5  # rad: the optimiser's model copy clips here, never active (|φ| ≤ φmax < 1.5)
FAR = 1.0e4  # m: where empty obstacle slots are parked (their terms are exactly 0)


# ------------------------------------------------------------------- shared problem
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
        if opts.wind == "estimated":  # a changing wind would need a parameter in the NLP
            raise ConfigValueError("wind", "NMPC and LTV-MPC take the wind as known or "
                                           "ignored (built into the NLP), not estimated")
        # the mean wind, when known, is a constant of the model (air-relative arcs + drift)
        wind = ctx.formulation.wind.mean if opts.wind == "known" else None
        self.model = dataclasses.replace(self.ac, bank_max=NLP_BANK_LIMIT, bank_rate_max=None,
                                         wind=wind)
        rates = [r for r in (self.ac.bank_rate_max, opts.bank_rate_max) if r is not None]
        self.rate = min(rates) if rates else None
        self.weights = depth_weights(self.N, opts.cost.alpha)
        self.times = self.dT * np.arange(1, self.N + 1)
        self.scene = Scene.from_world(ctx.world)
        self.r_cr = self.scene.nfz_margin if opts.cost.r_cr is None else opts.cost.r_cr
        self.cost_opt = (opts.cost if opts.cost.smooth_m > 0 else
                         dataclasses.replace(opts.cost, smooth_m=opts.smooth_m))
        self.cost_no_fov = dataclasses.replace(self.cost_opt, w_f=0.0)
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
        # the numbers that enter the compiled functions as parameters, not constants
        # (option weights_as_params): J_i^d's weights, w_ov, w_s and the depth weights
        weights = dict(cost_weights(self.cost_opt))
        if self.n_partners:
            weights["w_ov"] = opts.w_ov
        if self.slack:
            weights["w_s"] = opts.nfz_slack
        weights.update({f"depth:{k}": float(w) for k, w in enumerate(self.weights)})
        self.adaptive_fov = opts.fov_smooth_moving_m > 0
        self.fov_delta = opts.fov_smooth_m  # δ of the smooth J_f at the last decision
        self.fov_switch = adaptive.FovDeltaSwitch(opts.fov_smooth_m, opts.fov_smooth_moving_m,
                                         opts.fov_smooth_speed, opts.fov_smooth_band)
        if self.adaptive_fov:
            adaptive.check_adaptive_options(opts, self.cost_opt.w_f)
            weights[adaptive.FOV_DELTA] = opts.fov_smooth_m  # last: no other weight's index moves
        self.weight_names = list(weights)
        self.weight_values = np.array(list(weights.values()), float)
        self.nfz_slot_ids: list[int | None] = [None] * self.Kn
        self.occ_slot_ids: list[int | None] = [None] * self.Ko
        self.stored: Stored | None = None
        self.decisions = 0  # decisions prepared so far (greedy_init_every)
        self.nfz_only = dataclasses.replace(self.scene, occ_centers=np.zeros((0, 2)),
                                            occ_radii=np.zeros(0))
        self._roll, self._sub = (Buffered(f) for f in self._rollout_functions())
        self._linstep: Buffered | None = None  # built on first use (checks, RTI)

    def set_weight(self, name: str, value: float) -> None:
        """Change one parameter of :attr:`weight_names` for the next solves (no recompile)."""
        self.weight_values[self.weight_names.index(name)] = value

    # ------------------------------------------------------------ symbolic pieces
    def n_params(self) -> int:
        return (2 * self.N + 3 * self.Kn + 2 * self.Ko + self.n_partners * (2 * self.N + 1)
                + self.n_weights())

    def n_weights(self) -> int:
        """Weights passed as parameters (the tail of ``p``; 0 with ``weights_as_params``
        off: they are constants of the graph)."""
        return len(self.weight_names) if self.opts.weights_as_params else 0

    def weight_numbers(self) -> dict[str, float]:
        """Name → the weight's value (:attr:`weight_names`)."""
        return dict(zip(self.weight_names, self.weight_values.tolist(), strict=True))

    def weight_symbols(self, w: Any) -> dict[str, Any]:
        """Name → the weight in the compiled functions: the entries of ``w`` (the tail of the
        NLP parameters, or LTV's weight input), or the numbers with ``weights_as_params``
        off (``w`` is then ignored)."""
        if not self.n_weights():
            return self.weight_numbers()
        return {n: w[i] for i, n in enumerate(self.weight_names)}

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
                   partner_xy: Sequence[tuple[Any, Any, Any]] = (),
                   w: dict[str, Any] | None = None) -> Any:
        """w-less J_i^d (eq. 5.7) in CasADi: every term from :mod:`mpctrack.costs.thesis`,
        multiplied by the weights ``w`` (:meth:`weight_symbols`; default the numbers).

        Distances there are floored at 1 µm (``costs.DIST_FLOOR``): a straight initial guess
        often runs exactly through a target dead ahead, where √ has no derivative (fatrop
        hung on the NaN before the floor).
        """
        o = self.cost_opt
        w = self.weight_numbers() if w is None else w
        delta = self.opts.fov_smooth_m
        if delta > 0 and o.w_f > 0:  # J_f smoothed by δ (option fov_smooth_m)
            j = uav_stage_cost(x, y, psi, tx, ty, self.nfz_only, self.cost_no_fov, self.pan,
                               CASADI, w)
            if adaptive.FOV_DELTA in w:  # δ a parameter of the NLP (option fov_smooth_moving_m)
                jf = adaptive.smooth_fov_cost(x, y, psi, tx, ty, self.pan, o.fov_form,
                                              w[adaptive.FOV_DELTA])
            else:
                jf = fov_cost(x, y, psi, tx, ty, self.pan, o.fov_form, CASADI, delta)
            j = j + w["w_f"] * jf
        else:
            j = uav_stage_cost(x, y, psi, tx, ty, self.nfz_only, o, self.pan, CASADI, w)
        origin = np.zeros((1, 2))
        for s in range(occ.shape[1]):  # eq. (5.5), one slot each, relative coordinates
            ox, oy = occ[0, s], occ[1, s]
            j = j + w["w_sh"] * shadow_cost(x - ox, y - oy, tx - ox, ty - oy, origin, o.r_sh,
                                            o.c1, o.smooth_m, CASADI)
        for px, py, on in partner_xy:  # no-overlap, thesis 5.6.1
            j = j + w["w_ov"] * on * overlap_cost(x, y, px, py, tx, ty, CASADI)
        return j

    def stage_residuals(self, x: Any, y: Any, psi: Any, tx: Any, ty: Any, occ: Any,
                        partner_xy: Sequence[tuple[Any, Any, Any]], w: dict[str, Any]
                        ) -> list[Residual]:
        """The terms of :meth:`stage_cost` as residuals with convex outer functions
        (:mod:`mpctrack.costs.residuals`), for the Gauss-Newton Hessian."""
        o = self.cost_opt
        res = uav_stage_residuals(x, y, psi, tx, ty, self.nfz_only, o, self.pan, w,
                                  self.opts.fov_smooth_m)
        origin = np.zeros((1, 2))
        for s in range(occ.shape[1]):
            ox, oy = occ[0, s], occ[1, s]
            res += shadow_residuals(x - ox, y - oy, tx - ox, ty - oy, origin, o, w["w_sh"])
        for px, py, on in partner_xy:
            res.append(overlap_residual(x, y, px, py, tx, ty, w["w_ov"] * on))
        return res

    def substep_positions(self, xk: Any, u: Any) -> list[tuple[Any, Any]]:
        """Positions at the constraint points j·δT/m, j = 1 … m, of interval k."""
        out = []
        for j in range(1, self.m + 1):
            x1, y1, _, _ = self.model.step(xk[0], xk[1], xk[2], xk[3], u, self.dT * j / self.m,
                                           CASADI)
            out.append((x1, y1))
        return out

    # ------------------------------------------------------------ numeric pieces
    def _rollout_functions(self) -> tuple[casadi.Function, casadi.Function]:
        """CasADi SX functions of :meth:`rollout` and :meth:`sub_states` (the shared model's
        exact arc step, ``xp=CASADI``): one call per decision instead of N Python steps,
        compiled with the NLP when ``compile`` is on (the Python around the solve)."""
        N, m, h = self.N, self.m, self.dT / self.m
        x0, U = casadi.SX.sym("x0", 4), casadi.SX.sym("U", N)
        xs, us = [x0], []
        for k in range(N):
            u = casadi.fmin(casadi.fmax(U[k], -self.ac.bank_max), self.ac.bank_max)
            if self.rate is not None:
                step = self.rate * self.dT
                u = casadi.fmin(casadi.fmax(u, xs[k][3] - step), xs[k][3] + step)
            us.append(u)
            xs.append(casadi.vertcat(*self.model.step(*casadi.vertsplit(xs[k]), u, self.dT,
                                                      CASADI)))
        roll = casadi.Function("mpc_rollout", [x0, U], [casadi.vertcat(*us),
                                                         casadi.horzcat(*xs).T])
        sub = [x0]
        for j in range(N * m):
            bank = U[j // m] if j % m == 0 else sub[j][3]
            sub.append(casadi.vertcat(*self.model.step(*casadi.vertsplit(sub[j]), bank, h,
                                                       CASADI)))
        subf = casadi.Function("mpc_substates", [x0, U], [casadi.horzcat(*sub).T])
        if self.opts.compile:
            lib = compiled_functions("mpc_rollout", [roll, subf])
            if lib is not None:
                return lib[0], lib[1]
        return roll, subf

    def rollout(self, state: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Feasible banks (bounds, rate) and the states X_0 … X_N they fly (unwrapped ψ)."""
        uf, xs = self._roll(state, u)
        return uf.ravel(), xs

    def sub_states(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """States at the N·m+1 shooting nodes of feasible banks ``u`` (exact sub-arcs)."""
        return self._sub(state, u)[0]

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
        nfz = np.zeros((3, self.Kn))
        nfz[0], nfz[1] = park[0], park[1]
        active = np.zeros(self.Kn, bool)
        dropped_n = dropped_o = 0
        if self.Kn:
            clear = distances(sc.nfz_centers, p) - sc.nfz_radii
            want = np.flatnonzero(clear < self.reach + max(o.nfz_margin, self.r_cr))
            want = want[np.argsort(clear[want], kind="stable")]
            dropped_n = max(0, len(want) - self.Kn)
            self.nfz_slot_ids = assign_slots(self.nfz_slot_ids, list(want[:self.Kn]))
            full = [s for s, i in enumerate(self.nfz_slot_ids) if i is not None]
            ids = [self.nfz_slot_ids[s] for s in full]
            nfz[:2, full], nfz[2, full] = sc.nfz_centers[ids].T, sc.nfz_radii[ids]
            active[full] = True
        occ = np.empty((2, self.Ko))
        occ[0], occ[1] = park[0], park[1]
        if self.Ko:
            c1, r_sh = o.cost.c1, o.cost.r_sh
            d_ot = nearest_distances(sc.occ_centers, targets)
            d_op = distances(sc.occ_centers, p)
            slackness = d_ot - (d_op + self.reach) / c1  # < R_sh: may contribute
            want = np.flatnonzero(slackness < r_sh)
            want = want[np.argsort(slackness[want], kind="stable")]
            dropped_o = max(0, len(want) - self.Ko)
            self.occ_slot_ids = assign_slots(self.occ_slot_ids, list(want[:self.Ko]))
            full = [s for s, i in enumerate(self.occ_slot_ids) if i is not None]
            occ[:, full] = sc.occ_centers[[self.occ_slot_ids[s] for s in full]].T
        return nfz, active, occ, {"nfz_dropped": dropped_n, "occ_dropped": dropped_o}

    def params(self, targets: np.ndarray, nfz: np.ndarray, occ: np.ndarray,
               partners: Sequence[np.ndarray]) -> np.ndarray:
        parts = [targets.reshape(-1), nfz.T.reshape(-1), occ.T.reshape(-1)]
        for q in range(self.n_partners):
            if q < len(partners):
                parts += [partners[q].reshape(-1), [1.0]]
            else:
                parts += [np.zeros(2 * self.N), [0.0]]
        if self.n_weights():
            parts.append(self.weight_values)
        return np.concatenate(parts)

    def exact_cost(self, xs: np.ndarray, stage: Any) -> float:
        """Exact J_p (eq. 5.11) of states X_1 … X_N with the search planners' stage cost."""
        return float(stage(xs[None, 1:], np.arange(self.N))[0] @ self.weights)

    def greedy_guess(self, state: np.ndarray, stage: Any) -> tuple[np.ndarray, float]:
        """The best constant-bank path of the greedy fallback: ``(banks (N,), J_p)``."""
        k, _, cost = greedy_search(self.ac, state, self.fallback.banks, self.N, self.dT, stage,
                                   self.weights)
        return np.full(self.N, self.fallback.banks[k]), cost

    def greedy_guess_and_cost(self, state: np.ndarray, stage: Any, xs: np.ndarray
                              ) -> tuple[np.ndarray, float, float]:
        """:meth:`greedy_guess` and :meth:`exact_cost` of states ``xs`` (N+1, 4) from one
        call of ``stage`` over the D constant-bank paths and ``xs`` stacked: ``(banks (N,),
        J_p, J_p of xs)``, the same numbers as the two calls (the D rows' costs are the same
        (D, N) @ (N,) product as :func:`greedy_search`'s, ties to the earliest bank)."""
        banks, d = self.fallback.banks, len(self.fallback.banks)
        states = constant_bank_rollout(self.ac, state, banks, self.N, self.dT)
        j = stage(np.concatenate([states, xs[None, 1:]]), np.arange(self.N))
        costs = j[:d] @ self.weights
        k = int(np.argmin(costs))
        return np.full(self.N, banks[k]), float(costs[k]), float(j[d] @ self.weights)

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
    def _solve(self, step: Step) -> tuple[bool, Answer, dict[str, Any], Stored | None]:
        """Subclass: ``(ok, answer as returned, info, plan to store or None)``."""
        raise NotImplementedError

    def solve(self, step: Step) -> tuple[bool, np.ndarray, dict[str, Any], Stored | None]:
        """The subclass's :meth:`_solve`, its answer checked (:mod:`.checks`): ``(ok, banks
        (N,), info, plan to store or None)``. A reported success whose answer fails a check
        is a failure with status ``violated:<check>`` (the solver's own in
        ``solver_status``), counted in ``answer_violations``."""
        ok, ans, info, stored = self._solve(step)
        info = {**info, "answer_violations": 0}
        if ok:
            bad, excess = check_answer(self, step, ans)
            if bad is not None:
                ok, stored = False, None
                info.update(solver_status=info.get("status"), status=bad, answer_violations=1,
                            violation=excess[bad.split(":", 1)[1]])
        return ok, np.asarray(ans.u, float), info, stored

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
        if self.adaptive_fov:  # δ from the last observed target speed (adaptive.py)
            self.fov_delta = self.fov_switch(obs.target_speed)
            self.set_weight(adaptive.FOV_DELTA, self.fov_delta)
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
        due = self.decisions % o.greedy_init_every == 0 or step.shifted is None
        self.decisions += 1
        best = None  # the exact J_p of the shifted guess, only to compare
        if o.greedy_init and due:  # one stage call for the D paths and the shifted guess
            u, cost, best = self.greedy_guess_and_cost(state, stage, step.guess_x)
            seeds.append(("greedy", u, cost))
        if self.astar_banks is not None:
            seeds.append(("astar", *self.astar_guess(state, stage, near, targets, paths)))
        if seeds and best is None:
            best = self.exact_cost(step.guess_x, stage)
        for name, u, cost in seeds:
            if cost < best:
                best, step.init, step.duals = cost, name, None
                step.guess_u, step.guess_x = self.rollout(state, u)
        return step

    def plan(self, obs: Observation, partners: Sequence[tuple[np.ndarray, np.ndarray]] = ()
             ) -> Plan:
        """One decision: prepare, solve, fall back if needed, guard (module docstring)."""
        t0 = time.perf_counter()
        step = self.prepare(obs, partners)
        state = step.state
        prepare_ms = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        try:
            ok, u, info, stored = self.solve(step)
        except Exception as err:  # a solver fault must never end the flight
            msg = str(err).strip().splitlines()
            ok, u, stored = False, step.guess_u, None
            info = {"status": f"exception:{type(err).__name__}", "iterations": 0,
                    "error": msg[-1][:300] if msg else "", "answer_violations": 0}
        solve_ms = (time.perf_counter() - t0) * 1e3
        if self.adaptive_fov:
            info["fov_smooth_m"] = self.fov_delta
        info = {**info, **step.counts, "init": step.init, "solve_ms": solve_ms,
                "prepare_ms": prepare_ms,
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


__all__ = ["FAR", "NLP_BANK_LIMIT", "MPCOptions", "MPCProblem", "Step", "Stored", "assign_slots",
           "shift_plan"]
