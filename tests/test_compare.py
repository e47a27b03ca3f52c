"""``mpctrack compare`` (issue 14): solvers on identical instances, certified references."""

from __future__ import annotations

import dataclasses
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import mpctrack
from mpctrack.experiments.compare import CompareOptions, Evaluator, _enumerate, compare
from mpctrack.experiments.compare_report import profiles
from mpctrack.experiments.instances import InstanceOptions, build_set, load_set
from mpctrack.planners.search import bank_values
from mpctrack.sim.build import aircraft_of, load_formulation

# A* b = 3 over N = 4 steps, and greedy, on the very simple road world (extends the shipped one)
TOML = """
extends = "ch5-road-simple"
name = "tiny-compare"
[planners.a3]
kind = "astar"
horizon = 4
step_s = 2.0
branching = 3
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
[planners.g5]
kind = "greedy"
horizon = 4
step_s = 2.0
bank_values = 5
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
[planners.nmpc-x]
kind = "nmpc"
horizon = 4
step_s = 2.0
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
[planners.ltv]
kind = "ltv-mpc"
horizon = 4
step_s = 2.0
predictor = "road-midpoint"
cost = { w_e = 1.0, w_o = 10.0, w_sh = 1.0, r_min = 20.0, r_max = 120.0, eps = 10.0 }
"""
# the reference: enumeration at b = 3 exactly (3^4 = 81 ≤ 81 < 4^4), no other reference
EXACT = CompareOptions(repeats=1, enum_budget=81, astar_b_max=3, multistart=0)


@pytest.fixture(scope="module")
def sets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("cmp")
    (root / "tiny.toml").write_text(TOML)
    form = load_formulation(root / "tiny.toml")
    return {d.name: d for d in build_set(form, "a3", root / "sets",
                                         InstanceOptions(count=4, sequences=2, duration=12.0))}


def _brute_force(set_dir: Path, i: int) -> float:
    """Least J_p over the 81 bank sequences, each rolled out on its own (independent of
    compare's level-by-level enumeration)."""
    iset = load_set(set_dir)
    ev = Evaluator(iset)
    ac = aircraft_of(iset.formulation)[0]
    banks = bank_values(ac.bank_max, 3)
    best = np.inf
    for seq in itertools.product(range(3), repeat=4):
        s = iset.arrays["state"][i].copy()
        states = []
        for k in seq:
            s = ac.step_array(s, banks[k], iset.step_s)
            states.append(s)
        st = np.array(states)
        best = min(best, ev.cost_of(i, st[:, :2], st[:, 2]))
    return best


@pytest.mark.parametrize("cost", ["thesis", "nonflat"])
def test_astar_b3_n4_has_gap_zero_against_enumeration(sets: dict[str, Path], cost: str,
                                                      tmp_path: Path) -> None:
    df = compare(sets[cost], ["a3"], tmp_path, EXACT, figures=False).sort_values("instance")
    ref_line = next(x for x in map(json.loads, (tmp_path / "solves.jsonl").read_text()
                                   .splitlines()) if x["mode"] == "ref")
    enum = np.array([r["enum"] for r in sorted(ref_line["rows"], key=lambda r: r["instance"])])
    assert all(r["enum_b"] == 3 for r in ref_line["rows"])
    # A* at b = 3 is the b = 3 optimum: the enumeration's, and brute force's
    np.testing.assert_allclose(df["cost"], enum, rtol=0, atol=1e-9)
    for i in (0, 3):
        assert enum[i] == pytest.approx(_brute_force(sets[cost], i), abs=1e-9)
    # J_ref is the best known (a continuous plan may beat the b = 3 grid), never above it
    assert (df["ref"].to_numpy() <= enum + 1e-12).all() and (df["gap"] >= 0).all()
    assert ((df["gap"] == 0) == (df["ref_source"] == "enum(b=3)")).all()
    if cost == "nonflat":  # the non-flat variant is never zero here (the thesis's often is)
        assert (df["ref"] > 1e-6).all()


def test_enumeration_matches_brute_force_beyond_a_star(sets: dict[str, Path]) -> None:
    iset = load_set(sets["nonflat"])
    j, banks = _enumerate(iset, Evaluator(iset), 2, 3)
    assert j == pytest.approx(_brute_force(sets["nonflat"], 2), abs=1e-9)
    assert len(banks) == 4


