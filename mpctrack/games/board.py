"""The board of thesis 6.3–6.4.1: a local grid of square cells and its cell matrices.

Discretisation (6.3, Fig. 6.3): a board of ``nx × ny`` square cells of side ``cell``
on the global lattice ``cell·ℤ²``, so that a cell is the same patch of ground from one
decision to the next, and the mapping cell ↔ coordinates of 6.3 is exact both ways: cell
``k`` ↔ its centre, and every point of the board ↔ the cell containing it (both computed
from the same ``floor(x / cell)``, so no rounding can break the round trip).
Cells are numbered row-major, ``k = row·nx + col``, rows along +y, columns along +x.

Cell matrices (6.4.1), all vectorised over the cells:

* :func:`shadow_map` — eq. (6.1) cast from each pursuer's actual state through the
  *exact* occluder geometry (:meth:`World.line_of_sight`), optionally restricted by the
  camera's capture zone (Fig. 6.5);
* :func:`strategy_shadow` — the (m × m) shadow matrix of a pursuer *strategy*: cell j
  seen from an observer over cell i. A fixed-wing UAV cannot hold a 5 m cell (its turn
  radius is larger), so a strategy may be realised as an orbit of radius
  ``orbit_radius`` around the cell centre; ``S[i, j]`` is then the fraction of
  ``samples`` points of that orbit from which cell j is hidden (0/1 for a point observer,
  ``orbit_radius = 0``, the thesis's model);
* :func:`agent_map` (pursuer and evader maps C^P, C^E), :func:`nfz_map` (C^nfz),
  :func:`ground_map` (ground obstacles and the closed arena's outside, for the evader);
* distance matrices: :func:`distance_map` (Fig. 6.6: 1 at the point, falling linearly to
  0 at one board diagonal), :func:`proximity_matrix` (the evader distance matrix for every
  evader cell at once).

:func:`~mpctrack.games.routes.astar` finds the realisation route of 6.7 (Fig. 6.11) on
the board.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import shapely

from mpctrack.world.geometry import rounding_tol

if TYPE_CHECKING:
    from mpctrack.dynamics.camera import Camera
    from mpctrack.world.world import World

LOS_CHUNK = 2_000_000  # segment × occluder pairs per line_of_sight call (memory bound)


@dataclass(frozen=True, eq=False)
class Board:
    """A local board of ``nx × ny`` square cells of side ``cell`` (thesis 6.3).

    ``corner`` is the lattice index (integers) of cell 0, the lower-left one: cell 0
    covers ``[corner·cell, (corner + 1)·cell)`` in x and y.
    """

    corner: np.ndarray  # (2,) integer lattice index of cell 0
    cell: float
    nx: int
    ny: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "corner", np.asarray(self.corner, dtype=np.int64))

    @classmethod
    def around(cls, centre: np.ndarray, cell: float, nx: int, ny: int | None = None) -> Board:
        """The board whose middle cell (row ny//2, col nx//2) contains ``centre``."""
        ny = nx if ny is None else ny
        k = np.floor(np.asarray(centre, dtype=float) / cell).astype(np.int64)
        return cls(k - np.array([nx // 2, ny // 2]), float(cell), int(nx), int(ny))

    @classmethod
    def covering(cls, box: tuple[float, float, float, float], cell: float) -> Board:
        """The smallest board covering the box ``(x0, y0, x1, y1)``."""
        lo = np.floor(np.array(box[:2]) / cell).astype(np.int64)
        hi = np.ceil(np.array(box[2:]) / cell).astype(np.int64)
        n = np.maximum(hi - lo, 1)
        return cls(lo, float(cell), int(n[0]), int(n[1]))

    @property
    def origin(self) -> np.ndarray:
        """Lower-left corner of cell 0, m."""
        return self.corner * self.cell

    # ------------------------------------------------------------- cell ↔ coordinates
    @property
    def m(self) -> int:
        """Number of cells (the number of strategies of each player, thesis 6.5.3)."""
        return self.nx * self.ny

    @property
    def size(self) -> np.ndarray:
        return np.array([self.nx * self.cell, self.ny * self.cell])

    @property
    def diagonal(self) -> float:
        return float(np.hypot(*self.size))

    @property
    def centre(self) -> np.ndarray:
        """The board's centre point (centre of the middle cell when nx, ny are odd)."""
        return self.origin + self.size / 2

    @property
    def middle(self) -> int:
        """The middle cell, which contains the point the board was built around."""
        return self.index(self.ny // 2, self.nx // 2)

    @property
    def key(self) -> tuple[int, int, int, int, float]:
        """Hashable identity of the board on its lattice (for caches)."""
        return int(self.corner[0]), int(self.corner[1]), self.nx, self.ny, self.cell

    def index(self, row: np.ndarray | int, col: np.ndarray | int) -> np.ndarray | int:
        """Cell index of ``(row, col)``."""
        k = np.asarray(row) * self.nx + np.asarray(col)
        return int(k) if k.ndim == 0 else k

    def row_col(self, k: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """``(row, col)`` of cell index ``k``."""
        return np.divmod(np.asarray(k), self.nx)

    @cached_property
    def _corner(self) -> tuple[int, int]:
        return int(self.corner[0]), int(self.corner[1])

    @cached_property
    def centres(self) -> np.ndarray:
        """Centres of all cells (m, 2), row-major."""
        r, c = np.divmod(np.arange(self.m), self.nx)
        return (self.corner + np.stack([c, r], axis=1) + 0.5) * self.cell

    def centre_of(self, k: np.ndarray | int) -> np.ndarray:
        """Coordinates of the centre of cell(s) ``k``."""
        return self.centres[k]

    def cell_of(self, xy: np.ndarray, clip: bool = False) -> np.ndarray | int:
        """Index of the cell containing ``xy`` (..., 2); −1 off the board, or the
        nearest cell with ``clip=True``. Cells are half-open ``[x0, x0 + cell)``."""
        if isinstance(xy, np.ndarray) and xy.shape == (2,):  # one point: the same floats
            x, y = float(xy[0]) / self.cell, float(xy[1]) / self.cell
            if abs(x) < 2.0 ** 52 and abs(y) < 2.0 ** 52:  # finite, exact as integers
                col = math.floor(x) - self._corner[0]
                row = math.floor(y) - self._corner[1]
                if not (0 <= col < self.nx and 0 <= row < self.ny):
                    if not clip:
                        return -1
                    col, row = min(max(col, 0), self.nx - 1), min(max(row, 0), self.ny - 1)
                return row * self.nx + col
        p = np.floor(np.asarray(xy, dtype=float) / self.cell).astype(np.int64) - self.corner
        col, row = p[..., 0], p[..., 1]
        inside = (col >= 0) & (col < self.nx) & (row >= 0) & (row < self.ny)
        col, row = np.clip(col, 0, self.nx - 1), np.clip(row, 0, self.ny - 1)
        k = row * self.nx + col
        if not clip:
            k = np.where(inside, k, -1)
        return int(k) if np.ndim(k) == 0 else k

    def contains(self, xy: np.ndarray) -> np.ndarray | bool:
        out = np.asarray(self.cell_of(xy)) >= 0
        return bool(out) if out.ndim == 0 else out

    def neighbours(self, k: int, passable: np.ndarray | None = None) -> list[int]:
        """The ≤ 9 cells around ``k``, itself included (thesis 6.5.2 local search),
        dropping impassable ones (``k`` itself is always kept)."""
        r, c = divmod(int(k), self.nx)
        out = []
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < self.ny and 0 <= cc < self.nx:
                    n = rr * self.nx + cc
                    if n == k or passable is None or passable[n]:
                        out.append(n)
        return out

    def bbox(self, pad: float = 0.0) -> tuple[float, float, float, float]:
        x0, y0 = self.origin - pad
        x1, y1 = self.origin + self.size + pad
        return float(x0), float(y0), float(x1), float(y1)


# ------------------------------------------------------------------- local geometry


def _disc_meets_box(centers: np.ndarray, radii: np.ndarray, box: tuple[float, ...]
                    ) -> np.ndarray:
    """Discs (k, 2), (k,) meeting the closed axis-aligned box ``(x0, y0, x1, y1)``."""
    x0, y0, x1, y1 = box
    cx = np.clip(centers[:, 0], x0, x1)
    cy = np.clip(centers[:, 1], y0, y1)
    return np.hypot(centers[:, 0] - cx, centers[:, 1] - cy) <= radii


def footprint_clearance(world: World, xy: np.ndarray) -> np.ndarray:
    """Ground distance from points ``xy`` (..., 2) to the nearest occluder footprint
    (negative inside one, +inf without occluders)."""
    return world.occluder_clearance(xy)


def local_world(world: World, box: tuple[float, float, float, float]) -> World:
    """The world with only the occluders whose footprint meets ``box``.

    Exact for line of sight between points of the box: a segment joining two points of a
    convex box stays in it, so an occluder whose footprint misses the box cannot cut it.
    """
    def keep(occ):  # noqa: ANN001, ANN202 - DiscOccluders
        sel = _disc_meets_box(occ.centers, occ.radii, box) if len(occ) else np.zeros(0, bool)
        return dataclasses.replace(occ, centers=occ.centers[sel], radii=occ.radii[sel],
                                   heights=occ.heights[sel])

    rect = shapely.box(*box)
    sel = [i for i, p in enumerate(world.prisms) if p.intersects(rect)]
    return dataclasses.replace(world, cylinders=keep(world.cylinders), domes=keep(world.domes),
                               prisms=tuple(world.prisms[i] for i in sel),
                               prism_heights=world.prism_heights[sel])


def visibility(world: World, observers: np.ndarray, targets: np.ndarray,
               camera: Camera | None = None) -> np.ndarray:
    """``(P, m)`` boolean: ground target j seen from observer state p.

    ``observers`` (P, 5) rows ``(x, y, ψ, φ, h)``; ``targets`` (m, 2). Exact line of sight
    through the world's occluders, in chunks of observers to bound memory; with a
    ``camera`` also its capture zone (Fig. 6.5).
    """
    obs = np.asarray(observers, dtype=float)
    tgt = np.asarray(targets, dtype=float)
    p, m = len(obs), len(tgt)
    out = np.empty((p, m), dtype=bool)
    step = max(1, LOS_CHUNK // max(1, m * max(1, world.n_occluders)))
    for a in range(0, p, step):
        o = obs[a:a + step]
        los = world.line_of_sight(o[:, None, [0, 1, 4]], tgt[None, :, :])
        if camera is not None:
            los &= camera.sees(o[:, None, :4], o[:, None, 4], tgt[None, :, :])
        out[a:a + step] = los
    return out


# ---------------------------------------------------------------------- cell maps


def agent_map(board: Board, xy: np.ndarray) -> np.ndarray:
    """Pursuer / evader map (C^P, C^E of 6.4.1): 1 in the agent's cell, 0 elsewhere
    (all zeros when the agent is off the board)."""
    out = np.zeros(board.m)
    k = board.cell_of(xy)
    if k >= 0:
        out[k] = 1.0
    return out


def nfz_map(board: Board, world: World, extra: float = 0.0) -> np.ndarray:
    """C^nfz (6.4.1): 1 where a point of the cell square, enlarged by ``nfz_margin +
    extra``, may lie in a no-fly zone.

    Conservative: the clearance of any point of the cell is at least the centre's minus
    the half-diagonal. ``extra`` is the orbit radius when strategies are orbits.
    """
    clear = world.nfz_clearance(board.centres)
    half_diag = board.cell * math.sqrt(0.5)
    return (clear < world.nfz_margin + extra + half_diag).astype(float)


def ground_map(board: Board, world: World, pad: float = 0.0) -> np.ndarray:
    """C^ground (eq. 6.13): 1 where the cell square meets an occluder footprint grown by
    ``pad`` (the evader cannot drive through a building) or leaves the world bounds (the
    arena is closed, 6.9.1); exact for discs, shapely for prisms."""
    c = board.centres
    h = board.cell / 2
    lo, hi = c - h, c + h
    out = np.zeros(board.m, dtype=bool)
    for occ in (world.cylinders, world.domes):
        if len(occ):
            # distance from each disc centre to each cell square
            q = np.clip(occ.centers[None, :, :], lo[:, None, :], hi[:, None, :])
            d = np.linalg.norm(q - occ.centers[None], axis=2)
            out |= np.any(d <= occ.radii[None] + pad, axis=1)
    if world.prisms:
        boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
        for poly in world.prisms:
            out |= shapely.intersects(boxes, poly.buffer(pad) if pad > 0 else poly)
    x0, y0, x1, y1 = world.bounds
    out |= (lo[:, 0] < x0) | (lo[:, 1] < y0) | (hi[:, 0] > x1) | (hi[:, 1] > y1)
    return out.astype(float)


def distance_map(board: Board, point: np.ndarray, scale: float | None = None) -> np.ndarray:
    """A distance matrix (Fig. 6.6): ``1 − |c_k − point| / scale``, clipped at 0 —
    largest at ``point``, 0 at ``scale`` m (default: one board diagonal)."""
    d = np.linalg.norm(board.centres - np.asarray(point, dtype=float), axis=1)
    return np.clip(1.0 - d / (board.diagonal if scale is None else scale), 0.0, None)


def proximity_matrix(board: Board) -> np.ndarray:
    """``D[i, j]``: the evader distance matrix C_E^dist of an evader in cell j, read at
    cell i (6.4.1) — :func:`distance_map` for every evader cell at once (m, m)."""
    c = board.centres
    d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2)
    return np.clip(1.0 - d / board.diagonal, 0.0, None)


def shadow_map(board: Board, world: World, states: np.ndarray, altitudes: np.ndarray,
               cameras: tuple[Camera, ...] | None = None) -> np.ndarray:
    """Eq. (6.1) cast from each pursuer: ``(n, m)``, 1 where cell j's centre is hidden
    from pursuer n at its actual state ``(x, y, ψ, φ)`` (states (n, 4), altitudes (n,)).

    Exact occluder geometry; with ``cameras`` (one per pursuer) cells outside the capture
    zone count as shadow too (Fig. 6.5). Multiply the rows for the team's AND (eq. 6.9).
    """
    s = np.atleast_2d(np.asarray(states, dtype=float))
    alt = np.broadcast_to(np.asarray(altitudes, dtype=float), (len(s),))
    obs = np.concatenate([s[:, :4], alt[:, None]], axis=1)
    out = np.empty((len(s), board.m))
    for n in range(len(s)):
        cam = None if cameras is None else cameras[n]
        out[n] = ~visibility(world, obs[n:n + 1], board.centres, cam)[0]
    return out


def orbit_observers(board: Board, altitude: float, orbit_radius: float, samples: int,
                    heading_from: np.ndarray | None = None) -> np.ndarray:
    """Observer states ``(m, K, 5)`` realising each strategy cell (see module doc).

    An orbit of radius ``orbit_radius`` about each cell centre, flown clockwise (φ > 0),
    sampled at ``samples`` points, heading tangent to it; for ``orbit_radius = 0`` one
    point over the cell centre, heading from ``heading_from`` (the UAV's position) to the
    cell — the direction it arrives from (only a limited-FOV camera cares).
    """
    c = board.centres
    if orbit_radius <= 0.0:
        src = c if heading_from is None else np.asarray(heading_from, float)
        d = c - src
        psi = np.arctan2(d[:, 1], d[:, 0])
        obs = np.stack([c[:, 0], c[:, 1], psi, np.zeros(board.m), np.full(board.m, altitude)],
                       axis=1)
        return obs[:, None, :]
    a = 2 * np.pi * np.arange(samples) / samples
    x = c[:, 0, None] + orbit_radius * np.cos(a)[None]
    y = c[:, 1, None] + orbit_radius * np.sin(a)[None]
    psi = np.broadcast_to(a - np.pi / 2, x.shape)  # clockwise tangent
    return np.stack([x, y, psi, np.zeros_like(x), np.full_like(x, altitude)], axis=2)


def strategy_shadow(board: Board, world: World, altitude: float, camera: Camera | None = None,
                    orbit_radius: float = 0.0, samples: int = 8,
                    heading_from: np.ndarray | None = None) -> np.ndarray:
    """``S[i, j]`` (m × m): the shadow map of a pursuer playing cell i, read at cell j —
    the fraction of the observers realising strategy i (:func:`orbit_observers`) from
    which cell j's centre is hidden (exact line of sight; the capture zone too with a
    ``camera``). Only occluders near the board and its orbits are tested
    (:func:`local_world`, exact)."""
    obs = orbit_observers(board, altitude, orbit_radius, samples, heading_from)
    m, k = obs.shape[:2]
    near = local_world(world, board.bbox(pad=orbit_radius))
    seen = visibility(near, obs.reshape(m * k, 5), board.centres, camera)
    return 1.0 - seen.reshape(m, k, board.m).mean(axis=1)


def _pair_shadow(world: World, observers: np.ndarray, targets: np.ndarray,
                 camera: Camera | None) -> np.ndarray:
    """``1 − mean`` over the K observers of ``observers`` (p, K, 5) of "target p seen"
    (``targets`` (p, 2)): :func:`strategy_shadow` for p (strategy, cell) pairs, with the
    same line-of-sight and capture-zone booleans, in chunks bounding memory."""
    out, k = np.empty(len(observers)), observers.shape[1]
    step = max(1, LOS_CHUNK // max(1, k * max(1, world.n_occluders)))
    for a in range(0, len(out), step):
        o, t = observers[a:a + step], targets[a:a + step, None, :]
        seen = world.line_of_sight(o[:, :, [0, 1, 4]], t)
        if camera is not None:
            seen &= camera.sees(o[:, :, :4], o[:, :, 4], t)
        out[a:a + step] = 1.0 - seen.mean(axis=1)
    return out


def _razor_edge(world: World, box: tuple[float, float, float, float]) -> bool:
    """An occluder left out of :func:`local_world` ``(box)`` within :func:`rounding_tol` of
    the box: only such a one could change a line-of-sight boolean of a segment in it."""
    discs = [o for o in (world.cylinders, world.domes) if len(o)]
    x = max([*map(abs, box)] + [float((np.abs(o.centers).max(1) + o.radii).max()) for o in discs])
    tol, (x0, y0, x1, y1) = rounding_tol(x), box
    for o in discs:
        c = o.centers
        gap = np.hypot(c[:, 0] - np.clip(c[:, 0], x0, x1), c[:, 1] - np.clip(c[:, 1], y0, y1))
        if np.any((gap > o.radii) & (gap <= o.radii + tol)):
            return True
    rect = shapely.box(*box)
    return any(not poly.intersects(rect) and poly.distance(rect) <= tol for poly in world.prisms)


class ShadowPairs:
    """Arena-wide store of :func:`strategy_shadow` entries by absolute lattice cells.

    ``S[i, j]`` of a board depends only on the two cells' places on the lattice
    ``cell·ℤ²`` (a centre is ``(index + 0.5)·cell`` from its absolute index, the orbit
    about it likewise), so boards that overlap share entries: a board one cell over from
    a known one costs one new row and column of (strategy, cell) pairs instead of m².
    An entry is the value :func:`strategy_shadow` computes for any board holding both
    cells: a segment's line of sight in the board's box does not depend on which occluders
    outside the box are tested (:func:`local_world`), unless one lies within rounding
    distance of it (:func:`_razor_edge`): such a board is computed by :func:`strategy_shadow`
    and not stored (``bypassed``; ``computed`` and ``reused`` count pairs)."""

    def __init__(self, world: World, altitude: float, camera: Camera | None,
                 orbit_radius: float, samples: int, nx: int, ny: int) -> None:
        self.world, self.altitude, self.camera = world, altitude, camera
        self.orbit, self.samples, self.nx, self.ny = orbit_radius, samples, nx, ny
        self.rows: dict[tuple[int, int], np.ndarray] = {}  # observer cell → (2ny−1)(2nx−1)
        r, c = np.divmod(np.arange(nx * ny), nx)
        # flat offset of cell j relative to strategy cell i in a row of the store
        self.offsets = ((r[None] - r[:, None] + ny - 1) * (2 * nx - 1)
                        + (c[None] - c[:, None] + nx - 1))
        self.rc, self.computed, self.reused, self.bypassed = (r, c), 0, 0, 0

    def shadow(self, board: Board) -> np.ndarray:
        """``S`` (m × m) of ``board``, bit-identical to :func:`strategy_shadow`'s."""
        box = board.bbox(pad=self.orbit)
        if (board.nx, board.ny) != (self.nx, self.ny) or _razor_edge(self.world, box):
            self.bypassed += 1
            return strategy_shadow(board, self.world, self.altitude, self.camera, self.orbit,
                                   self.samples)
        (r, c), m = self.rc, board.m
        keys = list(zip((board.corner[0] + c).tolist(), (board.corner[1] + r).tolist(),
                        strict=True))
        rows = np.full((m, (2 * self.nx - 1) * (2 * self.ny - 1)), np.nan)
        for n in [n for n, key in enumerate(keys) if key in self.rows]:
            rows[n] = self.rows[keys[n]]
        S = rows[np.arange(m)[:, None], self.offsets]
        i_p, j_p = np.nonzero(np.isnan(S))
        self.reused += m * m - len(i_p)
        if len(i_p):
            self.computed += len(i_p)
            obs = orbit_observers(board, self.altitude, self.orbit, self.samples)
            vals = _pair_shadow(local_world(self.world, box), obs[i_p], board.centres[j_p],
                                self.camera)
            S[i_p, j_p] = rows[i_p, self.offsets[i_p, j_p]] = vals
            for i in np.unique(i_p).tolist():
                self.rows[keys[i]] = rows[i].copy()
        return S
