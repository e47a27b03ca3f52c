"""``mpctrack instances`` and ``mpctrack compare`` (issue 14), hooked into :mod:`mpctrack.cli`.

Errors are :class:`~mpctrack.problem.config.FormulationError` (one line, exit 2), as for
every command; the work is done by :mod:`mpctrack.experiments.instances` and
:mod:`mpctrack.experiments.compare`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from mpctrack.cli_args import positive_float as _positive_float
from mpctrack.cli_args import positive_int as _positive_int
from mpctrack.cli_args import split_top
from mpctrack.problem.config import FormulationError

ARGS = "<command line>"


def _share(text: str) -> float:
    """``--share``: a number in (0, 1]."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not 0 < v <= 1:
        raise FormulationError(ARGS, "--share", f"a share in (0, 1] expected, got {text!r}")
    return v






def add_parsers(add: Any) -> None:
    """``instances`` and ``compare`` (issue 14; mpctrack.experiments.compare)."""
    i = add("instances", help="freeze decision points of a reference planner into instance sets")
    i.add_argument("formulation", nargs="?", help="formulation (omit with --shipped)")
    i.add_argument("--planner", help="reference planner variant (default: the formulation's)")
    i.add_argument("--count", type=_positive_int("--count"), default=50)
    i.add_argument("--sequences", type=_positive_int("--sequences"), default=5)
    i.add_argument("--seed", type=_positive_int("--seed", 0), default=0)
    i.add_argument("--duration", type=_positive_float("--duration"), default=120.0,
                   help="each flight, s")
    i.add_argument("--w-track", type=_positive_float("--w-track"), default=0.1,
                   help="w_track of the non-flat set (CostOptions.w_track)")
    i.add_argument("--out", default="instances")
    i.add_argument("--shipped", action="store_true",
                   help="build the sets of every table-4.x/5.x row with a predictive planner")
    i.add_argument("--games", action="store_true",
                   help="freeze the board games a ch. 6 formulation poses (payoff matrices of "
                        "both players) instead of decision points; --out is the set directory")
    c = add("compare", help="every planner on the same instance sets: gaps, profiles; every "
                            "game solver on the same frozen games")
    c.add_argument("instances", nargs="+", help="instance set directories (or their parents)")
    c.add_argument("--planners",
                   help="comma-separated variants, e.g. astar-pred,nmpc-pred[solver=rti],do-mpc "
                        "(required for decision-point sets; for game sets the game solvers, "
                        "default all)")
    c.add_argument("--warm", action="store_true", help="also solve warm along each sequence")
    c.add_argument("--repeats", type=_positive_int("--repeats"), default=3)
    c.add_argument("--share", type=_share, default=0.95,
                   help="share of instances a solver must reach an accuracy on to be named "
                        "the fastest at it")
    c.add_argument("--out", default="runs/compare")
    c.add_argument("--workers", type=_positive_int("--workers"), default=2)
    c.add_argument("--executor", choices=("serial", "processes", "dask"), default=None)
    c.add_argument("--scheduler")
    c.add_argument("--resume", action="store_true", help="skip solves already in solves.jsonl")


def _shipped_sources() -> list[tuple[str, str]]:
    """(formulation, reference variant) of every table-4.x/5.x row that has a one-UAV
    predictive cell: its A* variant, else NMPC, greedy, LTV-MPC (in that order)."""
    from mpctrack.planners.search import SearchOptions
    from mpctrack.problem.config import to_plain
    from mpctrack.problem.load import find_formulation
    from mpctrack.reproduce.spec import tables
    from mpctrack.sim.build import load_formulation

    rank = {"astar": 0, "nmpc": 1, "greedy": 2, "ltv-mpc": 3}
    forms: dict[str, Any] = {}
    pairs: list[tuple[str, str]] = []
    for name, spec in tables().items():
        if not name.startswith(("table-4", "table-5", "prelim-5")):
            continue
        for row in spec.rows:
            cands = []
            for col in spec.columns:
                cell = spec.cells.get((row, col))
                if cell is None:
                    continue
                if cell.formulation not in forms:
                    forms[cell.formulation] = load_formulation(find_formulation(cell.formulation))
                form = forms[cell.formulation]
                ps = form.planner_spec(cell.planner)
                if isinstance(ps.options, SearchOptions) and len(form.uavs) == 1:
                    pred = json.dumps([ps.options.predictor, to_plain(ps.options.prediction)],
                                      sort_keys=True)
                    cands.append((rank.get(ps.kind, 9), cell.formulation, cell.planner, pred))
            if cands:
                pairs.append(min(cands))
    best: dict[tuple[str, str], tuple[int, str, str, str]] = {}
    for c in pairs:  # one set per formulation and predictor: the best-ranked reference
        if (c[1], c[3]) not in best or c < best[(c[1], c[3])]:
            best[(c[1], c[3])] = c
    return list(dict.fromkeys((c[1], c[2]) for c in pairs if best[(c[1], c[3])] == c))


