"""The formulation's ``[wind]`` and ``[detection]`` tables: out of the ideal simulator.

Kept beside :mod:`mpctrack.problem.schema` (which re-exports them and holds the
``Formulation`` fields) because that module is at the size limit. Both default to
today's ideal world (no wind, full information), so a formulation without these tables
runs exactly as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from mpctrack.problem.config import ConfigValueError, option

__all__ = ["WindConfig", "DetectionConfig"]


@dataclass(frozen=True)
class WindConfig:
    """Mean wind plus Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797 low-altitude model).

    The aircraft flies air-relative Dubins dynamics: ground velocity = airspeed vector +
    mean wind + gust (thesis 4.4.3 flight tests: wind up to 7 m/s; appendix A:
    "randomly generated windy conditions"). ``intensity = "from-wind"`` takes the wind at
    20 ft, W₂₀, from the mean wind through the MIL-F-8785C logarithmic profile
    (z₀ = 0.15 ft), σ_w = 0.1·W₂₀; the named levels are W₂₀ = 15 / 30 / 45 kt. Gusts are
    clipped to ``gust_max``: the bound the NFZ guard assumes (planners/safety.py).
    """

    speed: float = option("mean wind speed, m/s", ge=0, le=50, default=0.0)
    direction: float = option("direction the wind blows towards, counter-clockwise from +x",
                              angle=True, ge=-360, le=360, default=0.0)
    turbulence: bool = option("add Dryden turbulence", default=False)
    intensity: Literal["from-wind", "light", "moderate", "severe"] = option(
        "from-wind (W20 from the mean wind) | light | moderate | severe", default="from-wind")
    gust_max: float = option(
        "bound on the gust speed |w - mean|, m/s: gusts are clipped to it and the NFZ guard "
        "assumes it", ge=0, le=50, default=0.0)

    def __post_init__(self) -> None:
        if self.turbulence and self.gust_max <= 0:
            raise ConfigValueError("gust_max", "turbulence needs a positive gust bound (the "
                                               "NFZ guard assumes it)")

    @property
    def active(self) -> bool:
        """Whether the world has any wind at all."""
        return self.speed > 0 or self.turbulence

    @property
    def mean(self) -> tuple[float, float]:
        """Mean wind vector (x, y), m/s."""
        return (self.speed * math.cos(self.direction), self.speed * math.sin(self.direction))


@dataclass(frozen=True)
class DetectionConfig:
    """Noisy, missed and false detections, and the estimator that turns them into the
    planners' observation (thesis 6.10: an estimator "can replace the need for full
    information"). ``estimator = "full"`` is the thesis's assumption (5.1: "a precise UAV
    and target pose estimate") and ignores every other field.

    A target in the camera's zone and line of sight is detected with probability
    p_d(L) = p_max·(1 − (L/D_max)^k), L the ground range; a detection is the true position
    plus Gaussian noise of standard deviation σ₀ + s·L; false alarms arrive as a Poisson
    process of ``false_alarm_rate`` per UAV, uniform over the camera's D_max disc.
    """

    estimator: Literal["full", "kalman", "road-pf"] = option(
        "full (exact position when seen) | kalman (constant-velocity Kalman filter) | "
        "road-pf (particle filter on the road graph, 5.4.2)", default="full")
    p_max: float = option("detection probability at zero range", ge=0, le=1, default=1.0)
    p_exponent: float = option("k of p_d(L) = p_max (1 - (L/D_max)^k)", gt=0, default=4.0)
    sigma: float = option("σ₀, position noise at zero range, m", ge=0, default=0.0)
    sigma_slope: float = option("s, extra noise per metre of ground range", ge=0, default=0.0)
    false_alarm_rate: float = option("false alarms per second per UAV", ge=0, default=0.0)
    accel_sigma: float = option("Kalman: white-acceleration noise, m/s²", gt=0, default=0.5)
    gate: float = option("Kalman: χ² gate on the innovation (2 dof)", gt=0, default=13.8)
    particles: int = option("road-pf: number of particles", ge=10, le=100000, default=500)
    speed_sigma: float = option("road-pf: speed random walk, m/s per √s", ge=0, default=0.5)
    clutter_weight: float = option(
        "road-pf: likelihood floor for a detection that is a false alarm (relative to the "
        "Gaussian peak)", ge=0, le=1, default=0.01)
    loss_after: float = option("a track-loss episode: no detection for this long, s", gt=0,
                               default=2.0)
