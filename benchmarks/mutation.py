"""Mutation testing of the safety-critical and scoring code (issue 18), with mutmut 3.

    python benchmarks/mutation.py --json mutation.json [--src DIR] [--tests DIR]
        [--workdir DIR] [--jobs 2] [--parallel 2] [--only AREA] [--test-files T ...]

mutmut makes one-line deliberate bugs ("mutants") in the functions listed in ``TARGETS``
below (and only those) and runs, for each mutant, the tests that call the mutated function
(mutmut records which tests reach which function in a first, instrumented run; it forks one
process per mutant, so the imports are paid once). The targets are split in ``AREAS``, one
mutmut run each with the fast tests aimed at that area, ``--parallel`` areas at once. A
mutant is *killed* when a test fails, or when the run exceeds mutmut's limit of 15 times
the tests' unmutated wall time plus 15 s (a *timeout*, counted as killed and reported
apart); *survived* when every test passes; *no tests* when no test reaches it. Survivors
are either killed by a new test or listed, with a one-line reason, as equivalent (the
same behaviour as the original) in ``benchmarks/mutation-equivalents.toml``.

The run happens in a scratch directory: the package sources are copied from ``--src``
(default: this checkout; point it at a fixed snapshot, e.g. a ``git worktree``, so that
edits made while it runs do not disturb it) and the tests from ``--tests`` (default: this
checkout's ``tests/``; ``--test-files`` replaces every area's own test list, e.g. to score
an older suite). The JSON written holds, per module, the counts killed (of which timeouts)
/ survived (of which reached by no test) / equivalent and the score killed / (mutants −
equivalent), every survivor with its diff, the stale equivalents (listed but killed or
gone), the wall and CPU time and the load average before and after. The command prints
the same summary and exits 1 when a survivor is not listed as equivalent.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import fnmatch
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Run as ``python -c MUTMUT run ...`` in the scratch project. Three patches to mutmut 3.4:
# - pytest 9 dropped Node._nodeid, which its stats collector still reads;
# - only the functions of ``TARGETS`` (passed in MPCTRACK_MUTATION_TARGETS) are mutated:
#   mutmut mutates every function of a file, and every mutated function is called through
#   a trampoline that reads the environment on each call, so the hot helpers beside a
#   target (cost terms, the simulator's geometry) slowed its instrumented first pass;
# - it skips decorated classes, so no method of a dataclass (World, Scene) was mutated: a
#   class decorated with @dataclass alone is mutated here (its trampolines are methods and
#   ClassVar-annotated dicts, which are no dataclass fields);
# - its wall-clock timeout compares each running mutant with the estimate of *every*
#   mutant of the same file, so one mutant reached by no test (estimate 0) made every
#   mutant of that file running over 15 s a "timeout" (the guard's mutants, whose tests
#   take ~14 s, were cut at 15-16 s): here each mutant is held to its own tests' time.
MUTMUT = """import json, os, signal, sys, time
from datetime import datetime
import _pytest.nodes as n
if not hasattr(n.Node, '_nodeid'):
    n.Node._nodeid = property(lambda self: self.nodeid)
import libcst as cst
import mutmut.__main__ as mm
import mutmut.file_mutation as fm
TARGETS = json.loads(os.environ['MPCTRACK_MUTATION_TARGETS'])
def qualnames(module):
    out = {}
    for st in module.body:
        if isinstance(st, cst.FunctionDef):
            out[st] = st.name.value
        elif isinstance(st, cst.ClassDef) and isinstance(st.body, cst.IndentedBlock):
            for m in st.body.body:
                if isinstance(m, cst.FunctionDef):
                    out[m] = st.name.value + '.' + m.name.value
    return out
def mutate_file_contents(filename, code, covered_lines=None):
    module, mutations = fm.create_mutations(code, covered_lines)
    keep = set(TARGETS.get(str(filename).replace(os.sep, '/'), ()))
    names = qualnames(module)
    mutations = [m for m in mutations if names.get(m.contained_by_top_level_function) in keep]
    return fm.combine_mutations_to_source(module, mutations)
mm.mutate_file_contents = mutate_file_contents
def is_dataclass(decorator):
    e = decorator.decorator
    e = e.func if isinstance(e, cst.Call) else e
    return (isinstance(e, cst.Name) and e.value == 'dataclass') or (
        isinstance(e, cst.Attribute) and e.attr.value == 'dataclass')
