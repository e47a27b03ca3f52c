"""Issue 27: the MPC answer checks (mpctrack.planners.mpc.checks) on a tiny problem whose
every measure is computed by hand: a linear model, so that the shooting nodes, the NFZ
distances and the linearised (RTI) defects are closed forms.

The model (one sub-arc of length h): x' = x + 10h, y' = y + h·ψ, ψ' = ψ + h·b, φ' = b,
with b the bank command at the first sub-arc of an interval and the held bank φ after it
(as :meth:`MPCProblem.sub_states` holds it). N = 3 intervals of δT = 1 s, m = 2 sub-arcs.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mpctrack.planners.mpc.checks import CHECKS, Answer, answer_excess, check_answer
from mpctrack.planners.mpc.horizon import Step

N, M, DT = 3, 2, 1.0
BANK_MAX = 0.5


class LinearModel:
    """The linear stand-in for the shared model: ``step`` over any array namespace."""

    def step(self, x, y, psi, phi, b, dt, xp):  # noqa: ANN001, ANN201
        return x + 10.0 * dt, y + dt * psi, psi + dt * b, b + 0.0 * phi


class Problem:
    """What the checks read of an MPC problem (the protocol of checks.py)."""

    def __init__(self, rate: float | None = None, Kn: int = 0, soft: float = 0.0,
                 tol: tuple[float, float, float] = (1e-6, 1e-6, 1e-6), dT: float = DT
                 ) -> None:
        self.ac = SimpleNamespace(bank_max=BANK_MAX)
        self.model = LinearModel()
        self.opts = SimpleNamespace(check_bound_tol=tol[0], check_defect_tol=tol[1],
                                    check_nfz_tol=tol[2], nfz_slack=soft, nfz_margin=1.0,
                                    compile=False)
        self.N, self.m, self.Kn, self.dT, self.rate = N, M, Kn, dT, rate
        self._linstep = None

    def rollout(self, state: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Banks clipped to |φ| ≤ φmax and the rate, as flown."""
        out, prev = [], state[3]
        for v in np.asarray(u, float):
            v = float(np.clip(v, -BANK_MAX, BANK_MAX))
            if self.rate is not None:
                v = float(np.clip(v, prev - self.rate * DT, prev + self.rate * DT))
            out.append(v)
            prev = v
        return np.array(out), np.zeros((N + 1, 4))

    def sub_states(self, state: np.ndarray, u: np.ndarray) -> np.ndarray:
        return nodes(state, u)


def nodes(state, u) -> np.ndarray:  # noqa: ANN001
    """The N·m + 1 shooting nodes of banks ``u`` (the command at each interval's first
    sub-arc, the held bank after it)."""
    s = np.array(state, float)
    out = [s.copy()]
    h = DT / M
    for k in range(N):
        for j in range(M):
            b = u[k] if j == 0 else s[3]
            s = np.array(LinearModel().step(*s, b, h, np))
            out.append(s)
    return np.array(out)


def step_of(state, nfz=None, active=None) -> Step:  # noqa: ANN001
    nfz = np.zeros((3, 0)) if nfz is None else np.asarray(nfz, float)
    act = np.zeros(nfz.shape[1], bool) if active is None else np.asarray(active, bool)
    return Step(t=0.0, state=np.asarray(state, float), targets=np.zeros((N, 2)),
                stage=None, p=np.zeros(0), nfz=nfz, active=act, occ=np.zeros((2, 0)),
                partners=[], counts={})


X0 = np.array([0.0, 0.0, 0.0, 0.0])


def test_an_honest_answer_passes_every_check() -> None:
    u = np.array([0.25, -0.25, 0.0])
    status, ex = check_answer(Problem(), step_of(X0), Answer(u=u, states=nodes(X0, u)))
    assert status is None
    assert ex == {"finite": 0.0, "bounds": 0.0, "dynamics": 0.0, "nfz": 0.0}
    assert CHECKS == ("finite", "bounds", "dynamics", "nfz")


