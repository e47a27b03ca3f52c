"""Mutation testing of the safety-critical and scoring code (issue 18), with mutmut 3.

    python benchmarks/mutation.py --json mutation.json [--src DIR] [--tests DIR]
        [--workdir DIR] [--jobs 2] [--only MODULE_SUBSTRING]

mutmut makes one-line deliberate bugs ("mutants") in the functions listed in ``TARGETS``
below and runs, for each mutant, the tests of ``TEST_FILES`` that call the mutated function
(mutmut records which tests reach which function in a first, instrumented run; it forks one
process per mutant, so the imports are paid once). A mutant is *killed* when a test fails
(or the run exceeds mutmut's CPU limit: a timeout), *survived* when every test passes.
Survivors are either killed by a new test or listed, with a one-line reason, as equivalent
(the same behaviour as the original) in ``benchmarks/mutation-equivalents.toml``.

The run happens in a scratch directory: the package sources are copied from ``--src``
(default: this checkout; point it at a fixed snapshot, e.g. a ``git worktree``, so that
edits made while it runs do not disturb it) and the tests from ``--tests`` (default: this
checkout's ``tests/``). The JSON written holds, per module, the counts killed / survived /
equivalent / no tests / timeout and the score killed / (mutants − equivalent), every
survivor with its diff, the stale equivalents (listed but killed or gone) and the wall
time. The command prints the same summary and exits 1 when a survivor is not listed as
equivalent.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import fnmatch
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# pytest 9 dropped Node._nodeid, which mutmut 3.4's stats collector still reads
MUTMUT = ("import sys, _pytest.nodes as n\n"
          "if not hasattr(n.Node, '_nodeid'):\n"
          "    n.Node._nodeid = property(lambda self: self.nodeid)\n"
          "from mutmut.__main__ import cli; sys.argv[0] = 'mutmut'; cli()")
EQUIVALENTS = ROOT / "benchmarks" / "mutation-equivalents.toml"

# module file → functions mutated ("name" a module function, "Class.method" a method;
# mutmut 3 does not mutate decorated functions, properties or dataclass bodies).
TARGETS: dict[str, tuple[str, ...]] = {
    # the NFZ guard (thesis 3.3.1, Fig. 5.2)
    "mpctrack/planners/safety.py": ("NFZGuard.__init__", "NFZGuard._min_clearance",
                                    "NFZGuard.filter", "guard_wind", "make_guard", "guarded"),
    # exact line of sight and NFZ clearance (3.3)
    "mpctrack/world/world.py": ("signed_distance", "World.nfz_clearance",
                                "World.line_of_sight", "World.shadow_centres"),
    "mpctrack/world/geometry.py": ("min_convex_quadratic", "shadow_centre"),
    # metrics (3.4.1, 5.5.1)
    "mpctrack/sim/metrics.py": ("rising_edges", "compute_metrics", "deterministic"),
    # A*'s admissible heuristic and the scene pruning it relies on (5.4.1)
    "mpctrack/planners/search.py": ("reach_heuristic",),
    "mpctrack/costs/thesis.py": ("Scene.near",),
    # the zero-sum game solver (6)
    "mpctrack/games/solvers/zero_sum.py": ("_normalise", "_equilibrium_gap", "_gap_tolerance",
                                           "solve_zero_sum", "_linprog_zero_sum"),
    # the result tables: report cells and the findings' statistics
    "mpctrack/experiments/report.py": ("mean_ci", "fmt", "summarize"),
    "mpctrack/reproduce/spec.py": ("_cell_records", "_total", "_min"),
    "mpctrack/reproduce/stats.py": ("paired_verdict",),
}

# the tests mutmut runs (only those that reach a mutated function run for its mutants)
TEST_FILES = (
    "tests/test_safety.py", "tests/test_line_of_sight.py", "tests/test_metrics.py",
    "tests/test_search.py", "tests/test_costs.py", "tests/test_games_solvers.py",
    "tests/test_stats.py", "tests/test_findings.py", "tests/test_report_layer.py",
    "tests/test_guard_properties.py", "tests/test_mutation_kills.py",
)


def mutant_glob(path: str, function: str) -> str:
    """mutmut 3's name pattern for the mutants of one function of ``path``."""
    module = path.removesuffix(".py").replace("/", ".")
    if "." in function:
        cls, meth = function.split(".")
        return f"{module}.xǁ{cls}ǁ{meth}__mutmut_*"
    return f"{module}.x_{function}__mutmut_*"


