"""Mission metrics (thesis 3.4.1 and 5.5.1), computed from a run's log.

* ``visibility_ratio`` τ_vis = T_vis / T_m (eq. of 3.4.1), team visibility being the OR
  over UAVs (eq. 5.17);
* ``vis_loss_s`` — T_lost, seconds without visibility;
* ``score`` — the thesis's V_is = 100·T_lost/T_total + Σ flags (5.5.1), a flag each time a
  UAV comes closer to a NFZ than the flag margin (lower is better);
* ``score_thesis_flags`` — V_is with the thesis's own flag reading, "a flag for every time
  the UAV comes too close to an obstacle" (5.5.1): ``thesis_flags`` counts every close pass
  (entry into the flag margin) of a NFZ plus every close pass of an occluder footprint
  (ground distance), per UAV; ``lost_pct`` = 100·T_lost/T_total, its first term;
* ``nfz_incursions`` — times a UAV entered a NFZ (must be 0, thesis 3.3.1);
* ``min_nfz_clearance_m`` — least clearance along the flown arcs (None without NFZs);
* ``decision_ms_median`` / ``decision_ms_p95`` — planner wall time per decision;
* ``realtime_factor`` — simulated seconds per wall-clock second;
* the decision counters summed over a run's decisions from ``Decision.info``
  (``mpctrack.sim.loop.COUNTERS``): ``solver_failures``, ``fallbacks``,
  ``safety_overrides`` and ``answer_violations`` — solver answers reported as a success
  that failed the MPC core's check (bounds, dynamics, NFZ, finite values:
  :mod:`mpctrack.planners.mpc.checks`), each also counted in ``solver_failures``;
* estimation (:func:`estimation_metrics`): ``est_rmse_seen_m`` / ``est_rmse_hidden_m`` —
  RMSE of the planners' target estimate while the target is in view / hidden (with full
  information: 0 / the error of the last sighting); ``track_loss_episodes`` — stretches of
  at least ``loss_after`` s without a detection told to the planners; ``reacquire_s_mean``
  — their mean length, from the last detection to the next (None without one).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def rising_edges(flag: np.ndarray) -> int:
    """Number of False→True transitions along axis 0, summed over other axes (a run
    that starts True counts one)."""
    f = np.asarray(flag, dtype=bool)
    if f.size == 0:
        return 0
    f = f.reshape(len(f), -1)
    starts = f[0].sum() + np.sum(f[1:] & ~f[:-1])
    return int(starts)


def compute_metrics(
    team_visible: np.ndarray,
    clearance: np.ndarray,
    decision_ms: np.ndarray,
    dt: float,
    flag_margin: float,
    wall_s: float,
    counters: dict[str, int] | None = None,
    obstacle_clearance: np.ndarray | None = None,
) -> dict[str, Any]:
    """Metrics from per-step team visibility (K,), per-step per-UAV min clearance (K, n),
    per-decision wall times (D,), the step ``dt`` and the run's wall time;
    ``obstacle_clearance`` (K, n): per-step ground distance to the nearest occluder."""
    team_visible = np.asarray(team_visible, dtype=bool)
    clearance = np.asarray(clearance, dtype=float)
    k = len(team_visible)
    total = k * dt
    lost = float(np.sum(~team_visible) * dt)
    flags = rising_edges(clearance < flag_margin) if flag_margin > 0 else 0
    thesis_flags = flags
    if obstacle_clearance is not None and flag_margin > 0:
        thesis_flags += rising_edges(np.asarray(obstacle_clearance, float) < flag_margin)
    lost_pct = 100.0 * lost / total if total > 0 else 0.0
    finite = clearance[np.isfinite(clearance)]
    ms = np.asarray(decision_ms, dtype=float)
    out: dict[str, Any] = {
        "visibility_ratio": float(np.mean(team_visible)) if k else 0.0,
        "vis_loss_s": lost,
        "score": 100.0 * lost / total + flags if total > 0 else 0.0,
        "flags": flags,
        "lost_pct": lost_pct,
        "thesis_flags": thesis_flags,
        "score_thesis_flags": lost_pct + thesis_flags if total > 0 else 0.0,
        "nfz_incursions": rising_edges(clearance < 0.0),
        "min_nfz_clearance_m": float(finite.min()) if finite.size else None,
        "decision_ms_median": float(np.median(ms)) if ms.size else 0.0,
        "decision_ms_p95": float(np.percentile(ms, 95)) if ms.size else 0.0,
        "realtime_factor": float(total / max(wall_s, 1e-9)),
        "duration_s": total,
        "n_decisions": int(ms.size),
    }
    for key, value in (counters or {}).items():
        out[key] = int(value)
    return out


def estimation_metrics(team_visible: np.ndarray, detected: np.ndarray, est_xy: np.ndarray,
                       true_xy: np.ndarray, dt: float, loss_after: float) -> dict[str, Any]:
    """Estimate error split by true visibility, and track-loss episodes of ``detected``."""
    seen = np.asarray(team_visible, bool)
    err2 = np.sum((np.asarray(est_xy, float) - np.asarray(true_xy, float)) ** 2, axis=1)

    def rmse(mask: np.ndarray) -> float | None:
        return float(np.sqrt(np.mean(err2[mask]))) if mask.any() else None

    det = np.asarray(detected, bool)
    gaps: list[float] = []
    run = 0
    for flag in det:  # lengths of detection-free stretches that end in a detection
        if flag:
            if run * dt >= loss_after:
                gaps.append((run + 1) * dt)
            run = 0
        else:
            run += 1
    episodes = len(gaps) + int(run * dt >= loss_after)
    return {"est_rmse_seen_m": rmse(seen), "est_rmse_hidden_m": rmse(~seen),
            "track_loss_episodes": episodes,
            "reacquire_s_mean": float(np.mean(gaps)) if gaps else None}


def team_metrics(visible: np.ndarray, uav_xy: np.ndarray, target_xy: np.ndarray,
                 dt: float) -> dict[str, Any]:
    """What UAV 1's partners add (teams of 5.6; empty for one UAV), from per-tick
    visibility (K, n), UAV positions (K, n, 2) and the target's (K, 2):
    ``leader_lost_s`` — seconds UAV 1 does not see the target; ``partner_only_s`` —
    seconds only a partner sees it (the team's gain over UAV 1 alone);
    ``partner_nearest_pct`` — % of ticks a partner is nearer the target than UAV 1 (an
    evader hiding from the nearest UAV then hides from the partner)."""
    vis = np.asarray(visible, bool)
    if vis.ndim != 2 or vis.shape[1] < 2:
        return {}
    d = np.linalg.norm(np.asarray(uav_xy, float) - np.asarray(target_xy, float)[:, None],
                       axis=2)
    lead, partners = vis[:, 0], vis[:, 1:].any(axis=1)
    return {"leader_lost_s": float(np.sum(~lead) * dt),
            "partner_only_s": float(np.sum(~lead & partners) * dt),
            "partner_nearest_pct": float(100.0 * np.mean(d[:, 1:].min(axis=1) < d[:, 0]))
            if len(d) else 0.0}


# metrics that measure the machine, not the method: excluded from determinism checks
TIMING_KEYS = frozenset({"decision_ms_median", "decision_ms_p95", "realtime_factor", "wall_s"})


def deterministic(metrics: dict[str, Any]) -> dict[str, Any]:
    """The metrics without wall-clock measurements (same seed ⇒ same values)."""
    return {k: v for k, v in metrics.items() if k not in TIMING_KEYS}
