"""``mpctrack compare``: every solver on the same frozen problem instances (issue 14).

Every planner variant (``astar-pred``, ``nmpc-pred[solver=rti]``, a peer such as
``do-mpc``) is built once per instance set (:mod:`mpctrack.experiments.instances`) with the
set's horizon, δT and cost options, its predictor replaced by the frozen prediction, and
asked ``plan(observation)`` on every instance:

* ``cold`` — every solve from scratch (no stored plan, no multipliers);
* ``warm`` (option) — along each sequence of consecutive decisions in order, each solve
  warm-started from the planner's own previous one, as in closed loop.

Per instance it records the exact J_p (eq. 5.11) of the plan's flown-model path,
re-evaluated here from the path with the costs module (not the planner's own number),
the NFZ violation at the plan's nodes, the time (median of ``repeats``), iterations,
status and failure (an exception, a solver failure or a fallback).

The **reference** of an instance (:mod:`mpctrack.experiments.references`): the best plan
known (enumeration of the b^N bank sequences, A* at the finest branching that finishes, a
multistart NLP, branch-and-bound centres) and a proven lower bound; J_ref is the least of
that best plan and every solver's own result on the instance (so every gap is ≥ 0; the
record says which one set it). gap = (J − J_ref)/(J_ref + ``gap_shift``).

Only planners that have ``plan(observation)`` can be compared: the predictive ones
(greedy, astar, nmpc, ltv-mpc and their variants), the peers, and plugin planners that
have it; any other label is refused before any work (:func:`check_solvable`). A solve that
raises, or a task that fails whole (its worker died), is that solver's failure on those
instances; every other result is kept, and the report counts them.

Results: ``DIR/solves.jsonl`` (raw, one line per solver run over a set; ``resume`` skips
what is there), ``DIR/results.jsonl`` (one line per instance and solver, with ``planner``
and ``gap``) and the report of :mod:`mpctrack.experiments.compare_report`.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import re
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.experiments.instances import InstanceSet, find_sets, load_set
from mpctrack.experiments.references import (  # noqa: F401 - _enumerate: tests import it here
    Evaluator,
    FrozenPredictor,
    _enumerate,
    reference,
    zero_cost_share,
)
from mpctrack.experiments.references import context as _context
from mpctrack.experiments.sweep import execute_calls
from mpctrack.planners.search import SearchOptions
from mpctrack.problem import registry
from mpctrack.problem.config import FormulationError, option, to_plain

ARGS = "<command line>"
PEERS = ("do-mpc", "rockit", "acados")
STATE = ("stored", "nfz_slot_ids", "occ_slot_ids", "y", "last")  # receding-horizon memory


@dataclass(frozen=True)
class CompareOptions:
    """Settings of a comparison (our choices; recorded in every result line)."""

    repeats: int = option("solves per instance and mode; the time is their median", ge=1,
                          default=3)
    warm: bool = option("also solve warm along each sequence", default=False)
    enum_budget: int = option("largest b^N enumerated exhaustively", ge=1, default=60000)
    astar_b_max: int = option("finest A* branching tried for the reference", ge=2, default=15)
    astar_expansions: int = option("A* node budget per branching for the reference", ge=1,
                                   default=20000)
    multistart: int = option("IPOPT starts of the multistart NLP reference (0: none)", ge=0,
                             default=8)
    gap_shift: float = option("s of gap = (J − J_ref)/(J_ref + s), cost units", gt=0,
                              default=1.0)
    best_share: float = option("share of instances a solver must reach an accuracy on to be "
                               "named the fastest at it (the report only)", gt=0, le=1,
                               default=0.95)
    bound_boxes: int = option("box evaluations of the branch-and-bound lower bound per "
                              "instance (experiments/bounds.py)", ge=1, default=100000)
    bound_tol: float = option("the lower bound stops when ref − lb ≤ bound_tol·max(|ref|, "
                              "gap_shift): 'certified'", gt=0, default=0.01)


# ------------------------------------------------------------------- the solvers
def parse_label(label: str) -> tuple[str, dict[str, Any]]:
    """``name[key=value,…]`` → (name, overrides); values are JSON, else strings."""
    m = re.fullmatch(r"\s*([^\[\]]+?)\s*(?:\[(.*)\])?\s*", label)
    if not m:
        raise FormulationError(ARGS, "--planners", f"cannot read {label!r}")
    over: dict[str, Any] = {}
    for part in filter(None, (m.group(2) or "").split(",")):
        if "=" not in part:
            raise FormulationError(ARGS, "--planners", f"{label!r}: expected key=value")
        k, v = (s.strip() for s in part.split("=", 1))
        try:
            over[k] = json.loads(v)
        except json.JSONDecodeError:
            over[k] = v
    return m.group(1), over


def make_solver(iset: InstanceSet, label: str) -> Any:
    """The planner ``label`` posed on ``iset``'s problem (its predictor frozen)."""
    name, over = parse_label(label)
    if name in PEERS:
        from mpctrack.experiments.peers import make_peer

        solver = make_peer(name, iset, _context(iset), over)
    else:
        solver = _build(iset, name, _spec(iset, name, over))
        if not callable(getattr(solver, "plan", None)):
            raise FormulationError(ARGS, "--planners", f"{label!r} has no plan(observation) "
                                   f"(compare solves with: {', '.join(solvable(iset))})")
    solver.predictor = FrozenPredictor()
    return solver


