"""Game solvers on identical games against brute force, closed forms and Gambit (issue 24
item 4); failures recorded, never fatal."""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack.experiments import game_compare
from mpctrack.experiments.game_compare import (
    Problem,
    compare_games,
    gambit_missing,
    regret,
    solve_game,
)
from mpctrack.experiments.game_instances import write_games
from mpctrack.games.solvers.strategic import zero_sum_equivalent
from mpctrack.problem.config import FormulationError

GAMBIT = gambit_missing() is None
needs_gambit = pytest.mark.skipif(not GAMBIT, reason="pygambit is not installed")
PENNIES = np.array([[1.0, -1.0], [-1.0, 1.0]])


def problem(A: np.ndarray, B: np.ndarray, i: int = 0, j: int = 0) -> Problem:
    zs = zero_sum_equivalent(A, B)
    return Problem(A, B, i, j, B[i].copy(), (0, 0), None, None if zs is None else zs[0])


def brute_force_pure(A: np.ndarray, B: np.ndarray) -> list[tuple[int, int]]:
    m, n = A.shape
    return [(i, j) for i, j in itertools.product(range(m), range(n))
            if all(A[k, j] <= A[i, j] for k in range(m))
            and all(B[i, k] <= B[i, j] for k in range(n))]


def by_solver(rows: list[dict]) -> dict[str, dict]:
    return {r["solver"]: r for r in rows}


# ------------------------------------------------------------------ regret
def test_regret_closed_forms() -> None:
    u, e0 = np.array([0.5, 0.5]), np.array([1.0, 0.0])
    assert regret(PENNIES, -PENNIES, u, u) == 0.0  # the unique equilibrium
    assert regret(PENNIES, -PENNIES, e0, e0) == 2.0  # the column player gains 1 - (-1)
    assert regret(PENNIES, -PENNIES, e0, u) == 1.0  # column: 1 against the mix's 0
    A, B = np.array([[3.0, 0.0], [0.0, 2.0]]), np.array([[2.0, 0.0], [0.0, 3.0]])
    assert regret(A, B, np.array([0.6, 0.4]), np.array([0.4, 0.6])) == pytest.approx(0, abs=1e-15)
    assert regret(A, B, e0, np.array([0.0, 1.0])) == 2.0  # both would switch, each gains 2


def test_matching_pennies_every_solver() -> None:
    rows = by_solver(solve_game(problem(PENNIES, -PENNIES), list(game_compare.SOLVERS)
                                if GAMBIT else list(game_compare.PACKAGE)))
    assert not any(r["failed"] for r in rows.values())
    for name in ("zero-sum-lp", "double-oracle", "support-enum", "lemke-howson") + (
            ("gambit-lp", "gambit-lcp", "gambit-enummixed") if GAMBIT else ()):
        assert rows[name]["regret"] == pytest.approx(0.0, abs=1e-9), name
    for name in ("zero-sum-lp", "double-oracle") + (("gambit-lp",) if GAMBIT else ()):
        assert rows[name]["value"] == pytest.approx(0.0, abs=1e-9)
    assert rows["pure-enum"]["pure"] == [] and rows["tabu-nash"]["status"] != "nash"
    assert rows["pure-enum"]["regret"] == 2.0  # no pure equilibrium: least regret is 2


@pytest.mark.parametrize("a, b, c, d", [(3.0, -1.0, -2.0, 1.0), (0.5, 2.0, 1.5, 0.25),
                                        (-4.0, 6.0, 2.0, -1.0)])
def test_two_by_two_zero_sum_value_closed_form(a: float, b: float, c: float, d: float
                                               ) -> None:
    A = np.array([[a, b], [c, d]])
    value = (a * d - b * c) / (a + d - b - c)  # no saddle point in these three
    rows = by_solver(solve_game(problem(A, -A), ["zero-sum-lp", "double-oracle"]))
    for r in rows.values():
        assert r["value"] == pytest.approx(value, abs=1e-8) and r["regret"] < 1e-8


