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

from mpctrack.experiments.results import ResultsWriter, _clean, iter_records, run_key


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
    rec["key"] = experiment_key(rec)
    return rec


def job_key(job: Job) -> str:
    """The results key a job will have, computed without running it
    (:func:`experiment_key`)."""
    from mpctrack.problem.config import to_plain

    form = job.formulation_of()
    spec = form.planner_spec(job.planner)
    duration = form.sim.duration if job.duration is None else job.duration
    return experiment_key({"formulation_hash": form.content_hash, "planner": spec.name,
                           "kind": spec.kind, "options": to_plain(spec.options),
                           "seed": job.seed, "duration_s": duration})


def experiment_key(record: dict[str, Any]) -> str:
    """What identifies a run for ``--resume`` and for a table's own runs: the formulation's
    content hash, the planner variant and kind, seed, duration and only the planner options
    that differ from the kind's defaults (:func:`changed_options`). An option added later
    with a default that keeps the old behaviour is thus not a new experiment; a run whose
    options all differ from the defaults keeps the key :func:`~mpctrack.experiments.results.
    run_key` gives it. Computed from the record's own fields, so records written before
    this key (their stored ``key`` hashed every option) are found again."""
    kind = record.get("kind")
    return run_key({**record, "options": changed_options(kind, record.get("options"))})


def changed_options(kind: str | None, options: Any) -> Any:
    """``options`` (plain data, :func:`~mpctrack.problem.config.to_plain`) without the
    entries equal to the defaults of planner ``kind`` (recursively into nested tables);
    all of them when the kind or its defaults are unknown."""
    defaults = _default_options(kind) if isinstance(kind, str) else None
    return options if defaults is None else _diff(options, defaults)


def _diff(value: Any, default: Any) -> Any:
    if not (isinstance(value, dict) and isinstance(default, dict)):
        return value
    # compared as stored (JSON: inf and NaN read back as None), kept as given
    return {k: _diff(v, default[k]) if k in default else v for k, v in value.items()
            if k not in default or _clean(v) != _clean(default[k])}


@lru_cache(maxsize=256)
def _default_options(kind: str) -> dict[str, Any] | None:
    from mpctrack.problem import registry
    from mpctrack.problem.config import build, to_plain

    entry = registry.planners(include_internal=True).get(kind)
    if entry is None:
        return None
    try:
        plain = to_plain(build(entry.options, {}, "<defaults>", f"planners.{kind}"))
    except Exception:  # noqa: BLE001 - options without defaults: the key keeps them all
        return None
    return plain if isinstance(plain, dict) else None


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


class TaskError(Exception):
    """A job's exception as its worker saw it, as text only, so that it crosses any
    process or Dask worker whatever the original type (a plugin's exception may not
    pickle): ``kind`` (the type's name), ``message`` (one line, as
    :func:`traceback.format_exception_only` prints it) and ``trace`` (the traceback)."""

    def __init__(self, kind: str, message: str, trace: str = "") -> None:
        super().__init__(message)
        self.kind, self.message, self.trace = kind, message, trace

    def __reduce__(self) -> tuple[Any, tuple[str, str, str]]:
        return type(self), (self.kind, self.message, self.trace)

    def __str__(self) -> str:
        return self.message


WORKER_DIED = "WorkerDied"


def call_guarded(fn: Callable[[Any], Any], item: Any) -> Any:
    """``fn(item)``, or the :class:`TaskError` it raised (returned, not raised): what a
    worker sends back is always picklable."""
    try:
        return fn(item)
    except Exception as err:  # noqa: BLE001 - reported and counted by the caller
        msg = "".join(traceback.format_exception_only(type(err), err)).strip()
        return TaskError(type(err).__name__, " ".join(msg.split()), traceback.format_exc())


def _run_pool(fn: Callable[[Any], Any], items: list[Any], workers: int
              ) -> Iterator[tuple[Any, Any]]:
    """Yield ``(item, result)`` from one spawn pool with at most ``workers`` items in
    flight; stops at the first broken pool, yielding ``(item, None)`` for every item that
    was in flight then (and leaves the unsubmitted ones in ``items``)."""
    import multiprocessing as mp
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")  # no fork: CasADi / BLAS threads do not survive fork
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending: dict[Any, Any] = {}
        broken = False
        while (items or pending) and not broken:
            while items and len(pending) < workers:
                item = items.pop(0)
                pending[pool.submit(call_guarded, fn, item)] = item
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                item = pending.pop(fut)
                try:
                    yield item, fut.result()
                except BrokenProcessPool:
                    broken = True
                    yield item, None
                except Exception as err:  # noqa: BLE001 - e.g. an unpicklable result
                    yield item, TaskError(type(err).__name__, f"{type(err).__name__}: {err}")
        for item in pending.values():  # in flight when the pool broke
            yield item, None