def _spec(iset: InstanceSet, name: str, over: dict[str, Any]) -> Any:
    """The variant ``name`` of the set's formulation with the label's overrides."""
    form = iset.formulation
    if over:
        form = form.override({f"planners.{name}.{k}": v for k, v in over.items()})
    return form, form.planner_spec(name)


def _build(iset: InstanceSet, name: str, form_spec: tuple[Any, Any]) -> Any:
    """The planner built for the set's horizon, δT and cost (the fields its options have)."""
    form, spec = form_spec
    posed = {"horizon": iset.horizon, "step_s": iset.step_s, "cost": iset.cost}
    have = {f.name for f in dataclasses.fields(spec.options)}
    opts = dataclasses.replace(spec.options, **{k: v for k, v in posed.items() if k in have})
    ctx = dataclasses.replace(_context(iset), formulation=form)
    return registry.planners()[spec.kind].factory(ctx, opts)


def _is_plugin(kind: str) -> bool:
    module = getattr(registry.planners(include_internal=True)[kind].factory, "__module__", "")
    return not (module == "mpctrack" or module.startswith("mpctrack."))


def _has_plan(iset: InstanceSet, name: str, over: dict[str, Any] | None = None) -> bool:
    """Whether ``name`` can be asked ``plan(observation)`` on ``iset``: the predictive
    planners (SearchOptions) without building them; a plugin by building it once."""
    form_spec = _spec(iset, name, over or {})
    spec = form_spec[1]
    if isinstance(spec.options, SearchOptions):
        return True
    if not _is_plugin(spec.kind):
        return False
    try:
        planner = _build(iset, name, form_spec)
    except Exception as err:  # noqa: BLE001 - a broken plugin is bad input, one line
        raise FormulationError(ARGS, "--planners", f"{name!r}: building it failed: "
                               f"{' '.join(f'{type(err).__name__}: {err}'.split())[:200]}"
                               ) from None
    return callable(getattr(planner, "plan", None))


def solvable(iset: InstanceSet) -> list[str]:
    """The planners compare can solve ``iset`` with: the formulation's predictive variants
    and kinds (greedy, astar, nmpc, ltv-mpc), plugin planners that have
    ``plan(observation)`` and the peers installed here."""
    from mpctrack.experiments.peers import unavailable

    names = [*iset.formulation.planners, *registry.planners()]
    out = []
    for name in dict.fromkeys(names):
        try:
            if _has_plan(iset, name):
                out.append(name)
        except FormulationError:  # a kind with several variants here, a broken plugin
            continue
    return out + [p for p in PEERS if not unavailable(p)]


def check_solvable(sets: Sequence[InstanceSet], labels: Sequence[str]) -> None:
    """Refuse, before any work, a label that no set can be solved with: one
    :class:`FormulationError` naming the planners that can (overrides and peer options are
    validated here too, on every set)."""
    for label in labels:
        name, over = parse_label(label)
        for iset in sets:
            if name in PEERS:
                _check_peer(name, over, iset)
                continue
            try:
                ok = _has_plan(iset, name, over)
            except FormulationError as err:
                if err.file == ARGS:
                    raise
                raise FormulationError(ARGS, "--planners", f"{label!r} on {iset.name}: "
                                       f"{err.field}: {err.reason}") from None
            if not ok:
                raise FormulationError(ARGS, "--planners", f"{label!r} cannot be solved on "
                                       f"{iset.name}: it has no plan(observation) (compare "
                                       f"solves with: {', '.join(solvable(iset))})")


def _check_peer(name: str, over: dict[str, Any], iset: InstanceSet) -> None:
    from mpctrack.experiments.peers import ROCKIT_OPTIONS

    if name in ("do-mpc", "rockit") and iset.cost.alpha != 1.0:  # peers.py: not posed
        raise FormulationError(ARGS, "--planners", f"{name}: only α = 1 is posed")
    unknown = sorted(set(over) - set(ROCKIT_OPTIONS)) if name == "rockit" else []
    if unknown:
        raise FormulationError(ARGS, "--planners", f"rockit: no option {unknown[0]!r} "
                               f"(it takes {', '.join(ROCKIT_OPTIONS)})")


