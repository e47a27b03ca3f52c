"""Which CasADi QP solver answers the NMPC's real-time-iteration QPs correctly (issue 23, 2).

Run from the repository root::

    python benchmarks/qp_accuracy.py --json FILE [--quick] [--record] [--plugins a,b]

The QPs are those the ``nmpc`` planner's RTI step (sqpmethod, one QP per decision) solved
in closed loops of ch. 4 and ch. 5 formulations, still air and wind, both transcriptions
(recorded by :mod:`qp_record` into ``benchmarks/data/qp_*.npz``; ``--record`` refreshes
them, otherwise the saved ones are re-used). Each QP

    min ½ xᵀHx + gᵀx   s.t.  lbx ≤ x ≤ ubx,  lba ≤ Ax ≤ uba

is solved by every CasADi conic plugin of :data:`PLUGINS` that ``casadi.has_conic`` reports,
with its shipped options (printing off; osqp as the ``nmpc`` planner sets it; hpipm also
with ``inf = 1e4``), from the same warm start the RTI step gave its QP solver, each plugin
in child processes (a crash, as hpipm's segfault on the condensed QPs, is that QP's
reported failure and the child restarts after it); and by an independent reference: cvxpy
with Clarabel at tolerance 1e-10. Times are the wall time of the Function call
(``time_ms``, CasADi's input conversion included alike for every plugin).

An answer **agrees** when the plugin reports success, it is feasible to ``FEAS_TOL`` = 1e-6
(absolute, bounds and constraint rows alike) and its objective is within ``OBJ_RTOL`` of
the reference's: |f − f_ref| ≤ OBJ_RTOL·max(1, |f_ref|), OBJ_RTOL = 1e-4.
A reported success that is not an agreement is an **unreported failure**; a reported failure
(status, exception, or a solver that cannot be built for the QP's structure) is a **reported
failure**. QPs whose reference is not optimal or not feasible to FEAS_TOL are left out of
every share (counted as ``reference_failed``).

The default is chosen by a stated rule (:func:`choose_default`): among the plugins with no
unreported failure that can be built for every configuration and agree on at least
``MIN_AGREE`` = 99 % of the QPs (a solver that always says "failed" never lies, but cannot be
the default), those whose median time is at most
``FAST_FACTOR`` times the fastest one's are the fast ones; the most accurate of them (highest
agree_share, then the lower median time) is the recommended default.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import qp_data  # noqa: E402  (benchmarks/ on the path first)

FEAS_TOL = 1e-6  # issue 23: bounds and constraints to 1e-6
OBJ_RTOL = 1e-4  # objective agreement, relative to max(1, |f_ref|)
FAST_FACTOR = 2.0  # "fast": median time within this factor of the fastest candidate
MIN_AGREE = 0.99  # a candidate default answers (correctly) at least this share of the QPs
REF_TOL = 1e-10  # Clarabel's gap and feasibility tolerances
PLUGINS = ("qrqp", "piqp", "hpipm", "hpipm-inf1e4", "daqp", "proxqp", "osqp", "highs",
           "qpoases", "ipqp")
# a label with a dash is a plugin with other options: hpipm replaces infinite bounds by its
# option inf (1e8 by default), and with 1e8 it stops at its iteration limit on every QP with
# one-sided NFZ rows (measured: 1 of 100 ch5-road-simple-ms QPs; 100 of 100 with 1e4)
VARIANT_OPTIONS: dict[str, dict[str, Any]] = {"hpipm-inf1e4": {"inf": 1e4}}
DATA = HERE / "data"
LIE_PATH = HERE.parent / "tests" / "data" / "qrqp_lie.npz"

# options per plugin: printing off, never raise; osqp as the nmpc planner sets it
PLUGIN_OPTIONS: dict[str, dict[str, Any]] = {
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "ipqp": {"print_iter": False, "print_header": False, "print_info": False},
    "qpoases": {"printLevel": "none"},
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True,
                      "max_iter": 10000}},
    "highs": {"highs": {"output_flag": False}},
}

Solve = Callable[[dict[str, Any]], tuple[bool, np.ndarray, float, str]]


# ------------------------------------------------------------------------ the check
def objective(qp: dict[str, Any], x: np.ndarray) -> float:
    """½ xᵀHx + gᵀx."""
    return float(0.5 * x @ (qp["h"] @ x) + qp["g"] @ x)


def violation(qp: dict[str, Any], x: np.ndarray) -> tuple[float, float]:
    """``(bound violation, constraint-row violation)`` of ``x``, ≥ 0 (inf if not finite)."""
    x = np.asarray(x, float).ravel()
    if x.shape != qp["g"].shape or not np.all(np.isfinite(x)):
        return float("inf"), float("inf")
    vb = float(np.max(np.concatenate([qp["lbx"] - x, x - qp["ubx"], [0.0]])))
    ax = qp["a"] @ x
    va = float(np.max(np.concatenate([qp["lba"] - ax, ax - qp["uba"], [0.0]])))
    return vb, va


def verdict(qp: dict[str, Any], success: bool, x: np.ndarray, f_ref: float,
            feas_tol: float = FEAS_TOL, obj_rtol: float = OBJ_RTOL) -> dict[str, Any]:
    """Classify one answer: ``agree`` | ``unreported`` | ``reported`` (module docstring)."""
    vb, va = violation(qp, x)
    f = objective(qp, np.asarray(x, float).ravel()) if np.isfinite(vb) else float("nan")
    feasible = max(vb, va) <= feas_tol
    close = bool(np.isfinite(f) and abs(f - f_ref) <= obj_rtol * max(1.0, abs(f_ref)))
    kind = "reported" if not success else ("agree" if feasible and close else "unreported")
    return {"kind": kind, "bound_violation": vb, "row_violation": va, "objective": f,
            "feasible": feasible, "objective_agrees": close,
            "below_reference": bool(feasible and np.isfinite(f)
                                    and f < f_ref - obj_rtol * max(1.0, abs(f_ref)))}


# ------------------------------------------------------------------ the reference
def reference(qp: dict[str, Any]) -> tuple[bool, np.ndarray, float]:
    """cvxpy + Clarabel at REF_TOL: ``(usable, x, f)``; usable = optimal and feasible."""
    import cvxpy as cp
    import scipy.sparse as sp

    n = qp["g"].size
    x = cp.Variable(n)
    h = sp.csc_matrix(qp["h"])
    h = 0.5 * (h + h.T)
    cons = []
    for lo, hi in ((qp["lbx"], qp["ubx"]),):
        eq = lo == hi
        if eq.any():
            cons.append(x[np.flatnonzero(eq)] == lo[eq])
        for idx, sign in ((np.flatnonzero(np.isfinite(lo) & ~eq), 1),
                          (np.flatnonzero(np.isfinite(hi) & ~eq), -1)):
            if idx.size:
                cons.append(x[idx] >= lo[idx] if sign > 0 else x[idx] <= hi[idx])
    a = sp.csr_matrix(qp["a"])
    lo, hi = qp["lba"], qp["uba"]
    eq = lo == hi
    if eq.any():
        cons.append(a[np.flatnonzero(eq)] @ x == lo[eq])
    lo_i, hi_i = np.flatnonzero(np.isfinite(lo) & ~eq), np.flatnonzero(np.isfinite(hi) & ~eq)
    if lo_i.size:
        cons.append(a[lo_i] @ x >= lo[lo_i])
    if hi_i.size:
        cons.append(a[hi_i] @ x <= hi[hi_i])
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(h)) + qp["g"] @ x), cons)
    try:
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=REF_TOL, tol_gap_rel=REF_TOL,
                   tol_feas=REF_TOL, max_iter=500)
    except cp.error.SolverError:
        return False, np.full(n, np.nan), float("nan")
    if prob.status != cp.OPTIMAL or x.value is None:
        return False, np.full(n, np.nan), float("nan")
    xv = np.asarray(x.value, float)
    return max(violation(qp, xv)) <= FEAS_TOL, xv, objective(qp, xv)


# ------------------------------------------------------------------- the plugins
def conic_solver(label: str, data: Any) -> Solve:
    """A ``Solve`` of one configuration's QPs (one sparsity) by CasADi's plugin ``label``
    (or ``plugin-variant``, :data:`VARIANT_OPTIONS`); raises when it cannot be built for
    that structure."""
    import casadi

    hsp = casadi.Sparsity.triplet(*(int(v) for v in data["h_shape"]),
                                  data["h_rows"].tolist(), data["h_cols"].tolist())
    asp = casadi.Sparsity.triplet(*(int(v) for v in data["a_shape"]),
                                  data["a_rows"].tolist(), data["a_cols"].tolist())
    plugin = label.split("-")[0]
    opts = {"error_on_fail": False, **PLUGIN_OPTIONS.get(plugin, {}),
            **VARIANT_OPTIONS.get(label, {})}
    solver = casadi.conic(f"qp_{plugin}", plugin, {"h": hsp, "a": asp}, opts)

    def solve(qp: dict[str, Any]) -> tuple[bool, np.ndarray, float, str]:
        args = dict(h=casadi.DM(hsp, qp["h_vals"]), a=casadi.DM(asp, qp["a_vals"]),
                    g=qp["g"], lbx=qp["lbx"], ubx=qp["ubx"], lba=qp["lba"], uba=qp["uba"],
                    x0=qp["x0"], lam_x0=qp["lam_x0"], lam_a0=qp["lam_a0"])
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as err:
            return False, np.full(qp["g"].size, np.nan), 1e3 * (time.perf_counter() - t0), \
                f"exception: {str(err).strip().splitlines()[-1][:120]}"
        ms = 1e3 * (time.perf_counter() - t0)
        st = solver.stats()
        return bool(st.get("success", False)), np.asarray(sol["x"], float).ravel(), ms, \
            str(st.get("return_status", st.get("success")))

    return solve


# ---------------------------------------------------------------------- evaluation
def evaluate(solve: Solve, qps: Sequence[dict[str, Any]], refs: Sequence[tuple[bool, float]]
             ) -> list[dict[str, Any]]:
    """One verdict per QP (``None`` where the reference is unusable)."""
    out = []
    for qp, (usable, f_ref) in zip(qps, refs, strict=True):
        if not usable:
            out.append(None)
            continue
        ok, x, ms, status = solve(qp)
        v = verdict(qp, ok, x, f_ref)
        v.update(time_ms=ms, status=status)
        out.append(v)
    return out


def summarise(verdicts: Sequence[dict[str, Any] | None]) -> dict[str, Any]:
    """agree_share, unreported/reported failures, times of one plugin's verdicts."""
    vs = [v for v in verdicts if v is not None]
    n = len(vs)
    kinds = [v["kind"] for v in vs]
    times = [v["time_ms"] for v in vs if "time_ms" in v]
    succ = [v for v in vs if v["kind"] != "reported"]
    return {
        "n": n, "agree": kinds.count("agree"),
        "agree_share": kinds.count("agree") / n if n else float("nan"),
        "unreported_failures": kinds.count("unreported"),
        "reported_failures": kinds.count("reported"),
        "unreported_bound_violations": sum(v["bound_violation"] > FEAS_TOL for v in succ),
        "unreported_row_violations": sum(v["row_violation"] > FEAS_TOL for v in succ),
        "unreported_objective_only": sum(v["feasible"] and not v["objective_agrees"]
                                         for v in succ),
        "below_reference": sum(v["below_reference"] for v in vs),
        "max_bound_violation_success": max((v["bound_violation"] for v in succ), default=0.0),
        "time_ms_median": statistics.median(times) if times else float("nan"),
        "time_ms_p95": float(np.percentile(times, 95)) if times else float("nan"),
    }


