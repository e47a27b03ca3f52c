"""Solver faults injected mid-run, for every registered planner.

An :class:`Injector` monkeypatches the numeric entry points of the optimisation
libraries — CasADi ``nlpsol`` Functions (``Function.__call__`` / ``stats``, and the MPC
planners' buffered call of them, ``Buffered.__call__`` / ``stats``), OSQP
(``OSQP.solve``), cvxpy (``Problem.solve``) and HiGHS (``highspy.Highs.run``) — so that
a window of calls in the middle of the run fails in one of three ways:

* ``exception`` — the call raises (RuntimeError / ValueError / cvxpy SolverError);
* ``iteration-limit`` — the call returns, but the status says the iteration limit was
  hit (IPOPT ``Maximum_Iterations_Exceeded``, OSQP ``OSQP_MAX_ITER_REACHED``, cvxpy
  ``user_limit``, HiGHS ``kIterationLimit``);
* ``nan`` — the call "succeeds" with NaN primal (and dual) values.

Claim tested, per planner that calls any of them: the run completes; every decision
that met a fault reports ``solver_failures`` ≥ 1 and ``fallbacks`` ≥ 1 in its info and
the metrics sum them; the flown bank commands stay finite and bounded; no NFZ is
entered; and the planner recovers once the faults stop. A planner that calls no solver
must report no solver failure.
"""

from __future__ import annotations

import math
import tempfile
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import casadi
import cvxpy as cp
import highspy
import numpy as np
import osqp
import pytest
import scenarios as sc

from mpctrack import load_formulation
from mpctrack.planners.mpc.buffered import Buffered
from mpctrack.problem import registry
from mpctrack.problem.config import FormulationError
from mpctrack.sim import loop as sim

PLANNERS = list(registry.planners())
MODES = ("exception", "iteration-limit", "nan")
DURATION = 12.0  # s simulated, 24 decisions at 0.5 s
# team planners get members that optimise, when such planners are registered
MEMBER_PREFERENCE = ("ltv-mpc", "nmpc")
LEDGER = sc.Ledger("solver faults")


@pytest.fixture(scope="module", autouse=True)
def _print_ledger(request):
    yield
    sc.report(request.config, LEDGER.lines())


def _symbolic(args, kwargs) -> bool:
    vals = list(args) + list(kwargs.values())
    return any(isinstance(v, casadi.MX | casadi.SX) for v in vals)