def _snapshot(p: Any) -> dict[str, Any]:
    return {a: copy.deepcopy(getattr(p, a)) for a in STATE if hasattr(p, a)}


def _restore(p: Any, snap: dict[str, Any]) -> None:
    for a, v in snap.items():
        setattr(p, a, copy.deepcopy(v))


def _solve_once(solver: Any, obs: Any, ev: Evaluator, i: int) -> tuple[dict[str, Any], float]:
    t0 = time.perf_counter()
    try:
        plan = solver.plan(obs)
    except Exception as err:  # noqa: BLE001 - a solver fault is a counted failure
        ms = (time.perf_counter() - t0) * 1e3
        return {"cost": None, "failure": True, "status": f"exception:{type(err).__name__}",
                "error": str(err)[:200]}, ms
    ms = (time.perf_counter() - t0) * 1e3
    info = dict(getattr(plan, "info", None) or {})
    path = np.asarray(getattr(plan, "path", None), dtype=float)
    if path.shape != (ev.iset.horizon, 2) or not np.all(np.isfinite(path)):
        return {"cost": None, "failure": True, "status": "invalid-plan", "error":
                f"plan.path of shape {path.shape} (expected ({ev.iset.horizon}, 2), finite)",
                "iterations": info.get("iterations")}, ms
    w_f = ev.cost.w_f > 0
    cost = float(plan.cost) if w_f else ev.cost_of(i, plan.path)
    fail = bool(info.get("solver_failures", 0) or info.get("fallbacks", 0))
    return {"cost": cost, "planner_cost": float(plan.cost), "nfz_violation_m":
            ev.violation(plan.path), "iterations": info.get("iterations"),
            "status": str(info.get("status", "ok")), "failure": fail}, ms


def run_solver(iset: InstanceSet, label: str, mode: str, opts: CompareOptions
               ) -> list[dict[str, Any]]:
    """Solve every instance of ``iset`` with ``label`` in ``mode`` (cold | warm)."""
    solver = make_solver(iset, label)
    ev = Evaluator(iset)
    fresh = _snapshot(solver)
    a = iset.arrays
    order = np.lexsort((a["step"], a["sequence"]))
    out, prev_seq = [], None
    for i in order.tolist():
        if mode == "cold" or a["sequence"][i] != prev_seq:
            _restore(solver, fresh)
        prev_seq = a["sequence"][i]
        before = _snapshot(solver)
        solver.predictor.targets = a["targets"][i]
        obs = iset.observation(i)
        times = []
        for r in range(opts.repeats):
            if r:
                _restore(solver, before)
            rec, ms = _solve_once(solver, obs, ev, i)
            times.append(ms)
        out.append({"instance": i, "sequence": int(a["sequence"][i]), "step": int(a["step"][i]),
                    **rec, "time_ms": statistics.median(times)})
    return out


# --------------------------------------------------------------------- running
@dataclass(frozen=True)
class Task:
    """One unit of work: a set, and a solver label in a mode (or the reference)."""

    set_dir: str
    label: str  # "<reference>" or a planner label
    mode: str  # cold | warm | ref
    opts: CompareOptions
    plugins: tuple[str, ...] = ()  # plugin modules / files the worker imports first

    def key(self, set_key: str) -> str:
        """What identifies the task's result for ``resume``: the set, the solver, the mode
        and only the options that change that result."""
        used = (("enum_budget", "astar_b_max", "astar_expansions", "multistart",
                 "bound_boxes", "bound_tol", "gap_shift") if self.mode == "ref" else
                ("repeats",))
        ident = [set_key, self.label, self.mode, {k: getattr(self.opts, k) for k in used}]
        if self.mode == "ref":
            ident.append(REFERENCE_VERSION)  # references with a lower bound (issue 24.2)
        return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:20]


REFERENCE = "<reference>"
REFERENCE_VERSION = "ref+lb/1"  # a reference line of an older version is solved anew


def run_task(task: Task) -> dict[str, Any]:
    """Execute one task (in a worker); returns one raw line for ``solves.jsonl``."""
    registry.load_plugins(task.plugins)
    iset = load_set(task.set_dir)
    t0 = time.perf_counter()
    if task.mode == "ref":
        rows = reference(iset, task.opts)
    else:
        rows = run_solver(iset, task.label, task.mode, task.opts)
    return {"key": task.key(iset.key), "set": iset.name, "set_dir": task.set_dir,
            "set_key": iset.key, "cost_variant": iset.manifest["cost_variant"],
            "planner": task.label, "mode": task.mode, "options": to_plain(task.opts),
            "wall_s": time.perf_counter() - t0, "rows": rows}


