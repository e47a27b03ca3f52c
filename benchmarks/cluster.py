"""Reproduce tables on a real Dask TCP cluster on this machine, measure it, project it.

Issue 26 item 2. The script starts a ``dask scheduler`` and ``dask worker --nthreads 1``
processes on 127.0.0.1 (its own processes, stopped at the end), and for each worker count:

* pushes many tiny tasks through the same executor ``reproduce --scheduler`` uses
  (``sweep.execute_calls(..., "dask")``), at two batch sizes: the per-job scheduler
  overhead is the slope of elapsed time against the number of tasks, the connect/close
  cost its intercept;
* runs ``mpctrack reproduce TABLES --quick --scheduler tcp://...``, then the same with
  ``--resume`` (nothing may be re-run), and checks the results equal a local
  ``--executor processes`` run with ``benchmarks/same_numbers.py``;
* records elapsed time, the workers' CPU time (psutil, whole process trees) and the load.

Then it projects the full reproduction on W workers from the per-run wall times of a full
baseline (``--baseline``: 1,700 runs): list scheduling, longest first (LPT) and in the
order the tables submit their jobs, each job lengthened by the measured overhead, plus the
serial report phase measured by rendering every table from the baseline records.

    python benchmarks/cluster.py [--tables table-4.1,table-5.5] [--workers 1,2]
                                 [--tiny 200,800] [--project 2,16,64] [--json FILE]
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ENV = dict(os.environ)  # the subprocesses' environment (PYTHONPATH of the snapshot)
BASELINE = Path("/work/shared/baselines/full-75b39e5/results.jsonl")


def load() -> list[float]:
    """The 1-, 5- and 15-minute load averages (what ``uptime`` prints)."""
    return [round(x, 2) for x in os.getloadavg()]


def _tree_cpu(pid: int) -> float:
    """User + system CPU seconds of a process and its live children."""
    import psutil  # with dask.distributed (the 'dist' extra), which needs it
    proc = psutil.Process(pid)
    total = 0.0
    for p in [proc, *proc.children(recursive=True)]:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total


class Cluster:
    """A ``dask scheduler`` and ``n`` ``dask worker --nthreads 1`` processes on 127.0.0.1."""

    def __init__(self, n: int, tmp: Path) -> None:
        self.n, self.tmp = n, tmp
        self.file = tmp / f"scheduler-{n}.json"
        self.procs: list[subprocess.Popen[bytes]] = []
        self.log = open(tmp / f"cluster-{n}.log", "wb")  # noqa: SIM115 - closed in stop()

    def start(self) -> str:
        dask = str(Path(sys.executable).with_name("dask"))
        self.procs.append(subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(self.file)],
            stdout=self.log, stderr=self.log, env=ENV, cwd=self.tmp))
        t0 = time.monotonic()
        while not self.file.exists():
            if time.monotonic() - t0 > 120:
                raise RuntimeError("the dask scheduler did not start in 120 s")
            time.sleep(0.2)
        time.sleep(0.5)  # the file is written before it is complete on a slow machine
        self.address = json.loads(self.file.read_text())["address"]
        for i in range(self.n):
            self.procs.append(subprocess.Popen(
                [dask, "worker", self.address, "--nthreads", "1", "--nworkers", "1",
                 "--host", "127.0.0.1", "--no-dashboard", "--name", f"w{i}",
                 "--local-directory", str(self.tmp / f"w{self.n}-{i}")],
                stdout=self.log, stderr=self.log, env=ENV, cwd=self.tmp))
        from dask.distributed import Client
        with Client(self.address) as c:
            c.wait_for_workers(self.n, timeout=300)
        return self.address

    def worker_cpu(self) -> float:
        return sum(_tree_cpu(p.pid) for p in self.procs[1:])

    def scheduler_cpu(self) -> float:
        return _tree_cpu(self.procs[0].pid)

    def stop(self) -> None:
        for p in reversed(self.procs):
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        self.log.close()


def tiny_tasks(cluster: Cluster, sizes: list[int]) -> dict[str, Any]:
    """Elapsed time of ``m`` no-op tasks (``abs``) through sweep's dask executor, for each
    batch size (after a warm-up batch: the workers import mpctrack on their first task);
    the least-squares line gives the overhead per job and the fixed cost. The CPU time of
    the scheduler, the workers and this client per task is the load-independent figure."""
    import numpy as np

    from mpctrack.experiments.sweep import execute_calls
    address = cluster.address
    t0 = time.perf_counter()
    dict(execute_calls(abs, list(range(-20, 0)), "dask", scheduler=address))
    warm = time.perf_counter() - t0
    s0, w0, c0 = cluster.scheduler_cpu(), cluster.worker_cpu(), time.process_time()
    rows = []
    for m in sizes:
        t0 = time.perf_counter()
        out = dict(execute_calls(abs, list(range(-m, 0)), "dask", scheduler=address))
        dt = time.perf_counter() - t0
        assert all(out[k] == -k for k in out) and len(out) == m, "tiny tasks lost or wrong"
        rows.append({"tasks": m, "elapsed_s": round(dt, 4),
                     "ms_per_task": round(1e3 * dt / m, 2), "load": load()})
    n = sum(sizes)
    cpu = {"scheduler": cluster.scheduler_cpu() - s0, "workers": cluster.worker_cpu() - w0,
           "client": time.process_time() - c0}
    slope, icpt = np.polyfit([r["tasks"] for r in rows], [r["elapsed_s"] for r in rows], 1)
    return {"warm_up_s": round(warm, 3), "batches": rows,
            "overhead_ms_per_job": round(1e3 * float(slope), 3),
            "fixed_s": round(float(icpt), 3),
            "cpu_ms_per_task": {k: round(1e3 * v / n, 3) for k, v in cpu.items()},
            "cpu_ms_per_task_total": round(1e3 * sum(cpu.values()) / n, 3)}


def reproduce(tables: list[str], out: Path, extra: list[str]) -> dict[str, Any]:
    """Run ``mpctrack reproduce TABLES --quick --no-figures`` with ``extra`` arguments."""
    cmd = [sys.executable, "-m", "mpctrack", "reproduce", *tables, "--quick", "--no-figures",
           "--out", str(out), *extra]
    before = os.times()
    l0, t0 = load(), time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=ENV, cwd=out.parent)
    dt = time.perf_counter() - t0
    after = os.times()
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr[-2000:]}")
    lines = (out / "results.jsonl").read_text().splitlines()
    walls = [json.loads(x)["metrics"]["wall_s"] for x in lines if x.strip()]
    return {"command": " ".join(["mpctrack", *cmd[3:]]), "elapsed_s": round(dt, 2),
            "client_cpu_s": round((after.children_user + after.children_system)
                                  - (before.children_user + before.children_system), 2),
            "runs": len(walls), "job_wall_sum_s": round(sum(walls), 2),
            "load_before": l0, "load_after": load()}


def same_numbers(a: Path, b: Path) -> dict[str, Any]:
    p = subprocess.run([sys.executable, str(HERE / "same_numbers.py"), str(a / "results.jsonl"),
                        str(b / "results.jsonl")], capture_output=True, text=True, env=ENV)
    return {"exit": p.returncode, "last_line": (p.stdout.strip().splitlines() or [""])[-1]}


def snapshot(tmp: Path) -> str:
    """Extract the committed tree (``git archive HEAD``) into ``tmp/src`` and put it first
    on the path of this process and of every subprocess (which run in ``tmp``, not in the
    work tree): all runs see one version of the code, whatever is edited in the work tree
    meanwhile. Returns the commit."""
    root = HERE.parent
    commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], check=True,
                            capture_output=True, text=True).stdout.strip()
    src = tmp / "src"
    src.mkdir(parents=True, exist_ok=True)
    arch = subprocess.run(["git", "-C", str(root), "archive", commit, "mpctrack",
                           "formulations"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=arch, check=True)
    (src / "formulations").rename(src / "mpctrack" / "formulations")  # the package data
    ENV["PYTHONPATH"] = os.pathsep.join([str(src), ENV.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    sys.path.insert(0, str(src))
    return commit


def lpt(times: list[float], workers: int) -> float:
    """Makespan of list scheduling in the given order on ``workers`` identical workers."""
    heap = [0.0] * workers
    for t in times:
        heapq.heappush(heap, heapq.heappop(heap) + t)
    return max(heap)


def baseline_jobs(path: Path) -> tuple[list[float], list[float], list[dict[str, Any]]]:
    """Per-run wall times of the baseline: all of them, and in the order the full tables
    submit their jobs (jobs of today's tables found in the baseline, as ``--resume`` finds
    them), with those records re-keyed to today's job keys."""
    from mpctrack.experiments.results import iter_records
    from mpctrack.experiments.sweep import experiment_key, job_key
    from mpctrack.reproduce.spec import table_jobs, tables
    recs = list(iter_records(path))
    have: dict[str, dict[str, Any]] = {}
    for r in recs:
        have.setdefault(r.get("key") or "", r)
        have.setdefault(experiment_key(r), r)
    jobs = list(dict.fromkeys(j for s in tables().values() for j in table_jobs(s, False, None)))
    found = [({**have[k], "key": k}) for j in jobs if (k := job_key(j)) in have]
    return ([r["metrics"]["wall_s"] for r in recs],
            [r["metrics"]["wall_s"] for r in found], found)


