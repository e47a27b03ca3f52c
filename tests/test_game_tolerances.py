"""The game solvers' answer checks tested from both sides of their tolerances (issue 27):
nashpy's answer perturbed (fault injection) 10 % inside or outside the bimatrix check
(``tol`` = 1e-9·max(1, |A|, |B|), negative probabilities, sums), the general-sum fallback's
1e-6 check, and the strategically-zero-sum test's ``rtol``, each computed by hand.

Game G: A = [[2, −1], [−1, 1]], B = −A (zero-sum), x* = y* = (0.4, 0.6). With
x = x* + ε(1, −1), y = y*: A·y = (0.2, 0.2), so the row gap is 0; xᵀB = −(0.2 + 3ε,
0.2 − 2ε), xᵀBy = −0.2, so the column gap is 2ε.
"""

from __future__ import annotations

import nashpy
import numpy as np
import pytest

from mpctrack.games.solvers import GameSolverError, bimatrix
from mpctrack.games.solvers.bimatrix import equilibrium_gaps, lemke_howson
from mpctrack.games.solvers.strategic import (
    additive_residual,
    bimatrix_equilibrium,
    zero_sum_equivalent,
)

A = np.array([[2.0, -1.0], [-1.0, 1.0]])
B = -A
STAR = np.array([0.4, 0.6])
INSIDE, OUTSIDE = 0.9, 1.1


@pytest.fixture
def nash_answer(monkeypatch):
    """``nash_answer(x, y)``: nashpy's Lemke-Howson returns (x, y) from every label."""
    def install(x, y) -> list:
        calls: list = []

        def lh(self, initial_dropped_label=0):
            calls.append(initial_dropped_label)
            return np.array(x, float), np.array(y, float)
        monkeypatch.setattr(nashpy.Game, "lemke_howson", lh)
        return calls
    return install


def test_the_gaps_by_hand() -> None:
    eps = 1e-3
    x = STAR + eps * np.array([1.0, -1.0])
    row, col = equilibrium_gaps(A, B, x, STAR)
    assert row == pytest.approx(0.0, abs=1e-15) and col == pytest.approx(2 * eps, rel=1e-9)
    row, col = equilibrium_gaps(A, B, STAR, x)  # y off: row gap 3ε, column gap 0
    assert row == pytest.approx(3 * eps, rel=1e-9) and col == pytest.approx(0.0, abs=1e-15)
    with pytest.raises(ValueError, match="do not fit"):
        equilibrium_gaps(A, B, STAR, np.ones(3) / 3)


# (a, b): the game (a·A, −b·A), whose column gap for x = x* + ε(1, −1) is 2ε·b, against
# tol = 1e-9·max(1, 2a, 2b): the row payoffs largest, the column's, both below 1
SCALES = [(1.0, 1.0), (100.0, 100.0), (1.0, 50.0), (100.0, 2.0), (0.1, 0.1)]


def _tol9(a: float, b: float) -> float:
    return 1e-9 * max(1.0, 2 * a, 2 * b)


@pytest.mark.parametrize("a,b", SCALES)
def test_an_answer_just_inside_the_tolerance_is_kept(nash_answer, a: float, b: float
                                                     ) -> None:
    eps = INSIDE * _tol9(a, b) / (2 * b)
    x = STAR + eps * np.array([1.0, -1.0])
    calls = nash_answer(x, STAR)
    sol = lemke_howson(a * A, -b * A)
    assert sol.status == "nash" and sol.iterations == 1 and calls == [0]
    np.testing.assert_allclose(sol.strategies[0], x, rtol=0, atol=1e-15)


@pytest.mark.parametrize("a,b", SCALES)
def test_an_answer_just_outside_is_replaced_by_the_enumeration(nash_answer, a, b) -> None:
    eps = OUTSIDE * _tol9(a, b) / (2 * b)
    calls = nash_answer(STAR + eps * np.array([1.0, -1.0]), STAR)
    sol = lemke_howson(a * A, -b * A)
    assert calls == [0, 1, 2, 3]  # every label tried, each answer rejected
    assert sol.status == "support_fallback" and sol.iterations == 4
    np.testing.assert_allclose(sol.strategies[0], STAR, atol=1e-12)