def _failed_line(iset: InstanceSet, task: Task, err: Exception) -> dict[str, Any]:
    """A task that failed as a whole (it raised, its worker died): one failed row per
    instance of its set, so that the solver's failure is counted where it happened. Never
    written to ``solves.jsonl``: ``resume`` tries it again."""
    kind = getattr(err, "kind", type(err).__name__)
    a = iset.arrays
    rows = [{"instance": i, "sequence": int(a["sequence"][i]), "step": int(a["step"][i]),
             "cost": None, "failure": True, "status": f"task-error:{kind}",
             "error": str(err)[:200], "time_ms": None} for i in range(iset.n)]
    return {"key": task.key(iset.key), "set": iset.name, "set_dir": task.set_dir,
            "set_key": iset.key, "cost_variant": iset.manifest["cost_variant"],
            "planner": task.label, "mode": task.mode, "options": to_plain(task.opts),
            "wall_s": None, "rows": rows, "task_failed": True}


def compare(instances: str | Path | Sequence[str | Path], planners: Sequence[str],
            out: str | Path | None = None, opts: CompareOptions = CompareOptions(),
            executor: str = "serial", workers: int = 2, scheduler: str | None = None,
            resume: bool = False, progress: bool = False, figures: bool = True) -> Any:
    """Solve every instance set with every planner; returns the per-instance DataFrame
    (columns ``set``, ``cost_variant``, ``instance``, ``planner``, ``mode``, ``cost``,
    ``ref``, ``ref_source``, ``ref_proven_b``, ``gap``, ``time_ms``, ``failure``, …) and,
    with ``out``, writes results.jsonl, solves.jsonl and report.md/.html there."""
    import sys

    import pandas as pd

    from mpctrack.experiments import compare_report
    from mpctrack.experiments.results import iter_records

    paths = [instances] if isinstance(instances, str | Path) else list(instances)
    sets = [load_set(p) for p in find_sets([str(p) for p in paths])]
    from mpctrack.experiments.peers import unavailable

    kept = []
    for label in planners:
        name, _ = parse_label(label)
        why = unavailable(name) if name in PEERS else None
        if why:  # a peer that cannot run here: one line, and the others go on
            print(f"mpctrack: skipping {label}: {why}", file=sys.stderr)
            continue
        kept.append(label)
    check_solvable(sets, kept)  # a label no set can be solved with: refused before any work
    planners = kept
    modes = ["cold"] + (["warm"] if opts.warm else [])
    plugins = tuple(registry.plugins())
    tasks = [Task(str(s.path), REFERENCE, "ref", opts, plugins) for s in sets]
    tasks += [Task(str(s.path), lab, m, opts, plugins) for s in sets for lab in planners
              for m in modes]
    keys = {t: t.key(s.key) for s in sets for t in tasks if t.set_dir == str(s.path)}
    lines: list[dict[str, Any]] = []
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        solves = Path(out) / "solves.jsonl"
        if resume and solves.exists():
            have = {r["key"]: r for r in iter_records(solves)}
            lines = [have[keys[t]] for t in tasks if keys[t] in have]
            tasks = [t for t in tasks if keys[t] not in have]
    failures = []
    by_path = {str(s.path): s for s in sets}
    for task, res in execute_calls(run_task, tasks, executor, workers, scheduler):
        if isinstance(res, Exception):
            failures.append((task, str(res)))
            if progress:
                print(f"[compare] {task.label} ({task.mode}) failed: {res}", file=sys.stderr)
            if task.mode != "ref":  # every instance of the set: this solver's failure
                lines.append(_failed_line(by_path[task.set_dir], task, res))
            continue
        lines.append(res)
        if out is not None:
            _append(Path(out) / "solves.jsonl", res)
        if progress:
            print(f"[compare] {res['set']} · {res['planner']} · {res['mode']}: "
                  f"{res['wall_s']:.1f} s", file=sys.stderr, flush=True)
    df = pd.DataFrame(compare_report.gaps(lines, opts.gap_shift))
    df.attrs["failures"] = [f"{t.label} ({t.mode}) on {t.set_dir}: {m}" for t, m in failures]
    df.attrs["n_failed"] = compare_report.count_failed(df, failures)
    if out is not None:
        compare_report.write(df, Path(out), failures, figures, opts.best_share)
    return df


def _append(path: Path, line: dict[str, Any]) -> None:
    import os

    from mpctrack.experiments.results import _clean

    data = (json.dumps(_clean(line), sort_keys=True, allow_nan=False) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


__all__ = ["CompareOptions", "Evaluator", "compare", "make_solver", "parse_label", "reference",
           "run_solver", "zero_cost_share"]