def report_phase(records: list[dict[str, Any]]) -> dict[str, Any]:
    """CPU and wall seconds of rendering every full table from ``records`` (the serial part
    of ``reproduce all``, figures aside)."""
    from mpctrack.reproduce.spec import render_table_parts, table_records, tables
    t0, c0 = time.perf_counter(), time.process_time()
    done, failed = [], []
    for name, spec in tables().items():
        try:
            render_table_parts(spec, table_records(spec, records, False), False)
            done.append(name)
        except Exception as err:  # noqa: BLE001 - a table whose baseline cells are missing
            failed.append(f"{name}: {type(err).__name__}: {str(err)[:80]}")
    return {"wall_s": round(time.perf_counter() - t0, 2),
            "cpu_s": round(time.process_time() - c0, 2), "tables": len(done),
            "not_rendered": failed, "load": load()}


def project(walls: list[float], ordered: list[float], overhead_s: float, serial_s: float,
            workers: list[int]) -> list[dict[str, Any]]:
    """Projected wall time of a job set on each worker count (Amdahl with the measured job
    lengths): list scheduling of ``walls`` longest first (LPT) and of ``ordered`` (today's
    jobs found in the baseline) both longest first and in submission order; each job
    lengthened by the per-job overhead, plus the serial part (report, connection)."""
    total, longest = sum(walls), max(walls)
    out = []
    for w in workers:
        with_o = [t + overhead_s for t in walls]
        m_lpt = lpt(sorted(with_o, reverse=True), w)
        today = [t + overhead_s for t in ordered]
        bound = max(longest + overhead_s, sum(with_o) / w)
        out.append({"workers": w, "lpt_jobs_s": round(m_lpt, 1),
                    "lower_bound_jobs_s": round(bound, 1),
                    "today_lpt_jobs_s": round(lpt(sorted(today, reverse=True), w), 1)
                    if today else None,
                    "today_submission_order_jobs_s": round(lpt(today, w), 1) if today else None,
                    "projected_wall_s": round(m_lpt + serial_s, 1),
                    "speedup_vs_1": round((total + len(walls) * overhead_s + serial_s)
                                          / (m_lpt + serial_s), 2)})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", default="table-4.1,table-5.5")
    ap.add_argument("--workers", default="1,2", help="worker counts of the measured clusters")
    ap.add_argument("--tiny", default="200,800", help="tiny-task batch sizes")
    ap.add_argument("--project", default="1,2,16,64,128,256")
    ap.add_argument("--baseline", type=Path, default=BASELINE)
    ap.add_argument("--idle", type=float, default=20.0,
                    help="seconds the idle workers' own CPU use is measured for")
    ap.add_argument("--keep", type=Path, help="keep the run directories here")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--work-tree", action="store_true",
                    help="run the work tree's code, not a snapshot of HEAD")
    args = ap.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # stop the cluster in `finally`
    tables_ = args.tables.split(",")
    res: dict[str, Any] = {"tables": tables_, "load_start": load(), "clusters": []}
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = args.keep or Path(tmpd)
        tmp.mkdir(parents=True, exist_ok=True)
        res["commit"] = "work tree" if args.work_tree else snapshot(tmp)
        print(f"code: {res['commit']}", flush=True)
        print(f"load {load()}: local processes run (--workers 2)", flush=True)
        res["local"] = reproduce(tables_, tmp / "local", ["--executor", "processes",
                                                          "--workers", "2"])
        print(f"  {res['local']}", flush=True)
        for n in [int(x) for x in args.workers.split(",")]:
            cl = Cluster(n, tmp)
            try:
                addr = cl.start()
                print(f"load {load()}: cluster of {n} worker(s) at {addr}", flush=True)
                row: dict[str, Any] = {"workers": n}
                c0, t0 = cl.worker_cpu(), time.perf_counter()
                time.sleep(args.idle)
                row["idle_cpu_per_worker"] = round((cl.worker_cpu() - c0)
                                                   / (n * (time.perf_counter() - t0)), 4)
                row["tiny"] = tiny_tasks(cl, [int(x) for x in args.tiny.split(",")])
                print(f"  tiny tasks: {row['tiny']}", flush=True)
                c0, s0 = cl.worker_cpu(), cl.scheduler_cpu()
                d = tmp / f"dask-{n}"
                row["run"] = reproduce(tables_, d, ["--scheduler", addr])
                row["run"]["worker_cpu_s"] = round(cl.worker_cpu() - c0, 2)
                row["run"]["scheduler_cpu_s"] = round(cl.scheduler_cpu() - s0, 2)
                row["run"]["efficiency"] = round(row["run"]["job_wall_sum_s"]
                                                 / (n * row["run"]["elapsed_s"]), 3)
                row["run"]["worker_cpu_net_s"] = round(  # the idle workers' ticking aside
                    row["run"]["worker_cpu_s"]
                    - row["idle_cpu_per_worker"] * n * row["run"]["elapsed_s"], 2)
                print(f"  run: {row['run']}", flush=True)
                row["resume"] = reproduce(tables_, d, ["--scheduler", addr, "--resume"])
                row["resume"]["rerun"] = row["resume"]["runs"] - row["run"]["runs"]
                print(f"  resume: {row['resume']}", flush=True)
                row["same_as_local"] = same_numbers(tmp / "local", d)
                print(f"  same_numbers local vs dask-{n}: {row['same_as_local']}", flush=True)
            finally:
                cl.stop()
            res["clusters"].append(row)
    cls = res["clusters"]
    if len(cls) >= 2:
        a, b = cls[0], cls[-1]
        res["speedup"] = {
            "from_workers": a["workers"], "to_workers": b["workers"],
            "wall": round(a["run"]["elapsed_s"] / b["run"]["elapsed_s"], 2),
            "worker_cpu_ratio": round(b["run"]["worker_cpu_s"] / a["run"]["worker_cpu_s"], 3),
            "worker_cpu_net_ratio": round(b["run"]["worker_cpu_net_s"]
                                          / a["run"]["worker_cpu_net_s"], 3),
            "cpu_per_elapsed": [round(c["run"]["worker_cpu_s"] / c["run"]["elapsed_s"], 2)
                                for c in (a, b)]}
        # if each worker had a core of its own: the work split n ways, its growth counted
        res["speedup"]["one_core_each_estimate"] = round(
            b["workers"] / a["workers"] / res["speedup"]["worker_cpu_net_ratio"], 2)
        print(f"speed-up: {res['speedup']}")
    walls, ordered, found = baseline_jobs(args.baseline)
    res["report_phase"] = report_phase(found)
    print(f"report phase of the full tables from the baseline: {res['report_phase']}")
    overhead = max(c["tiny"]["overhead_ms_per_job"] for c in cls) / 1e3
    fixed = max(c["tiny"]["fixed_s"] for c in cls)
    serial = res["report_phase"]["wall_s"] + max(fixed, 0.0)
    i_long = max(range(len(walls)), key=walls.__getitem__)
    recs = [json.loads(x) for x in args.baseline.read_text().splitlines() if x.strip()]
    res["baseline"] = {
        "path": str(args.baseline), "runs": len(walls),
        "job_wall_sum_s": round(sum(walls), 1), "longest_s": round(walls[i_long], 2),
        "longest_job": f"{recs[i_long]['formulation']} · {recs[i_long]['planner']} · "
                       f"{recs[i_long]['duration_s']:g} s",
        "top5_s": sorted((round(w, 1) for w in walls), reverse=True)[:5],
        "today_jobs_found": len(ordered),
        "workers_where_longest_binds": int(sum(walls) // walls[i_long]) + 1}
    res["projection_inputs"] = {"overhead_s_per_job": overhead, "serial_s": round(serial, 2)}
    res["projection"] = project(walls, ordered, overhead, serial,
                                [int(x) for x in args.project.split(",")])
    print(f"baseline: {res['baseline']}")
    print(f"projection inputs: {res['projection_inputs']}")
    for p in res["projection"]:
        print(f"  {p}")
    res["load_end"] = load()
    ok = all(c["same_as_local"]["exit"] == 0 and c["resume"]["rerun"] == 0 for c in cls)
    res["identical_and_resumed"] = ok
    print(f"identical to local, nothing re-run on --resume: {ok}; load {load()}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=1) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