def test_an_explicit_tolerance_replaces_the_default(nash_answer) -> None:
    x = STAR + 1e-5 * np.array([1.0, -1.0])  # column gap 2e-5
    nash_answer(x, STAR)
    assert lemke_howson(A, B, tol=INSIDE ** -1 * 2e-5).status == "nash"
    assert lemke_howson(A, B, tol=OUTSIDE ** -1 * 2e-5).status == "support_fallback"


def test_a_negative_probability_within_the_tolerance_is_clipped(nash_answer) -> None:
    """A pure equilibrium (0, 0) of a coordination game, nashpy's x = (1, −δ): kept
    (clipped to (1, 0)) when δ ≤ tol, rejected beyond."""
    C = np.array([[3.0, 0.0], [0.0, 1.0]])
    tol = 1e-4
    nash_answer([1.0, -INSIDE * tol], [1.0, 0.0])
    sol = lemke_howson(C, C, tol=tol)
    assert sol.status == "nash"
    np.testing.assert_array_equal(sol.strategies[0], [1.0, 0.0])
    nash_answer([1.0, -OUTSIDE * tol], [1.0, 0.0])
    assert lemke_howson(C, C, tol=tol).status == "support_fallback"
    nash_answer([1.0, 0.0], [1.0, -INSIDE * tol])  # the column player's too
    assert lemke_howson(C, C, tol=tol).status == "nash"
    nash_answer([1.0, 0.0], [1.0, -OUTSIDE * tol])
    assert lemke_howson(C, C, tol=tol).status == "support_fallback"


@pytest.mark.parametrize("player", [0, 1])
def test_a_profile_must_sum_to_one_within_1e_6(nash_answer, player: int) -> None:
    C = np.array([[3.0, 0.0], [0.0, 1.0]])
    for s, kept in ((INSIDE * 1e-6, True), (OUTSIDE * 1e-6, False), (-OUTSIDE * 1e-6, False)):
        p = [[1.0 + s, 0.0], [1.0, 0.0]]
        nash_answer(p[player], p[1 - player])
        sol = lemke_howson(C, C, tol=1e-3)
        assert (sol.status == "nash") is kept, s
        if kept:
            np.testing.assert_array_equal(sol.strategies[player], [1.0, 0.0])  # renormalised


def test_the_checks_bounds_are_inclusive(nash_answer) -> None:
    """A probability of exactly −tol and a gain of exactly tol (exact in binary) pass."""
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    nash_answer([1.0, -0.25], [1.0, 0.0])
    assert lemke_howson(C, C, tol=0.25).status == "nash"
    nash_answer([1.0, 0.0], [1.0, -0.25])
    assert lemke_howson(C, C, tol=0.25).status == "nash"
    # x = (1, 0), y = (3/4, 1/4): the column player gains 1 − 3/4 = 1/4 by deviating
    nash_answer([1.0, 0.0], [0.75, 0.25])
    assert lemke_howson(C, C, tol=0.25).status == "nash"
    assert lemke_howson(C, C, tol=0.2).status == "support_fallback"
    nash_answer([0.75, 0.25], [1.0, 0.0])  # the row player's gain 1/4
    assert lemke_howson(C, C, tol=0.25).status == "nash"
    assert lemke_howson(C, C, tol=0.2).status == "support_fallback"


@pytest.mark.parametrize("bad", [[np.nan, 1.0], [0.5, 0.2, 0.3], "xy"])
def test_a_malformed_answer_is_never_returned(nash_answer, bad) -> None:
    nash_answer(bad, STAR) if bad != "xy" else nash_answer(STAR, STAR)
    if bad == "xy":
        def lh(self, initial_dropped_label=0):
            return object(), object()
        nashpy.Game.lemke_howson = lh  # undone by the fixture's monkeypatch
    sol = lemke_howson(A, B)
    assert sol.status == "support_fallback"