def choose_default(summary: dict[str, dict[str, Any]], built_everywhere: set[str]
                   ) -> dict[str, Any]:
    """The most accurate of the fast ones (module docstring's rule)."""
    trusted = [p for p, s in summary.items() if s["unreported_failures"] == 0
               and p in built_everywhere and s["n"] > 0 and s["agree_share"] >= MIN_AGREE]
    if not trusted:
        return {"default": None, "rule": RULE, "reason": "no candidate"}
    fastest = min(summary[p]["time_ms_median"] for p in trusted)
    fast = [p for p in trusted if summary[p]["time_ms_median"] <= FAST_FACTOR * fastest]
    best = max(fast, key=lambda p: (summary[p]["agree_share"], -summary[p]["time_ms_median"]))
    return {"default": best, "rule": RULE, "trusted": sorted(trusted), "fast": sorted(fast),
            "fastest_trusted_ms": fastest}


RULE = (f"candidates: unreported_failures == 0, agree_share >= {MIN_AGREE} and built for "
        f"every recorded configuration; "
        f"fast: time_ms_median <= {FAST_FACTOR} x the fastest candidate's; default: the fast "
        f"one with the highest agree_share (ties: lower time_ms_median)")


# --------------------------------------------------------------------------- running
def recorded(refresh: bool) -> list[str]:
    """The configurations' names, recorded first when missing or ``refresh``."""
    import qp_record

    DATA.mkdir(exist_ok=True)
    for src in qp_record.SOURCES:
        path = DATA / f"qp_{src.name}.npz"
        if refresh or not path.exists():
            t0 = time.perf_counter()
            arrays = qp_record.record(src)
            qp_record.save(path, arrays, src)
            print(f"recorded {src.name}: {arrays['g'].shape[0]} of {int(arrays['n_recorded'])} "
                  f"QPs in {time.perf_counter() - t0:.1f} s -> {path.relative_to(HERE.parent)}",
                  flush=True)
    return [src.name for src in qp_record.SOURCES]


