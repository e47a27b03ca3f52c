"""The ``mpctrack`` command (docs/architecture.md; the public contract is in README.md).

Exit codes: 0 success; 2 bad input, reported as one line
``mpctrack: error: <file>: <field>: <reason>`` with no traceback and no output files;
1 internal failure.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from mpctrack.cli_args import positive_float, split_top
from mpctrack.cli_args import positive_int as _positive_int
from mpctrack.problem.config import FormulationError
from mpctrack.problem.registry import PLUGINS_ENV

ARGS = "<command line>"


class UsageError(Exception):
    """Bad command-line arguments: reported like a bad formulation field."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{ARGS}: {field}: {reason}")
        self.field, self.reason = field, reason

    def __reduce__(self) -> tuple[Any, tuple[str, str], dict[str, Any]]:  # across workers
        return type(self), (self.field, self.reason), dict(self.__dict__)


def overridden(form: Any, changes: dict[str, Any]) -> Any:
    """``form.override(changes)`` with its errors blamed on ``--set KEY``, not on the file."""
    try:
        return form.override(changes)
    except FormulationError as err:
        raise UsageError(f"--set {err.field}", err.reason) from None


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(self.prog.split()[-1] if " " in self.prog else "arguments", message)


_duration = positive_float("--duration")  # --duration SECONDS


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """--help shows every default (argparse shows it only for options with a help text)."""

    def _format_action(self, action: argparse.Action) -> str:
        if action.help is None and action.option_strings:
            action.help = "(default: %(default)s)"
        return super()._format_action(action)


def _common() -> argparse.ArgumentParser:
    c = argparse.ArgumentParser(add_help=False)
    c.add_argument("--plugin", action="append", default=[], metavar="MODULE_OR_FILE",
                   help="import a plugin (a module name or a .py file) that registers "
                        "planners, targets, predictors, cost terms or tables; repeatable; "
                        f"${PLUGINS_ENV} adds more")
    return c


def _overrides(c: argparse.ArgumentParser) -> None:
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="sets",
                   help="override a formulation key (dotted path, TOML value: "
                        "uav.0.speed=18, planners.astar.horizon=8); repeatable")


def build_parser() -> Parser:
    p = Parser(prog="mpctrack", description="UAV ground-target tracking toolbox "
                                            "(Theodorakopoulos 2009, reproduced and extended)",
               formatter_class=HelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    common = _common()

    def add(name: str, **kw: Any) -> Parser:
        return sub.add_parser(name, parents=[common], formatter_class=HelpFormatter, **kw)

    add("list", help="formulations, planners, target behaviours and tables")

    t = add("thesis", help="where a thesis equation lives in the code (from the docstrings)")
    t.add_argument("equation", nargs="?", help="an equation number such as 5.2; omit for all")
    t.add_argument("--markdown", action="store_true",
                   help="print the whole map as Markdown (docs/thesis-map.md)")

    s = add("schema", help="every formulation key and planner option: type, default, bounds, "
                           "unit, doc")
    s.add_argument("what", nargs="?", help="a section (sim, world, uav, target, metrics, …), a "
                                           "planner kind (astar), a target behaviour, or "
                                           "cost-terms; omit to list them")
    s.add_argument("--markdown", action="store_true",
                   help="print the whole reference as Markdown (docs/formulation.md)")

    r = add("run", help="simulate one formulation with one planner")
    r.add_argument("formulation", help="a .toml path or a shipped formulation name")
    r.add_argument("--planner", help="planner variant (default: the formulation's)")
    r.add_argument("--seed", type=_positive_int("--seed", 0), default=0)
    r.add_argument("--duration", type=_duration, help="override sim.duration, s")
    r.add_argument("--out", default="runs", help="output directory (results.jsonl, plots)")
    r.add_argument("--plot", action="store_true", help="save trajectory and timeline PNGs")
    r.add_argument("--gif", action="store_true", help="save an animation of the run")
    r.add_argument("--save-log", action="store_true",
                   help="store the log arrays (DIR/logs/*.npz) for `mpctrack plot`")
    _overrides(r)

    b = add("bench", help="formulations × planners × seeds, with a report")
    b.add_argument("formulations", nargs="+")
    b.add_argument("--planners", help="comma-separated variants (default: each formulation's)")
    b.add_argument("--seeds", type=_positive_int("--seeds"), default=3)
    b.add_argument("--duration", type=_duration)
    b.add_argument("--workers", type=_positive_int("--workers"), default=2)
    b.add_argument("--executor", choices=("serial", "processes", "dask"), default=None)
    b.add_argument("--scheduler", help="Dask scheduler: tcp://HOST:PORT or 'local'")
    b.add_argument("--out", default="runs/bench")
    b.add_argument("--resume", action="store_true", help="skip runs already in results.jsonl")
    b.add_argument("--save-logs", action="store_true",
                   help="store every run's log arrays (DIR/logs/*.npz) for `mpctrack plot`")
    _overrides(b)
    b.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="sweep a formulation key; several --grid make their Cartesian "
                        "product, each combination a variant recorded with its overrides")

    pl = add("plot", help="re-draw figures from a results directory, no re-run")
    pl.add_argument("results_dir")
    pl.add_argument("--gif", action="store_true", help="also animate each stored log")

    q = add("reproduce", help="reproduce thesis tables (table-4.1 … or all)")
    q.add_argument("tables", nargs="+", help="table names, or 'all'")
    q.add_argument("--quick", action="store_true", help="fewer seeds, shorter runs")
    q.add_argument("--out", default="runs/reproduce")
    q.add_argument("--workers", type=_positive_int("--workers"), default=2)
    q.add_argument("--executor", choices=("serial", "processes", "dask"), default=None)
    q.add_argument("--scheduler")
    q.add_argument("--resume", action="store_true")
    q.add_argument("--no-figures", action="store_true")
    q.add_argument("--seeds", type=_positive_int("--seeds"), default=None,
                   help="seeds per cell for every table (default: the table's own)")
    from mpctrack.compare_cli import add_parsers

    add_parsers(add)  # instances, compare (issue 14)
    from mpctrack import peers_cli

    peers_cli.add_parser(add)  # peers install acados (issue 23 item 5)
    return p


