"""Issue 16 item 7: the committed evader of the ch6 *-tall variants."""

from __future__ import annotations

import dataclasses

import numpy as np

import mpctrack
from mpctrack.interfaces import Context
from mpctrack.problem.load import find_formulation
from mpctrack.sim.loop import aircraft_of
from mpctrack.targets.board_evader import BoardEvader


def _evader(commit: bool):
    form = mpctrack.load_formulation(find_formulation("ch6-light-tall"))
    assert form.target_options.commit  # the variant's evader commits
    assert form.world.cylinders.heights.min() >= 20.0  # 0.5-0.75 of the 40 m altitude
    ctx = Context(form, form.world, aircraft_of(form), (), np.random.default_rng(0), (0,))
    ev = BoardEvader(ctx, dataclasses.replace(form.target_options, commit=commit,
                                              start_spread=0.0))
    occ = form.world.cylinders
    centre, r = occ.centers[0], occ.radii[0]
    u = np.array([1.0, 0.0])
    ev.state[:2] = centre + (r + 1.5) * u  # tucked behind building 0 ...
    hidden_from = np.array([[*(centre - 120.0 * u), 0.0, 0.0]])  # ... seen from far away
    seen_from = np.array([[*(centre + 30.0 * u), 0.0, 0.0]])  # ... right above it
    eye = np.array([*hidden_from[0, :2], form.uavs[0].altitude])
    assert not form.world.line_of_sight(eye, ev.state[:2])
    return ev, hidden_from, seen_from


def test_committed_evader_keeps_its_goal_while_hidden_and_on_its_way():
    for commit in (True, False):
        ev, hidden_from, seen_from = _evader(commit)
        ev.act(0.0, hidden_from)
        far = ev.board.index(0, 0)  # a goal it has not reached
        ev.goal = far
        ev.act(1.0, hidden_from)  # the next decision time, still hidden
        assert ev.decisions == (1 if commit else 2)
        assert (ev.goal == far) == commit
        ev.act(2.0, seen_from)  # seen: it re-plans, committed or not
        assert ev.decisions == (2 if commit else 3)


def test_committed_evader_replans_once_its_goal_is_reached():
    ev, hidden_from, _ = _evader(True)
    ev.act(0.0, hidden_from)
    ev.goal = ev.board.cell_of(ev.state[:2])  # it stands in its goal cell
    ev.act(1.0, hidden_from)
    assert ev.decisions == 2