skip = fm.MutationVisitor._skip_node_and_children
def skip_node_and_children(self, node):
    if isinstance(node, cst.ClassDef) and node.decorators and all(
            is_dataclass(d) for d in node.decorators):
        return False
    return skip(self, node)
fm.MutationVisitor._skip_node_and_children = skip_node_and_children
def timeout_checker(mutants):
    files = list({id(m): m for m, _, _ in mutants}.values())
    def inner():
        while True:
            time.sleep(1)
            now = datetime.now()
            for m in files:
                with mm.START_TIMES_BY_PID_LOCK:
                    starts = dict(m.start_time_by_pid)
                    keys = dict(m.key_by_pid)
                for pid, start in starts.items():
                    own = m.estimated_time_of_tests_by_mutant.get(keys.get(pid), 0.0)
                    if (now - start).total_seconds() > (own + 1) * 15:
                        try:
                            os.kill(pid, signal.SIGXCPU)
                        except ProcessLookupError:
                            pass
    return inner
mm.timeout_checker = timeout_checker
sys.argv[0] = 'mutmut'
mm.cli()
"""
EQUIVALENTS = ROOT / "benchmarks" / "mutation-equivalents.toml"

# module file → functions mutated ("name" a module function, "Class.method" a method;
# mutmut 3 does not mutate decorated functions or properties).
TARGETS: dict[str, tuple[str, ...]] = {
    # the NFZ guard (thesis 3.3.1, Fig. 5.2)
    "mpctrack/planners/safety.py": ("NFZGuard.__init__", "NFZGuard._min_clearance",
                                    "NFZGuard._least", "NFZGuard._upwind_escape",
                                    "NFZGuard.filter",
                                    "guard_wind", "make_guard", "guarded"),
    # exact line of sight and NFZ clearance (3.3)
    "mpctrack/world/world.py": ("signed_distance", "World.nfz_clearance",
                                "World.line_of_sight", "World.shadow_centres"),
    "mpctrack/world/geometry.py": ("min_convex_quadratic", "shadow_centre"),
    # metrics (3.4.1, 5.5.1)
    "mpctrack/sim/metrics.py": ("rising_edges", "compute_metrics", "deterministic"),
    "mpctrack/sim/loop.py": ("_arc_clearances",),  # the flown arcs' clearances, batched
    # A*'s admissible heuristic and the scene pruning it relies on (5.4.1)
    "mpctrack/planners/search.py": ("reach_heuristic",),
    "mpctrack/costs/scene.py": ("Scene.near",),
    # the zero-sum game solver (6)
    "mpctrack/games/solvers/zero_sum.py": ("_normalise", "_equilibrium_gap", "_gap_tolerance",
                                           "solve_zero_sum", "_linprog_zero_sum",
                                           "_RestrictedGame.add_col",
                                           "_RestrictedGame.col_block"),
    # the result tables: report cells and the findings' statistics
    "mpctrack/experiments/report.py": ("mean_ci", "fmt", "summarize"),
    "mpctrack/reproduce/spec.py": ("_total", "_min", "_fmt_clipped", "findings", "_delta",
                                   "overall"),
    "mpctrack/reproduce/table.py": ("_cell_records", "Samples.__init__", "Samples.__getitem__",
                                    "Samples._runs", "Samples.statuses", "Samples.seeds",
                                    "Samples.values", "Samples.paired", "paired_check"),
    "mpctrack/reproduce/stats.py": ("paired_verdict",),
    # the chapters' findings: what each table claims and how it decides it (issue 27)
    "mpctrack/reproduce/ch4.py": ("_ranked", "_listing", "best_at", "worst_at", "decreasing",
                                  "below_one_collapses"),
    "mpctrack/reproduce/ch5.py": ("_astar_beats_greedy", "_prediction_helps", "_road_checks",
                                  "_benefit", "_benefits", "_more_benefit", "_t54_derive",
                                  "_benefit_grows", "_benefit_complex_over_simple",
                                  "_less_loss"),
    "mpctrack/reproduce/ch6.py": ("_above_random", "_best", "ranking", "fallback_shares",
                                  "_beats", "_fewer_losses", "_pareto_lower"),
    "mpctrack/reproduce/robustness.py": ("_paired", "costs_visibility", "_spiral_near_70",
                                         "knowing_helps", "_no_incursion", "paired_effects"),
    # the solver findings of the table-5.x reports (paired over identical instances)
    "mpctrack/reproduce/solvers.py": ("_sets", "section", "_f", "derive_with"),
    # the game solvers' answer checks: general-sum equilibria and the zero-sum form
    "mpctrack/games/solvers/bimatrix.py": ("_tol", "equilibrium_gaps", "_verified"),
    "mpctrack/games/solvers/strategic.py": ("_double_centre", "additive_residual",
                                            "zero_sum_equivalent", "_is_equilibrium",
                                            "bimatrix_equilibrium"),
    # the board solvers' pure-equilibrium check (eq. 6.17-6.18) and one tabu step (6.5.3)
    "mpctrack/games/solvers/pure.py": ("pure_nash_equilibria", "_tabu_move",
                                       "_best_non_tabu_neighbour", "_MatrixSource._count",
                                       "_MatrixSource.gains", "_MatrixSource._order",
                                       "_MatrixSource.best_deviation", "_search",
                                       "TabuTables.__init__", "TabuTables.search"),
    # compare: solver labels, references' certification and gap bound, gaps, the summary
    # and the profiles' data
    "mpctrack/experiments/compare.py": ("parse_label",),
    "mpctrack/experiments/references.py": ("certify", "gap_bound"),
    "mpctrack/experiments/compare_report.py": ("_label", "gaps", "summary", "profiles",
                                               "_set_line", "_fastest", "fastest_lines"),
    "mpctrack/experiments/compare_stats.py": ("sgm", "reach", "time_sgm", "fastest_at"),
    # every NMPC / LTV-MPC answer checked before use: bounds, rate, defects, NFZ (issue 23)
    "mpctrack/planners/mpc/checks.py": ("_linear_defect", "_bank_excess", "answer_excess",
                                        "check_answer"),
    # compare's proven lower bound: the search, its root box, the per-term bounds and the
    # interval helpers (the enclosures of BoundProblem.bound / _linear_lb / _fov_lb are
    # checked against brute force by tests/test_references.py, not scored here)
    "mpctrack/experiments/bounds.py": ("_sinc", "_cos_range", "_prod_lo", "_prod_hi", "_sq_min",
                                       "lower_bound", "BoundProblem.__init__",
                                       "BoundProblem._term_lb", "BoundProblem._piece",
                                       "BoundProblem._slope", "BoundProblem.banks_of"),
    # the QP-accuracy benchmark's agreement decision and its choice of the default QP solver
    "benchmarks/qp_accuracy.py": ("objective", "violation", "verdict", "summarise",
                                  "choose_default"),
    # what every answer of the game-solver comparison is held to: its regret and tolerance
    "mpctrack/experiments/game_checks.py": ("regret_tol", "regret"),
    # the game-set loader and the readers it shares with the decision-point sets
    "mpctrack/experiments/game_instances.py": ("is_game_set", "find_game_sets",
                                               "_read_manifest", "_read_arrays", "load_games"),
    "mpctrack/experiments/instances.py": ("load_manifest", "load_npz"),
}

# One mutmut run per area, each with the fast tests aimed at its functions (test files, or
# pytest node ids): mutmut's first pass runs all of an area's tests instrumented, and each
# mutant re-runs every test that reached its function. Whole simulations (the NFZ
# invariant, long runs) reach the guard and the geometry too, but cost minutes per mutant.
AREAS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # the guard's decisions and clearances against a plain-loop reference; the adversarial
    # flights (test_guard_properties, test_safety's hypothesis test) stay in CI, not here
    "guard": (("mpctrack/planners/safety.py",),
              ("tests/test_mutation_guard.py",
               "tests/test_safety.py::test_guard_is_transparent_far_from_zones")),
    "line_of_sight": (("mpctrack/world/world.py", "mpctrack/world/geometry.py"),
                      ("tests/test_line_of_sight.py", "tests/test_mutation_geometry.py",
                       "tests/test_mut_world.py")),
    "metrics": (("mpctrack/sim/metrics.py", "mpctrack/sim/loop.py"),
                ("tests/test_metrics.py", "tests/test_mutation_kills.py",
                 "tests/test_sim_batched.py")),
    "search": (("mpctrack/planners/search.py", "mpctrack/costs/scene.py"),
               ("tests/test_mutation_search.py",
                "tests/test_search.py::test_reach_heuristic_is_admissible_at_every_node",
                "tests/test_search.py::test_reach_heuristic_is_not_trivial",
                "tests/test_search.py::test_astar_equals_exhaustive_enumeration",
                "tests/test_costs.py::test_scene_near_keeps_every_cost")),
    "zero_sum": (("mpctrack/games/solvers/zero_sum.py",),
                 ("tests/test_games_solvers.py", "tests/test_mutation_kills.py",
                  "tests/test_zero_sum_tolerance.py", "tests/test_games_do_block.py")),
    "report": (("mpctrack/experiments/report.py", "mpctrack/reproduce/spec.py",
                "mpctrack/reproduce/table.py", "mpctrack/reproduce/stats.py"),
               ("tests/test_stats.py", "tests/test_findings.py", "tests/test_report_layer.py",
                "tests/test_mutation_spec.py")),
    # each finding fed constructed runs where it must hold, be reversed, or sit just
    # above / below the 5 % threshold (tests/verdict_samples.py)
    "findings": (("mpctrack/reproduce/ch4.py", "mpctrack/reproduce/ch5.py",
                  "mpctrack/reproduce/ch6.py", "mpctrack/reproduce/robustness.py"),
                 ("tests/test_verdicts_ch4.py", "tests/test_verdicts_ch5.py",
                  "tests/test_verdicts_ch6.py", "tests/test_verdicts_robustness.py")),
    "solver_findings": (("mpctrack/reproduce/solvers.py",), ("tests/test_verdicts_solvers.py",)),
    # nashpy's answers and the fallback's perturbed just inside / outside each tolerance
    "game_checks": (("mpctrack/games/solvers/bimatrix.py", "mpctrack/games/solvers/strategic.py"),
                    ("tests/test_game_tolerances.py", "tests/test_bimatrix.py",
                     "tests/test_games_mixed.py::test_bimatrix_equilibrium_is_a_nash_point")),
    "pure": (("mpctrack/games/solvers/pure.py",), ("tests/test_mut_pure.py",
                                                    "tests/test_tabu_matrix.py",
                                                    "tests/test_tabu_walk.py")),
    # a two-instance, two-solver compare computed by hand
    "compare": (("mpctrack/experiments/compare.py", "mpctrack/experiments/references.py",
                 "mpctrack/experiments/compare_report.py", "mpctrack/experiments/compare_stats.py"),
                ("tests/test_compare_handcomputed.py", "tests/test_compare_bounds.py",
                 "tests/test_compare_summary.py", "tests/test_mut_compare_report.py")),
    # this round's new code, each with a small problem computed by hand
    "mpc_checks": (("mpctrack/planners/mpc/checks.py",), ("tests/test_mut_checks.py",)),
    "bounds": (("mpctrack/experiments/bounds.py",), ("tests/test_mut_bounds.py",)),
    "qp_agreement": (("benchmarks/qp_accuracy.py",), ("tests/test_mut_qp.py",)),
    "game_loader": (("mpctrack/experiments/game_instances.py",
                     "mpctrack/experiments/instances.py", "mpctrack/experiments/game_checks.py"),
                    ("tests/test_mut_game_loader.py", "tests/test_mut_game_checks.py")),
}

# every test file any area runs (the default of --test-files, for reference)
TEST_FILES = tuple(dict.fromkeys(t for _, ts in AREAS.values() for t in ts))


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
    dirs = ["mpctrack/"]
    if any(t.startswith("benchmarks/") for t in targets):
        # a benchmark script's functions: its directory's scripts (not the data) are copied
        # and mutated in place; the tests load the script by path as the module
        # ``benchmarks.<name>``, the name mutmut gives its mutants (tests/test_mut_qp.py)
        (work / "benchmarks").mkdir()
        for f in (src / "benchmarks").glob("*.py"):
            shutil.copy(f, work / "benchmarks" / f.name)
        dirs.append("benchmarks/")
    files = sorted(p.relative_to(work).as_posix() for d in dirs
                   for p in (work / d).rglob("*.py"))
    skip = [f for f in files if f not in targets]
    test_files = present(work, test_files)
    cfg = ["[mutmut]", "paths_to_mutate ="] + [f"    {d}" for d in dirs] + ["do_not_mutate ="]
    cfg += [f"    {f}" for f in skip]
    cfg += ["tests_dir ="] + [f"    {t}" for t in test_files]
    (work / "setup.cfg").write_text("\n".join(cfg) + "\n")


def present(work: Path, test_files: tuple[str, ...]) -> list[str]:
    """The entries of ``test_files`` (files or node ids) whose file exists under ``work``."""
    return [t for t in test_files if (work / t.split("::")[0]).exists()]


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
    for meta in (work / "mutants").rglob("*.py.meta"):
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
        if module not in sources:  # top-level functions and methods, by line numbers
            text = path.read_text()
            lines = text.splitlines()
            tree = ast.parse(text)
            nodes = [n for top in tree.body for n in
                     ([top] if isinstance(top, ast.FunctionDef) else
                      [m for m in top.body if isinstance(m, ast.FunctionDef)]
                      if isinstance(top, ast.ClassDef) else [])]
            sources[module] = {n.name: "\n".join(lines[n.lineno - 1:n.end_lineno])
                               for n in nodes}
        funcs = sources[module]
        orig = funcs.get(func.rsplit("__mutmut_", 1)[0] + "__mutmut_orig", "")
        mutant = funcs.get(func, "")
        lines = difflib.unified_diff(orig.splitlines()[1:], mutant.splitlines()[1:],
                                     lineterm="", n=0)
        out[name] = "\n".join(x for x in lines if x[:1] in "+-" and x[:3] not in ("+++", "---"))
    return out


def run_area(area: str, work: Path, src: Path, tests: Path, targets: dict[str, tuple[str, ...]],
             test_files: tuple[str, ...], jobs: int) -> dict:
    """One mutmut run over ``targets`` with ``test_files``: its results and costs."""
    work.mkdir(parents=True)
    prepare(work, src, tests, targets, test_files)
    globs = [mutant_glob(p, f) for p, fs in targets.items() for f in fs]
    env = dict(os.environ, PYTHONHASHSEED="0", HYPOTHESIS_PROFILE="ci",
               MPCTRACK_MUTATION_TARGETS=json.dumps(targets))
    start = time.perf_counter()
    # mutmut's own module must be imported as mutmut.__main__, not run as __main__ (its
    # trampolines import it again, which would set the multiprocessing start method twice)
    with subprocess.Popen([sys.executable, "-c", MUTMUT, "run", "--max-children", str(jobs),
                           *globs], cwd=work, env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True) as proc:
        out, _ = proc.communicate()
    wall = time.perf_counter() - start
    stats = json.loads((work / "mutants" / "mutmut-stats.json").read_text()) \
        if (work / "mutants" / "mutmut-stats.json").exists() else {}
    return {"area": area, "wall_s": round(wall, 1), "returncode": proc.returncode,
            "results": collect(work, globs),
            "globs": globs, "tests": present(work, test_files), "output": out[-3000:],
            "stats_pass_cpu_s": round(stats.get("stats_time", 0.0), 1),
            "tests_run_s": round(sum(stats.get("duration_by_test", {}).values()), 1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, required=True, help="where to write the results")
    ap.add_argument("--src", type=Path, default=ROOT, help="checkout whose package is mutated")
    ap.add_argument("--tests", type=Path, default=ROOT / "tests", help="the tests to run")
    ap.add_argument("--workdir", type=Path, help="scratch directory (default: a temporary one)")
    ap.add_argument("--jobs", type=int, default=2, help="mutants tested at once per area")
    ap.add_argument("--parallel", type=int, default=2, help="areas run at once")
    ap.add_argument("--only", default="", help="run only this area, or the areas (or module "
                    "paths) containing this")
    ap.add_argument("--test-files", nargs="*", help="run these tests (files or node ids) in "
                    "every area instead of each area's own (e.g. a whole old suite)")
    args = ap.parse_args(argv)

    # an area's exact name selects that area alone ("report" is also in compare_report.py)
    areas = {args.only: AREAS[args.only]} if args.only in AREAS else {
        a: (mods, tests) for a, (mods, tests) in AREAS.items()
        if args.only in a or any(args.only in m for m in mods)}
    work = args.workdir or Path(tempfile.mkdtemp(prefix="mpctrack-mutation-"))
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    src, tests = args.src.resolve(), args.tests.resolve()
    load0, cpu0, start = os.getloadavg(), resource.getrusage(resource.RUSAGE_CHILDREN), \
        time.perf_counter()
    with ThreadPoolExecutor(max(1, args.parallel)) as pool:
        runs = list(pool.map(lambda item: run_area(
            item[0], work / item[0], src, tests,
            {m: TARGETS[m] for m in item[1][0] if args.only in item[0] or args.only in m},
            tuple(args.test_files) if args.test_files else item[1][1], args.jobs),
            areas.items()))
    wall = time.perf_counter() - start
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    load1 = os.getloadavg()
    results = {name: (*res, run["area"]) for run in runs for name, res in run["results"].items()}
    failed = [run for run in runs if run["returncode"] != 0]
    for run in failed:
        sys.stdout.write(run["output"])
        print(f"mutation: mutmut failed in area {run['area']} (exit {run['returncode']})")
    if not results or failed:
        print("mutation: mutmut produced no results" if not results else "")
        return 2

    equivalents = load_equivalents()
    globs = [g for run in runs for g in run["globs"]]
    modules: dict[str, dict[str, float]] = {}
    survivors, stale = [], []
    for name, (path, status, area) in sorted(results.items()):
        row = modules.setdefault(path, {"area": area, "mutants": 0, "killed": 0, "survived": 0,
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
            survivors.append({"mutant": name, "module": path, "status": status, "area": area})
    stale += [{"mutant": n, "why": "listed as equivalent but no such mutant"}
              for n in equivalents if n not in results and any(
                  fnmatch.fnmatchcase(n, g) for g in globs)]
    for run in runs:
        diffs = diffs_of(work / run["area"], [s["mutant"] for s in survivors
                                              if s["area"] == run["area"]])
        for s in survivors:
            s["diff"] = diffs.get(s["mutant"], s.get("diff", ""))
    for row in modules.values():
        live = row["mutants"] - row["equivalent"]
        row["score"] = round(row["killed"] / live, 4) if live else 1.0
    killed = sum(r["killed"] for r in modules.values())
    live = sum(r["mutants"] - r["equivalent"] for r in modules.values())
    report = {"tool": "mutmut " + _mutmut_version(), "src": str(src), "tests_dir": str(tests),
              "targets": {m: TARGETS[m] for _, (ms, _) in areas.items() for m in ms},
              "wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "jobs": args.jobs,
              "parallel": args.parallel, "cores": os.cpu_count(),
              "load_before": [round(x, 2) for x in load0],
              "load_after": [round(x, 2) for x in load1],
              "areas": {r["area"]: {k: r[k] for k in ("wall_s", "stats_pass_cpu_s",
                                                      "tests_run_s", "tests")} for r in runs},
              "modules": modules, "total": {"mutants": len(results), "killed": killed,
                                            "live": live,
                                            "score": round(killed / live, 4) if live else 1.0},
              "survivors": survivors, "stale_equivalents": stale}
    args.json.write_text(json.dumps(report, indent=1, ensure_ascii=False) + "\n")
    print(f"mutmut on {len(results)} mutants in {len(runs)} areas ({args.parallel} at once, "
          f"{args.jobs} jobs each): {wall:.0f} s wall, {cpu:.0f} s CPU, load "
          f"{load0[0]:.1f} -> {load1[0]:.1f} (1-min avg), {os.cpu_count()} cores")
    for r in runs:
        print(f"  area {r['area']}: {r['wall_s']:.0f} s wall, first pass "
              f"{r['stats_pass_cpu_s']:.0f} s CPU, tests {', '.join(r['tests'])}")
    print(f"{'module':38s} {'mutants':>7s} {'killed':>6s} {'(t/o)':>5s} {'surv':>4s} "
          f"{'(none)':>6s} {'equiv':>5s} score")
    for path, r in sorted(modules.items()):
        print(f"{path:38s} {r['mutants']:7d} {r['killed']:6d} {r['timeout']:5d} "
              f"{r['survived']:4d} {r['no_tests']:6d} {r['equivalent']:5d} "
              f"{100 * r['score']:5.1f}%")
    print(f"{'total':38s} {len(results):7d} {killed:6d} "
          f"{sum(r['timeout'] for r in modules.values()):5d} {len(survivors):4d} "
          f"{sum(r['no_tests'] for r in modules.values()):6d} "
          f"{sum(r['equivalent'] for r in modules.values()):5d} "
          f"{100 * report['total']['score']:5.1f}%")
    print("(t/o): of the killed, by mutmut's timeout (wall > 15 x (the tests' unmutated "
          "time + 1 s)); (none): of the survivors, reached by no test")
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
