"""Issue 27: line of sight (World.line_of_sight, thesis 3.3) at the ends of the sight
segment, where its prefilter lets a disc through whose closest approach to the infinite
line lies behind the target or beyond the observer: the segment from the target (s = 0)
to the observer (s = 1) decides, not its extensions; and a dome is tested when no
cylinder is near."""

from __future__ import annotations

import numpy as np
import pytest

from mpctrack.world.world import DiscOccluders, World

BOUNDS = np.array([-500.0, -500.0, 500.0, 500.0])
TARGET = np.array([[0.0, 0.0]])


def world(kind: str, centre: tuple, radius: float, height: float, **more) -> World:  # noqa: ANN003
    occ = DiscOccluders(np.array([centre], float), np.array([radius]), np.array([height]))
    return World(BOUNDS, **{("cylinders" if kind == "cylinder" else "domes"): occ}, **more)


def test_a_cylinder_behind_the_target_does_not_block() -> None:
    # centre (−3, −1), R 3.1: √10 = 3.16 m from the target, so the segment from (0, 0) to
    # (100, 100) clears it; the line through them, extended behind the target to (−2, −2),
    # passes √2 m from the centre (inside)
    w = world("cylinder", (-3.0, -1.0), 3.1, 100.0)
    assert w.line_of_sight(np.array([[100.0, 100.0, 50.0]]), TARGET).tolist() == [True]
    # the same cylinder 0.1 m wider holds the target: blocked
    w = world("cylinder", (-3.0, -1.0), 3.2, 100.0)
    assert w.line_of_sight(np.array([[100.0, 100.0, 50.0]]), TARGET).tolist() == [False]


def test_an_occluder_beyond_a_low_observer_does_not_block() -> None:
    # the mirror image beyond the observer (100, 100) at 10 m, below the 40 m occluder
    obs = np.array([[100.0, 100.0, 10.0]])
    for kind in ("cylinder", "dome"):
        w = world(kind, (103.0, 101.0), 3.1, 40.0)
        assert w.line_of_sight(obs, TARGET).tolist() == [True], kind
        w = world(kind, (103.0, 101.0), 3.5, 40.0)  # holds the observer: blocked
        assert w.line_of_sight(obs, TARGET).tolist() == [False], kind


def test_a_dome_is_tested_when_no_cylinder_is_near() -> None:
    far = DiscOccluders(np.array([[-400.0, -400.0]]), np.array([5.0]), np.array([50.0]))
    w = world("dome", (50.0, 50.0), 10.0, 100.0, cylinders=far)
    assert w.line_of_sight(np.array([[100.0, 100.0, 50.0]]), TARGET).tolist() == [False]
    assert w.line_of_sight(np.array([[100.0, -100.0, 50.0]]), TARGET).tolist() == [True]


def test_a_sight_line_just_inside_an_occluders_edge_is_blocked() -> None:
    # a horizontal sight line 1e-5 m inside the edge of a disc of R = 10 (q ≈ −2·R·1e-5 =
    # −2e-4 m², far from rounding): blocked; 1e-5 m outside it: visible
    w = world("cylinder", (0.0, 0.0), 10.0, 100.0)
    for y, seen in ((10.0 - 1e-5, False), (10.0 + 1e-5, True)):
        got = w.line_of_sight(np.array([[50.0, y, 50.0]]), np.array([[-50.0, y]]))
        assert got.tolist() == [seen], y


def test_two_segments_keep_their_own_numbers() -> None:
    """Issue 26: one segment is tested on its own scalars, a batch pair by pair; two
    segments, one blocked and one clear, are not one segment twice."""
    # both segments' boxes meet the cylinder's: the first runs through its centre, the
    # second passes 18.6 m from it
    w = world("cylinder", (50.0, 0.0), 10.0, 100.0)
    obs = np.array([[100.0, 0.0, 50.0], [100.0, 40.0, 50.0]])
    both = w.line_of_sight(obs, np.zeros((2, 2)))
    assert both.tolist() == [False, True]
    assert [w.line_of_sight(obs[i:i + 1], TARGET)[0] for i in range(2)] == both.tolist()
    assert w.line_of_sight(obs[::-1], np.zeros((2, 2))).tolist() == [True, False]


def test_no_segment_gives_an_empty_answer() -> None:
    w = world("dome", (50.0, 50.0), 10.0, 30.0)
    got = w.line_of_sight(np.zeros((0, 3)), np.zeros((0, 2)))
    assert isinstance(got, np.ndarray) and got.shape == (0,) and got.dtype == bool
    assert w.line_of_sight(np.zeros((0, 4, 3)), np.zeros((4, 2))).shape == (0, 4)


def test_distances_refuse_states_for_points() -> None:
    """A (…, 4) state is not a point: the message says what shape is wanted."""
    w = World(BOUNDS, nfz_centers=np.array([[0.0, 0.0]]), nfz_radii=np.array([10.0]))
    assert float(w.nfz_clearance(np.array([20.0, 0.0]))) == 10.0
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 2\)"):
        w.nfz_clearance(np.array([20.0, 0.0, 0.3, 0.0]))


def test_one_observer_row_against_a_row_of_targets_broadcasts() -> None:
    """Observers (1, 3) and targets (1, 4, 2): leading shapes (1,) and (1, 4) broadcast to
    (1, 4), though both start with 1."""
    w = world("cylinder", (50.0, 0.0), 10.0, 100.0)
    tgt = np.array([[[0.0, 0.0], [0.0, 40.0], [200.0, 0.0], [0.0, -40.0]]])
    got = w.line_of_sight(np.array([[100.0, 0.0, 50.0]]), tgt)
    assert got.shape == (1, 4) and got.tolist() == [[False, True, True, True]]