def worker(plugin: str, source: str, refs: Path, out: Path, start: int, quick: bool) -> None:
    """Solve ``source``'s QPs from ``start`` with ``plugin``, one JSON line per QP appended
    to ``out`` as soon as it is known (a crash loses no verdict before it)."""
    data = qp_data.load(DATA / f"qp_{source}.npz", quick)
    ref = np.load(refs)
    with out.open("a") as fh:
        try:
            solve = conic_solver(plugin, data)
        except RuntimeError as err:
            fh.write(json.dumps({"build_failed": str(err).strip().splitlines()[-1][:160]}) + "\n")
            return
        qps = qp_data.qp_list(data)
        for k in range(start, len(qps)):
            v = evaluate(solve, [qps[k]], [(bool(ref["usable"][k]), float(ref["f"][k]))])[0]
            fh.write(json.dumps({"k": k, "v": v}) + "\n")
            fh.flush()


def _failed(status: str) -> dict[str, Any]:
    return {"kind": "reported", "status": status, "bound_violation": float("inf"),
            "row_violation": float("inf"), "feasible": False, "objective_agrees": False,
            "below_reference": False}


def run_plugin(plugin: str, source: str, refs: Path, n: int, usable: np.ndarray, quick: bool,
               tmp: Path) -> tuple[list[dict[str, Any] | None], str | None]:
    """Every verdict of ``plugin`` on ``source``, each solve in a child process (hpipm
    segfaults on the condensed QPs): a crash is a reported failure of that QP, and the
    child restarts after it. Returns the verdicts and a build failure, if any."""
    out = tmp / f"{plugin}-{source}.jsonl"
    verdicts: dict[int, dict[str, Any] | None] = {}
    start = 0
    while start < n:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", plugin, source,
               str(refs), str(out), str(start)] + (["--quick"] if quick else [])
        run = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        lines = [json.loads(ln) for ln in out.read_text().splitlines()] if out.exists() else []
        for rec in lines:
            if "build_failed" in rec:
                return [_failed(f"build failed: {rec['build_failed']}") if usable[k] else None
                        for k in range(n)], rec["build_failed"]
            verdicts[rec["k"]] = rec["v"]
        done = max(verdicts, default=-1) + 1
        if run.returncode == 0 and done >= n:
            break
        if run.returncode == 0:
            raise RuntimeError(f"{plugin} on {source}: worker stopped at {done} of {n}: "
                               f"{run.stderr[-300:]}")
        verdicts[done] = _failed(f"crashed (exit {run.returncode})") if usable[done] else None
        start = done + 1
    return [verdicts[k] for k in range(n)], None