def _first_answer(monkeypatch, eps: float, game: tuple) -> None:
    """bimatrix.lemke_howson answers x* + ε(1, −1), y* for ``game`` (and must be asked
    about that game)."""
    def lh(A_, B_):
        assert np.array_equal(A_, game[0]) and np.array_equal(B_, game[1])
        x = STAR + eps * np.array([1.0, -1.0])
        return bimatrix.GameSolution((x, STAR), (0.0, 0.0), "nash", 1, 0.0)
    monkeypatch.setattr(bimatrix, "lemke_howson", lh)


@pytest.mark.parametrize("a,b", SCALES)
def test_the_general_sum_fallback_checks_at_1e_6(monkeypatch, a: float, b: float) -> None:
    """bimatrix_equilibrium keeps the issue-13 solver's answer when its gaps are within
    1e-6·max(1, |A|, |B|), else falls back to nashpy's own pivoting (exact here)."""
    game = (a * A, -b * A)
    tol = 1e3 * _tol9(a, b)
    _first_answer(monkeypatch, INSIDE * tol / (2 * b), game)
    x, _ = bimatrix_equilibrium(*game)
    np.testing.assert_allclose(x, STAR + INSIDE * tol / (2 * b) * np.array([1.0, -1.0]),
                               rtol=0, atol=1e-15)
    _first_answer(monkeypatch, OUTSIDE * tol / (2 * b), game)
    x, y = bimatrix_equilibrium(*game)
    np.testing.assert_allclose(x, STAR, atol=1e-12)
    np.testing.assert_allclose(y, STAR, atol=1e-12)


# a 3×2 general-sum game (neither zero-sum nor common interest) with one equilibrium
G3 = (np.array([[3.0, 0.0], [0.0, 2.0], [1.0, 1.0]]), np.array([[1.0, 3.0], [2.0, 0.0],
                                                                [0.0, 1.0]]))


@pytest.fixture
def nashpy_faults(monkeypatch):
    """The issue-13 solver fails; nashpy's Lemke-Howson gives ``answers[label]`` (a
    profile, or an exception to raise) and the real answer for the labels not listed."""
    real = nashpy.Game.lemke_howson

    def install(answers: dict) -> list:
        calls: list = []

        def lh(self, initial_dropped_label=0):
            calls.append(initial_dropped_label)
            ans = answers.get(initial_dropped_label)
            if isinstance(ans, Exception):
                raise ans
            return real(self, initial_dropped_label) if ans is None else ans
        monkeypatch.setattr(nashpy.Game, "lemke_howson", lh)
        monkeypatch.setattr(bimatrix, "lemke_howson", lambda *a: 1 / 0)
        return calls
    return install


def _is_nash(game, x, y) -> bool:
    return max(equilibrium_gaps(*game, x, y)) <= 1e-9


def test_nashpy_is_asked_about_the_game_itself(nashpy_faults) -> None:
    calls = nashpy_faults({})
    x, y = bimatrix_equilibrium(*G3)
    assert calls == [0] and _is_nash(G3, x, y)


def test_nashpy_failures_and_malformed_answers_move_to_the_next_label(nashpy_faults) -> None:
    good = np.array([0.0, 0.0, 0.0])
    calls = nashpy_faults({0: ValueError("degenerate"), 1: (np.ones(2) / 2, np.ones(2) / 2),
                           2: (np.array([0.5, 0.5, np.nan]), np.ones(2) / 2),
                           3: (np.ones(3) / 3, np.array([np.inf, 0.0])),
                           4: (good, np.ones(2) / 2)})
    with pytest.raises(GameSolverError, match=r"^Lemke-Howson found no equilibrium "
                                              r"\(degenerate game\)$"):
        bimatrix_equilibrium(*G3)
    assert calls == [0, 1, 2, 3, 4]  # every label of the 3×2 game, none past m + n
    calls = nashpy_faults({0: ValueError("degenerate"), 1: (np.ones(2) / 2, np.ones(2) / 2),
                           2: (good, np.ones(2) / 2), 3: (np.ones(3) / 3, np.zeros(2))})
    x, y = bimatrix_equilibrium(*G3)
    assert calls == [0, 1, 2, 3, 4] and _is_nash(G3, x, y)


