"""The world of thesis 3.3: bounds, no-fly zones, occluders with a height, road network.

* No-fly zones (3.3.1) live in the flight plane: circles and polygons, each wrapped in the
  safety blanket ``nfz_margin`` (the minimum critical distance R_cr of thesis 5.3.1).
* Occluders (3.3.2) hide the ground: vertical cylinders, domes (half-ellipsoids of
  footprint radius R and height H, the thesis's chapter-5 obstacles) and polygon prisms.
* The road network (3.3.3) is a networkx graph whose nodes carry a ``pos`` attribute;
  crossroads (the decision waypoints of 5.4.2) are the nodes of degree ≥ 3.

:meth:`World.line_of_sight` is exact for these shapes: the segment from the UAV at
altitude to the target on the ground is blocked iff some point of it lies inside an
occluder (its boundary included).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import networkx as nx
import numpy as np
import shapely

from mpctrack.world.geometry import min_convex_quadratic, rounding_tol, shadow_centre


@dataclass(frozen=True, eq=False)
class DiscOccluders:
    """Occluders with a circular footprint: centres (m, 2), radii (m,), heights (m,)."""

    centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    heights: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.radii)


def signed_distance(xy: np.ndarray, discs: tuple[tuple[np.ndarray, np.ndarray], ...],
                    polygons: tuple[shapely.Polygon, ...],
                    boundaries: tuple[shapely.Geometry, ...] | None = None) -> np.ndarray:
    """Signed distance from points ``xy`` (..., 2) to the nearest of a set of discs
    ``(centers (k, 2), radii (k,))`` and polygons: negative inside, ``+inf`` if none.
    ``boundaries``: the polygons' boundaries when the caller keeps them (``.boundary``
    builds a new geometry at every access)."""
    xy = np.asarray(xy, dtype=float)
    if xy.shape[-1:] != (2,):
        raise ValueError(f"points must have shape (..., 2), not {xy.shape}")
    out = np.full(xy.shape[:-1], np.inf)
    x, y = xy[..., 0, None], xy[..., 1, None]
    for centers, radii in discs:
        if len(radii):
            # |p − c| as √(dx² + dy²): the numbers of np.linalg.norm(p − c, axis=-1) (the
            # same products and sum of two terms) without its overhead
            dx, dy = x - centers[:, 0], y - centers[:, 1]
            out = np.minimum(out, (np.sqrt(dx * dx + dy * dy) - radii).min(axis=-1))
    if polygons:
        flat = xy.reshape(-1, 2)
        pts = shapely.points(flat)
        edges = boundaries if boundaries is not None else [p.boundary for p in polygons]
        for poly, edge in zip(polygons, edges, strict=True):
            d = shapely.distance(pts, edge)
            inside = shapely.contains_xy(poly, flat[:, 0], flat[:, 1])
            out = np.minimum(out, np.where(inside, -d, d).reshape(out.shape))
    return out


@dataclass(frozen=True, eq=False)
class World:
    """Static world, known a priori to every planner (thesis 3.3)."""

    bounds: np.ndarray  # (4,) xmin, ymin, xmax, ymax
    nfz_margin: float = 0.0  # R_cr, thesis 5.3.1
    nfz_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    nfz_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    nfz_polygons: tuple[shapely.Polygon, ...] = ()
    cylinders: DiscOccluders = field(default_factory=DiscOccluders)
    domes: DiscOccluders = field(default_factory=DiscOccluders)
    prisms: tuple[shapely.Polygon, ...] = ()
    prism_heights: np.ndarray = field(default_factory=lambda: np.zeros(0))
    roads: nx.Graph | None = None

    # ------------------------------------------------------------------ no-fly zones
    @property
    def has_nfz(self) -> bool:
        return len(self.nfz_radii) > 0 or len(self.nfz_polygons) > 0

    def nfz_clearance(self, xy: np.ndarray) -> np.ndarray:
        """Signed distance (m) from points ``xy`` (..., 2) to the nearest NFZ boundary.

        Negative inside a zone, ``+inf`` when the world has none. The safety blanket is
        *not* subtracted: clearance < ``nfz_margin`` is a thesis "flag" (5.5.1), < 0 an
        incursion.
        """
        return signed_distance(xy, *self._nfz)

    @cached_property
    def _nfz(self) -> tuple[Any, ...]:
        """The arguments of :func:`signed_distance` for the NFZs, built once."""
        return (((np.asarray(self.nfz_centers, float).reshape(-1, 2),
                  np.asarray(self.nfz_radii, float)),),
                tuple(self.nfz_polygons), tuple(p.boundary for p in self.nfz_polygons))

    def occluder_clearance(self, xy: np.ndarray) -> np.ndarray:
        """Signed ground distance from ``xy`` (..., 2) to the nearest occluder footprint
        (negative inside one, ``+inf`` without occluders)."""
        return signed_distance(xy, *self._occluders)

    @cached_property
    def _occluders(self) -> tuple[Any, ...]:
        """The arguments of :func:`signed_distance` for the occluder footprints."""
        discs = tuple((np.asarray(o.centers, float).reshape(-1, 2), np.asarray(o.radii, float))
                      for o in (self.cylinders, self.domes))
        return discs, tuple(self.prisms), tuple(p.boundary for p in self.prisms)

    def nfz_discs(self) -> tuple[np.ndarray, np.ndarray]:
        """All NFZs as discs ``(centers (k,2), radii (k,))`` for potential-field costs.

        Polygons are represented by their minimum bounding circle (conservative).
        """
        centers, radii = [self.nfz_centers], [self.nfz_radii]
        for poly in self.nfz_polygons:
            circ = shapely.minimum_bounding_circle(poly)
            c = np.array(circ.centroid.coords[0])
            centers.append(c[None])
            radii.append(np.array([shapely.minimum_bounding_radius(poly)]))
        return np.concatenate(centers).reshape(-1, 2), np.concatenate(radii)

    # -------------------------------------------------------------------- occluders
    @property
    def n_occluders(self) -> int:
        return len(self.cylinders) + len(self.domes) + len(self.prisms)

    def occluder_discs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All occluders as discs ``(centers, radii, heights)`` for cost terms and games.

        Prisms are represented by their minimum bounding circle.
        """
        centers = [self.cylinders.centers, self.domes.centers]
        radii = [self.cylinders.radii, self.domes.radii]
        heights = [self.cylinders.heights, self.domes.heights, self.prism_heights]
        for poly in self.prisms:
            circ = shapely.minimum_bounding_circle(poly)
            centers.append(np.array(circ.centroid.coords[0])[None])
            radii.append(np.array([shapely.minimum_bounding_radius(poly)]))
        return (np.concatenate(centers).reshape(-1, 2), np.concatenate(radii),
                np.concatenate(heights))

    @cached_property
    def _disc_occluders(self) -> tuple[tuple[Any, ...], ...]:
        """Per non-empty disc-occluder kind, built once for :meth:`line_of_sight`: (is a
        dome, centre x (m,), centre y (m,), radii, radii², heights, max |coordinate| any
        point of a disc reaches)."""
        out = []
        for occ, dome in ((self.cylinders, False), (self.domes, True)):
            if len(occ):
                cen = np.asarray(occ.centers, dtype=float).reshape(-1, 2)
                rad = np.asarray(occ.radii, dtype=float)
                out.append((dome, np.ascontiguousarray(cen[:, 0]), np.ascontiguousarray(cen[:, 1]),
                            rad, rad ** 2, np.asarray(occ.heights, dtype=float),
                            float(np.abs(cen).max() + rad.max())))
        return tuple(out)

    def line_of_sight(self, observers: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Exact visibility of ground targets from observers at altitude.

        ``observers`` (..., 3) rows ``(x, y, h)``, ``targets`` (..., 2) on the ground; the
        leading shapes broadcast. Returns a boolean array, True where the segment from
        observer to target meets no occluder. With s ∈ [0, 1] running from the target
        (s = 0) to the observer (s = 1), a point of the segment is at horizontal position
        T + s·(P − T) and height s·h:

        * cylinder (R, H): blocked iff min over s ∈ [0, min(1, H/h)] of |T − c + s·d|² − R²
          is ≤ 0 — a convex quadratic in s, minimised in closed form;
        * dome (R, H), the half-ellipsoid |r|²/R² + z²/H² ≤ 1: blocked iff the convex
          quadratic |T − c + s·d|²/R² + (s·h/H)² − 1 has a non-positive minimum on [0, 1];
        * prism (polygon, H): blocked iff the ground projection of the part of the
          segment below H intersects the polygon (shapely, vectorised over targets).
        """
        obs = np.asarray(observers, dtype=float)
        tgt = np.asarray(targets, dtype=float)
        shape = obs.shape[:-1]
        if tgt.shape[:-1] != shape:
            shape = np.broadcast_shapes(shape, tgt.shape[:-1])
            obs = np.broadcast_to(obs, shape + (3,))
            tgt = np.broadcast_to(tgt, shape + (2,))
        obs, tgt = obs.reshape(-1, 3), tgt.reshape(-1, 2)
        blocked = np.zeros(len(tgt), dtype=bool)
        d = obs[:, :2] - tgt  # (n, 2) horizontal direction target → observer
        h = obs[:, 2]
        dd = np.sum(d * d, axis=1)  # (n,)
        # Prefilter (conservative): only the (segment, disc) pairs whose horizontal
        # bounding boxes meet, the disc grown by tol, are evaluated. Any other pair has
        # |point − centre|² − R² ≥ tol² all along the segment, far above the rounding of
        # the quadratic (≲ 200·2⁻⁵³·X² for coordinates |·| ≤ X; tol = rounding_tol(X)), so
        # its q is > 0 and it would not block: the booleans are those of the full test.
        # Each evaluated pair runs the same float operations as the full (n, m) test.
        lo = np.minimum(tgt, obs[:, :2])
        hi = np.maximum(tgt, obs[:, :2])
        if len(tgt) and self._disc_occluders:
            x_seg = max(float(hi.max()), -float(lo.min()))
            lo_x, lo_y, hi_x, hi_y = lo[:, 0, None], lo[:, 1, None], hi[:, 0, None], hi[:, 1, None]
            tx, ty, dx, dy = tgt[:, 0], tgt[:, 1], d[:, 0], d[:, 1]
        for dome, cx, cy, rad, r2_all, heights, x_occ in self._disc_occluders:
            if not len(tgt):
                break
            reach = rad + rounding_tol(max(x_seg, x_occ))  # X bounds every |coordinate|
            near = ((lo_x <= cx + reach) & (hi_x >= cx - reach)
                    & (lo_y <= cy + reach) & (hi_y >= cy - reach))
            n_i, m_i = np.nonzero(near)
            if not len(n_i):
                continue
            # one segment (the simulator's every tick): its numbers as scalars, the same
            # arithmetic per pair without gathering copies of them
            sel = 0 if len(tgt) == 1 else n_i
            rel_x, rel_y = tx[sel] - cx[m_i], ty[sel] - cy[m_i]  # target − centre, (p,)
            dn_x, dn_y = dx[sel], dy[sel]
            b = 2.0 * (rel_x * dn_x + rel_y * dn_y)
            c = rel_x * rel_x + rel_y * rel_y
            r2 = r2_all[m_i]
            if dome:
                a = dd[sel] / r2 + (h[sel] / heights[m_i]) ** 2
                q = min_convex_quadratic(a, b / r2, c / r2 - 1.0, 0.0, 1.0)
            else:
                with np.errstate(divide="ignore"):
                    s_top = np.minimum(1.0, heights[m_i] / h[sel])
                q = min_convex_quadratic(dd[sel], b, c - r2, 0.0, s_top)
            blocked[n_i[q <= 0.0]] = True
        for poly, height in zip(self.prisms, self.prism_heights, strict=True):
            todo = ~blocked
            if not todo.any():
                break
            with np.errstate(divide="ignore"):
                s_top = np.minimum(1.0, height / h[todo])
            start = tgt[todo]
            end = start + s_top[:, None] * d[todo]
            lines = shapely.linestrings(np.stack([start, end], axis=1))
            degenerate = np.all(np.isclose(start, end), axis=1)
            hit = np.where(
                degenerate,
                shapely.intersects_xy(poly, start[:, 0], start[:, 1]),
                shapely.intersects(lines, poly),
            )
            blocked[np.flatnonzero(todo)[hit]] = True
        return ~blocked.reshape(shape)

    def shadow_centres(self, uav_xy: np.ndarray, c1: float = 3.0) -> np.ndarray:
        """Shadow-centre approximation of every occluder from ``uav_xy`` (..., 2).

        Thesis eq. 5.3–5.4 (c₁ = 3). Returns (..., m, 2). A cost-term helper only; scoring
        uses :meth:`line_of_sight`.
        """
        centers, _, _ = self.occluder_discs()
        p = np.asarray(uav_xy, dtype=float)[..., None, :]
        xs, ys = shadow_centre(p[..., 0], p[..., 1], centers[:, 0], centers[:, 1], c1)
        return np.stack([xs, ys], axis=-1)

    # ------------------------------------------------------------------------ roads
    def road_positions(self) -> np.ndarray:
        """Road node coordinates (n_nodes, 2), indexed by node id 0..n−1."""
        if self.roads is None:
            return np.zeros((0, 2))
        return np.array([self.roads.nodes[n]["pos"] for n in range(self.roads.number_of_nodes())],
                        dtype=float)

    def crossroads(self) -> list[int]:
        """Decision waypoints: road nodes of degree ≥ 3 (thesis 3.3.3, 5.4.2)."""
        if self.roads is None:
            return []
        return sorted(n for n, deg in self.roads.degree() if deg >= 3)

    def inside_bounds(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float)
        x0, y0, x1, y1 = self.bounds
        return (xy[..., 0] >= x0) & (xy[..., 0] <= x1) & (xy[..., 1] >= y0) & (xy[..., 1] <= y1)

    @property
    def center(self) -> np.ndarray:
        x0, y0, x1, y1 = self.bounds
        return np.array([(x0 + x1) / 2, (y0 + y1) / 2])