def cmd_instances(args: argparse.Namespace) -> int:
    from mpctrack.experiments.compare import zero_cost_share
    from mpctrack.experiments.instances import InstanceOptions, build_set
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation

    if args.games:
        return _instances_games(args)
    opts = InstanceOptions(args.count, args.sequences, args.seed, args.duration, args.w_track)
    if args.shipped:
        pairs = _shipped_sources()
    elif args.formulation:
        pairs = [(args.formulation, args.planner)]
    else:
        raise FormulationError(ARGS, "instances", "name a formulation, or --shipped")
    for fname, ref in pairs:
        form = load_formulation(find_formulation(fname))
        ref = ref or form.planner
        out = Path(args.out) / f"{form.name}.{ref}" if args.shipped else Path(args.out)
        for d in build_set(form, ref, out, opts):
            share = zero_cost_share(d)
            print(f"{d}: {opts.count} instances of {form.name} · {ref}; J_p = 0 on "
                  f"{100 * share:.1f} % (exhaustive enumeration)")
    return 0


def _instances_games(args: argparse.Namespace) -> int:
    """``instances FORMULATION --games``: freeze the board games it poses (issue 24.4)."""
    from mpctrack.experiments.game_instances import freeze_games

    if args.shipped or not args.formulation:
        raise FormulationError(ARGS, "--games", "name one ch. 6 formulation (not --shipped)")
    kw = {"planner": args.planner} if args.planner else {}
    path = freeze_games(args.formulation, count=args.count, out=Path(args.out), seed=args.seed,
                        **kw)
    print(f"{path}: {args.count} games frozen from {args.formulation}")
    return 0


def _compare_games(args: argparse.Namespace) -> int:
    """``compare`` on frozen game sets: every game solver (or ``--planners``), Gambit beside
    them when installed; exit 1 when a solver task failed."""
    from mpctrack.experiments.game_compare import compare_games

    solvers = [x for x in split_top(args.planners) if x] if args.planners else None
    df, n_failed = compare_games([Path(p) for p in args.instances], out=Path(args.out),
                                 solvers=solvers, workers=args.workers)
    print(f"{len(df)} game solves; {n_failed} failed solver tasks")
    print(f"report: {Path(args.out) / 'report.md'}", file=sys.stderr)
    return 1 if n_failed else 0


def cmd_compare(args: argparse.Namespace) -> int:
    from mpctrack.experiments.compare import CompareOptions, compare
    from mpctrack.experiments.compare_report import fastest_lines, summary
    from mpctrack.experiments.game_instances import is_game_set

    games = [is_game_set(p) for p in args.instances]
    if all(games):
        return _compare_games(args)
    if any(games):
        raise FormulationError(ARGS, "instances", "game sets and decision-point sets are "
                               "compared separately (one kind per command)")
    labels = [x for x in split_top(args.planners or "") if x]
    if not labels:
        raise FormulationError(ARGS, "--planners", "name at least one planner")
    opts = CompareOptions(repeats=args.repeats, warm=args.warm, best_share=args.share)
    executor = args.executor or ("dask" if args.scheduler else "processes")
    df = compare(args.instances, labels, args.out, opts, executor, args.workers,
                 args.scheduler, args.resume, progress=True)
    if len(df):
        cols = ["set", "solver", "gap_mean", "within_1pct", "failures", "errors",
                "time_med_ms", "within_per_ms"]
        print(summary(df)[cols].to_string(index=False))
        print("\n".join(["", *fastest_lines(df, args.share)]))
    print(f"report: {Path(args.out) / 'report.md'}", file=sys.stderr)
    n_failed = int(df.attrs.get("n_failed", 0))
    if n_failed:
        print(f"mpctrack: {n_failed} failed ({len(df.attrs.get('failures', []))} whole tasks; "
              "the rest solves that raised): see the report", file=sys.stderr)
    return 1 if n_failed else 0
