"""The command line, the results store and the sweep runner."""

from __future__ import annotations

import json

import pytest

from mpctrack.experiments.results import ResultsWriter, iter_records, load
from mpctrack.experiments.sweep import Job, run_sweep
from mpctrack.problem.load import find_formulation, formulation_dir
from mpctrack.sim.metrics import deterministic

REQUIRED = {"visibility_ratio", "vis_loss_s", "score", "nfz_incursions", "min_nfz_clearance_m",
            "decision_ms_median", "decision_ms_p95", "realtime_factor"}


def test_list(cli):
    proc = cli("list")
    assert proc.returncode == 0, proc.stderr
    assert "target-aim" in proc.stdout and "demo-arena" in proc.stdout


@pytest.mark.parametrize("path", sorted(formulation_dir().glob("*.toml")), ids=lambda p: p.stem)
def test_run_every_shipped_formulation(tmp_path, path, capsys):
    """``mpctrack run NAME`` in this process (``cli.main``, the code ``python -m mpctrack``
    runs; the subprocess entry point is checked by the other tests here): one interpreter
    for 51 formulations instead of 51 imports of the package (~2 s each)."""
    from mpctrack.cli import main

    rc = main(["run", path.stem, "--duration", "20", "--out", str(tmp_path), "--plot"])
    assert rc == 0, capsys.readouterr().err
    (rec,) = list(iter_records(tmp_path))
    assert rec["formulation"] == path.stem
    assert REQUIRED <= set(rec["metrics"])
    assert rec["metrics"]["nfz_incursions"] == 0
    assert list(tmp_path.glob("*.png"))


def test_bad_arguments_exit_2(cli, tmp_path, capsys):
    """Through ``cli.main`` in this process, and the last one through the real entry point
    in a subprocess (its exit status and whole stderr, import-time output included)."""
    from mpctrack.cli import main

    def in_process(*args: str) -> tuple[int, str]:
        capsys.readouterr()
        rc = main(list(args))
        return rc, capsys.readouterr().err

    def subprocess(*args: str) -> tuple[int, str]:
        proc = cli(*args)
        return proc.returncode, proc.stderr

    for run, args in ((in_process, ["run", "demo-arena", "--seed", "-1"]),
                      (in_process, ["run", "demo-arena", "--planner", "zz"]),
                      (in_process, ["bench", "demo-arena", "--seeds", "0"]),
                      (in_process, ["reproduce", "table-9.9"]),
                      (in_process, ["frobnicate"]),
                      (subprocess, ["bench", "demo-arena", "--seeds", "0"]),
                      (subprocess, ["frobnicate"])):
        rc, stderr = run(*args, "--out", str(tmp_path / "o")) if args[0] != "frobnicate" \
            else run(*args)
        assert rc == 2, (args, stderr)
        assert len(stderr.strip().splitlines()) == 1 and stderr.startswith(
            "mpctrack: error: "), stderr
        assert not (tmp_path / "o").exists()


def test_bench_writes_results_and_report(cli, tmp_path):
    proc = cli("bench", "demo-arena", "--planners", "random-arcs,target-aim", "--seeds", "2",
               "--duration", "30", "--workers", "2", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    recs = list(iter_records(tmp_path))
    assert sorted((r["planner"], r["seed"]) for r in recs) == [
        ("random-arcs", 0), ("random-arcs", 1), ("target-aim", 0), ("target-aim", 1)]
    report = (tmp_path / "report.md").read_text()
    assert "random-arcs" in report and "±" in report


def test_executors_agree_and_resume_skips(tmp_path):
    path = str(find_formulation("demo-arena"))
    jobs = [Job(path, p, s, 20.0) for p in ("random-arcs", "target-aim") for s in range(2)]
    serial, f1 = run_sweep(jobs, tmp_path / "a", executor="serial", progress=False)
    procs, f2 = run_sweep(jobs, tmp_path / "b", executor="processes", workers=2, progress=False)
    assert not f1 and not f2

    def view(recs):
        return sorted((r["planner"], r["seed"], json.dumps(deterministic(r["metrics"]),
                                                           sort_keys=True)) for r in recs)

    assert view(serial) == view(procs)
    again, _ = run_sweep(jobs, tmp_path / "a", executor="serial", resume=True, progress=False)
    assert len(list(iter_records(tmp_path / "a"))) == 4  # nothing re-run or re-appended
    assert view(again) == view(serial)


def test_torn_last_line_is_ignored_and_repaired(tmp_path):
    w = ResultsWriter(tmp_path)
    w.append({"formulation": "f", "planner": "p", "seed": 0, "metrics": {"score": 1.0}})
    with open(tmp_path / "results.jsonl", "ab") as fh:
        fh.write(b'{"formulation": "f", "planner": "p", "se')  # killed mid-write
    assert len(list(iter_records(tmp_path))) == 1
    ResultsWriter(tmp_path).append({"formulation": "f", "planner": "p", "seed": 1,
                                    "metrics": {"score": float("nan")}})
    recs = list(iter_records(tmp_path))
    assert [r["seed"] for r in recs] == [0, 1]
    assert recs[1]["metrics"]["score"] is None  # NaN is not JSON: stored as null
    loaded = load(tmp_path)
    assert len(loaded) == 2


def test_plot_redraws_from_stored_results(cli, tmp_path):
    proc = cli("bench", "demo-arena", "--planners", "random-arcs", "--seeds", "1",
               "--duration", "20", "--workers", "1", "--out", str(tmp_path), "--save-logs")
    assert proc.returncode == 0, proc.stderr
    proc = cli("plot", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    pngs = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert "score-vs-decision-time.png" in pngs
    assert "demo-arena--random-arcs--seed0.png" in pngs
    assert cli("plot", str(tmp_path / "nothing")).returncode == 2


def test_reproduce_runner_renders_thesis_beside_ours(tmp_path):
    from mpctrack.reproduce.spec import _TABLES, Cell, TableSpec, register_table, run_tables

    spec = TableSpec(
        name="table-test", title="runner check", thesis_ref="none", metrics=("visibility_ratio",),
        rows=("arcs", "aim"), columns=("arena",),
        cells={("arcs", "arena"): Cell("demo-arena", "random-arcs", {"visibility_ratio": 0.5}),
               ("aim", "arena"): Cell("demo-arena", "target-aim", {"visibility_ratio": 0.9})},
        seeds=2, quick_seeds=2, quick_duration=20.0,
        checks=(lambda m: ("aim sees at least as much as arcs",
                           m[("aim", "arena")]["visibility_ratio"]
                           >= m[("arcs", "arena")]["visibility_ratio"]),))
    register_table(spec)
    try:
        text, failures = run_tables(["table-test"], True, tmp_path, executor="serial",
                                    progress=False)
    finally:
        _TABLES.pop("table-test")
    assert not failures
    assert "| arcs | 50.0% |" in text  # the thesis number printed beside ours
    assert "arena ours" in text and "±" in text
    assert "aim sees at least as much as arcs" in text
    html = (tmp_path / "report.html").read_text()
    assert "<table>" in html and "runner check" in html
    assert len(list(iter_records(tmp_path))) == 4


def test_one_splitter_keeps_bracketed_options_with_their_label():
    from mpctrack.cli_args import split_top

    assert split_top("nmpc[solver=rti,horizon=20],astar, greedy") == [
        "nmpc[solver=rti,horizon=20]", "astar", "greedy"]
    assert split_top("[1,2],[3,4]") == ["[1,2]", "[3,4]"]
    assert split_top("'a,b',c") == ["'a,b'", "c"]