def test_non_finite_numbers_are_counted_in_every_returned_array() -> None:
    u = np.array([np.nan, 0.0, 0.0])
    states = nodes(X0, np.zeros(3))
    states[2, 1] = np.inf
    slack = np.zeros((N * M, 1))
    slack[0, 0] = np.nan
    ans = Answer(u=u, states=states, slack=slack, other_u=[np.array([0.0, -np.inf, 9.0])])
    status, ex = check_answer(Problem(), step_of(X0), ans)
    assert status == "violated:finite"
    # 4 non-finite numbers; nothing else measured (the 9.0 out of bounds is not looked at)
    assert ex == {"finite": 4.0, "bounds": 0.0, "dynamics": 0.0, "nfz": 0.0}
    # a single non-finite number is a violation (the tolerance is 0)
    one = Answer(u=np.array([0.0, np.inf, 0.0]))
    assert check_answer(Problem(tol=(1.0, 1.0, 1.0)), step_of(X0), one) == (
        "violated:finite", {"finite": 1.0, "bounds": 0.0, "dynamics": 0.0, "nfz": 0.0})


def test_bank_bound_excess_and_its_tolerance_both_ways() -> None:
    u = np.array([0.75, 0.0, -0.5])  # 0.25 rad above φmax = 0.5
    ex = answer_excess(Problem(), step_of(X0), Answer(u=u))
    assert ex == {"finite": 0.0, "bounds": 0.25, "dynamics": 0.0, "nfz": 0.0}
    assert check_answer(Problem(tol=(0.25, 0, 0)), step_of(X0), Answer(u=u))[0] is None
    assert check_answer(Problem(tol=(0.125, 0, 0)), step_of(X0),
                        Answer(u=u))[0] == "violated:bounds"
    neg = answer_excess(Problem(), step_of(X0), Answer(u=np.array([0.0, -0.625, 0.0])))
    assert neg["bounds"] == 0.125


def test_bank_rate_excess_starts_from_the_measured_bank() -> None:
    # rate 0.125 rad/s over δT = 1 s; measured bank 0.25: the first step is 0.25 − 0 = 0.25,
    # 0.125 over the limit; then 0 → 0.0625 (inside), 0.0625 → 0.4375 (0.25 over)
    state = np.array([0.0, 0.0, 0.0, 0.25])
    pb = Problem(rate=0.125)
    assert answer_excess(pb, step_of(state), Answer(u=np.array([0.0, 0.0625, 0.0625])))[
        "bounds"] == 0.125
    assert answer_excess(pb, step_of(state), Answer(u=np.array([0.25, 0.25, 0.0])))[
        "bounds"] == 0.125
    ex = answer_excess(pb, step_of(state), Answer(u=np.array([0.25, 0.0625, 0.4375])))
    assert ex["bounds"] == 0.25
    assert answer_excess(pb, step_of(state), Answer(u=np.array([0.25, 0.125, 0.0])))[
        "bounds"] == 0.0
    # the limit is the rate times δT: 0.0625 rad/s over 2 s steps allows 0.125 per step
    two = Problem(rate=0.0625, dT=2.0)
    assert answer_excess(two, step_of(state), Answer(u=np.array([0.5, 0.5, 0.375])))[
        "bounds"] == 0.125
    # without a rate limit the same banks are inside
    assert answer_excess(Problem(), step_of(state),
                         Answer(u=np.array([0.25, 0.0625, 0.4375])))["bounds"] == 0.0


def test_other_bank_sequences_slacks_and_the_initial_state_are_bounded_too() -> None:
    u = np.zeros(3)
    pb = Problem(Kn=1)
    other = Answer(u=u, other_u=[np.zeros(3), np.array([0.0, 0.875, 0.0])])
    assert answer_excess(pb, step_of(X0), other)["bounds"] == 0.375
    slack = np.zeros((N * M, 1))
    slack[3, 0] = -0.0625
    assert answer_excess(pb, step_of(X0), Answer(u=u, slack=slack))["bounds"] == 0.0625
    assert answer_excess(pb, step_of(X0), Answer(u=u, slack=np.zeros((0, 1))))["bounds"] == 0
    states = nodes(X0, u)
    states[0, 2] = -0.5  # X_0 is not the measured state: 0.5 rad off
    ex = answer_excess(pb, step_of(X0), Answer(u=u, states=states))
    assert ex["bounds"] == 0.5
    # X_0 against a measured state off the origin (the difference, not the sum)
    here = np.array([3.0, -2.0, 0.25, 0.125])
    states = nodes(here, u)
    assert answer_excess(pb, step_of(here), Answer(u=u, states=states))["bounds"] == 0.0
    states[0, 1] = -1.5  # y 0.5 m off
    assert answer_excess(pb, step_of(here), Answer(u=u, states=states))["bounds"] == 0.5
    # the largest of the bounds measures wins
    ex = answer_excess(pb, step_of(X0), Answer(u=np.array([0.625, 0.0, 0.0]), slack=slack))
    assert ex["bounds"] == 0.125


