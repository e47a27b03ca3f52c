"""The no-fly-zone invariant, for every registered planner (thesis 3.3.1: "no autonomous
drone should ever enter into such a zone").

Claim tested: ``nfz_incursions == 0`` whenever the world leaves room to turn —
:func:`scenarios.room_to_turn`: every UAV starts farther than R_cr from every NFZ, both of
its full-bank escape loops (bank-rate transient included) stay clear of every NFZ by
R_cr, and the NFZs are more than 2ρ_min apart.

Each planner first meets the canonical trap (its target waiting under a NFZ straight
ahead), then ``WORLDS`` random worlds drawn from fixed seeds: circle and polygon NFZs (one
across the UAV's path), occluders, roads or none, one or two UAVs, every target behaviour.
The count is fixed, not a time budget, so every machine runs the same worlds (issue 18):
``MPCTRACK_NFZ_WORLDS`` per planner (default 2 in CI; the long profile sets 1000). The
runs last 20–40 s; the planners of ``SLOW`` (10–100 ms per decision) fly 20 s ones rather
than being skipped.
A planner whose factory refuses a scenario (ConfigValueError → FormulationError on a
``planners.*`` field) is not tested on it: the refusal and its reason are counted in the
ledger printed at the end, and a planner that accepts no scenario at all fails.

Incursions are counted twice: by the simulator's metric, and independently here by
re-sampling every flown arc of the log every 0.25 m.
"""

from __future__ import annotations

import math
import os
import tempfile
import zlib
from pathlib import Path

import numpy as np
import pytest
import scenarios as sc

from mpctrack import load_formulation, simulate
from mpctrack.dynamics.models import arc_step, turn_rate
from mpctrack.problem import registry
from mpctrack.problem.config import ConfigValueError, FormulationError

PLANNERS = list(registry.planners())

# Planners of other engineers with a known incursion: kind → reason (xfail, strict).
KNOWN_INCURSIONS: dict[str, str] = {}

WORLDS = int(os.environ.get("MPCTRACK_NFZ_WORLDS", "2"))
SLOW = frozenset({"nmpc", "board-nash", "board-mixed", "board-team-mixed"})

LEDGER = sc.Ledger("NFZ invariant ([n close]: runs that came within R_cr + 20 m of a NFZ)")


@pytest.fixture(scope="module", autouse=True)
def _print_ledger(request):
    yield
    sc.report(request.config, LEDGER.lines())


def resampled_min_clearance(form, log, spacing: float = 0.25) -> float:
    """Least NFZ clearance along every flown arc of ``log``, sampled every ``spacing``
    m, from the logged states alone (the bank held over tick k is the bank logged at
    tick k + 1)."""
    world = form.world
    if not world.has_nfz or len(log.t) < 2:
        return math.inf
    dt = form.sim.dt
    s0 = log.uav[:-1]  # (K-1, n, 4)
    bank = log.uav[1:, :, 3]
    speed = np.array([u.speed for u in form.uavs])
    m = int(math.ceil(speed.max() * dt / spacing))
    frac = np.linspace(0.0, 1.0, m + 1)
    omega = turn_rate(bank, speed[None], form.sim.g)
    x, y, _ = arc_step(s0[..., 0, None], s0[..., 1, None], s0[..., 2, None], omega[..., None],
                       speed[None, :, None], dt * frac)
    return float(np.min(world.nfz_clearance(np.stack([x, y], axis=-1))))


def run_checked(kind: str, data: dict, seed: int, directory: Path) -> dict | None:
    """Load, check the precondition, simulate and check the invariant; None when the
    planner refuses the scenario (counted in the ledger)."""
    LEDGER.tried[kind] += 1
    path = sc.write_formulation(directory, data, "scenario")
    try:
        form = load_formulation(path)
    except FormulationError as err:
        if sc.planner_error(err):
            LEDGER.reject(kind, f"load: {err.field}: {err.reason}")
            return None
        raise AssertionError(f"generated world rejected: {err}\n{sc.to_toml(data)}") from None
    ok, why = sc.room_to_turn(form)
    assert ok, f"generator broke the precondition ({why}):\n{sc.to_toml(data)}"
    try:
        res = simulate(form, seed=seed)
    except FormulationError as err:
        if not sc.planner_error(err):
            raise
        LEDGER.reject(kind, f"factory: {err.field}: {err.reason}")
        return None
    except ConfigValueError as err:  # option checked only mid-run: see test_fuzz_formulations
        LEDGER.reject(kind, f"mid-run ConfigValueError: {err}")
        return None
    LEDGER.accepted[kind] += 1
    m = res.metrics
    if m["min_nfz_clearance_m"] is not None and \
            m["min_nfz_clearance_m"] < form.world.nfz_margin + 20.0:
        LEDGER.close[kind] += 1  # the run came within R_cr + 20 m of a zone
    resampled = resampled_min_clearance(form, res.log)
    repro = f"planner {kind}, seed {seed}, formulation:\n{sc.to_toml(data)}"
    assert m["nfz_incursions"] == 0, f"{m['nfz_incursions']} incursion(s), min clearance " \
                                     f"{m['min_nfz_clearance_m']:.2f} m; {repro}"
    assert resampled >= 0.0, f"arc re-sampling finds clearance {resampled:.3f} m; {repro}"
    if form.world.has_nfz:  # the simulator's metric agrees (its samples are ≤ 0.5 m apart,
        # and clearance is 1-Lipschitz: it may miss at most 0.25 m between two of them)
        assert m["min_nfz_clearance_m"] <= resampled + 0.25 + 1e-9, (m, resampled)
    banks = res.log.bank_cmd
    assert np.all(np.isfinite(banks)), repro
    return m


