"""Several UAVs on one target (thesis 5.6), built from any single-UAV planner.

Team visibility is the Boolean OR of each UAV's (eq. 5.17) — the simulator scores it so,
and every UAV's observation carries the team's latest sighting.

* ``hierarchical`` — 5.6.2: UAV I plans alone, ignoring the others; each next UAV plans
  from the target *and* the plans of the UAVs before it, with the no-overlap principle of
  5.6.1 (:func:`mpctrack.costs.thesis.overlap_cost`, weighted by its planner's ``w_ov``), so that
  it watches from another angle and covers the leader's losses.
* ``leader-random`` — the baseline of Table 5.5: UAV I plans, the others fly
  pseudo-random arcs (``random-arcs``) "with active target detection".

Members are planner variants of the same formulation (or registered kinds), each built
for one UAV. A member that can coordinate implements :class:`TeamMember` (``plan(obs,
partners)`` returning an object with ``bank``, ``times``, ``path``, ``info``), as the
search planners do; any other planner is simply asked to ``decide``.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from mpctrack.interfaces import Decision, Observation
from mpctrack.planners.baselines import RandomArcsOptions
from mpctrack.problem import registry
from mpctrack.problem.config import ConfigValueError, option
from mpctrack.problem.registry import register_planner

if TYPE_CHECKING:
    from mpctrack.interfaces import Context

COUNTERS = ("solver_failures", "fallbacks", "safety_overrides", "answer_violations",
            "cost_term_negative")  # summed over the team members (as sim/loop.py sums them)


class TeamMember(Protocol):
    """A single-UAV planner that can plan against partners' plans."""

    def plan(self, obs: Observation,
             partners: Sequence[tuple[np.ndarray, np.ndarray]] = ()) -> Any: ...


def build_member(ctx: Context, variant: str, uav: int, rng: np.random.Generator,
                 field_name: str) -> Any:
    """Planner variant ``variant`` of the formulation, commanding UAV ``uav`` only."""
    try:
        spec = ctx.formulation.planner_spec(variant)
    except Exception as err:  # FormulationError: unknown variant
        raise ConfigValueError(field_name, getattr(err, "reason", str(err))) from None
    entry = registry.planners()[spec.kind]
    if entry.multi_uav:
        raise ConfigValueError(field_name, f"{variant!r} is itself a team planner")
    sub = dataclasses.replace(ctx, uav_indices=(uav,), rng=rng)
    return entry.factory(sub, spec.options)


class Team:
    """Members decide in order; each coordinating member sees the earlier plans."""

    def __init__(self, ctx: Context, members: list[Any]) -> None:
        self.members = members
        self.ctx = ctx

    def decide(self, obs: Observation) -> Decision:
        plans: list[tuple[np.ndarray, np.ndarray]] = []
        banks = np.empty(len(self.members))
        counters: Counter[str] = Counter()
        costs, statuses, iterations = [], [], []
        for i, member in enumerate(self.members):
            if hasattr(member, "plan"):
                p = member.plan(obs, tuple(plans))
                plans.append((np.asarray(p.times), np.asarray(p.path)))
                bank, info = p.bank, p.info
            else:
                d = member.decide(obs)
                bank, info = float(np.atleast_1d(d.bank)[0]), d.info
            banks[i] = bank
            for key in COUNTERS:
                counters[key] += int(info.get(key, 0))
            if "cost" in info:
                costs.append(float(info["cost"]))
            statuses.append(str(info.get("status", "-")))
            if "iterations" in info:
                iterations.append(int(info["iterations"]))
        out: dict[str, Any] = dict(counters)
        if costs:
            out["cost"] = float(sum(costs))
        if any(st != "-" for st in statuses):  # e.g. "Solve_Succeeded|-": one field a member
            out["status"] = "|".join(statuses)
        if iterations:
            out["iterations"] = sum(iterations)
        return Decision(banks, out)


@dataclass(frozen=True)
class HierarchicalOptions:
    """Options of ``hierarchical`` (thesis 5.6.2)."""

    leader: str = option("planner variant of UAV I (plans alone)")
    follower: str = option(
        "planner variant of the other UAVs, planning against the earlier plans "
        "(default: the leader's; give it w_ov > 0 for the no-overlap principle)",
        default="")


def _streams(ctx: Context) -> list[np.random.Generator]:
    return list(ctx.rng.spawn(len(ctx.uav_indices)))


@register_planner("hierarchical", HierarchicalOptions, multi_uav=True)
def _hierarchical(ctx: Context, opts: HierarchicalOptions) -> Team:
    """UAV I plans alone; UAV II plans from the target and UAV I's plan (thesis 5.6.2)."""
    rngs = _streams(ctx)
    follower = opts.follower or opts.leader
    members = [build_member(ctx, opts.leader if i == 0 else follower, k, rngs[i],
                            "leader" if i == 0 else "follower")
               for i, k in enumerate(ctx.uav_indices)]
    return Team(ctx, members)


@dataclass(frozen=True)
class LeaderRandomOptions:
    """Options of ``leader-random`` (Table 5.5's "UAV2: Random")."""

    leader: str = option("planner variant of UAV I")
    random: RandomArcsOptions = option(
        "random-arcs settings of the other UAVs", default_factory=RandomArcsOptions)


@register_planner("leader-random", LeaderRandomOptions, multi_uav=True)
def _leader_random(ctx: Context, opts: LeaderRandomOptions) -> Team:
    """UAV I plans; the others fly pseudo-random arcs (thesis Table 5.5 baseline)."""
    rngs = _streams(ctx)
    entry = registry.planners()["random-arcs"]
    members = [build_member(ctx, opts.leader, ctx.uav_indices[0], rngs[0], "leader")]
    for i, k in enumerate(ctx.uav_indices[1:], start=1):
        sub = dataclasses.replace(ctx, uav_indices=(k,), rng=rngs[i])
        members.append(entry.factory(sub, opts.random))
    return Team(ctx, members)
