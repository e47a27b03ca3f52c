"""benchmarks/scaling.py and benchmarks/cluster.py: the fitting and scheduling helpers
against closed forms and brute force, and the smallest real curve end to end."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scenarios import load_benchmark

import mpctrack
from mpctrack.sim.metrics import deterministic

sc = load_benchmark("scaling")
cl = load_benchmark("cluster")


@settings(max_examples=40, deadline=None)
@given(st.floats(-2.0, 4.0), st.floats(1e-3, 1e3), st.integers(2, 8))
def test_fit_power_recovers_a_known_exponent(k: float, c: float, n: int) -> None:
    x = np.geomspace(3.0, 3000.0, n)
    fit = sc.fit_power(x, c * x ** k)
    assert fit["exponent"] == pytest.approx(k, abs=1e-3)
    assert fit["log_c"] == pytest.approx(math.log(c), abs=2e-3)
    assert fit["r2"] == pytest.approx(1.0, abs=1e-6)
    assert len(fit["points"]) == n


def test_fit_power_with_noise_and_bad_input() -> None:
    rng = np.random.default_rng(0)
    x = np.geomspace(10, 1000, 12)
    y = 0.5 * x ** 1.5 * np.exp(rng.normal(0.0, 0.05, x.size))
    fit = sc.fit_power(x, y)
    assert abs(fit["exponent"] - 1.5) < 0.05 and 0.99 < fit["r2"] <= 1.0
    with pytest.raises(ValueError):
        sc.fit_power([1.0, 2.0], [1.0, 0.0])  # log 0
    with pytest.raises(ValueError):
        sc.fit_power([1.0], [1.0])


def test_fit_exp_recovers_a_growth_factor() -> None:
    x = np.arange(2, 9)
    assert sc.fit_exp(x, 0.01 * 3.7 ** x)["base"] == pytest.approx(3.7, abs=1e-3)


def test_curve_verdict_names_a_departure() -> None:
    rows = [{"cpu_ms": float(v) ** 2, "ms": float(v) ** 2} for v in (1, 2, 4, 8)]
    c = sc.curve("c", "x", [1.0, 2.0, 4.0, 8.0], rows, "cpu_ms", "linear", 1.0, 0.25)
    assert c["departs"] and "departs by +1.00" in c["verdict"]
    assert c["fit_wall"]["exponent"] == pytest.approx(2.0)
    ok = sc.curve("c", "x", [1.0, 2.0, 4.0, 8.0], rows, "cpu_ms", "quadratic", 2.0, 0.25)
    assert not ok["departs"]


def _opt_makespan(times: list[float], w: int) -> float:
    best = math.inf
    for assign in itertools.product(range(w), repeat=len(times)):
        loads = [0.0] * w
        for t, k in zip(times, assign, strict=True):
            loads[k] += t
        best = min(best, max(loads))
    return best


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0.1, 10.0), min_size=1, max_size=7), st.integers(1, 3))
def test_lpt_within_grahams_bound_of_brute_force(times: list[float], w: int) -> None:
    """Longest-first list scheduling: OPT ≤ LPT ≤ (4/3 − 1/(3W))·OPT (Graham 1969)."""
    opt = _opt_makespan(times, w)
    got = cl.lpt(sorted(times, reverse=True), w)
    assert opt - 1e-9 <= got <= (4 / 3 - 1 / (3 * w)) * opt + 1e-9
    assert got >= max(max(times), sum(times) / w) - 1e-9


def test_projection_amdahl_terms() -> None:
    walls = [60.0] + [1.0] * 600
    p1, p64, p1000 = cl.project(walls, walls, 0.01, 5.0, [1, 64, 1000])
    assert p1["lpt_jobs_s"] == pytest.approx(660.0 + 601 * 0.01, abs=0.1)
    assert p1000["lpt_jobs_s"] == pytest.approx(60.01, abs=0.01)  # the longest job binds
    assert p64["lower_bound_jobs_s"] <= p64["lpt_jobs_s"] <= p1["lpt_jobs_s"]
    assert p1000["projected_wall_s"] == pytest.approx(65.0, abs=0.1)
    late = cl.project(walls, [1.0] * 600 + [60.0], 0.0, 0.0, [64])[0]  # longest job last
    assert late["today_submission_order_jobs_s"] > late["today_lpt_jobs_s"] == 60.0


def test_cpu_timer_changes_no_number() -> None:
    """The wrapper the decision curves fly through gives the plain run's numbers."""
    form = mpctrack.load_formulation(mpctrack.find_formulation("ch4-static"))
    plain = mpctrack.simulate(form, "target-aim", seed=3, duration=30.0)
    row = sc.decision_time(form, "target-aim", 30.0, {})
    timed = mpctrack.simulate(form, sc.PlannerSpec("t", "scaling-cpu-timer",
                                                   sc.TimerOptions("target-aim")),
                              seed=3, duration=30.0)
    assert deterministic(timed.metrics) == deterministic(plain.metrics)
    assert row["decisions"] == plain.metrics["n_decisions"] and row["cpu_ms"] >= 0.0


def test_smallest_real_curves_end_to_end(tmp_path: Path) -> None:
    """The world curves (line of sight, J_i^d vs occluders and NFZs) through main(), with
    the JSON and the figure: each curve fitted over its named points, with its theory."""
    out = tmp_path / "s.json"
    assert sc.main(["--quick", "--only", "world", "--json", str(out)]) == 0
    import json
    res = json.loads(out.read_text())
    assert [c["name"] for c in res["curves"]] == [
        "line of sight vs occluders", "J_i^d vs occluders", "J_i^d vs NFZs",
        "J_i^d on Scene.near's sub-scene vs occluders + NFZs"]
    for c in res["curves"]:
        assert c["theory"] and c["expected_exponent"] == 1.0
        assert [p[0] for p in c["fit"]["points"]] == c["xs"][2:]
        assert all(r["cpu_ms"] > 0 for r in c["rows"])
    los = res["curves"][0]["rows"]
    assert all(0 < r["visible"] <= r["pairs"] for r in los)
    assert los[0]["visible"] > los[-1]["visible"]  # more occluders hide more
    assert (tmp_path / "s.png").stat().st_size > 10_000
