"""The simulator's way out of the ideal world: wind for the advance step, detections and an
estimator for the sense step (``[wind]`` and ``[detection]`` of the formulation).

Both draw from generator streams of their own, spawned from the run seed after the streams
the loop already uses, so that a run without wind and noise keeps every number.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mpctrack.dynamics.wind import WindField
from mpctrack.problem.schema import Formulation
from mpctrack.targets.estimation import Detector, make_estimator


def extra_streams(seed: int, n_uav: int) -> tuple[np.random.Generator, np.random.Generator]:
    """(wind, detection) generators: children 2 + n and 3 + n of the run seed's sequence
    (the loop's own streams are children 0 … 1 + n, unchanged)."""
    seqs = np.random.SeedSequence(int(seed)).spawn(4 + n_uav)
    return np.random.default_rng(seqs[2 + n_uav]), np.random.default_rng(seqs[3 + n_uav])


def make_wind(form: Formulation, aircraft: tuple[Any, ...], rng: np.random.Generator
              ) -> WindField | None:
    """The wind field of the run, None in still air."""
    return WindField(form.wind, aircraft, form.sim.dt, rng) if form.wind.active else None


class Perception:
    """Detections → estimator → what the planners are told (the sense step).

    :meth:`sense` returns ``(visible per UAV, team detection, seen, seen_t)`` in the form
    the loop builds its :class:`~mpctrack.interfaces.Observation` from: ``seen`` = (x, y,
    heading, speed) of the estimate at the last accepted detection, ``seen_t`` its time.
    :meth:`current` is the estimate now (for the RMSE metrics).
    """

    def __init__(self, form: Formulation, cameras: tuple[Any, ...], start: np.ndarray,
                 rng: np.random.Generator) -> None:
        cfg = form.detection
        self.detector = Detector(cfg, tuple(c.d_max for c in cameras), form.sim.dt, rng)
        self.estimator = make_estimator(cfg, form.world, form.target.v_max, rng)
        self.seen = np.asarray(start, float).copy()
        self.seen_t = 0.0

    def sense(self, t: float, uav_xy: np.ndarray, in_view: np.ndarray, target_xy: np.ndarray
              ) -> tuple[np.ndarray, bool, np.ndarray, float]:
        dets = self.detector.detect(uav_xy, in_view, target_xy)
        accepted = self.estimator.step(t, dets)
        vis = np.zeros(len(in_view), bool)
        if accepted:
            xy, vel = self.estimator.estimate()
            self.seen = np.array([xy[0], xy[1], math.atan2(vel[1], vel[0]),
                                  float(np.hypot(*vel))])
            self.seen_t = t
            for i, _, _ in dets:
                vis[i] = True
        return vis, accepted, self.seen.copy(), self.seen_t

    def current(self) -> np.ndarray:
        """The estimator's position estimate now (before the first detection: the start)."""
        if not getattr(self.estimator, "ready", False):
            return self.seen[:2].copy()
        return self.estimator.estimate()[0]
