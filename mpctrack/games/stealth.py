"""Indicator of stealthiness (thesis 6.8, algorithm of Fig. 6.14).

A map, independent of where the pursuer is, of how well each patch of ground can hide
the evader: divide the world into cells of the shadow length L_sh (eq. 6.22), mark the
cells that hold an obstacle, and give each cell the number of obstacle cells among its
3 × 3 neighbourhood (itself included): 0 for open ground, 9 for a spot shadowed from
every direction. Computed once, offline (6.8.2: "the above calculation can be done
offline before the start of the mission"); the evader reads it as an attraction term
(:func:`mpctrack.games.payoffs.evader_matrix`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mpctrack.games.board import Board, ground_map

if TYPE_CHECKING:
    from mpctrack.world.world import World


def shadow_length(d_eye: float, h_obs: float, h_eye: float) -> float:
    """Eq. (6.22): length of the shadow an obstacle of height ``h_obs`` casts beyond
    itself, seen from an eye at altitude ``h_eye`` and ground distance ``d_eye`` —
    L_sh = d·h_obs / (h_eye − h_obs) by similar triangles (infinite if h_eye ≤ h_obs)."""
    if h_eye <= h_obs:
        return math.inf
    return d_eye * h_obs / (h_eye - h_obs)


def neighbour_count(occupied: np.ndarray) -> np.ndarray:
    """Fig. 6.14 inner loop: for each cell of the boolean grid (ny, nx), the number of
    occupied cells in its 3 × 3 neighbourhood, itself included (0…9)."""
    occ = np.asarray(occupied, dtype=int)
    pad = np.pad(occ, 1)
    ny, nx = occ.shape
    return sum(pad[1 + dr:1 + dr + ny, 1 + dc:1 + dc + nx]
               for dr in (-1, 0, 1) for dc in (-1, 0, 1))


@dataclass(frozen=True, eq=False)
class StealthMap:
    """The indicator of stealthiness over the world (6.8.2): ``values`` (ny, nx) in 0…9
    on the cells of ``board`` (lattice cells of side L_sh covering the world bounds)."""

    board: Board
    occupied: np.ndarray  # (ny, nx) bool: an obstacle within the cell (Fig. 6.14)
    values: np.ndarray  # (ny, nx) int 0…9

    @classmethod
    def build(cls, world: World, cell: float) -> StealthMap:
        """Fig. 6.14 on lattice cells of side ``cell`` (L_sh) covering ``world.bounds``."""
        board = Board.covering(tuple(world.bounds), cell)
        # obstacles only: the arena edge is not an obstacle here
        inside = dataclasses.replace(world, bounds=np.array(board.bbox()))
        occupied = ground_map(board, inside).reshape(board.ny, board.nx).astype(bool)
        return cls(board, occupied, neighbour_count(occupied))

    def at(self, xy: np.ndarray) -> np.ndarray:
        """Indicator at points ``xy`` (..., 2); 0 off the map."""
        k = np.asarray(self.board.cell_of(xy))
        flat = self.values.reshape(-1)
        return np.where(k >= 0, flat[np.clip(k, 0, None)], 0)