def _execute_local(fn: Callable[[Any], Any], items: Sequence[Any], workers: int
                   ) -> Iterator[tuple[Any, Any]]:
    """Yield ``(item, result | exception)`` as calls finish, on a process pool that
    survives a worker's death: when the pool breaks (a crash, ``os._exit``, the OOM
    killer), the items then in flight are run again one at a time in a fresh worker, so
    the one that kills it again is known; that is its failure (``WorkerDied``), and every
    other item still runs."""
    queue, suspects = list(items), []
    while queue or suspects:
        alone = bool(suspects)
        dead = []
        for item, out in _run_pool(fn, suspects if alone else queue, 1 if alone else workers):
            if out is None:
                dead.append(item)
            else:
                yield item, out
        if alone or len(dead) == 1:  # it was the only call running: convicted
            for item in dead:
                yield item, TaskError(WORKER_DIED, f"{WORKER_DIED}: the worker process died "
                                                   "while running it, alone in its worker")
        else:
            suspects = dead


def _execute_dask(fn: Callable[[Any], Any], items: Sequence[Any], workers: int,
                  scheduler: str) -> Iterator[tuple[Any, Any]]:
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
        futures = {client.submit(call_guarded, fn, j, pure=False): j for j in items}
        for fut in as_completed(list(futures)):
            item = futures[fut]
            try:
                yield item, fut.result()
            except Exception as err:  # noqa: BLE001 - e.g. KilledWorker: reported, counted
                yield item, TaskError(type(err).__name__, f"{type(err).__name__}: {err}")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def execute_calls(fn: Callable[[Any], Any], items: Sequence[Any], executor: str = "processes",
                  workers: int = 2, scheduler: str | None = None
                  ) -> Iterator[tuple[Any, Any]]:
    """Yield ``(item, fn(item) | TaskError)`` for every item, in completion order, on the
    ``serial``, ``processes`` or ``dask`` executor. ``fn`` must be a module-level
    function (it is pickled); a failing or crashing call is its item's failure only."""
    if executor == "serial" or (executor == "processes" and (workers <= 1 or len(items) <= 1)):
        for item in items:
            yield item, call_guarded(fn, item)
    elif executor == "processes":
        yield from _execute_local(fn, items, workers)
    elif executor == "dask":
        yield from _execute_dask(fn, items, workers, scheduler or "local")
    else:
        raise ValueError(f"unknown executor {executor!r}")


def execute(jobs: Sequence[Job], executor: str = "processes", workers: int = 2,
            scheduler: str | None = None) -> Iterator[tuple[Job, Any]]:
    """Yield ``(job, record | TaskError)`` for every job, in completion order."""
    yield from execute_calls(run_job, jobs, executor, workers, scheduler)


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
        have: dict[str, dict[str, Any]] = {}
        for r in iter_records(writer.path):  # by the key it was stored with, and by today's
            have.setdefault(r.get("key") or "", r)
            have.setdefault(experiment_key(r), r)
        keys = {j: job_key(j) for j in jobs}  # a found record carries its job's key
        records.extend({**have[keys[j]], "key": keys[j]} for j in jobs if keys[j] in have)
        jobs = [j for j in jobs if keys[j] not in have]
    failures: list[tuple[Job, str]] = []
    order = {job_key(j): i for i, j in enumerate(jobs)}
    bar = Progress(len(jobs), enabled=progress)
    try:
        for job, out in execute(longest_first(jobs), executor, workers, scheduler):
            if isinstance(out, Exception):
                failures.append((job, msg := str(out)))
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
    records.sort(key=lambda r: order.get(r.get("key", ""), -1))  # the jobs' order, any executor
    return records, failures


def simulated_seconds(job: Job) -> float:
    """How long ``job`` flies (its ``duration``, else its formulation's), 0 if unknown."""
    if job.duration is not None:
        return float(job.duration)
    try:
        return float(load_cached(job.formulation).sim.duration)
    except Exception:  # noqa: BLE001 - a bad formulation fails in its own job, not here
        return 0.0


def longest_first(jobs: Sequence[Job]) -> list[Job]:
    """``jobs`` by simulated duration, longest first (stable): the hour-long missions start
    before the short ones, so no worker idles at the end of a sweep waiting for one of
    them. The order only changes when each job runs; every job carries its own seed, so no
    number moves, and :func:`run_sweep` returns the records in the jobs' own order."""
    return sorted(jobs, key=lambda j: -simulated_seconds(j))
