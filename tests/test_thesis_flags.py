"""The thesis-reading V_is (issue 16, item 3) end to end: the simulator records per-tick
occluder clearances and the flags are counted from them."""

from __future__ import annotations

import numpy as np
import pytest

from mpctrack import find_formulation, load_formulation, simulate


def test_offroad_run_counts_close_passes_of_domes() -> None:
    form = load_formulation(find_formulation("ch5-offroad"))
    res = simulate(form, form.default_spec("astar"), seed=0, duration=120.0)
    log, m, world = res.log, res.metrics, res.formulation.world
    # independent reference: ground distance from the UAV to each dome's edge, by hand
    d = np.linalg.norm(log.uav[:, 0, None, :2] - world.domes.centers[None], axis=2)
    near = (d - world.domes.radii[None]).min(axis=1) < form.flag_margin
    passes = int(near[0] + np.sum(near[1:] & ~near[:-1]))
    assert passes > 0  # the run does pass domes
    assert m["thesis_flags"] == m["flags"] + passes
    assert m["score_thesis_flags"] == pytest.approx(m["lost_pct"] + m["thesis_flags"])
    assert m["score"] == pytest.approx(m["lost_pct"] + m["flags"])