class Injector:
    """Counts numeric solver calls and fails calls ``first … first + count − 1``."""

    def __init__(self, mode: str | None, first: int = 0, count: int = 0,
                 libs: frozenset[str] = frozenset({"casadi", "osqp", "cvxpy", "highs"})) -> None:
        self.mode, self.first, self.count, self.libs = mode, first, count, libs
        self.inside = 0  # > 0 while a library call runs: its own inner calls do not count
        self.calls: Counter[str] = Counter()
        self.n = 0
        self.injected = 0
        self.decision = -1
        self.faulted: set[int] = set()
        self.infos: list[dict] = []
        self.limited: set[int] = set()  # ids of solver objects whose status we falsify

    def hit(self, lib: str) -> bool:
        if self.inside or lib not in self.libs:
            return False
        self.calls[lib] += 1
        self.n += 1
        on = self.mode is not None and self.first < self.n <= self.first + self.count
        if on:
            self.injected += 1
            self.faulted.add(self.decision)
        return on

    # ---------------------------------------------------------------- patches
    def install(self, mp: pytest.MonkeyPatch) -> None:
        inj = self

        def nlp_patches(f_call, f_stats, numeric_nlp, nans):  # noqa: ANN001, ANN202
            """``__call__`` and ``stats`` of a CasADi callable that fail its NLP solves."""
            def call(fn, *args, **kwargs):
                if not numeric_nlp(fn, args, kwargs) or not inj.hit("casadi"):
                    inj.limited.discard(id(fn))
                    return f_call(fn, *args, **kwargs)
                if inj.mode == "exception":
                    raise RuntimeError("injected CasADi failure")
                out = f_call(fn, *args, **kwargs)
                if inj.mode == "iteration-limit":
                    inj.limited.add(id(fn))
                    return out
                return {k: nans(v) for k, v in out.items()}

            def stats(fn, *args, **kwargs):
                st = f_stats(fn, *args, **kwargs)
                if id(fn) in inj.limited:
                    st = dict(st, success=False, return_status="Maximum_Iterations_Exceeded",
                              unified_return_status="SOLVER_RET_LIMITED")
                return st
            return call, stats

        # plain Function calls, and the FunctionBuffer the MPC planners call nlpsol through
        for cls, numeric_nlp, nans in (
                (casadi.Function,
                 lambda fn, a, kw: fn.is_a("Nlpsol", True) and not _symbolic(a, kw),
                 lambda v: casadi.DM(np.full(v.shape, np.nan))),
                (Buffered, lambda fb, a, kw: fb.f.is_a("Nlpsol", True),
                 lambda v: np.full(np.shape(v), np.nan))):
            call, stats = nlp_patches(cls.__call__, cls.stats, numeric_nlp, nans)
            mp.setattr(cls, "__call__", call)
            mp.setattr(cls, "stats", stats)

        o_solve = osqp.OSQP.solve

        def qp_solve(qp, *args, **kwargs):
            if not inj.hit("osqp"):
                return o_solve(qp, *args, **kwargs)
            if inj.mode == "exception":
                raise ValueError("injected OSQP failure")
            res = o_solve(qp, *args, **kwargs)
            info = SimpleNamespace(**vars(res.info))
            if inj.mode == "iteration-limit":
                info.status, info.status_val = "maximum iterations reached", \
                    osqp.SolverStatus.OSQP_MAX_ITER_REACHED
                return SimpleNamespace(**{**vars(res), "info": info})
            return SimpleNamespace(**{**vars(res), "x": np.full_like(res.x, np.nan),
                                      "y": np.full_like(res.y, np.nan)})

        mp.setattr(osqp.OSQP, "solve", qp_solve)

        c_solve = cp.Problem.solve

        def lp_solve(problem, *args, **kwargs):
            hit = inj.hit("cvxpy")
            if hit and inj.mode == "exception":
                raise cp.error.SolverError("injected cvxpy failure")
            inj.inside += 1  # cvxpy's HIGHS back end calls highspy itself
            try:
                value = c_solve(problem, *args, **kwargs)
            finally:
                inj.inside -= 1
            if not hit:
                return value
            if inj.mode == "iteration-limit":
                problem._status = cp.USER_LIMIT
            else:
                for v in problem.variables():
                    v.save_value(np.full(v.shape, np.nan))
                for c in problem.constraints:
                    for d in c.dual_variables:
                        d.save_value(np.full(d.shape, np.nan))
            return value

        mp.setattr(cp.Problem, "solve", lp_solve)

        h_run, h_status = highspy.Highs.run, highspy.Highs.getModelStatus
        h_sol = highspy.Highs.getSolution

        def run(h, *args, **kwargs):
            if not inj.hit("highs"):
                inj.limited.discard(id(h))
                return h_run(h, *args, **kwargs)
            if inj.mode == "exception":
                raise RuntimeError("injected HiGHS failure")
            inj.limited.add(id(h))
            return h_run(h, *args, **kwargs)

        def status(h, *args, **kwargs):
            if id(h) in inj.limited and inj.mode == "iteration-limit":
                return highspy.HighsModelStatus.kIterationLimit
            return h_status(h, *args, **kwargs)

        def solution(h, *args, **kwargs):
            sol = h_sol(h, *args, **kwargs)
            if id(h) in inj.limited and inj.mode == "nan":
                return SimpleNamespace(col_value=np.full(len(sol.col_value), np.nan),
                                       row_dual=np.full(len(sol.row_dual), np.nan),
                                       col_dual=np.full(len(sol.col_dual), np.nan),
                                       row_value=np.full(len(sol.row_value), np.nan))
            return sol

        mp.setattr(highspy.Highs, "run", run)
        mp.setattr(highspy.Highs, "getModelStatus", status)
        mp.setattr(highspy.Highs, "getSolution", solution)

        # per-decision bookkeeping: wrap whatever the simulator instantiates
        make = sim.make_planners

        class Recorder:
            def __init__(self, planner):
                self.planner = planner

            def decide(self, obs):
                inj.decision += 1
                d = self.planner.decide(obs)
                inj.infos.append(dict(d.info))
                return d

        mp.setattr(sim, "make_planners",
                   lambda *a, **k: [(Recorder(p), idx) for p, idx in make(*a, **k)])


def _scenario(kind: str, directory: Path, variant: dict | None = None):
    """The canonical head-on world in the first flavour the planner accepts."""
    singles = sc.single_uav_planners()
    members = [m for m in MEMBER_PREFERENCE if m in singles] or None
    for flavour in sc.scenario_flavours(kind):
        data = sc.head_on(kind, duration=DURATION, **flavour)
        if members:
            rng = np.random.default_rng(0)
            data["planners"]["p"] = sc.planner_table(kind, rng, members[:1])
        if variant:
            data["planners"]["p"].update(variant)
        form = load_formulation(sc.write_formulation(directory, data, "faults"))
        try:
            sim.make_planners(form, form.planner_spec(), [np.random.default_rng(0)] * 4)
        except FormulationError as err:
            LEDGER.reject(kind, f"{err.field}: {err.reason}")
            continue
        return form
    pytest.fail(f"{kind} accepts none of the head-on flavours: {dict(LEDGER.rejected[kind])}")


def _run(form, mp: pytest.MonkeyPatch, inj: Injector):
    with mp.context() as m:
        inj.install(m)
        res = sim.simulate(form, seed=0)
    return res