def test_nashpy_answers_are_clipped_and_normalised(nashpy_faults) -> None:
    C = np.array([[3.0, 0.0], [0.0, 1.0]])
    nashpy_faults({0: (np.array([1.0, -1e-3]), np.array([2.0, 0.0]))})
    x, y = bimatrix_equilibrium(C, C)
    np.testing.assert_array_equal(x, [1.0, 0.0])
    np.testing.assert_array_equal(y, [1.0, 0.0])
    nashpy_faults({0: (np.array([2.0, 0.0]), np.array([1.0, -1e-3]))})
    x, y = bimatrix_equilibrium(C, C)
    np.testing.assert_array_equal(x, [1.0, 0.0])
    np.testing.assert_array_equal(y, [1.0, 0.0])


def test_at_most_labels_initial_labels_are_tried(nashpy_faults) -> None:
    rng = np.random.default_rng(5)
    game = (rng.normal(size=(5, 5)), rng.normal(size=(5, 5)))
    wrong = (np.eye(5)[0], np.eye(5)[0] * 0.0 + 0.2)
    calls = nashpy_faults({k: wrong for k in range(10)})
    if _is_nash(game, *wrong):  # pragma: no cover - the seed's game is not that one
        pytest.skip("the wrong answer happens to be an equilibrium")
    with pytest.raises(GameSolverError):
        bimatrix_equilibrium(*game)
    assert calls == list(range(8))
    calls = nashpy_faults({k: wrong for k in range(10)})
    with pytest.raises(GameSolverError):
        bimatrix_equilibrium(*game, labels=3)
    assert calls == [0, 1, 2]


# ------------------------------------------------------- strategically zero-sum test
def _orthogonal_pattern(a: np.ndarray, seed: int) -> np.ndarray:
    """A double-centred 3×3 pattern orthogonal to ``a`` with max |·| = 1: added to B it
    leaves the least-squares factor c unchanged and is the whole residual."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=a.shape)
    d = d - d.mean(axis=0) - d.mean(axis=1)[:, None] + d.mean()
    d -= (np.sum(d * a) / np.sum(a * a)) * a
    return d / np.abs(d).max()


def _dc(M: np.ndarray) -> np.ndarray:
    return M - M.mean(axis=0) - M.mean(axis=1)[:, None] + M.mean()


@pytest.mark.parametrize("seed,c,size", [(0, 2.5, 1.0), (1, 2.5, 1.0), (2, 0.2, 1.0),
                                         (3, 0.5, 0.1)])
def test_zero_sum_form_just_inside_and_outside_rtol(seed: int, c: float, size: float) -> None:
    """c = 2.5: B the larger; c = 0.2: A the larger; size 0.1: both below 1 (scale 1)."""
    rng = np.random.default_rng(10 + seed)
    A3 = size * rng.normal(size=(3, 3))
    u, v = size * c * rng.normal(size=3), size * c * rng.normal(size=3)
    base = -c * A3 + u[:, None] + v[None, :]
    pattern = _orthogonal_pattern(_dc(A3), seed)
    rtol = 1e-6
    scale = lambda B_: max(1.0, np.abs(A3).max(), np.abs(B_).max())  # noqa: E731
    B_in = base + INSIDE * rtol * scale(base) * pattern
    out = zero_sum_equivalent(A3, B_in, rtol)
    assert out is not None and out[1] == pytest.approx(c, rel=1e-9)
    # Z = A − v(j)/c: the column's own terms v, recovered from B + c·A
    np.testing.assert_allclose(out[0], A3 - ((B_in + c * A3).mean(axis=0) / c)[None, :],
                               atol=1e-9)
    B_out = base + OUTSIDE * rtol * scale(base) * pattern
    assert zero_sum_equivalent(A3, B_out, rtol) is None
    assert zero_sum_equivalent(A3, -base, rtol) is None  # c < 0: a common-interest game
    # B exactly −A plus additive terms except for the sign: c = −2.5 … rejected; and B
    # additive with a factor exactly 0 (integers: no rounding) has no zero-sum form
    ints = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 3.0], [2.0, 0.0, 1.0]])
    assert zero_sum_equivalent(ints, np.add.outer([1.0, 2.0, 3.0], [0.0, 1.0, 2.0]),
                               rtol) is None


def test_an_additive_column_payoff_has_no_zero_sum_form() -> None:
    rng = np.random.default_rng(10)
    A3 = rng.normal(size=(3, 3))
    u, v = 2.5 * rng.normal(size=3), 2.5 * rng.normal(size=3)
    assert zero_sum_equivalent(A3, u[:, None] + v[None, :], 1e-6) is None


def test_the_default_rtol_is_tight() -> None:
    rng = np.random.default_rng(3)
    A3 = rng.normal(size=(3, 3))
    pattern = _orthogonal_pattern(_dc(A3), 30)
    assert zero_sum_equivalent(A3, -2.0 * A3 + 1e-7 * pattern) is None  # > 1e-9 of scale
    assert zero_sum_equivalent(A3, -2.0 * A3 + 1e-11 * pattern) is not None


def test_a_nearly_additive_row_payoff_is_not_taken_as_additive() -> None:
    """A = u + v + 0.01·P (Σa² ≈ 1e-4·ΣP², above (rtol·scale)² ≈ 8e-5) and B = −3A: the
    least-squares factor 3, not the additive branch's 1 (which would reject B)."""
    u, v = np.array([1.0, 2.0, 3.0]), np.array([0.0, -1.0, 0.5])
    P = _orthogonal_pattern(np.zeros((3, 3)) + np.eye(3) - 1 / 3, 7)
    A3 = u[:, None] + v[None, :] + 0.01 * P
    out = zero_sum_equivalent(A3, -3.0 * A3, 1e-3)
    assert out is not None and out[1] == pytest.approx(3.0, rel=1e-9)


