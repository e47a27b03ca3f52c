"""Mission metrics (thesis 3.4.1 and 5.5.1), computed from a run's log.

* ``visibility_ratio`` τ_vis = T_vis / T_m (eq. of 3.4.1), team visibility being the OR
  over UAVs (eq. 5.17);
* ``vis_loss_s`` — T_lost, seconds without visibility;
* ``score`` — the thesis's V_is = 100·T_lost/T_total + Σ flags (5.5.1), a flag each time a
  UAV comes closer to a NFZ than the flag margin (lower is better);
* ``nfz_incursions`` — times a UAV entered a NFZ (must be 0, thesis 3.3.1);
* ``min_nfz_clearance_m`` — least clearance along the flown arcs (None without NFZs);
* ``decision_ms_median`` / ``decision_ms_p95`` — planner wall time per decision;
* ``realtime_factor`` — simulated seconds per wall-clock second.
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
) -> dict[str, Any]:
    """Metrics from per-step team visibility (K,), per-step per-UAV min clearance (K, n),
    per-decision wall times (D,), the step ``dt`` and the run's wall time."""
    team_visible = np.asarray(team_visible, dtype=bool)
    clearance = np.asarray(clearance, dtype=float)
    k = len(team_visible)
    total = k * dt
    lost = float(np.sum(~team_visible) * dt)
    flags = rising_edges(clearance < flag_margin) if flag_margin > 0 else 0
    finite = clearance[np.isfinite(clearance)]
    ms = np.asarray(decision_ms, dtype=float)
    out: dict[str, Any] = {
        "visibility_ratio": float(np.mean(team_visible)) if k else 0.0,
        "vis_loss_s": lost,
        "score": 100.0 * lost / total + flags if total > 0 else 0.0,
        "flags": flags,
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


# metrics that measure the machine, not the method: excluded from determinism checks
TIMING_KEYS = frozenset({"decision_ms_median", "decision_ms_p95", "realtime_factor", "wall_s"})


def deterministic(metrics: dict[str, Any]) -> dict[str, Any]:
    """The metrics without wall-clock measurements (same seed ⇒ same values)."""
    return {k: v for k, v in metrics.items() if k not in TIMING_KEYS}
