"""The obstacles the cost terms see (thesis 5.3.1): :class:`Scene`, shared by the thesis
terms (:mod:`mpctrack.costs.thesis`) and user terms (:mod:`mpctrack.costs.user`)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from mpctrack.world.geometry import nearest_distances

if TYPE_CHECKING:
    from mpctrack.world.world import World


def _empty2() -> np.ndarray:
    return np.zeros((0, 2))


def _empty1() -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True, eq=False)
class Scene:
    """The obstacles the costs see, as discs (numpy constants in both namespaces).

    ``nfz_*``: no-fly zones (J_o); ``occ_*``: visibility occluders, whose centres cast the
    approximate shadows of eq. (5.3–5.5) and which are the target's ground obstacles
    (eq. 5.14); ``bounds``: world rectangle; ``nfz_margin``: the world's R_cr.
    """

    nfz_centers: np.ndarray = field(default_factory=_empty2)
    nfz_radii: np.ndarray = field(default_factory=_empty1)
    occ_centers: np.ndarray = field(default_factory=_empty2)
    occ_radii: np.ndarray = field(default_factory=_empty1)
    bounds: np.ndarray = field(default_factory=lambda: np.array([-np.inf, -np.inf,
                                                                 np.inf, np.inf]))
    nfz_margin: float = 0.0

    @classmethod
    def from_world(cls, world: World) -> Scene:
        """NFZs and occluders of ``world`` as discs (polygons by their bounding circle)."""
        nc, nr = world.nfz_discs()
        oc, orad, _ = world.occluder_discs()
        return cls(np.asarray(nc, float).reshape(-1, 2), np.asarray(nr, float),
                   np.asarray(oc, float).reshape(-1, 2), np.asarray(orad, float),
                   np.asarray(world.bounds, float), float(world.nfz_margin))

    def near(self, uav_xy: np.ndarray, reach: float, target_xy: np.ndarray, r_cr: float,
             r_sh: float, c1: float) -> Scene:
        """The sub-scene that can contribute to J_o and J_sh^d for a UAV within ``reach`` of
        ``uav_xy`` and target positions ``target_xy`` (k, 2).

        Exact, not approximate: a NFZ farther than R_cr + R_i + reach contributes 0 to
        eq. (5.1); a shadow centre moves by |Δp|/c1 when the UAV moves by Δp (eq. 5.4), so
        an occluder with |o − t| − (|o − p| + reach)/c1 ≥ R_sh for every target position t
        contributes 0 to eq. (5.5).
        """
        p = np.asarray(uav_xy, float).reshape(2)
        t = np.asarray(target_xy, float).reshape(-1, 2)
        keep_nfz = np.linalg.norm(self.nfz_centers - p, axis=1) < r_cr + self.nfz_radii + reach
        if len(self.occ_radii):
            d_ot = nearest_distances(self.occ_centers, t)
            d_op = np.linalg.norm(self.occ_centers - p, axis=1)
            keep_occ = d_ot - (d_op + reach) / c1 < r_sh
        else:
            keep_occ = np.zeros(0, bool)
        return replace(self, nfz_centers=self.nfz_centers[keep_nfz],
                       nfz_radii=self.nfz_radii[keep_nfz],
                       occ_centers=self.occ_centers[keep_occ], occ_radii=self.occ_radii[keep_occ])
