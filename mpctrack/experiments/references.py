"""The two sides of a reference in ``mpctrack compare`` (issue 24, item 2).

**Upper bound** (``ref``, the best plan known; ``ref_method`` names it): the least exact
J_p (eq. 5.7, 5.11–5.12) of

* exhaustive enumeration of the b^N bank sequences for the largest b with b^N ≤
  ``enum_budget`` (:func:`_enumerate`; optimal for that discretisation);
* A* with the admissible reach heuristic at the finest b ≤ ``astar_b_max`` that finishes
  within ``astar_expansions`` (optimal for that b);
* IPOPT (the ``nmpc`` planner's NLP, ``solver = ipopt``) started from the enumeration's
  best, from A*'s best, from constant banks and from seeded random sequences
  (:func:`_multistart`); every answer is checked — finite, within ±φmax, rolled out on the
  exact arcs, NFZ-clear — and re-costed here, never taken from the solver;
* the centres of the branch-and-bound boxes below (exact bank sequences, re-costed), the
  best of them polished by IPOPT when it improved on the above.

``mpctrack compare`` then also takes every solver's own plan (compare_report.gaps).

**Lower bound** (``lower_bound``, ``lb_method``): the branch-and-bound of
:mod:`mpctrack.experiments.bounds` (its proof is there).

``certified`` = (ref − lower_bound) ≤ ``CERTIFY_TOL``·max(|ref|, shift) (1 %, shift =
``gap_shift``); :func:`gap_bound` = (J − lower_bound)/max(|lower_bound|, shift), an upper
bound on the gap to the unknown continuous optimum.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.costs.thesis import depth_weights, uav_stage_cost
from mpctrack.experiments.bounds import BOUND_BOXES, BOUND_TOL, BoundProblem, lower_bound
from mpctrack.experiments.instances import InstanceSet, load_set
from mpctrack.interfaces import Context
from mpctrack.planners.search import astar_search, bank_values, reach_heuristic

CERTIFY_TOL = 0.01  # "certified": the bounds meet within 1 % (of max(|ref|, shift))
BANK_TOL = 1e-6  # rad: an NLP bank beyond ±φmax by more than this is a wrong answer


# ------------------------------------------------------------------ exact costs
class FrozenPredictor:
    """Returns the instance's frozen prediction (the same for every solver)."""

    def __init__(self) -> None:
        self.targets = np.zeros((0, 2))

    def predict(self, obs: Any, times: np.ndarray) -> np.ndarray:
        if len(times) != len(self.targets):
            raise ValueError("horizon differs from the instance's prediction")
        return self.targets.copy()


def context(iset: InstanceSet) -> Context:
    """The planners' context of ``iset``'s formulation (UAV 0)."""
    from mpctrack.sim.build import aircraft_of, cameras_of

    form = iset.formulation
    return Context(form, form.world, aircraft_of(form), cameras_of(form),
                   np.random.default_rng(0), (0,))


class Evaluator:
    """Exact J_p (eq. 5.7, 5.11) and NFZ violation of a path, from the instance data alone."""

    def __init__(self, iset: InstanceSet) -> None:
        from mpctrack.sim.build import aircraft_of

        self.iset, self.cost = iset, iset.cost
        self.scene = iset.scene()
        self.weights = depth_weights(iset.horizon, iset.cost.alpha)
        self.ac = aircraft_of(iset.formulation)[0]
        cam = iset.formulation.uavs[0].camera
        self.pan = 0.0 if cam.kind == "poor-sideways" else cam.pan

    def near(self, i: int) -> Any:
        """The obstacles that can contribute at instance ``i`` (exact: Scene.near)."""
        iset, c = self.iset, self.cost
        reach = self.ac.speed * iset.step_s * iset.horizon
        r_cr = self.scene.nfz_margin if c.r_cr is None else c.r_cr
        return self.scene.near(iset.arrays["state"][i][:2], reach, iset.arrays["targets"][i],
                               r_cr, c.r_sh, c.c1)

    def stage(self, i: int) -> Any:
        tg, scene = self.iset.arrays["targets"][i], self.near(i)

        def f(states: np.ndarray, d: Any) -> np.ndarray:
            return uav_stage_cost(states[..., 0], states[..., 1], states[..., 2], tg[d, 0],
                                  tg[d, 1], scene, self.cost, self.pan)
        return f

    def cost_of(self, i: int, path: np.ndarray, psi: np.ndarray | None = None) -> float:
        st = np.zeros((len(path), 3))
        st[:, :2] = path
        if psi is not None:
            st[:, 2] = psi
        return float(self.stage(i)(st, np.arange(len(path))) @ self.weights)

    def cost_of_banks(self, i: int, banks: np.ndarray) -> tuple[float, np.ndarray]:
        """Exact J_p of commanding ``banks`` (N,) from instance ``i``'s state, and the states
        flown (N, 4) (bounds and rate limit applied by the model)."""
        s = self.iset.arrays["state"][i].copy()
        states = []
        for b in np.asarray(banks, float):
            s = self.ac.step_array(s, b, self.iset.step_s)
            states.append(s)
        st = np.array(states)
        return float(self.stage(i)(st, np.arange(len(st))) @ self.weights), st

    def violation(self, path: np.ndarray) -> float:
        clear = self.iset.formulation.world.nfz_clearance(np.asarray(path, float))
        return float(max(0.0, -float(np.min(clear)))) if np.size(clear) else 0.0