def test_an_additive_row_payoff_and_the_residual() -> None:
    """A = u(i) + v(j): the row player ignores the column; then B must be additive too,
    within rtol·scale; additive_residual of a 2×2 with one entry off by e is |e|/4."""
    u, v = np.array([1.0, 2.0]), np.array([0.5, -1.0])
    A2 = u[:, None] + v[None, :]
    e = np.zeros((2, 2))
    e[0, 0] = 1.0
    assert additive_residual(A2) == pytest.approx(0.0, abs=1e-15)
    assert additive_residual(A2 + 0.4 * e) == pytest.approx(0.1, rel=1e-12)
    assert additive_residual(np.zeros((0, 0))) == 0.0
    rtol = 1e-3
    B_base = 3.0 * A2
    scale = max(1.0, np.abs(A2).max(), np.abs(B_base).max())
    out = zero_sum_equivalent(A2, B_base + 4 * INSIDE * rtol * scale * e, rtol)
    assert out is not None and out[1] == 1.0
    assert zero_sum_equivalent(A2, B_base + 4 * OUTSIDE * rtol * scale * e, rtol) is None
    # an A additive only to within rtol·scale still counts as additive
    almost = A2 + 4 * INSIDE * rtol * e
    assert zero_sum_equivalent(almost, B_base, rtol) is not None
    with pytest.raises(ValueError, match="one shape"):
        zero_sum_equivalent(A2, np.zeros((2, 3)))


def test_a_tiny_zero_sum_factor_is_measured_against_the_payoffs_norm() -> None:
    """B = −c·A with A = 50·[[1, −1], [−1, 1]] (double-centred, ‖a‖ = 100, scale 50,
    rtol 1e-9: the threshold c·‖a‖ ≤ 5e-8). c = 1e-9: c·‖a‖ = 1e-7 is above it, a genuine
    zero-sum game (Z = A); c = 1e-10: 1e-8, within rounding of an additive B: refused."""
    from mpctrack.games.solvers.strategic import zero_sum_equivalent

    A = 50.0 * np.array([[1.0, -1.0], [-1.0, 1.0]])
    got = zero_sum_equivalent(A, -1e-9 * A)
    assert got is not None
    Z, c = got
    assert c == pytest.approx(1e-9, rel=1e-12) and np.allclose(Z, A, rtol=0, atol=1e-12)
    assert zero_sum_equivalent(A, -1e-10 * A) is None
