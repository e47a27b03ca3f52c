"""Do two result sets hold the same numbers? (the refactor check of the developers' guide)

    python benchmarks/same_numbers.py BEFORE/results.jsonl AFTER/results.jsonl [--only PREFIX]

Runs are matched by (formulation, planner, seed, duration); every metric is compared
exactly except the timing fields (wall time, decision times, real-time factor), which a
refactor may move. Prints each difference and exits 1 if there is any, 0 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

TIMING = {"wall_s", "decision_ms_median", "decision_ms_p95", "decision_ms_max",
          "decision_ms_mean", "realtime_factor"}


def load(path: Path) -> dict[tuple, dict]:
    out = {}
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            out[(r["formulation"], r["planner"], r["seed"], r.get("duration_s"))] = r
    return out


def same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--only", default="", help="compare only formulations with this prefix")
    args = ap.parse_args(argv)
    a, b = load(args.before), load(args.after)
    keys = sorted(k for k in set(a) | set(b) if k[0].startswith(args.only))
    diffs = 0
    compared = 0
    added: set[str] = set()
    for k in keys:
        if k not in a or k not in b:
            print(f"{k}: only in {'after' if k in b else 'before'}")
            diffs += 1
            continue
        ma, mb = a[k]["metrics"], b[k]["metrics"]
        compared += 1
        for m in sorted((set(ma) | set(mb)) - TIMING):
            if m.startswith("decision_ms") or m.endswith("_ms"):
                continue
            if m not in ma:
                added.add(m)
                continue
            if not same(ma.get(m), mb.get(m)):
                print(f"{k}: {m}: {ma.get(m)!r} -> {mb.get(m)!r}")
                diffs += 1
        if a[k].get("formulation_hash") != b[k].get("formulation_hash"):
            print(f"{k}: formulation_hash {a[k].get('formulation_hash')} -> "
                  f"{b[k].get('formulation_hash')}")
    if added:
        print(f"metrics new in after (not compared): {', '.join(sorted(added))}")
    print(f"{compared} runs compared, {diffs} differences (timing fields aside)")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
