"""Sweeps of formulations × planners × seeds on one of three executors.

* ``serial`` — in this process;
* ``processes`` — a local process pool (``--workers K``, the default executor);
* ``dask`` — a Dask distributed cluster (``--scheduler tcp://HOST:PORT``, or ``local`` to
  start a LocalCluster), from the ``dist`` extra.

A job is plain data (formulation path, planner variant, seed, duration): every executor
loads the formulation itself and seeds the run from the job alone, so the same jobs give
the same metrics on every executor. Each finished run is appended to
``DIR/results.jsonl`` as it completes (see :mod:`mpctrack.experiments.results`); ``resume`` skips
jobs whose key is already recorded.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from mpctrack.experiments.results import ResultsWriter, iter_records, run_key


@dataclass(frozen=True)
class Job:
    """One run to do."""

    formulation: str  # path of the formulation file
    planner: str  # variant name (or registered planner)
    seed: int
    duration: float | None = None
    log_dir: str | None = None  # save the run's log arrays there (for `mpctrack plot`)
    overrides: str = ""  # JSON {dotted key: value} applied with Formulation.override
    plugins: tuple[str, ...] = ()  # plugin modules / files every worker imports first

    def formulation_of(self) -> Any:
        """The job's formulation (loaded once per process), with its overrides."""
        form = load_cached(self.formulation)
        return form.override(json.loads(self.overrides)) if self.overrides else form


@lru_cache(maxsize=64)
def _load(path: str, mtime: float) -> Any:
    from mpctrack.sim.build import load_formulation

    return load_formulation(path)


def load_cached(path: str) -> Any:
    """A formulation, loaded once per process (re-read if the file changes)."""
    return _load(path, os.path.getmtime(path))


def run_job(job: Job) -> dict[str, Any]:
    """Run one job and return its results record (executed in the worker)."""
    from mpctrack.problem.registry import load_plugins
    from mpctrack.sim.loop import simulate

    load_plugins(job.plugins)
    form = job.formulation_of()
    res = simulate(form, job.planner, seed=job.seed, duration=job.duration)
    if job.log_dir is not None:
        from mpctrack.experiments.results import save_log

        save_log(res, job.log_dir)
    rec = res.record()
    if job.overrides:
        rec["overrides"] = json.loads(job.overrides)
    rec["key"] = run_key(rec)
    return rec


def job_key(job: Job) -> str:
    """The results key a job will have, computed without running it."""
    form = job.formulation_of()
    spec = form.planner_spec(job.planner)
    from mpctrack.problem.config import to_plain

    duration = form.sim.duration if job.duration is None else job.duration
    return run_key({"formulation_hash": form.content_hash, "planner": spec.name,
                    "kind": spec.kind, "options": to_plain(spec.options), "seed": job.seed,
                    "duration_s": duration})


class Progress:
    """Runs done / total, ETA and failures: a tqdm bar on a terminal, log lines otherwise."""

    def __init__(self, total: int, label: str = "runs", enabled: bool = True) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.t0 = time.monotonic()
        self.enabled = enabled
        self.bar = None
        if enabled and sys.stderr.isatty():
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, unit="run", desc=label, file=sys.stderr)
            except ImportError:  # pragma: no cover - tqdm is a dependency
                self.bar = None
        self._last_line = 0.0

    def update(self, ok: bool, what: str = "") -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=self.failed)
            return
        if not self.enabled:
            return
        now = time.monotonic()
        if self.done == self.total or now - self._last_line > 2.0 or not ok:
            rate = self.done / max(now - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("nan")
            print(f"[mpctrack] {self.done}/{self.total} runs, {self.failed} failed, "
                  f"ETA {eta:.0f} s {what}", file=sys.stderr, flush=True)
            self._last_line = now

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _execute_local(jobs: Sequence[Job], workers: int) -> Iterator[tuple[Job, Any]]:
    """Yield ``(job, record | exception)`` as runs finish, on a process pool."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # no fork: CasADi / BLAS threads do not survive fork
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending = {pool.submit(run_job, j): j for j in jobs}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                job = pending.pop(fut)
                try:
                    yield job, fut.result()
                except Exception as err:  # noqa: BLE001 - reported and counted
                    yield job, err


def _execute_dask(jobs: Sequence[Job], workers: int, scheduler: str) -> Iterator[tuple[Job, Any]]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as err:  # pragma: no cover - depends on the extra
        raise RuntimeError("the dask executor needs the 'dist' extra: "
                           "pip install 'mpctrack[dist]'") from err
    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futures = {client.submit(run_job, j, pure=False): j for j in jobs}
        for fut in as_completed(list(futures)):
            job = futures[fut]
            try:
                yield job, fut.result()
            except Exception as err:  # noqa: BLE001 - reported and counted
                yield job, err
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def execute(jobs: Sequence[Job], executor: str = "processes", workers: int = 2,
            scheduler: str | None = None) -> Iterator[tuple[Job, Any]]:
    """Yield ``(job, record | exception)`` for every job, in completion order."""
    if executor == "serial" or (executor == "processes" and (workers <= 1 or len(jobs) <= 1)):
        for j in jobs:
            try:
                yield j, run_job(j)
            except Exception as err:  # noqa: BLE001 - reported and counted
                yield j, err
    elif executor == "processes":
        yield from _execute_local(jobs, workers)
    elif executor == "dask":
        yield from _execute_dask(jobs, workers, scheduler or "local")
    else:
        raise ValueError(f"unknown executor {executor!r}")


def run_sweep(
    jobs: Iterable[Job],
    out_dir: str | Path | None,
    executor: str = "processes",
    workers: int = 2,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> tuple[list[dict[str, Any]], list[tuple[Job, str]]]:
    """Run ``jobs``, appending each finished run to ``out_dir/results.jsonl``.

    Returns ``(records, failures)``: the records of this sweep's runs (with ``resume``,
    also those found already recorded for these jobs) and ``(job, error)`` pairs.
    """
    jobs = list(dict.fromkeys(jobs))  # drop duplicates, keep order
    writer = ResultsWriter(out_dir) if out_dir is not None else None
    records: list[dict[str, Any]] = []
    if resume and writer is not None:
        have = {r.get("key"): r for r in iter_records(writer.path)}
        keys = {j: job_key(j) for j in jobs}
        records.extend(have[keys[j]] for j in jobs if keys[j] in have)
        jobs = [j for j in jobs if keys[j] not in have]
    failures: list[tuple[Job, str]] = []
    bar = Progress(len(jobs), enabled=progress)
    try:
        for job, out in execute(jobs, executor, workers, scheduler):
            if isinstance(out, Exception):
                msg = "".join(traceback.format_exception_only(type(out), out)).strip()
                failures.append((job, msg))
                bar.update(False, f"(failed: {job.planner} seed {job.seed}: {msg})")
                continue
            if writer is not None:
                writer.append(out)
            records.append(out)
            if on_record is not None:
                on_record(out)
            bar.update(True)
    finally:
        bar.close()
    return records, failures