# ------------------------------------------------------------ pure equilibria
@settings(max_examples=60, deadline=None)
@given(st.integers(1, 5), st.integers(1, 5), st.integers(0, 2 ** 32 - 1))
def test_pure_equilibria_equal_brute_force_and_gambit(m: int, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.integers(-2, 3, (m, n)).astype(float)  # small integers: many ties
    B = rng.integers(-2, 3, (m, n)).astype(float)
    truth = brute_force_pure(A, B)
    names = ["pure-enum", "tabu-nash"] + (["gambit-enumpure"] if GAMBIT else [])
    rows = by_solver(solve_game(problem(A, B, int(rng.integers(m)), int(rng.integers(n))),
                                names))
    assert [tuple(q) for q in rows["pure-enum"]["pure"]] == truth
    if GAMBIT:
        assert [tuple(q) for q in rows["gambit-enumpure"]["pure"]] == truth
        assert rows["pure-enum"]["agree_gambit"] is True
        assert rows["tabu-nash"]["agree_gambit"] is True
    tabu = rows["tabu-nash"]
    assert {tuple(q) for q in tabu["pure"]} <= set(truth)
    assert (tabu["status"] == "nash") == bool(tabu["pure"])
    if tabu["status"] == "nash":
        assert tabu["regret"] == 0.0


@needs_gambit
def test_zero_sum_values_equal_gambits() -> None:
    rng = np.random.default_rng(7)
    for _ in range(12):
        m, n = rng.integers(2, 9, 2)
        A = rng.normal(size=(m, n))
        # strategically zero-sum: B = -c A + u(i) + v(j)
        B = -1.7 * A + rng.normal(size=(m, 1)) + rng.normal(size=(1, n))
        rows = by_solver(solve_game(problem(A, B), ["zero-sum-lp", "double-oracle",
                                                    "gambit-lp", "gambit-lcp"]))
        g = rows["gambit-lp"]["value"]
        for name in ("zero-sum-lp", "double-oracle", "gambit-lcp"):
            assert abs(rows[name]["value"] - g) <= 1e-6, name
            assert rows[name]["agree_gambit"] is True
            assert rows[name]["regret"] <= 1e-6


@needs_gambit
def test_support_enumeration_finds_gambits_equilibria() -> None:
    rng = np.random.default_rng(11)
    for _ in range(8):  # random float games: non-degenerate with probability one
        A, B = rng.normal(size=(4, 4)), rng.normal(size=(4, 4))
        rows = by_solver(solve_game(problem(A, B), ["support-enum", "gambit-enummixed"]))
        assert rows["support-enum"]["equilibria"] == rows["gambit-enummixed"]["equilibria"]
        assert rows["gambit-enummixed"]["agree_gambit"] is None or \
            rows["gambit-enummixed"]["agree_gambit"] is True


# --------------------------------------------------------------- whole runs
def write_random_set(path: Path, k: int = 3, m: int = 4, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    A = rng.integers(-3, 4, (k, m, m)).astype(float)
    B = -A + rng.integers(-2, 3, (k, 1, m))  # strategically zero-sum, c = 1
    arrays = {"A": A, "B": B, "evader_now": B[:, 0, :], "i_now": np.zeros(k, int),
              "j_now": np.zeros(k, int), "t": np.arange(k, dtype=float),
              "seed": np.zeros(k, int), "play": np.arange(k),
              "board_centre": np.zeros((k, 2)), "uav_state": np.zeros((k, 4))}
    manifest = {"name": "random", "formulation": "<random>", "formulation_path": "",
                "formulation_hash": "", "planner": "none", "planner_kind": "none",
                "planner_options": {}, "board": {"strategies": m}, "zero_sum_factor": 1.0,
                "made_with": {"seed": seed}}
    return write_games(path, arrays, manifest)


def test_compare_writes_results_and_report(tmp_path: Path) -> None:
    s = write_random_set(tmp_path / "set")
    df, failed = compare_games([s], tmp_path / "out")
    assert failed == 0
    names = list(game_compare.PACKAGE) + (list(game_compare.GAMBIT) if GAMBIT else [])
    assert len(df) == 3 * len(names)
    lines = [json.loads(x) for x in (tmp_path / "out" / "results.jsonl").read_text().split("\n")
             if x]
    assert len(lines) == len(df) and {x["solver"] for x in lines} == set(names)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Regret of what each solver plays" in report
    if GAMBIT:
        agree = df["agree_gambit"].dropna()
        assert len(agree) and agree.astype(bool).all()
        assert "## Agreement with Gambit" in report and "| disagree |" in report


def test_a_failing_solver_is_recorded_and_the_rest_kept(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    s = write_random_set(tmp_path / "set")

    def broken(p: Problem, cache: dict) -> None:
        raise ZeroDivisionError("injected")

    def stuck(p: Problem, cache: dict) -> None:
        time.sleep(5)

    monkeypatch.setitem(game_compare.SOLVERS, "minimax", broken)
    monkeypatch.setitem(game_compare.SOLVERS, "utility-max", stuck)
    t0 = time.perf_counter()
    df, failed = compare_games([s], tmp_path / "out", ["minimax", "utility-max", "pure-enum"],
                               time_limit_s=0.2)
    assert time.perf_counter() - t0 < 4
    assert failed == 3  # the raising solver's tasks; the timeouts are counted in the frame
    assert int(df["failed"].sum()) == 6
    assert set(df[df["solver"] == "minimax"]["status"]) == {"failed"}
    assert set(df[df["solver"] == "utility-max"]["status"]) == {"timeout"}
    kept = df[df["solver"] == "pure-enum"]
    assert len(kept) == 3 and not kept["failed"].any()
    report = (tmp_path / "out" / "report.md").read_text()
    assert "ZeroDivisionError: injected" in report and "utility-max timeout: 3" in report


def test_without_gambit_one_line_and_the_package_runs(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture) -> None:
    s = write_random_set(tmp_path / "set", k=1)
    monkeypatch.setattr(game_compare, "gambit_missing", lambda: "pygambit is not installed")
    df, failed = compare_games([s], tmp_path / "out", ["pure-enum", "gambit-enumpure"])
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["mpctrack: skipping Gambit: pygambit is not installed"]
    assert failed == 0 and list(df["solver"]) == ["pure-enum"]


def test_unknown_solver_is_refused(tmp_path: Path) -> None:
    s = write_random_set(tmp_path / "set", k=1)
    with pytest.raises(FormulationError, match="--solvers: unknown game solver 'nope'"):
        compare_games([s], tmp_path / "out", ["nope"])


def test_reproduce_section_on_shipped_sets(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                           ) -> None:
    from mpctrack.reproduce import game_solvers

    monkeypatch.setattr(game_solvers, "INSTANCES", tmp_path)
    assert "no shipped game sets" in game_solvers.section("ch6-x", quick=True)
    write_random_set(tmp_path / "games-ch6-x.none", k=2)
    text = game_solvers.section("ch6-x", quick=True)
    assert text.startswith("### Solvers on identical games")
    assert "| tabu-nash | 2 | 2 | 0 |" in text
    if GAMBIT:
        assert "✔ every pure equilibrium the package reports is one of Gambit's" in text
        assert "✔ every zero-sum value equals Gambit's lp to 1e-6" in text


def test_process_pool_gives_the_serial_numbers(tmp_path: Path) -> None:
    s = write_random_set(tmp_path / "set", k=4)
    names = ["tabu-nash", "pure-enum", "double-oracle", "minimax"]
    cols = ["game", "solver", "status", "regret", "value", "pure", "played", "failed"]
    serial, f1 = compare_games([s], tmp_path / "a", names, workers=1)
    pool, f2 = compare_games([s], tmp_path / "b", names, workers=2)
    assert f1 == f2 == 0
    assert serial[cols].to_json() == pool[cols].to_json()


@needs_gambit
def test_shipped_board_games_agree_with_gambit(tmp_path: Path) -> None:
    """Real ch. 6 games (ch6-high, 3 × 3 boards): the package's pure equilibria are
    Gambit's, its zero-sum values Gambit's to 1e-6."""
    from mpctrack.reproduce.game_solvers import INSTANCES

    names = ["tabu-nash", "pure-enum", "zero-sum-lp", "double-oracle", "gambit-enumpure",
             "gambit-lp"]
    df, failed = compare_games([INSTANCES / "games-ch6-high.nash-3x3"], tmp_path, names)
    assert failed == 0 and len(df) == 10 * len(names)
    checked = df[df["solver"].isin(["tabu-nash", "pure-enum", "zero-sum-lp",
                                    "double-oracle"])]
    assert checked["agree_gambit"].astype(bool).all()
    assert (df[df["solver"] == "pure-enum"]["equilibria"] > 0).any()  # some have pure ones


def test_a_false_equilibrium_claim_is_a_failure(monkeypatch: pytest.MonkeyPatch) -> None:
    """Checked, not trusted: Gambit's floating-point lcp once returned regret 0.08 on a
    196 × 196 ch6-high game; any such claim is a failure with its own status."""
    def liar(p: Problem, cache: dict) -> game_compare.Answer:
        return game_compare.Answer(np.array([1.0, 0.0]), np.array([1.0, 0.0]), "nash")

    monkeypatch.setitem(game_compare.SOLVERS, "lemke-howson", liar)
    row = by_solver(solve_game(problem(PENNIES, -PENNIES), ["lemke-howson"]))["lemke-howson"]
    assert row["status"] == "not-equilibrium" and row["failed"]
    assert row["regret"] == 2.0 and "regret 2 > 1e-06" in row["error"]


class _Durations:
    """What derive_games reads of a table's samples: the runs' durations."""

    def __init__(self, durations: list[float]) -> None:
        self.d = durations

    def __iter__(self):
        return iter([("row", "col")])

    def values(self, key, metric):
        return self.d


def test_the_ch6_tables_carry_the_games_section_full_and_leave_it_out_quick(monkeypatch):
    from mpctrack.reproduce import game_solvers

    derive = game_solvers.derive_games("ch6-high", 60.0)
    assert "Left out of quick runs" in derive(_Durations([60.0, 60.0]))
    monkeypatch.setattr(game_solvers, "section", lambda f, quick: f"SECTION {f} {quick}")
    assert derive(_Durations([450.0])) == "SECTION ch6-high False"
    from mpctrack.reproduce.spec import Samples, tables

    spec = tables()["table-6.2"]
    records = [{"formulation": c.formulation, "planner": c.planner, "seed": seed,
                "duration_s": 60.0, "statuses": {},
                "metrics": {**{m: 0.5 + 0.01 * seed for m in spec.metrics},
                            "duration_s": 60.0}}
               for c in spec.cells.values() for seed in range(3)]
    assert "Left out of quick runs" in spec.derive(Samples(spec, records))