def world_params(kind: str, i: int) -> dict:
    """The ``i``-th random world of planner ``kind``: a fixed seed, same on every machine."""
    rng = np.random.default_rng([18, zlib.crc32(kind.encode()), i])
    flavours = sc.scenario_flavours(kind)
    flavour = flavours[i % len(flavours)]
    behaviours = sc.target_behaviours(flavour["roads"])
    duration = 20.0 if kind in SLOW else float(rng.choice([20.0, 30.0, 40.0]))
    return {"rng": rng, "flavour": flavour, "n_nfz": int(rng.integers(1, 6)),
            "duration": duration, "target": behaviours[int(rng.integers(len(behaviours)))],
            "run_seed": int(rng.integers(0, 1001))}


def _marks(kind: str) -> list:
    if kind in KNOWN_INCURSIONS:
        return [pytest.mark.xfail(strict=True, reason=KNOWN_INCURSIONS[kind])]
    return []


@pytest.mark.parametrize("kind", [pytest.param(k, marks=_marks(k)) for k in PLANNERS])
def test_no_planner_enters_a_no_fly_zone(kind):
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        # the canonical trap, in the first flavour the planner accepts
        for flavour in sc.scenario_flavours(kind):
            if run_checked(kind, sc.head_on(kind, **flavour), 0, directory) is not None:
                break
        for i in range(WORLDS):
            p = world_params(kind, i)
            data = sc.random_scenario(p["rng"], kind, duration=p["duration"],
                                      target=p["target"], n_nfz=p["n_nfz"], **p["flavour"])
            run_checked(kind, data, p["run_seed"], directory)
    LEDGER.notes[kind].append(f"{WORLDS} random worlds")
    assert LEDGER.accepted[kind] >= 1, \
        f"{kind} accepted none of {LEDGER.tried[kind]} scenarios: " \
        f"{dict(LEDGER.rejected[kind])} — extend tests/scenarios.py for what it needs"


def test_precondition_is_not_vacuous():
    """The random worlds are not trivially safe: a planner that ignores NFZs (the guard
    off, aiming at a target under the zone) does enter in the canonical trap."""
    if "target-aim" not in PLANNERS:
        pytest.skip("planner not registered")
    data = sc.head_on("target-aim")
    data["planners"]["p"]["guard"] = False
    data.setdefault("sim", {})["guard"] = False  # and the simulator's own guard off too
    with tempfile.TemporaryDirectory() as tmp:
        form = load_formulation(sc.write_formulation(Path(tmp), data))
        assert sc.room_to_turn(form)[0]
        res = simulate(form)
    assert res.metrics["nfz_incursions"] >= 1
    assert resampled_min_clearance(form, res.log) < 0


def test_room_to_turn_rejects_traps():
    """The precondition itself: a start too close, and two zones closer than 2ρ_min."""
    data = sc.head_on("target-aim" if "target-aim" in PLANNERS else PLANNERS[0])
    with tempfile.TemporaryDirectory() as tmp:
        close = dict(data, world=dict(data["world"], nfz=[
            {"kind": "circle", "center": [0.0, 60.0], "radius": 30.0}]))
        form = load_formulation(sc.write_formulation(Path(tmp), close, "close"))
        ok, why = sc.room_to_turn(form)
        assert not ok and "escape loop" in why
        pair = dict(data, world=dict(data["world"], nfz=[
            {"kind": "circle", "center": [300.0, 0.0], "radius": 40.0},
            {"kind": "circle", "center": [300.0, 100.0], "radius": 40.0}]))
        form = load_formulation(sc.write_formulation(Path(tmp), pair, "pair"))
        ok, why = sc.room_to_turn(form)
        assert not ok and "apart" in why
