"""The closed loop: determinism, hidden-target information, NFZ accounting, teams."""

from __future__ import annotations

import numpy as np

from mpctrack import find_formulation, load_formulation, simulate
from mpctrack.interfaces import Decision, Observation
from mpctrack.sim.metrics import deterministic


def test_same_seed_same_numbers_other_seed_differs():
    form = load_formulation(find_formulation("demo-arena"))
    a = simulate(form, "random-arcs", seed=5, duration=120)
    b = simulate(form, "random-arcs", seed=5, duration=120)
    c = simulate(form, "random-arcs", seed=6, duration=120)
    assert deterministic(a.metrics) == deterministic(b.metrics)
    assert np.array_equal(a.log.uav, b.log.uav)
    assert not np.array_equal(a.log.uav, c.log.uav)


def test_planner_sees_only_last_sighting(monkeypatch):
    """While the target is hidden the observation carries its last seen position."""
    from mpctrack.planners import baselines
    from mpctrack.problem import registry

    seen: list[Observation] = []

    class Spy(baselines.TargetAim):
        def decide(self, obs):
            seen.append(obs)
            return super().decide(obs)

    entry = registry.planners()["target-aim"]
    monkeypatch.setitem(registry._PLANNERS, "target-aim",
                        registry.Entry("target-aim", lambda ctx, o: Spy(ctx, o), entry.options,
                                       entry.doc))
    form = load_formulation(find_formulation("demo-arena"))
    res = simulate(form, "target-aim", seed=0, duration=200)
    truth = res.log.target[:, :2]
    hidden = [o for o in seen if not o.target_visible]
    visible = [o for o in seen if o.target_visible]
    assert hidden and visible
    for o in visible:
        k = int(round(o.t / form.sim.dt))
        assert np.allclose(o.target_xy, truth[k])
    for o in hidden:
        k_seen = int(round(o.target_seen_t / form.sim.dt))
        assert np.allclose(o.target_xy, truth[k_seen])
        assert o.target_age > 0 or o.t == 0.0  # t = 0: the initial hand-off


def test_incursion_is_detected_between_ticks(monkeypatch):
    """A planner flying straight through a NFZ is counted, even at a coarse time step."""
    from mpctrack.problem import registry

    class Straight:
        def decide(self, obs):
            return Decision(0.0)

    entry = registry.planners()["target-aim"]
    monkeypatch.setitem(registry._PLANNERS, "target-aim",
                        registry.Entry("target-aim", lambda ctx, o: Straight(), entry.options,
                                       entry.doc))
    # heading south from (180, 290) flies through the circle NFZ at (180, 180), r 40; the
    # simulator's own guard is off, or it would turn the UAV away
    form2 = load_formulation(find_formulation("demo-arena")).override(
        {"uav.0.position": [180.0, 290.0], "uav.0.heading_deg": -90.0, "sim.guard": False})
    res = simulate(form2, "target-aim", duration=30)
    assert res.metrics["nfz_incursions"] == 1
    assert res.metrics["min_nfz_clearance_m"] < -39.0  # flew through the centre


def test_two_uavs_independent_instances_and_or_visibility():
    import dataclasses

    form = load_formulation(find_formulation("demo-arena"))
    u2 = dataclasses.replace(form.uavs[0], position=(0.0, -250.0), heading=0.0)
    form2 = dataclasses.replace(form, uavs=(form.uavs[0], u2))  # same world: the start is clear
    res = simulate(form2, "random-arcs", seed=1, duration=120)
    assert res.log.uav.shape[1] == 2
    assert np.array_equal(res.log.team_visible, res.log.visible.any(axis=1))
    assert not np.allclose(res.log.uav[:, 0], res.log.uav[:, 1])