def test_dynamics_defect_against_the_flown_banks() -> None:
    u = np.array([0.25, 0.0, -0.25])
    states = nodes(X0, u)
    states[4, 0] += 3.0  # node 4 three metres east
    status, ex = check_answer(Problem(tol=(1e-6, 3.0, 1e-6)), step_of(X0),
                              Answer(u=u, states=states))
    assert status is None and ex["dynamics"] == 3.0
    assert check_answer(Problem(tol=(1e-6, 2.5, 1e-6)), step_of(X0),
                        Answer(u=u, states=states))[0] == "violated:dynamics"
    # banks out of bounds: the states are compared with the clipped banks' nodes (as flown)
    wild = np.array([1.0, 0.0, 0.0])
    ex = answer_excess(Problem(), step_of(X0), Answer(u=wild, states=nodes(X0, wild)))
    flown = nodes(X0, np.array([0.5, 0.0, 0.0]))
    assert ex["bounds"] == 0.5
    assert ex["dynamics"] == pytest.approx(np.max(np.abs(nodes(X0, wild) - flown)), abs=0)
    assert ex["dynamics"] > 0


def test_rti_defects_are_those_of_the_linearised_dynamics() -> None:
    # the model is linear, so the linearisation about any point is the model itself: the
    # defects of states that follow it exactly are 0 whatever the linearisation point, and
    # a node moved by 2 m shows as 2 m (+ the 2 m it moves its successor's prediction by)
    u = np.array([0.25, -0.125, 0.0])
    state = np.array([1.0, -2.0, 0.125, 0.25])
    xbar = nodes(state, np.array([0.5, 0.25, -0.25])) + 0.375
    lin = (xbar, np.array([0.5, 0.25, -0.25]))
    exact = nodes(state, u)
    ans = Answer(u=u, states=exact, lin=lin)
    assert answer_excess(Problem(), step_of(state), ans)["dynamics"] == pytest.approx(0, abs=1e-12)
    moved = exact.copy()
    moved[3, 2] += 2.0  # ψ of node 3: its own defect 2, node 4's y prediction off by h·2 = 1
    ex = answer_excess(Problem(), step_of(state), Answer(u=u, states=moved, lin=lin))
    assert ex["dynamics"] == pytest.approx(2.0, abs=1e-12)
    # the held bank: node 2 (second sub-arc) steers with φ_1, not the command
    held = exact.copy()
    held[1, 3] += 0.5  # φ_1 off by 0.5: its own defect 0.5, node 2's ψ by h·0.5 = 0.25
    ex = answer_excess(Problem(), step_of(state), Answer(u=u, states=held, lin=lin))
    assert ex["dynamics"] == pytest.approx(0.5, abs=1e-12)
    # a command off the states' own: every node after it disagrees with the prediction
    ex = answer_excess(Problem(), step_of(state), Answer(u=u + np.array([0, 0.5, 0]),
                                                         states=exact, lin=lin))
    assert ex["dynamics"] == pytest.approx(0.5, abs=1e-12)
    # the nonlinear check (no lin) sees the moved node as 2 rad off too
    assert answer_excess(Problem(), step_of(state), Answer(u=u, states=moved))[
        "dynamics"] == pytest.approx(2.0, abs=1e-12)
    # the linear check builds its step function once and reuses it
    pb = Problem()
    answer_excess(pb, step_of(state), Answer(u=u, states=moved, lin=lin))
    first = pb._linstep
    assert first is not None
    answer_excess(pb, step_of(state), Answer(u=u, states=moved, lin=lin))
    assert pb._linstep is first


