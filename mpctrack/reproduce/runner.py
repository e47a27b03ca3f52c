"""What the reproduction runner (:func:`mpctrack.reproduce.spec.run_tables`) shows and
draws with: :class:`Phase`, the progress of each phase (runs, report, figures) — a bar
(count, elapsed, ETA) on a terminal, a plain line every few seconds when stderr is not a
terminal or has no width (CI logs) —; :func:`figure_run`, the table's own seed-0 run a
figure draws (its log under ``out/logs``); :func:`end_summary`, what the command prints at
the end: the report's path and the summary, not the whole report.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO


def _columns(stream: TextIO) -> int:
    """The terminal's width behind ``stream`` (0: not a terminal, or no width)."""
    try:
        if not stream.isatty():
            return 0
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m}:{s:02d}"


class Phase:
    """Progress of one phase (``runs``, ``report``, ``figures``): a tqdm bar (count,
    elapsed, ETA) on a terminal with a width, else a line ``[mpctrack] runs 12/40,
    elapsed 0:31, ETA 1:19`` every ``every`` seconds (a background ``ticker`` thread prints
    it while nothing finishes) and at the end."""

    def __init__(self, label: str, total: int, enabled: bool = True, every: float = 5.0,
                 stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic, ticker: bool = True) -> None:
        self.label, self.total, self.done = label, total, 0
        self.stream = sys.stderr if stream is None else stream
        self.enabled, self.every, self.clock = enabled and total > 0, every, clock
        self.t0 = self._last = clock()
        self.bar = None
        self._stop: threading.Event | None = None
        self._lock = threading.Lock()
        self._what = ""
        if self.enabled and _columns(self.stream) > 0:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=label, unit="", file=self.stream,
                            bar_format="{desc}: {bar} {n_fmt}/{total_fmt} "
                                       "[elapsed {elapsed}, ETA {remaining}]{postfix}")
        elif self.enabled and ticker:  # a line every `every` s, even while nothing finishes
            self._stop = threading.Event()
            threading.Thread(target=self._tick_lines, daemon=True).start()

    def _tick_lines(self) -> None:
        assert self._stop is not None
        while not self._stop.wait(self.every):
            with self._lock:
                if self.clock() - self._last >= self.every * 0.99:
                    self._line(self.clock(), self._what)

    def tick(self, n: int = 1, what: str = "") -> None:
        """``n`` more steps done (``what``: shown beside the count)."""
        self.done += n
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(n)
            if what:
                self.bar.set_postfix_str(what, refresh=False)
            return
        with self._lock:
            self._what = what
            now = self.clock()
            if now - self._last >= self.every or self.done >= self.total:
                self._line(now, what)

    def _line(self, now: float, what: str = "") -> None:
        elapsed = now - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.nan
        print(f"[mpctrack] {self.label} {self.done}/{self.total}, elapsed {_clock(elapsed)}, "
              f"ETA {_clock(eta) if self.done < self.total else '0:00'}"
              + (f" ({what})" if what else ""), file=self.stream, flush=True)
        self._last = now

    def close(self) -> None:
        if self._stop is not None:
            self._stop.set()
        if self.bar is not None:
            self.bar.close()
        elif self.enabled and self.done < self.total:
            with self._lock:
                self._line(self.clock(), "stopped")


def figure_run(out: Any, formulation: str, planner: str, duration: float | None,
               seed: int = 0) -> tuple[Any, str]:
    """The run a figure draws, and how it was got: this reproduction's own run
    (``out/logs``, written by the sweep for every seed-0 job) when its duration and
    formulation version are the ones asked for, else a re-simulation of that same job
    (deterministic: the same numbers). ``duration`` None: the formulation's own."""
    from mpctrack.experiments.results import StoredRun, log_path
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation
    from mpctrack.sim.loop import simulate

    form = load_formulation(find_formulation(formulation))
    want = form.sim.duration if duration is None else duration
    path = log_path(out, form.name, planner, seed)  # out/logs/…
    if path.is_file():
        run = StoredRun(path)
        if not run.stale and run.record.get("duration_s") == want:
            return run, f"this table's run (seed {seed}, {want:g} s)"
    return (simulate(form, planner, seed=seed, duration=duration),
            f"re-simulated: the table's job (seed {seed}, {want:g} s)")


def end_summary(text: str, out_dir: Any, lines: int = 10) -> str:
    """What ``mpctrack reproduce`` prints at the end: the report's path, the run count, the
    findings' totals and the summary's first ``lines`` tables (thesis order; the rest named
    by count), not the whole report."""
    rows = text.split("## Summary", 1)[-1].split("## Contents", 1)[0].splitlines()
    table = [[c.strip() for c in r.strip().strip("|").split("|")] for r in rows
             if r.startswith("| [")]
    head = next((r for r in text.splitlines() if " runs of " in r), "")
    totals: dict[str, int] = {}
    for cols in table:
        for part in cols[2].split("  ") if cols[2] != "–" else []:
            sym, _, n = part.partition(" ")
            totals[sym] = totals.get(sym, 0) + int(n)
    words = {"✔": "hold", "≈": "not significant", "✘": "reversed",
             "–": "too small to decide", "·": "not in this run"}
    out = [f"report: {Path(out_dir) / 'report.md'}", head,
           "findings: " + ", ".join(f"{s} {totals[s]} {words.get(s, '')}".rstrip()
                                    for s in words if s in totals)]
    for cols in table[:lines]:
        name = cols[0].split("]")[0].lstrip("[")
        where = cols[3] if len(cols[3]) <= 72 else cols[3][:71] + "…"
        out.append(f"  {cols[1]:<2} {name:<24} {where}")
    if len(table) > lines:
        out.append(f"  … and {len(table) - lines} more tables in the report")
    return "\n".join(out)