def test_gaps_nonnegative_and_outputs(sets: dict[str, Path], tmp_path: Path) -> None:
    opts = CompareOptions(repeats=1, warm=True, enum_budget=81, astar_b_max=5, multistart=2)
    df = mpctrack.compare([sets["nonflat"]], ["g5", "a3", "ltv"], tmp_path, opts)
    assert set(df["mode"]) == {"cold", "warm"} and len(df) == 4 * 3 * 2
    assert (df["gap"] >= 0).all() and (df["ref"] <= df["cost"] + 1e-12).all()
    # the cost is re-evaluated from the path: the planners' own numbers agree
    np.testing.assert_allclose(df["cost"], df["planner_cost"], rtol=1e-9, atol=1e-9)
    # greedy's 5 constant banks are in A*'s b = 5 tree, so the b = 5 reference beats greedy
    g = df[df["planner"] == "g5"]
    assert (g["ref"] <= g["cost"]).all()
    lines = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert len(lines) == len(df) and all("planner" in x and "gap" in x for x in lines)
    report = (tmp_path / "report.md").read_text()
    assert "profile-time-nonflat.png" in report and "profile-gap-nonflat.png" in report
    assert (tmp_path / "profile-time-nonflat.png").stat().st_size > 1000
    assert (tmp_path / "report.html").exists()
    # --resume: nothing is solved again, the same table comes back (and a cold-only run
    # after a cold + warm one finds everything it needs)
    before = (tmp_path / "solves.jsonl").read_text()
    cold = compare([sets["nonflat"]], ["g5"], tmp_path, dataclasses.replace(opts, warm=False),
                   resume=True, figures=False)
    assert (tmp_path / "solves.jsonl").read_text() == before and set(cold["mode"]) == {"cold"}
    again = compare([sets["nonflat"]], ["g5", "a3", "ltv"], tmp_path, opts, resume=True,
                    figures=False)
    assert (tmp_path / "solves.jsonl").read_text() == before
    pd.testing.assert_frame_equal(again.sort_values(list(again.columns[:8])).reset_index(
        drop=True), df.sort_values(list(df.columns[:8])).reset_index(drop=True))


def test_performance_profile_by_hand() -> None:
    """Two solvers, three instances: ρ from the definition (Dolan & Moré 2002)."""
    rows = []
    for inst, (ta, tb, ga, gb) in enumerate([(1.0, 2.0, 0, 0), (4.0, 1.0, 0, 0.5),
                                             (3.0, 3.0, 0.005, 0)]):
        for s, t, g in (("a", ta, ga), ("b", tb, gb)):
            rows.append({"cost_variant": "x", "set_key": "k", "instance": inst, "planner": s,
                         "mode": "cold", "time_ms": t, "gap": g, "failure": False})
    prof = profiles(pd.DataFrame(rows), np.array([1.0, 2.0, 4.0]), np.array([1.0, 1.5]))
    tau, rho = prof["x"]["time"]
    # a: ratios 1, 1 (b is not within 1 % on instance 1), 1 → all at τ = 1
    np.testing.assert_allclose(rho["a"], [1, 1, 1])
    # b: ratios 2, ∞, 1
    np.testing.assert_allclose(rho["b"], [1 / 3, 2 / 3, 2 / 3])
    _, rho_g = prof["x"]["gap"]
    np.testing.assert_allclose(rho_g["b"], [2 / 3, 1])


def test_unavailable_peer_is_one_line_and_the_rest_runs(sets: dict[str, Path], tmp_path: Path,
                                                         capsys: pytest.CaptureFixture,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "rockit", None)  # as if not installed: import fails
    df = compare(sets["thesis"], ["a3", "rockit"], tmp_path, EXACT, figures=False)
    err = [ln for ln in capsys.readouterr().err.splitlines() if "rockit" in ln]
    assert len(err) == 1 and err[0].startswith("mpctrack: skipping rockit")
    assert set(df["planner"]) == {"a3"}


def test_do_mpc_peer_solves_the_same_instances(sets: dict[str, Path], tmp_path: Path) -> None:
    pytest.importorskip("do_mpc")
    df = compare(sets["nonflat"], ["do-mpc"], tmp_path, EXACT, figures=False)
    assert len(df) == 4 and (df["gap"] >= 0).all() and not df["failure"].any()
    # its plan is costed by the same exact J_p as every other solver's
    np.testing.assert_allclose(df["cost"], df["planner_cost"], rtol=1e-9, atol=1e-9)