def save_lie(source: str, data: Any, k: int, v: dict[str, Any], f_ref: float) -> None:
    """One QP on which qrqp reports success and leaves the bounds: tests/data/qrqp_lie.npz."""
    LIE_PATH.parent.mkdir(exist_ok=True)
    keep = {f: data[f] for f in ("h_shape", "h_rows", "h_cols", "a_shape", "a_rows", "a_cols")}
    per_qp = {f: data[f][k] for f in ("h_vals", "a_vals", "g", "lbx", "ubx", "lba", "uba", "x0",
                                      "lam_x0", "lam_a0")}
    np.savez_compressed(
        LIE_PATH, **keep, **per_qp, reference_objective=np.array(f_ref),
        qrqp_objective=np.array(v["objective"]),
        qrqp_bound_violation=np.array(v["bound_violation"]),
        source=np.array(f"benchmarks/data/qp_{source}.npz QP {k} (closed-loop decision "
                        f"{int(data['step'][k])})"))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--quick", action="store_true", help="every 4th recorded QP")
    ap.add_argument("--record", action="store_true", help="re-record the QPs first")
    ap.add_argument("--plugins", default=",".join(PLUGINS))
    ap.add_argument("--save-lie", action="store_true",
                    help=f"write qrqp's worst unreported bound violation to {LIE_PATH.name}")
    ap.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        plugin, source, refs, out, start = args.worker
        worker(plugin, source, Path(refs), Path(out), int(start), args.quick)
        return 0
    if args.json is None:
        ap.error("--json FILE is required")
    import casadi

    plugins = [p for p in args.plugins.split(",") if p and casadi.has_conic(p.split("-")[0])]
    names = recorded(args.record)
    per: dict[str, list[Any]] = {p: [] for p in plugins}
    per_source: dict[str, dict[str, Any]] = {p: {} for p in plugins}
    built: dict[str, set[str]] = {p: set() for p in plugins}
    sources, ref_ms, ref_failed, n_total = {}, [], 0, 0
    lie: tuple[float, tuple[Any, ...]] | None = None
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        for name in names:
            data = qp_data.load(DATA / f"qp_{name}.npz", args.quick)
            qps = qp_data.qp_list(data)
            usable, fs = np.zeros(len(qps), bool), np.full(len(qps), np.nan)
            for k, qp in enumerate(qps):
                t0 = time.perf_counter()
                usable[k], _, fs[k] = reference(qp)
                ref_ms.append(1e3 * (time.perf_counter() - t0))
            refs = tmp / f"ref-{name}.npz"
            np.savez(refs, usable=usable, f=fs)
            n_total += len(qps)
            ref_failed += int((~usable).sum())
            sources[name] = {"qps": len(qps), "n_vars": int(data["g"].shape[1]),
                             "n_rows": int(data["lba"].shape[1]),
                             "reference_failed": int((~usable).sum()),
                             **{k[5:]: str(v) for k, v in data.items() if k.startswith("meta_")}}
            for p in plugins:
                vs, build_error = run_plugin(p, name, refs, len(qps), usable, args.quick, tmp)
                if build_error is None:
                    built[p].add(name)
                per[p] += vs
                s = summarise(vs)
                per_source[p][name] = {k: s[k] for k in ("n", "agree", "unreported_failures",
                                                         "reported_failures", "time_ms_median")}
                per_source[p][name]["statuses"] = dict(Counter(
                    v["status"] for v in vs if v is not None and v["kind"] != "agree"))
                if p == "qrqp":
                    for k, v in enumerate(vs):
                        if v and v["kind"] == "unreported" and v["bound_violation"] > FEAS_TOL \
                                and (lie is None or v["bound_violation"] > lie[0]):
                            lie = (v["bound_violation"], (name, data, k, v, float(fs[k])))
            print(f"{name}: {len(qps)} QPs, reference unusable on {int((~usable).sum())}; " +
                  ", ".join(f"{p} {per_source[p][name]['agree']}" for p in plugins), flush=True)
    summary = {p: summarise(per[p]) for p in plugins}
    for p in plugins:
        summary[p]["per_source"] = per_source[p]
        summary[p]["built_for"] = sorted(built[p])
    choice = choose_default(summary, {p for p in plugins if built[p] == set(names)})
    result = {"qps": n_total, "reference": "cvxpy + Clarabel", "reference_tol": REF_TOL,
              "reference_failed": ref_failed,
              "reference_time_ms_median": statistics.median(ref_ms), "feas_tol": FEAS_TOL,
              "obj_rtol": OBJ_RTOL, "quick": args.quick, "casadi": casadi.__version__,
              "sources": sources, "plugins": summary, "choice": choice}
    if lie is not None:
        name, data, k, v, f_ref = lie[1]
        result["qrqp_lie"] = {"source": name, "qp": k, "bound_violation": lie[0],
                              "objective": v["objective"], "reference_objective": f_ref}
        if args.save_lie:
            save_lie(*lie[1])
            result["qrqp_lie"]["saved"] = str(LIE_PATH.relative_to(HERE.parent))
    args.json.write_text(json.dumps(result, indent=2, default=float))
    print(f"\n{n_total} QPs, reference (Clarabel) usable on {n_total - ref_failed}; agree = "
          f"success, feasible to {FEAS_TOL:g}, |f - f_ref| <= {OBJ_RTOL:g} max(1, |f_ref|)")
    print("| plugin | agree_share | unreported (bounds / rows / objective) | reported | "
          "median ms | p95 ms | max bound viol. on success |")
    print("|---|---|---|---|---|---|---|")
    for p, s in sorted(summary.items(), key=lambda kv: -kv[1]["agree_share"]):
        print(f"| {p} | {s['agree_share']:.3f} | {s['unreported_failures']} "
              f"({s['unreported_bound_violations']} / {s['unreported_row_violations']} / "
              f"{s['unreported_objective_only']}) | {s['reported_failures']} | "
              f"{s['time_ms_median']:.3f} | {s['time_ms_p95']:.3f} | "
              f"{s['max_bound_violation_success']:.3g} |")
    print(f"\nrule: {RULE}\nmost accurate of the fast ones: {choice['default']} "
          f"(fast: {', '.join(choice.get('fast', []))})")
    if lie is not None:
        print(f"qrqp lie: {result['qrqp_lie']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