def _executor(args: argparse.Namespace) -> str:
    if args.executor:
        return args.executor
    return "dask" if args.scheduler else "processes"


def cmd_list() -> int:
    from mpctrack.problem import registry
    from mpctrack.problem.load import formulation_dir
    from mpctrack.reproduce.spec import tables
    from mpctrack.sim.build import load_formulation

    print("Formulations:")
    for path in sorted(formulation_dir().glob("*.toml")):
        form = load_formulation(path)
        variants = ", ".join(form.planners) or "-"
        print(f"  {form.name:<28} {form.thesis:<32} planners: {variants}")
    print("\nPlanners:")
    for name, e in registry.planners().items():
        print(f"  {name:<28} {e.doc}")
    print("\nTarget behaviours:")
    for name, e in registry.targets().items():
        print(f"  {name:<28} {e.doc}")
    print("\nTables (mpctrack reproduce NAME):")
    for name, spec in tables().items():
        print(f"  {name:<28} {spec.title}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from mpctrack.experiments.results import ResultsWriter, safe_name, save_log
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation, with_world
    from mpctrack.sim.loop import simulate

    form = load_formulation(find_formulation(args.formulation))
    changes = parse_sets(args.sets)
    if changes:
        form = with_world(overridden(form, changes))
    spec = planner_spec(form, args.planner)
    if args.duration is not None:
        form = form.with_duration(args.duration)
    result = simulate(form, spec, seed=args.seed)
    out = Path(args.out)
    record = result.record()
    if changes:
        record["overrides"] = changes
    appended = ResultsWriter(out).append(record)
    m = result.metrics
    from mpctrack.experiments.report import RUN_METRICS, metric_line

    print(f"{form.name} · {spec.name} · seed {args.seed} · {m['duration_s']:.0f} s simulated "
          "(conventions: docs/conventions.md)")
    for key in RUN_METRICS:
        if key in m:
            print(f"  {metric_line(key, m[key])}")
    stem = f"{safe_name(form.name)}-{safe_name(spec.name)}-seed{args.seed}"
    if args.plot:
        from mpctrack.experiments.plots import trajectory, visibility_timeline

        trajectory(result, out / f"{stem}.png")
        visibility_timeline(result, out / f"{stem}-timeline.png")
        print(f"  plot                   {out / f'{stem}.png'}")
    if args.gif:
        from mpctrack.experiments.plots import animate

        print(f"  animation              {animate(result, out / f'{stem}.gif')}")
    if args.save_log:
        print(f"  log                    {save_log(result, out)}")
    print(f"  results                {out / 'results.jsonl'}"
          + ("" if appended else " (this run was already there: not appended again)"))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from mpctrack.experiments.report import bench_report
    from mpctrack.experiments.results import write_atomic
    from mpctrack.experiments.sweep import Job, run_sweep
    from mpctrack.problem import registry
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation, with_world

    jobs = []
    sets = parse_sets(args.sets)
    variants = [{**sets, **combo} for combo in parse_grid(args.grid)]
    plugins = tuple(registry.plugins())
    for name in args.formulations:
        path = find_formulation(name)
        base = load_formulation(path)
        names = [n for n in split_top(args.planners) if n] if args.planners else [base.planner]
        for changes in variants:
            form = with_world(overridden(base, changes)) if changes else base  # validate now
            for planner in names:
                planner_spec(form, planner.strip())  # validate before any output
                log_dir = str(Path(args.out)) if args.save_logs else None
                jobs += [Job(str(path), planner.strip(), s, args.duration, log_dir,
                             overrides=json.dumps(changes, sort_keys=True) if changes else "",
                             plugins=plugins)
                         for s in range(args.seeds)]
    records, failures = run_sweep(jobs, args.out, _executor(args), args.workers, args.scheduler,
                                  args.resume)
    text = bench_report(records)
    if failures:
        text += "\n## Failed runs\n\n" + "\n".join(f"- {j.planner} seed {j.seed}: {msg}"
                                                  for j, msg in failures) + "\n"
    write_atomic(Path(args.out) / "report.md", text)
    print(text)
    return 1 if failures else 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from mpctrack.reproduce.spec import run_tables, tables

    known = tables()
    names = list(known) if args.tables == ["all"] else args.tables
    for n in names:
        if n not in known:
            raise UsageError("reproduce", f"unknown table {n!r} (known: {', '.join(known)}, all)")
    text, failures = run_tables(names, args.quick, args.out, _executor(args), args.workers,
                                args.scheduler, args.resume, figures=not args.no_figures,
                                seeds=args.seeds)
    from mpctrack.reproduce.runner import end_summary

    print(end_summary(text, args.out))  # the report's path and its summary, not the report
    return 1 if failures else 0


def cmd_plot(args: argparse.Namespace) -> int:
    from mpctrack.experiments import plots
    from mpctrack.experiments.results import RESULTS, StoredRun, iter_records

    root = Path(args.results_dir)
    if not (root / RESULTS).is_file():
        raise UsageError("plot", f"{root} holds no {RESULTS}")
    out = root / "plots"
    records = list(iter_records(root))
    written = [plots.score_vs_decision_time(records, out / "score-vs-decision-time.png"),
               plots.score_vs_decision_time(records, out / "visibility-vs-decision-time.png",
                                            "visibility_ratio")]
    for npz in sorted((root / "logs").glob("*.npz")):
        run = StoredRun(npz)
        title = None
        if run.stale:
            title = f"{run.formulation.name} · {run.planner.name} · seed {run.seed} " \
                    "(formulation file changed since this run)"
        plots.trajectory(run, out / f"{npz.stem}.png", title=title)
        plots.visibility_timeline(run, out / f"{npz.stem}-timeline.png")
        written += [out / f"{npz.stem}.png", out / f"{npz.stem}-timeline.png"]
        if args.gif:
            written.append(plots.animate(run, out / f"{npz.stem}.gif"))
    for p in written:
        print(p)
    return 0


def parse_value(text: str) -> Any:
    """A ``--set`` / ``--grid`` value: a TOML value (18, 1.5, true, "a", [1, 2]); a bare
    word that is not TOML is taken as a string (``planner=astar``)."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if text and all(ch.isalnum() or ch in "-_." for ch in text):
            return text
        raise UsageError("--set", f"not a TOML value: {text!r} (quote strings: '\"text\"')"
                         ) from None


def parse_sets(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` items → ``{key: value}`` (later items win)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError("--set", f"expected KEY=VALUE, got {item!r}")
        out[key.strip()] = parse_value(value.strip())
    return out


def parse_grid(items: Sequence[str]) -> list[dict[str, Any]]:
    """``KEY=V1,V2`` items → their Cartesian product, one dict per combination ([{}] when
    there is no grid)."""
    import itertools

    axes = []
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise UsageError("--grid", f"expected KEY=V1,V2,..., got {item!r}")
        axes.append([(key.strip(), parse_value(v)) for v in split_top(values)])
    return [dict(combo) for combo in itertools.product(*axes)]


def planner_spec(form: Any, name: str | None) -> Any:
    """The planner variant ``name`` of ``form``; an unknown name is an error of the
    command line (``--planner``), with the nearest known name suggested."""
    import difflib

    if name is None:
        return form.planner_spec(None)
    try:
        return form.planner_spec(name)
    except FormulationError as err:
        from mpctrack.problem import registry

        if name in registry.planners():  # a kind with several tuned variants: name one
            raise UsageError("--planner", err.reason) from None
        known = sorted({*form.planners, *registry.planners()})
        near = difflib.get_close_matches(name, known, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise UsageError("--planner", f"unknown planner {name!r} for {form.name} "
                                      f"(known: {', '.join(known)}){hint}") from err


def cmd_thesis(args: argparse.Namespace) -> int:
    from mpctrack.thesis_map import markdown, thesis_map

    if args.markdown:
        print(markdown(), end="")
        return 0
    found = thesis_map()
    eqs = [args.equation.strip("()")] if args.equation else list(found)
    if args.equation and eqs[0] not in found:
        raise UsageError("thesis", f"no docstring cites eq. ({eqs[0]}) (cited: "
                                   f"{', '.join(found)})")
    for eq in eqs:
        for site in found[eq]:
            print(f"({eq})  {site.where}  — {site.summary}")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from mpctrack.problem.reference import markdown, rows_for, sections

    if args.markdown:
        print(markdown(), end="")
        return 0
    if not args.what:
        for group, names in sections().items():
            print(f"{group}:")
            print("  " + ", ".join(names))
        print("\nmpctrack schema NAME shows one of them; --markdown prints them all.")
        return 0
    title, rows = rows_for(args.what)
    print(title)
    width = max((len(r.key) for r in rows), default=10)
    for r in rows:
        extra = ", ".join(x for x in (r.type, f"default {r.default}", r.bounds,
                                      r.unit and f"unit {r.unit}") if x)
        print(f"  {r.key:<{width}}  {r.doc}  [{extra}]")
    return 0


def _load_plugins(refs: Sequence[str]) -> None:
    """Load ``--plugin`` references here and hand them to worker processes (spawned
    workers and Dask workers started from this process read ``$MPCTRACK_PLUGINS``)."""
    import os

    from mpctrack.problem import registry

    if not refs:
        return
    paths = [str(Path(r).resolve()) if r.endswith(".py") else r for r in refs]
    for r in paths:
        if r.endswith(".py") and not Path(r).is_file():
            raise UsageError("--plugin", f"no such file {r}")
    registry.load_plugins(paths)
    old = [p for p in os.environ.get(PLUGINS_ENV, "").split(os.pathsep) if p]
    os.environ[PLUGINS_ENV] = os.pathsep.join(dict.fromkeys([*old, *paths]))


def main(argv: Sequence[str] | None = None) -> int:
    from mpctrack import compare_cli, peers_cli

    try:
        args = build_parser().parse_args(argv)
        _load_plugins(getattr(args, "plugin", []))
        handler: Any = {"list": lambda a: cmd_list(), "run": cmd_run, "bench": cmd_bench,
                        "reproduce": cmd_reproduce, "plot": cmd_plot,
                        "schema": cmd_schema, "thesis": cmd_thesis,
                        "instances": compare_cli.cmd_instances,
                        "compare": compare_cli.cmd_compare,
                        "peers": peers_cli.cmd_peers}[args.command]
        return handler(args)
    except (FormulationError, UsageError) as err:
        print(f"mpctrack: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mpctrack: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as err:  # noqa: BLE001 - an internal failure: report it, exit 1
        traceback.print_exc()
        print(f"mpctrack: internal error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1


def _json(obj: Any) -> str:  # pragma: no cover - debugging aid
    return json.dumps(obj, indent=2, default=str)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
