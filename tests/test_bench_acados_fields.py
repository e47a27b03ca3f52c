"""bench_nmpc's issue-23 verdicts against acados, on hand-made timings and J_p (both ways).

The per-round ratio's verdict (✔ only when the CPU interval lies at or below 1, ✘ when it lies
above, ≈ when it straddles) and the two-sided 1 % J_p check of ``ratio_vs_acados_rti`` and
``ratio_vs_acados_rti_same_regularisation`` (benchmarks/nmpc_targets.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scenarios import load_benchmark

nt = load_benchmark("nmpc_targets")


def _times(ratio: float, spread: float, n: int = 60, seed: int = 1) -> dict[str, np.ndarray]:
    """acados 3 ms per round (wall and CPU), ours ``ratio`` times it with a relative spread."""
    rng = np.random.default_rng(seed)
    theirs = np.full((n, 2), 3.0)
    ours = theirs * ratio * (1.0 + spread * rng.uniform(-1.0, 1.0, size=(n, 1)))
    return {"ours": ours, "acados-rti": theirs}


@pytest.mark.parametrize(("ratio", "spread", "verdict"), [
    (0.9, 0.02, "✔"), (1.1, 0.02, "✘"), (1.0, 0.2, "≈"), (0.99, 0.005, "✔"), (1.01, 0.005, "✘")])
def test_the_per_round_verdict_reads_the_interval(ratio, spread, verdict):
    r = nt.per_round_ratio(_times(ratio, spread), "ours", "acados-rti")
    lo, hi = r["cpu"]["ci95"]
    assert r["rounds"] == 60 and lo <= r["cpu"]["median"] <= hi
    assert r["cpu"]["median"] == pytest.approx(ratio, rel=spread + 1e-9)
    assert r["no_slower_cpu"] == verdict


def test_per_round_needs_both_sides_and_equal_rounds():
    t = _times(0.9, 0.01)
    assert nt.per_round_ratio(t, "ours", "missing") is None
    t["ours"] = t["ours"][:-1]
    assert nt.per_round_ratio(t, "ours", "acados-rti") is None


def _out(jp_ours: float, jp_acados: float, ms_ours: float = 3.0) -> dict:
    row = {"decide_ms_median": 3.0, "decide_cpu_ms_median": 3.0, "call_ms_median": 1.0,
           "failures": 0}
    return {"solvers": {"ours": {"compiled": {**row, "decide_ms_median": ms_ours,
                                              "mean_J_p": jp_ours}},
                        "acados-rti": {"compiled": {**row, "mean_J_p": jp_acados}}}}


@pytest.mark.parametrize(("ours", "within", "not_above"), [
    (22.0, True, True), (22.0 * 1.0099, True, True), (22.0 * 1.0101, False, False),
    (22.0 * 0.9901, True, True), (22.0 * 0.9899, False, True), (19.28, False, True)])
def test_the_J_p_check_is_two_sided(ours, within, not_above):
    d = nt._versus_acados(_out(ours, 22.0, ms_ours=2.7), "ours",
                          {"ours": np.array([ours]), "acados-rti": np.array([22.0])},
                          _times(0.9, 0.01))
    assert d["J_p"]["within_1_percent"] is within
    assert d["J_p"]["not_above_1_percent"] is not_above
    assert d["J_p"]["ours_over_acados"] == pytest.approx(ours / 22.0)
    assert d["time_ratio"] == pytest.approx(0.9) and d["per_round"]["no_slower_cpu"] == "✔"


def test_a_missing_side_gives_none_and_issue23_says_why():
    out = _out(22.0, 22.0)
    del out["solvers"]["acados-rti"]
    assert nt._versus_acados(out, "ours", {}, {}) is None
    out["refused"] = {}
    nt.issue23(out, "no Gauss-Newton", "acados peer: not installed")
    assert out["ratio_vs_acados_rti"] is None
    assert out["ratio_vs_acados_rti_why"] == "acados peer: not installed"
    assert out["ratio_vs_acados_rti_same_regularisation"] == "acados peer: not installed"