# ------------------------------------------------------------------ upper bounds
def _enumerate(iset: InstanceSet, ev: Any, i: int, b: int) -> tuple[float, np.ndarray]:
    """Least J_p over all b^N bank sequences, expanded level by level: (J, banks)."""
    from mpctrack.sim.build import aircraft_of

    ac = aircraft_of(iset.formulation)[0]
    banks = bank_values(ac.bank_max, b)
    n, stage = iset.horizon, ev.stage(i)
    states = iset.arrays["state"][i][None].copy()
    g = np.zeros(1)
    for d in range(n):
        states = ac.step_array(np.repeat(states, b, axis=0), np.tile(banks, len(g)),
                               iset.step_s)
        g = np.repeat(g, b) + ev.weights[d] * stage(states, d)
    k = int(np.argmin(g))
    seq = [(k // b ** (n - 1 - d)) % b for d in range(n)]
    return float(g[k]), banks[np.asarray(seq)]


def zero_cost_share(set_dir: str | Path, enum_budget: int = 60000) -> float:
    """Share of a set's instances whose enumerated optimum (largest b with b^N ≤
    ``enum_budget``) has J_p = 0; written into the set's manifest as ``zero_cost_share``."""
    iset = load_set(set_dir)
    ev = Evaluator(iset)
    b = max(b for b in range(1, 64) if b ** iset.horizon <= enum_budget or b == 1)
    share = float(np.mean([_enumerate(iset, ev, i, b)[0] <= 1e-9 for i in range(iset.n)]))
    man = dict(iset.manifest, zero_cost_share=share)
    (Path(set_dir) / "manifest.json").write_text(json.dumps(man, indent=1, sort_keys=True)
                                                 + "\n")
    return share


def _nlp(iset: InstanceSet) -> Any:
    from mpctrack.planners.mpc.nmpc import NMPC, NMPCOptions

    nlp = NMPC(context(iset), NMPCOptions(horizon=iset.horizon, step_s=iset.step_s,
                                          cost=iset.cost, warm_start=False, greedy_init=False,
                                          max_iter=300, solver="ipopt"))
    nlp.predictor = FrozenPredictor()
    return nlp


def _multistart(nlp: Any, iset: InstanceSet, ev: Any, i: int, seeds: list[np.ndarray],
                starts: int) -> tuple[float, np.ndarray] | None:
    """Best exact J_p of IPOPT from ``starts`` guesses: the ``seeds`` (the enumeration's and
    A*'s best), 5 constant banks, then seeded random sequences. Only checked answers count:
    solver success, finite banks within ±φmax, NFZ-clear flown path, J_p re-evaluated."""
    rng = np.random.default_rng(i)
    bmax = nlp.ac.bank_max
    guesses = list(seeds) + [np.full(iset.horizon, v) for v in np.linspace(-bmax, bmax, 5)]
    guesses += [rng.uniform(-bmax, bmax, iset.horizon)
                for _ in range(max(0, starts - len(guesses)))]
    nlp.predictor.targets = iset.arrays["targets"][i]
    obs = iset.observation(i)
    best: tuple[float, np.ndarray] | None = None
    for u0 in guesses[:starts]:
        nlp.stored = None
        step = nlp.prepare(obs)
        step.guess_u, step.guess_x = nlp.rollout(step.state, u0)
        step.duals, step.init = None, "multistart"
        try:
            ok, u, _, _ = nlp.solve(step)
        except Exception:  # noqa: BLE001 - a failed start is just not counted
            continue
        u = np.asarray(u, float).reshape(-1)
        # IPOPT may overstep its bounds by its bound_relax_factor (1e-8): what the model
        # flies is the clipped command; a larger excess is a wrong answer
        if (not ok or len(u) != iset.horizon or not np.all(np.isfinite(u))
                or np.any(np.abs(u) > bmax + BANK_TOL)):
            continue
        u = np.clip(u, -bmax, bmax)
        j, st = ev.cost_of_banks(i, u)
        if ev.violation(st[:, :2]) > 0 or not np.isfinite(j):
            continue
        if best is None or j < best[0]:
            best = (j, u)
    return best


def certify(ref: float, lb: float | None, shift: float = 1.0, tol: float = CERTIFY_TOL) -> bool:
    """True where the bounds meet: ref − lb ≤ tol·max(|ref|, shift)."""
    return lb is not None and ref - lb <= tol * max(abs(ref), shift)


def gap_bound(j: float | None, lb: float | None, shift: float = 1.0) -> float:
    """(J − lb)/max(|lb|, shift): an upper bound on J's gap to the continuous optimum."""
    if j is None or lb is None:
        return float("inf")
    return max(0.0, (j - lb) / max(abs(lb), shift))


def bound_columns(rec: dict[str, Any] | None, j: float | None, ref: float,
                  shift: float = 1.0) -> dict[str, Any]:
    """The bound columns of one solver's row in compare's results: ``rec`` the instance's
    reference record, ``j`` the solver's J_p, ``ref`` the final best known (after every
    solver's plan). ``below_lower_bound`` flags a J_p under the bound by more than 1e-9
    relative (a bug, never expected)."""
    lb = None if rec is None else rec.get("lower_bound")
    below = j is not None and lb is not None and j < lb - 1e-9 * max(1.0, abs(j))
    return {"lower_bound": lb, "lb_method": None if rec is None else rec.get("lb_method"),
            "gap_bound": gap_bound(j, lb, shift), "certified": certify(ref, lb, shift),
            "below_lower_bound": below}


# ------------------------------------------------------------------ the records
def reference(iset: InstanceSet, opts: Any) -> list[dict[str, Any]]:
    """Upper and lower bounds of every instance of ``iset`` (module docstring); ``opts`` a
    CompareOptions (``bound_boxes``, ``bound_tol`` default to BOUND_BOXES, BOUND_TOL)."""
    ev = Evaluator(iset)
    ac = ev.ac
    n, dT = iset.horizon, iset.step_s
    shift = float(getattr(opts, "gap_shift", 1.0))
    max_boxes = int(getattr(opts, "bound_boxes", BOUND_BOXES))
    tol = float(getattr(opts, "bound_tol", BOUND_TOL))
    b_enum = max(b for b in range(1, 64) if b ** n <= opts.enum_budget or b == 1)
    nlp = _nlp(iset) if opts.multistart else None
    out = []
    for i in range(iset.n):
        rec: dict[str, Any] = {"instance": i}
        t0 = time.perf_counter()
        j_enum, u_enum = _enumerate(iset, ev, i, b_enum)
        rec.update(enum_b=b_enum, enum=j_enum, enum_ms=(time.perf_counter() - t0) * 1e3)
        cands: list[tuple[float, str, np.ndarray]] = [(j_enum, f"enum(b={b_enum})", u_enum)]
        state, targets = iset.arrays["state"][i], iset.arrays["targets"][i]
        h = reach_heuristic(iset.cost, ev.near(i), targets, ev.weights, ac.speed * dT)
        rec.update(astar_b=None, astar=None)
        t0 = time.perf_counter()
        stage = ev.stage(i)
        u_astar = None
        for b in range(b_enum + 1, opts.astar_b_max + 1):
            banks = bank_values(ac.bank_max, b)
            seq, _, j, _, status = astar_search(ac, state, banks, n, dT, stage, ev.weights, h,
                                                opts.astar_expansions, batch=16)
            if status != "optimal":
                break
            rec.update(astar_b=b, astar=float(j))
            u_astar = banks[np.asarray(seq)]
            cands.append((float(j), f"astar(b={b})", u_astar))
        rec["astar_ms"] = (time.perf_counter() - t0) * 1e3
        rec["multistart"] = None
        t0 = time.perf_counter()
        if nlp is not None:
            seeds = [u_enum] + ([u_astar] if u_astar is not None else [])
            ms = _multistart(nlp, iset, ev, i, seeds, opts.multistart)
            if ms is not None:
                rec["multistart"] = ms[0]
                cands.append((ms[0], "multistart-nlp", ms[1]))
        rec["multistart_ms"] = (time.perf_counter() - t0) * 1e3
        ref, method, _ = min(cands, key=lambda c: c[0])
        t0 = time.perf_counter()
        res = lower_bound(BoundProblem(ev, i), ref, shift, tol, max_boxes)
        if res.ub < ref:
            ref, method = res.ub, "bnb-centre"
            polished = (_multistart(nlp, iset, ev, i, [res.banks], 1)
                        if nlp is not None and res.banks is not None else None)
            if polished is not None and polished[0] < ref:
                ref, method = polished[0], "bnb-centre+nlp"
        rec.update(ref=ref, ref_method=method, lower_bound=res.lb, lb_method=(
            f"bnb({res.status}, {res.boxes} boxes)"), bound_ms=(time.perf_counter() - t0) * 1e3,
            certified=certify(ref, res.lb, shift), certify_tol=CERTIFY_TOL)
        out.append(rec)
    return out


__all__ = ["Evaluator", "bound_columns", "certify", "gap_bound", "reference",
           "zero_cost_share"]
