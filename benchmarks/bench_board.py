"""Benchmark: one chapter-6 run with the faster board geometry against the old path, side
by side in one process, checking that every metric is the same.

Run: ``PYTHONPATH=. python benchmarks/bench_board.py [--quick] [--formulation F --planner P]``.

Three variants of the same run (default ``ch6-high-guard`` · ``guard``, seed 0, 60 s):

* ``old`` — line of sight testing every (segment, disc) pair (the implementation before
  the prefilter, kept verbatim in ``tests/test_board_speed_los.py`` and loaded from there)
  and the strategy shadow cached by board position only (``PAIR_CACHE = False``);
* ``los`` — the prefiltered :meth:`World.line_of_sight`, board-position cache only;
* ``new`` — the prefiltered line of sight and the arena-wide cell-pair store
  (:class:`mpctrack.games.board.ShadowPairs`).

After a 3 s warm-up run (imports and first calls), prints CPU (``time.process_time``) and
wall time of each, the ratios old/new, the store's pair counts, the machine's load average,
and exits 1 if any metric (timing fields aside) differs between the variants. Nothing is
hard-coded.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

import mpctrack
import mpctrack.games.board as board_games
import mpctrack.planners.board_model as board_planners
from mpctrack.sim.loop import simulate
from mpctrack.world.world import World

TIMING = ("wall_s", "realtime_factor")


def reference_los():
    path = Path(__file__).resolve().parents[1] / "tests" / "test_board_speed_los.py"
    spec = importlib.util.spec_from_file_location("_los_reference", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)

    def line_of_sight(self, observers, targets):  # noqa: ANN001, ANN202 - World method
        return mod.reference_line_of_sight(self, observers, targets)
    return line_of_sight


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="30 s simulated instead of 60 s")
    ap.add_argument("--formulation", default="ch6-high-guard")
    ap.add_argument("--planner", default="guard")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    form = mpctrack.load_formulation(mpctrack.find_formulation(args.formulation))
    form = form.with_duration(30.0 if args.quick else 60.0)
    new_los, old_los = World.line_of_sight, reference_los()
    stores: list = []
    init = board_games.ShadowPairs.__init__

    def recording_init(self, *a, **k):  # noqa: ANN001, ANN002, ANN003, ANN202
        init(self, *a, **k)
        stores.append(self)

    board_games.ShadowPairs.__init__ = recording_init
    print(f"{form.name} · {args.planner} · seed {args.seed} · {form.sim.duration:.0f} s "
          f"simulated; load average {os.getloadavg()[0]:.2f} (2 cores)")
    simulate(form.with_duration(3.0), args.planner, seed=args.seed)  # imports, first calls
    stores.clear()
    out = {}
    for name, los, pairs in (("old", old_los, False), ("los", new_los, False),
                             ("new", new_los, True)):
        World.line_of_sight = los
        board_planners.PAIR_CACHE = pairs
        c0, w0 = time.process_time(), time.perf_counter()
        res = simulate(form, args.planner, seed=args.seed)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        out[name] = (cpu, wall, res.metrics)
        print(f"  {name:4s} cpu {cpu:7.2f} s   wall {wall:7.2f} s   "
              f"visibility {res.metrics['visibility_ratio']:.4f}")
    World.line_of_sight = new_los
    board_planners.PAIR_CACHE = True
    old, new = out["old"], out["new"]
    print(f"  ratio old/new: cpu {old[0] / new[0]:.2f}x, wall {old[1] / new[1]:.2f}x; "
          f"old/los: cpu {old[0] / out['los'][0]:.2f}x")
    for s in stores:
        print(f"  pair store: {s.computed} pairs computed, {s.reused} reused "
              f"({s.reused / max(1, s.computed + s.reused):.1%}), {s.bypassed} boards bypassed")
    bad = 0
    for name in ("los", "new"):
        a, b = old[2], out[name][2]
        for k in sorted(set(a) | set(b)):
            if k in TIMING or k.startswith("decision_ms"):
                continue
            if a.get(k) != b.get(k) and not (a.get(k) != a.get(k) and b.get(k) != b.get(k)):
                print(f"  DIFFERENT {name}: {k} {a.get(k)!r} != {b.get(k)!r}")
                bad += 1
    print("  same metrics in all three" if not bad else f"  {bad} metric differences")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
