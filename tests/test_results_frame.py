"""Results for analysis: DataFrames, no duplicate lines, no pooled samples, printed
metrics with their direction (issue 13, items 7 and 8)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from mpctrack.cli import main
from mpctrack.experiments.report import bench_report, metric_line
from mpctrack.experiments.results import ResultsWriter, iter_records, load, run_key
from mpctrack.experiments.sweep import Job, job_key, run_sweep
from mpctrack.problem.load import find_formulation
from mpctrack.reproduce.spec import table_jobs, table_records, tables
from mpctrack.sim.build import load_formulation
from mpctrack.sim.loop import simulate
from mpctrack.sim.metrics import compute_metrics


def _rec(seed: int, duration: float, score: float, digest: str = "h1") -> dict:
    return {"formulation": "f", "formulation_hash": digest, "planner": "p", "kind": "k",
            "options": {}, "seed": seed, "duration_s": duration,
            "metrics": {"score": score, "visibility_ratio": 0.5, "duration_s": duration}}


def test_load_is_always_a_dataframe(tmp_path):
    with pytest.raises(FileNotFoundError):  # a missing path is an error (issue 25 item 6)
        load(tmp_path / "nothing-here")
    (tmp_path / "results.jsonl").write_text("")
    empty = load(tmp_path)
    assert isinstance(empty, pd.DataFrame) and len(empty) == 0
    assert {"formulation", "planner", "seed", "duration_s"} <= set(empty.columns)
    w = ResultsWriter(tmp_path)
    for s in range(3):
        w.append(_rec(s, 10.0, float(s)))
    df = load(tmp_path)
    assert isinstance(df, pd.DataFrame) and list(df["seed"]) == [0, 1, 2]
    assert list(df["score"]) == [0.0, 1.0, 2.0]  # metrics flattened to columns
    assert "metric_duration_s" not in df.columns  # same value as the field: not repeated


def test_a_run_already_recorded_is_not_appended_twice(tmp_path):
    w = ResultsWriter(tmp_path)
    assert w.append(_rec(0, 10.0, 1.0)) is True
    assert w.append(_rec(0, 10.0, 1.0)) is False  # same key, same writer
    assert ResultsWriter(tmp_path).append(_rec(0, 10.0, 1.0)) is False  # a later writer
    assert ResultsWriter(tmp_path).append(_rec(0, 20.0, 1.0)) is True  # other duration
    assert len(list(iter_records(tmp_path))) == 2


def test_sweeps_into_the_same_out_never_duplicate(tmp_path):
    path = str(find_formulation("demo-arena"))
    jobs = [Job(path, "random-arcs", s, 15.0) for s in range(2)]
    for _ in range(2):  # the second sweep re-runs (no --resume) but appends nothing
        recs, fails = run_sweep(jobs, tmp_path, executor="serial", progress=False)
        assert not fails and len(recs) == 2
    keys = [r["key"] for r in iter_records(tmp_path)]
    assert len(keys) == 2 and set(keys) == {job_key(j) for j in jobs}


def test_run_prints_rounded_metrics_with_direction(tmp_path, capsys):
    for _ in range(2):
        assert main(["run", "demo-arena", "--duration", "20", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"visibility_ratio\s+\d{1,3}\.\d%\s+higher is better", out), out
    assert re.search(r"score\s+\d+\.\d\s+lower is better", out), out
    assert re.search(r"nfz_incursions\s+\d+\s+must be 0", out), out
    assert re.search(r"decision_ms_median\s+\d+\.\d\d ms\s+lower is faster", out), out
    assert "not appended again" in out  # the second run
    assert len(list(iter_records(tmp_path))) == 1


def test_metric_line_rounds():
    assert metric_line("visibility_ratio", 0.93456).split()[:2] == ["visibility_ratio", "93.5%"]
    assert metric_line("vis_loss_s", 13.2468).split()[1:3] == ["13.2", "s"]
    assert metric_line("min_nfz_clearance_m", None).split()[1] == "–"
    assert metric_line("nfz_incursions", 2).split()[1] == "2"


def test_bench_report_never_pools_durations_or_versions():
    recs = [_rec(0, 10.0, 1.0), _rec(1, 10.0, 1.0), _rec(0, 20.0, 5.0), _rec(1, 20.0, 5.0),
            _rec(0, 10.0, 9.0, digest="h2")]
    text = bench_report(recs)
    sections = re.split(r"^## ", text, flags=re.M)[1:]
    assert len(sections) == 3, text
    def score_cell(section: str) -> float:  # the score column, found by its header
        rows = [r.split("|")[1:-1] for r in section.splitlines() if r.startswith("|")]
        col = next(i for i, h in enumerate(rows[0]) if "score" in h)
        return float(next(r for r in rows[2:] if r[1].strip() == "p")[col].split("±")[0])

    means = sorted(score_cell(s) for s in sections)
    assert means == [1.0, 5.0, 9.0]  # pooling would give 3.0 or 4.2
    assert re.search(r"score[^|]*↓ \|", text) and "τ_vis ↑" in text  # directions
    assert "## f · 10 s" in text and "## f · 20 s" in text


def test_reproduce_cells_take_only_their_tables_runs():
    spec = tables()["table-4.1"]
    job = table_jobs(spec, quick=True)[0]
    rec = {"formulation": load_formulation(job.formulation).name, "planner": job.planner,
           "seed": job.seed, "metrics": {}, "key": job_key(job)}
    other = dict(rec, key=job_key(Job(job.formulation, job.planner, job.seed, 7.0)))
    stale = {k: v for k, v in rec.items() if k != "key"} | {"formulation_hash": "old",
                                                             "duration_s": 1.0}
    assert run_key(stale) != rec["key"]
    assert table_records(spec, [rec, other, stale], quick=True) == [rec]


def test_log_to_frame_matches_the_log_and_the_metrics():
    form = load_formulation(find_formulation("demo-arena"))
    res = simulate(form, seed=3, duration=30.0)
    log = res.log
    df = log.to_frame()
    k, n = log.visible.shape
    assert len(df) == k * n
    np.testing.assert_array_equal(df["x"].to_numpy().reshape(k, n), log.uav[:, :, 0])
    np.testing.assert_array_equal(df["phi"].to_numpy().reshape(k, n), log.uav[:, :, 3])
    # an independent recomputation of the run's metrics from the frame alone
    ticks = df[df["uav"] == 0]
    again = compute_metrics(ticks["team_visible"].to_numpy(),
                            df["clearance"].to_numpy().reshape(k, n),
                            log.to_frame(decisions=True)["ms"].to_numpy(), form.sim.dt,
                            form.flag_margin, 1.0)
    for m in ("visibility_ratio", "vis_loss_s", "score", "nfz_incursions"):
        assert again[m] == pytest.approx(res.metrics[m])
    assert len(log.to_frame(decisions=True)) == res.metrics["n_decisions"]


def test_conventions_doc_lists_every_printed_metric_and_the_sign_holds():
    from pathlib import Path

    from mpctrack.experiments.report import CONVENTIONS, RUN_METRICS
    from mpctrack.sim.build import aircraft_of

    doc = (Path(__file__).resolve().parents[1] / "docs" / "conventions.md").read_text()
    for m in set(CONVENTIONS) | set(RUN_METRICS):
        assert re.search(rf"^\| [^|]*`{m}`", doc, re.M), m
    # φ > 0 turns right: from heading +x the UAV drifts to −y and ψ decreases
    ac = aircraft_of(load_formulation(find_formulation("demo-arena")))[0]
    state = np.array([0.0, 0.0, 0.0, 0.3])
    for _ in range(10):
        state = ac.step_array(state, np.array(0.3), 0.5)
    assert state[1] < 0 and state[2] < 0