def _check_faulted_run(kind: str, form, res, inj: Injector, mode: str) -> None:
    m, log = res.metrics, res.log
    what = f"{kind} / {mode}: {inj.injected} faults in calls {inj.first + 1}–" \
           f"{inj.first + inj.count} of {dict(inj.calls)}"
    assert inj.injected >= 1 and inj.faulted, what
    assert len(inj.infos) == m["n_decisions"], what
    for d in sorted(inj.faulted):
        info = inj.infos[d]
        assert info.get("solver_failures", 0) >= 1, f"{what}: decision {d} hid it: {info}"
        assert info.get("fallbacks", 0) >= 1, f"{what}: decision {d} no fallback: {info}"
        if "answer_violations" in info:  # the MPC core's answer check (issue 23)
            # a NaN "success" is a violated answer; a reported failure is not
            # (a team counts one per faulted member, as it counts their solver failures)
            expect = info["solver_failures"] if mode == "nan" else 0
            assert info["answer_violations"] == expect, f"{what}: {d}: {info}"
    for key in ("solver_failures", "fallbacks"):
        assert m[key] == sum(int(i.get(key, 0)) for i in inj.infos), (what, key)
    bank_max = max(u.bank_max for u in form.uavs)
    assert np.all(np.isfinite(log.bank_cmd)), what
    assert np.all(np.abs(log.bank_cmd) <= bank_max + 1e-9), what
    assert m["nfz_incursions"] == 0, what
    later = inj.infos[max(inj.faulted) + 2:]
    if later:  # recovers once the faults stop
        assert any(i.get("solver_failures", 0) == 0 for i in later), what


# Planners that let an injected fault escape: (kind, mode) → reason, xfail strict. Empty
# since games/solvers/ turns any exception of highspy.Highs.run() into GameSolverError.
KNOWN_FAULT_BUGS: dict[tuple[str, str], str] = {}

_PROBES: dict[str, tuple] = {}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("faults")


def _probe(kind: str, workdir: Path, mp: pytest.MonkeyPatch):
    """The planner's scenario and its fault-free run (cached per planner)."""
    if kind not in _PROBES:
        directory = workdir / kind
        directory.mkdir()
        form = _scenario(kind, directory)
        probe = Injector(None)
        base = _run(form, mp, probe)
        _PROBES[kind] = (form, probe, base)
        LEDGER.tried[kind] += 1
        if probe.n:
            LEDGER.accepted[kind] += 1
            LEDGER.notes[kind].append(f"calls {dict(probe.calls)} in {len(probe.infos)} "
                                      "decisions")
        else:
            LEDGER.notes[kind].append("calls no solver")
    return _PROBES[kind]


def _params():
    out = []
    for kind in PLANNERS:
        bugs = {m: r for (k, m), r in KNOWN_FAULT_BUGS.items() if k == kind}
        marks = [pytest.mark.xfail(strict=True, reason="; ".join(bugs.values()))] if bugs else []
        out.append(pytest.param(kind, marks=marks, id=kind))
    return out


@pytest.mark.parametrize("kind", _params())
def test_solver_faults_mid_run_are_survived_and_counted(kind, workdir, monkeypatch):
    """One case per planner. A planner that calls a solver meets each fault mode in turn;
    one that calls none (its probe counted no call to any patched library) must report
    no solver failure — one case, not one per fault mode (issue 18)."""
    form, probe, base = _probe(kind, workdir, monkeypatch)
    if probe.n == 0:
        assert base.metrics["solver_failures"] == 0  # (fallbacks may be a planner's own:
        return  # board-nash falls back to least regret when a board has no pure equilibrium)
    per_decision = probe.n / max(1, len(probe.infos))
    first = int(probe.n * 0.3)  # about a third into the run
    count = max(1, int(math.ceil(2 * per_decision)))  # about two decisions' worth
    for mode in MODES:
        inj = Injector(mode, first, count)
        res = _run(form, monkeypatch, inj)
        _check_faulted_run(kind, form, res, inj, mode)


# ---------------------------------------------------- the planners that must optimise
@pytest.mark.parametrize("kind,variant,lib", [
    ("nmpc", {}, "casadi"),
    ("nmpc", {"solver": "sqpmethod"}, "casadi"),
    ("ltv-mpc", {}, "osqp"),
    ("board-mixed", {"mixed_solver": "lp"}, "cvxpy"),
    ("board-mixed", {}, "highs"),
], ids=["nmpc-ipopt", "nmpc-sqp", "ltv-mpc-osqp", "board-mixed-lp", "board-mixed-oracle"])
def test_optimising_planners_call_their_solver_and_survive(kind, variant, lib, monkeypatch):
    """The generic test above is not vacuous for these: each calls its library, and a
    fault in that library is survived and counted."""
    if kind not in PLANNERS:
        pytest.skip("planner not registered")
    with tempfile.TemporaryDirectory() as tmp:
        form = _scenario(kind, Path(tmp), variant)
        probe = Injector(None)
        _run(form, monkeypatch, probe)
        assert probe.calls[lib] > 0, f"{kind} {variant} made no {lib} call: {dict(probe.calls)}"
        for mode in MODES:
            if (kind, mode) in KNOWN_FAULT_BUGS and lib == "highs":
                continue  # xfailed above
            inj = Injector(mode, int(probe.calls[lib] * 0.3), 1, frozenset({lib}))
            res = _run(form, monkeypatch, inj)
            _check_faulted_run(kind, form, res, inj, mode)