def prepare(work: Path, src: Path, tests: Path, targets: dict[str, tuple[str, ...]],
            test_files: tuple[str, ...] = TEST_FILES) -> None:
    """The scratch project mutmut runs in: package, formulations as a package, tests."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(src / "mpctrack", work / "mpctrack", ignore=ignore)
    # the formulations are package data mapped from the top level (pyproject); here they
    # sit inside the copied package, so mpctrack.formulations is found without the
    # editable install's finder (which would read the live checkout)
    shutil.copytree(src / "formulations", work / "mpctrack" / "formulations", ignore=ignore)
    (work / "mpctrack" / "formulations" / "__init__.py").write_text("")
    shutil.copytree(tests, work / "tests", ignore=ignore)
    shutil.copy(src / "pyproject.toml", work / "pyproject.toml")
    files = sorted(p.relative_to(work).as_posix() for p in (work / "mpctrack").rglob("*.py"))
    skip = [f for f in files if f not in targets]
    test_files = [t for t in test_files if (work / t).exists()]
    cfg = ["[mutmut]", "paths_to_mutate = mpctrack/", "do_not_mutate ="]
    cfg += [f"    {f}" for f in skip]
    cfg += ["tests_dir ="] + [f"    {t}" for t in test_files]
    (work / "setup.cfg").write_text("\n".join(cfg) + "\n")


def load_equivalents(path: Path = EQUIVALENTS) -> dict[str, str]:
    """``{mutant name: reason}`` from the checked-in equivalents file."""
    if not path.exists():
        return {}
    data = tomllib.loads(path.read_text())
    return {e["mutant"]: e["reason"] for e in data.get("equivalent", [])}


STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests",
          34: "skipped", 35: "suspicious", 36: "timeout", -24: "timeout", 24: "timeout",
          152: "timeout", 255: "timeout", -11: "segfault", None: "not checked"}


def collect(work: Path, globs: list[str]) -> dict[str, tuple[str, str]]:
    """``{mutant name: (module file, status)}`` of the mutants matching ``globs``."""
    out = {}
    for meta in (work / "mutants" / "mpctrack").rglob("*.py.meta"):
        rel = meta.relative_to(work / "mutants").as_posix().removesuffix(".meta")
        data = json.loads(meta.read_text())
        for name, code in data["exit_code_by_key"].items():
            if any(fnmatch.fnmatchcase(name, g) for g in globs):
                out[name] = (rel, STATUS.get(code, f"exit {code}"))
    return out


def diffs_of(work: Path, names: list[str]) -> dict[str, str]:
    """``{mutant: its diff}`` (changed lines only), read from mutmut's mutated files, where
    each mutant is a copy of the function named ``<function>__mutmut_<k>`` beside
    ``<function>__mutmut_orig``."""
    sources: dict[str, dict[str, str]] = {}
    out = {}
    for name in names:
        module, func = name.rsplit(".", 1)
        path = work / "mutants" / (module.replace(".", "/") + ".py")
        if module not in sources:
            text = path.read_text()
            sources[module] = {n.name: ast.get_source_segment(text, n) or "" for n in
                               ast.walk(ast.parse(text)) if isinstance(n, ast.FunctionDef)}
        funcs = sources[module]
        orig = funcs.get(func.rsplit("__mutmut_", 1)[0] + "__mutmut_orig", "")
        mutant = funcs.get(func, "")
        lines = difflib.unified_diff(orig.splitlines()[1:], mutant.splitlines()[1:],
                                     lineterm="", n=0)
        out[name] = "\n".join(x for x in lines if x[:1] in "+-" and x[:3] not in ("+++", "---"))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, required=True, help="where to write the results")
    ap.add_argument("--src", type=Path, default=ROOT, help="checkout whose package is mutated")
    ap.add_argument("--tests", type=Path, default=ROOT / "tests", help="the tests to run")
    ap.add_argument("--workdir", type=Path, help="scratch directory (default: a temporary one)")
    ap.add_argument("--jobs", type=int, default=2, help="mutants tested at once (2 cores)")
    ap.add_argument("--only", default="", help="mutate only modules whose path contains this")
    ap.add_argument("--test-files", nargs="*", help="run only these of TEST_FILES")
    args = ap.parse_args(argv)

    targets = {p: f for p, f in TARGETS.items() if args.only in p}
    globs = [mutant_glob(p, f) for p, fs in targets.items() for f in fs]
    work = args.workdir or Path(tempfile.mkdtemp(prefix="mpctrack-mutation-"))
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    test_files = tuple(args.test_files) if args.test_files else TEST_FILES
    prepare(work, args.src.resolve(), args.tests.resolve(), targets, test_files)
    env = dict(os.environ, PYTHONHASHSEED="0", HYPOTHESIS_PROFILE="ci")
    start = time.perf_counter()
    # mutmut's own module must be imported as mutmut.__main__, not run as __main__ (its
    # trampolines import it again, which would set the multiprocessing start method twice)
    run = subprocess.run([sys.executable, "-c", MUTMUT, "run", "--max-children", str(args.jobs),
                          *globs], cwd=work, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    results = collect(work, globs)
    if not results:
        sys.stdout.write(run.stdout[-4000:] + run.stderr[-4000:])
        print("mutation: mutmut produced no results")
        return 2

    equivalents = load_equivalents()
    modules: dict[str, dict[str, float]] = {}
    survivors, stale = [], []
    for name, (path, status) in sorted(results.items()):
        row = modules.setdefault(path, {"mutants": 0, "killed": 0, "survived": 0,
                                        "equivalent": 0, "no_tests": 0, "timeout": 0})
        row["mutants"] += 1
        if status in ("killed", "timeout", "segfault"):
            row["killed"] += 1
            row["timeout"] += status == "timeout"
            if name in equivalents:
                stale.append({"mutant": name, "why": f"listed as equivalent but {status}"})
        elif name in equivalents:
            row["equivalent"] += 1
        else:
            row["survived"] += 1
            row["no_tests"] += status == "no tests"
            survivors.append({"mutant": name, "module": path, "status": status})
    stale += [{"mutant": n, "why": "listed as equivalent but no such mutant"}
              for n in equivalents if n not in results and any(
                  fnmatch.fnmatchcase(n, g) for g in globs)]
    diffs = diffs_of(work, [s["mutant"] for s in survivors])
    for s in survivors:
        s["diff"] = diffs.get(s["mutant"], "")
    for row in modules.values():
        live = row["mutants"] - row["equivalent"]
        row["score"] = round(row["killed"] / live, 4) if live else 1.0
    killed = sum(r["killed"] for r in modules.values())
    live = sum(r["mutants"] - r["equivalent"] for r in modules.values())
    report = {"tool": "mutmut " + _mutmut_version(), "src": str(args.src.resolve()),
              "tests": [t for t in test_files if (work / t).exists()],
              "targets": targets, "wall_s": round(wall, 1), "jobs": args.jobs,
              "modules": modules, "total": {"mutants": len(results), "killed": killed,
                                            "live": live,
                                            "score": round(killed / live, 4) if live else 1.0},
              "survivors": survivors, "stale_equivalents": stale}
    args.json.write_text(json.dumps(report, indent=1, ensure_ascii=False) + "\n")
    print(f"mutmut on {len(results)} mutants, {args.jobs} jobs, {wall:.0f} s wall")
    print(f"{'module':44s} {'mutants':>7s} {'killed':>6s} {'surv':>5s} {'equiv':>5s} score")
    for path, r in sorted(modules.items()):
        print(f"{path:44s} {r['mutants']:7d} {r['killed']:6d} {r['survived']:5d} "
              f"{r['equivalent']:5d} {100 * r['score']:5.1f}%")
    print(f"{'total':44s} {len(results):7d} {killed:6d} {len(survivors):5d} "
          f"{len(results) - killed - len(survivors):5d} {100 * report['total']['score']:5.1f}%")
    for s in survivors:
        print(f"survived: {s['mutant']} ({s['status']})\n{s['diff']}")
    for s in stale:
        print(f"stale equivalent: {s['mutant']}: {s['why']}")
    if not args.workdir:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if survivors else 0


def _mutmut_version() -> str:
    from importlib.metadata import version

    return version("mutmut")


if __name__ == "__main__":
    sys.exit(main())
