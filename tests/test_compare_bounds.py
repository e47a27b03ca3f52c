"""compare's claims about its references, by hand (issue 27): when a reference is
"certified" (its bounds meet within 1 % of max(|ref|, shift)), the gap bound against the
lower bound, and the solver labels the command reads (``name[key=value,…]``)."""

from __future__ import annotations

import math

import pytest

from mpctrack.experiments.compare import parse_label
from mpctrack.experiments.references import CERTIFY_TOL, certify, gap_bound
from mpctrack.problem.config import FormulationError

INSIDE, OUTSIDE = 0.9, 1.1


@pytest.mark.parametrize("ref,shift", [(10.0, 1.0), (-10.0, 1.0), (0.5, 1.0), (0.5, 2.0),
                                       (0.0, 1.0)])
def test_certified_just_inside_the_tolerance_not_just_outside(ref: float, shift: float
                                                               ) -> None:
    room = CERTIFY_TOL * max(abs(ref), shift)
    assert CERTIFY_TOL == 0.01
    assert certify(ref, ref - INSIDE * room, shift) is True
    assert certify(ref, ref - OUTSIDE * room, shift) is False
    assert certify(ref, ref + 5.0, shift) is True  # a lower bound above: the bounds meet
    assert certify(ref, None, shift) is False


def test_certify_takes_its_own_tolerance() -> None:
    assert certify(10.0, 9.0, tol=INSIDE ** -1 * 0.1) is True
    assert certify(10.0, 9.0, tol=OUTSIDE ** -1 * 0.1) is False


def test_gap_bound_by_hand() -> None:
    assert gap_bound(12.0, 10.0) == pytest.approx(0.2)  # (12 − 10)/10
    assert gap_bound(0.5, 0.25) == pytest.approx(0.25)  # (0.5 − 0.25)/max(0.25, 1)
    assert gap_bound(0.5, 0.25, shift=0.5) == pytest.approx(0.5)
    assert gap_bound(-1.0, -2.0) == pytest.approx(0.5)  # |lb| = 2
    assert gap_bound(1.0, 3.0) == 0.0  # J below the lower bound: no gap
    assert gap_bound(None, 1.0) == math.inf and gap_bound(1.0, None) == math.inf


def test_labels_name_a_planner_and_its_overrides() -> None:
    assert parse_label("nmpc-pred[solver=rti]") == ("nmpc-pred", {"solver": "rti"})
    assert parse_label(" astar ") == ("astar", {})
    assert parse_label('a[x=1, y=true,z="s t"]') == ("a", {"x": 1, "y": True, "z": "s t"})
    assert parse_label("a[k= v=w ]") == ("a", {"k": "v=w"})  # split at the first '='
    assert parse_label("a[]") == ("a", {})
    assert parse_label("a[x=1,]") == ("a", {"x": 1})


@pytest.mark.parametrize("label,reason", [("[x=1]", "cannot read '[x=1]'"),
                                          ("a[b]", "'a[b]': expected key=value"),
                                          ("a]b", "cannot read 'a]b'")])
def test_bad_labels_say_what_is_wrong(label: str, reason: str) -> None:
    with pytest.raises(FormulationError) as err:
        parse_label(label)
    assert err.value.field == "--planners" and err.value.reason == reason
    assert err.value.file == "<command line>" or err.value.file.startswith("<")


def test_certify_defaults_and_its_inclusive_bound() -> None:
    assert certify(0.5, 0.5 - 0.015) is False  # default shift 1: room 0.01
    assert certify(0.5, 0.5 - 0.015, shift=2.0) is True  # room 0.02
    assert certify(0.5, 0.25, tol=0.25) is True  # ref − lb = 0.25 = 0.25·max(0.5, 1), exact