NFZ = [[-3.0, 5.0], [0.0, 0.0], [10.0, 100.0]]  # the second slot is not in use


@pytest.mark.parametrize("soft", [0.0, 0.5])
def test_nfz_excess_at_the_flown_nodes_after_x0(soft: float) -> None:
    # straight flight along +x from the origin: the nodes after X_0 are at x = 5, 10, …;
    # the NFZ (−3, 0), R = 10, margin 1 needs d ≥ 11, the nearest node (5, 0) has d = 8
    u = np.zeros(3)
    pb = Problem(Kn=2, soft=soft)
    step = step_of(X0, NFZ, [True, False])
    slack = np.zeros((N * M, 2)) if soft else None
    ex = answer_excess(pb, step, Answer(u=u, slack=slack))
    assert ex["nfz"] == pytest.approx(3.0, abs=1e-12)
    assert check_answer(pb, step, Answer(u=u, slack=slack))[0] == "violated:nfz"
    assert check_answer(Problem(Kn=2, soft=soft, tol=(1e-6, 1e-6, 3.5)), step,
                        Answer(u=u, slack=slack))[0] is None
    if soft:  # a slack of 1 m at every node: 2 m left
        ex = answer_excess(pb, step, Answer(u=u, slack=np.ones((N * M, 2))))
        assert ex["nfz"] == pytest.approx(2.0, abs=1e-12)
        # soft constraints and no slack returned: the check is skipped
        assert answer_excess(pb, step, Answer(u=u))["nfz"] == 0.0


def test_nfz_distance_in_both_coordinates() -> None:
    # flying along y = 2: the NFZ (5, 6), R = 10, is 4 m from the node (5, 2): 7 m short
    here = np.array([0.0, 2.0, 0.0, 0.0])
    ex = answer_excess(Problem(Kn=1), step_of(here, [[5.0], [6.0], [10.0]], [True]),
                       Answer(u=np.zeros(3)))
    assert ex["nfz"] == pytest.approx(7.0, abs=1e-12)


def test_nfz_check_skipped_without_slots_in_use_and_zero_when_clear() -> None:
    u = np.zeros(3)
    assert answer_excess(Problem(Kn=2), step_of(X0, NFZ, [False, False]),
                         Answer(u=u))["nfz"] == 0.0
    assert answer_excess(Problem(Kn=0), step_of(X0, NFZ, [True, True]),
                         Answer(u=u))["nfz"] == 0.0
    far = [[-30.0], [0.0], [10.0]]  # the nearest node 35 m away: 24 m clear
    assert answer_excess(Problem(Kn=1), step_of(X0, far, [True]), Answer(u=u))["nfz"] == 0.0
    # both slots in use: the worse one counts (the nodes at x ≥ 5 are inside R = 100 at (5, 0))
    ex = answer_excess(Problem(Kn=2), step_of(X0, NFZ, [True, True]), Answer(u=u))
    assert ex["nfz"] == pytest.approx(101.0, abs=1e-12)


def test_the_first_violated_check_names_the_status() -> None:
    u = np.array([0.75, 0.0, 0.0])
    states = nodes(X0, np.array([0.5, 0.0, 0.0]))
    states[5, 1] += 4.0
    step = step_of(X0, NFZ, [True, False])
    status, ex = check_answer(Problem(Kn=2), step, Answer(u=u, states=states))
    assert status == "violated:bounds"
    assert ex["bounds"] == 0.25 and ex["dynamics"] == pytest.approx(4.0, abs=1e-12)
    assert ex["nfz"] == pytest.approx(3.0, abs=1e-12)
    status, _ = check_answer(Problem(Kn=2, tol=(0.25, 1e-6, 1e-6)), step,
                             Answer(u=u, states=states))
    assert status == "violated:dynamics"
    status, _ = check_answer(Problem(Kn=2, tol=(0.25, 4.0, 1e-6)), step,
                             Answer(u=u, states=states))
    assert status == "violated:nfz"