def test_rockit_peer_reaches_the_same_optimum(sets: dict[str, Path], tmp_path: Path) -> None:
    """rockit poses our NMPC's NLP (same costs, model, horizon, NFZ slots, frozen
    prediction): started from the same guess (the b = 3 A* plan, which chooses the basin:
    J_p is non-convex, and from the held bank the two IPOPT runs do end in different local
    minima on some instances), both reach the same J_p up to solver tolerance. On the
    non-flat cost (the thesis's J_p is 0 on all four: equal but telling nothing)."""
    pytest.importorskip("rockit")
    same = "nmpc-x[solver=ipopt,nfz_substeps=1,greedy_init=false,astar_init=3,compile=false]"
    df = compare(sets["nonflat"], ["rockit[astar_init=3]", same], tmp_path, EXACT,
                 figures=False)
    j = df.pivot(index="instance", columns="planner", values="cost")
    assert len(j) == 4 and not df["failure"].any() and (df["nfz_violation_m"] == 0).all()
    assert (j[same] > 1e-3).all()
    np.testing.assert_allclose(j["rockit[astar_init=3]"], j[same], rtol=1e-4, atol=1e-4)
    # its plan is costed by the same exact J_p; gaps against the b = 3 enumeration are ≥ 0
    np.testing.assert_allclose(df["cost"], df["planner_cost"], rtol=1e-9, atol=1e-9)
    assert (df["gap"] >= 0).all()


def test_rockit_peer_takes_only_its_options(sets: dict[str, Path], tmp_path: Path) -> None:
    pytest.importorskip("rockit")
    from mpctrack.problem.config import FormulationError

    with pytest.raises(FormulationError, match="rockit: no option 'solver'"):
        compare(sets["thesis"], ["rockit[solver=fatrop]"], tmp_path, EXACT, figures=False)


def test_tracking_term_is_the_v_shape_in_both_namespaces() -> None:
    """w_track·|d − d*| (the non-flat option): numpy and CasADi agree with the closed form,
    and the smooth stand-in lies above it by at most μ/2 per hinge."""
    import casadi

    from mpctrack.costs.thesis import CostOptions, tracking_cost
    from mpctrack.dynamics.xp import CASADI

    opts = CostOptions(r_min=20.0, r_max=120.0, eps=10.0, w_track=0.1)
    assert opts.track_distance == 65.0  # mid-band (R_min + R_max − ε)/2
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-150, 150, (2, 50))
    d = np.hypot(x, y)
    np.testing.assert_allclose(tracking_cost(x, y, 0.0, 0.0, 65.0), np.abs(d - 65.0), atol=1e-9)
    sx, sy = casadi.SX.sym("x"), casadi.SX.sym("y")
    f = casadi.Function("f", [sx, sy], [tracking_cost(sx, sy, 0.0, 0.0, 65.0, 1.0, CASADI)])
    smooth = np.array([float(f(a, b)) for a, b in zip(x, y, strict=True)])
    assert np.all(smooth >= np.abs(d - 65.0) - 1e-9) and np.all(smooth <= np.abs(d - 65.0) + 1.0)


def test_game_sets_are_wired_to_the_game_modules(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture) -> None:
    """``instances F --games`` calls freeze_games and ``compare`` on game sets calls
    compare_games (issue 24.4, modules of their own; stand-ins record the calls), exit 1
    when a solver task failed; game and decision-point sets are not mixed."""
    from mpctrack.cli import main
    from mpctrack.experiments import game_compare, game_instances

    calls: list[tuple[str, tuple, dict]] = []

    def freeze(*a, **kw):  # noqa: ANN002, ANN003, ANN202
        calls.append(("freeze", a, kw))
        kw["out"].mkdir(parents=True)
        return kw["out"]

    def solve(*a, **kw):  # noqa: ANN002, ANN003, ANN202
        calls.append(("compare", a, kw))
        return pd.DataFrame({"solver": ["x", "y"]}), len(calls) - 2

    monkeypatch.setattr(game_instances, "freeze_games", freeze)
    monkeypatch.setattr(game_compare, "compare_games", solve)
    monkeypatch.setattr(game_instances, "is_game_set", lambda p: Path(p).name == "g")
    out = tmp_path / "g"
    assert main(["instances", "ch6-high", "--games", "--count", "7", "--out", str(out),
                 "--seed", "3"]) == 0
    assert calls[-1] == ("freeze", ("ch6-high",), {"count": 7, "out": out, "seed": 3})
    assert main(["compare", str(out), "--out", str(tmp_path / "r"), "--workers", "1"]) == 0
    assert calls[-1] == ("compare", ([out],), {"out": tmp_path / "r", "solvers": None,
                                                "workers": 1})
    assert main(["compare", str(out), "--planners", "lp,tabu", "--out", str(tmp_path / "r")]) == 1
    assert calls[-1][2]["solvers"] == ["lp", "tabu"]
    capsys.readouterr()
    assert main(["compare", str(out), str(tmp_path), "--planners", "a3"]) == 2
    assert "compared separately" in capsys.readouterr().err
