"""Evaluation functions of thesis 6.4.1: pursuer (6.2–6.6), team (6.7–6.11), evader (6.12–6.16).

Each player's strategy is a cell of the board. For a pursuer strategy i and an evader
strategy j the maps of 6.4.1 are one-hot (C^P = e_i, C^E = e_j), so the thesis's cell
sums Σ_cells collapse to entries of the cell matrices of :mod:`mpctrack.games.board`:

* visibility (6.2)   P^vis  = w_sh·w_E·S[i, j]      (the shadow map of strategy i at j)
* traversability (6.3) P^tra = w_nfz·w_P·N[i]
* proximity (6.4)    P^prox = w_prox·(D[i, j] + δ_ij) (evader distance matrix at i)
* centre (6.5)       P^c    = w_c·D_c[i]
* pursuer (6.6)      A[i, j] = −P^tra − P^vis + P^prox + P^c.

The team payoff (6.7–6.11) uses OR traversability (each pursuer's NFZ cells count) and
AND visibility (the evader is lost only if hidden from both: S[i₁, j]·S[i₂, j]); the
evader's (6.12–6.16) flips the signs of visibility and proximity and penalises ground
obstacles. Reading of the printed formulas, where they are ambiguous:

* 6.9 and 6.8 print no weights; we keep w_sh·w_E and w_nfz·w_P as in 6.2–6.3, so the
  team payoff reduces to the individual one when both pursuers play the same cell;
* 6.10 prints (C^P1 + C^P2)·w_prox·C^E; we add the evader distance matrix as in 6.4
  ("rewards positions that bring the evader close to any of the drones");
* 6.14 prints C_E^dist·C^E, non-zero only where the agents share a cell; we read it as
  6.4 with the sign inverted, as the text says ("the sign of ... the intra-agent
  proximity values are inverted");
* the centre term carries a weight w_c (6.5 has none, i.e. w_c = 1). The thesis used it
  "to keep the game contained within an area" (6.4.1): its board covered the arena. Our
  board is local, so the evader's centre (6.15) is, by default, the closed arena's centre
  (``e_anchor = "arena"``, distances scaled by the arena's half-diagonal), which keeps a
  fleeing evader out of the corners; ``"board"`` uses the local board's centre (the
  evader's own cell: a pull towards the closest hideout, 6.1). The pursuer's (6.5) is the
  board centre, i.e. the evader's last seen position;
* the evader may add the indicator of stealthiness (6.8, :mod:`~mpctrack.games.stealth`)
  with weight e_stealth, normalised to [0, 1].

The weight rule of 6.4.1, w_nfz·w_P ≥ w_sh·w_E ("the drone should prefer to let the
evader slide into a shadow rather than move into a NFZ"), is checked when the options
load (:class:`PursuerWeights`); the evader's analogue for ground obstacles likewise.

:func:`payoff_matrices` builds both full matrices in one vectorised pass;
:func:`payoff_matrices_loop` is the plain per-cell reference the tests and the benchmark
compare it with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from mpctrack.games.board import (
    Board,
    distance_map,
    ground_map,
    nfz_map,
    orbit_observers,
    proximity_matrix,
    strategy_shadow,
)
from mpctrack.games.solvers.strategic import mixed_equilibrium
from mpctrack.problem.config import ConfigValueError, option

if TYPE_CHECKING:
    from mpctrack.dynamics.camera import Camera
    from mpctrack.games.stealth import StealthMap
    from mpctrack.world.world import World


@dataclass(frozen=True)
class PursuerWeights:
    """Weights of the pursuer's evaluation function (eq. 6.2–6.11).

    Defaults are a choice (the thesis gives only the rule w_nfz·w_P ≥ w_sh·w_E).
    """

    w_shadow: float = option("w_sh: evader in a shadow (6.2, 6.9)", ge=0, default=10.0)
    w_evader: float = option("w_E: evader map weight (6.2)", ge=0, default=1.0)
    w_nfz: float = option("w_nfz: pursuer over a NFZ (6.3, 6.8)", ge=0, default=20.0)
    w_pursuer: float = option("w_P: pursuer map weight (6.3)", ge=0, default=1.0)
    w_prox: float = option("w_prox: pursuer near the evader (6.4)", ge=0, default=2.0)
    w_center: float = option(
        "w_c: pursuer near the board centre "
        "(6.5; 1 in the thesis)",
        ge=0, default=1.0)

    def __post_init__(self) -> None:
        if self.w_nfz * self.w_pursuer < self.w_shadow * self.w_evader:
            raise ConfigValueError(
                "w_nfz", f"thesis 6.4.1 weight rule w_nfz·w_P ≥ w_sh·w_E violated: "
                         f"{self.w_nfz:g}·{self.w_pursuer:g} < {self.w_shadow:g}·"
                         f"{self.w_evader:g} (the drone would rather enter a no-fly zone "
                         f"than let the evader hide)")


@dataclass(frozen=True)
class EvaderWeights:
    """Weights of the evader's evaluation function (eq. 6.12–6.16); defaults a choice."""

    e_shadow: float = option("w_sh: being in a shadow (6.12)", ge=0, default=10.0)
    e_evader: float = option("w_E: evader map weight (6.12–6.13)", ge=0, default=1.0)
    e_ground: float = option("w_ground: a ground obstacle (6.13)", ge=0, default=100.0)
    e_prox: float = option("w_prox: being near a pursuer (6.14)", ge=0, default=2.0)
    e_center: float = option("w_c: near the centre (6.15)", ge=0, default=1.0)
    e_anchor: Literal["arena", "board"] = option(
        "centre of 6.15: the closed arena's or the local board's", default="arena")
    e_stealth: float = option(
        "indicator of stealthiness, 0…1 "
        "(6.8; 0 = the thesis's 6.16)",
        ge=0, default=0.0)

    def __post_init__(self) -> None:
        # our analogue of the 6.4.1 rule: no cell with a ground obstacle (where the evader
        # cannot drive) may ever beat a free one, whatever the other terms say
        others = self.e_shadow * self.e_evader + 4 * self.e_prox + self.e_center + self.e_stealth
        if self.e_ground * self.e_evader < others:
            raise ConfigValueError(
                "e_ground", f"e_ground·e_evader = {self.e_ground * self.e_evader:g} must be ≥ "
                            f"e_shadow·e_evader + 4·e_prox + e_center + e_stealth = {others:g}, "
                            f"so that the evader never aims into a ground obstacle")


@dataclass(frozen=True, eq=False)
class BoardGame:
    """The cell matrices of one board (6.4.1), pursuer strategies × evader strategies.

    ``shadow[i, j]`` (strategy shadow, :func:`~mpctrack.games.board.strategy_shadow`),
    ``proximity[i, j]`` (evader distance matrix of cell j read at i), ``same[i, j]``
    (both in one cell), per-cell ``nfz``, ``ground``, ``centre`` (distance matrix of the
    board centre, 6.5), ``evader_centre`` (that of 6.15) and ``stealth`` (0…1).
    """

    board: Board
    shadow: np.ndarray
    nfz: np.ndarray
    ground: np.ndarray
    proximity: np.ndarray
    centre: np.ndarray
    evader_centre: np.ndarray
    stealth: np.ndarray

    @property
    def same(self) -> np.ndarray:
        return np.eye(self.board.m)


def build_game(board: Board, world: World, altitude: float, camera: Camera | None = None,
               orbit_radius: float = 0.0, samples: int = 8,
               heading_from: np.ndarray | None = None, stealth: StealthMap | None = None,
               shadow: np.ndarray | None = None, proximity: np.ndarray | None = None,
               strategies: bool = True, ground_pad: float = 0.0,
               evader_anchor: Literal["arena", "board"] = "board") -> BoardGame:
    """All cell matrices of ``board`` (vectorised). ``shadow`` / ``proximity`` may be
    passed in when cached (they depend only on the board's place / shape); with
    ``strategies=False`` they are left empty (0, m), for :func:`evader_utility` only.
    ``evader_anchor`` picks the evader's centre (:class:`EvaderWeights` ``e_anchor``)."""
    if not strategies:
        shadow = proximity = np.zeros((0, board.m))
    if shadow is None:
        shadow = strategy_shadow(board, world, altitude, camera, orbit_radius, samples,
                                 heading_from)
    if proximity is None:
        proximity = proximity_matrix(board)
    st = np.zeros(board.m) if stealth is None else stealth.at(board.centres) / 9.0
    point, scale = evader_centre(board, world, evader_anchor)
    return BoardGame(board, shadow, nfz_map(board, world, orbit_radius),
                     ground_map(board, world, ground_pad), proximity,
                     distance_map(board, board.centre), distance_map(board, point, scale), st)


def evader_centre(board: Board, world: World, anchor: str) -> tuple[np.ndarray, float | None]:
    """The point and distance scale of the evader's centre term (6.15)."""
    if anchor == "arena":
        x0, y0, x1, y1 = world.bounds
        return world.center, 0.5 * math.hypot(x1 - x0, y1 - y0)
    return board.centre, None


def pursuer_terms(shadow: np.ndarray, prox: np.ndarray, same: np.ndarray, nfz: np.ndarray,
                  centre: np.ndarray, w: PursuerWeights) -> np.ndarray:
    """Eq. (6.6) from its terms; rows index pursuer strategies, columns evader ones."""
    tra = w.w_nfz * w.w_pursuer * nfz[:, None]  # (6.3)
    vis = w.w_shadow * w.w_evader * shadow  # (6.2)
    near = w.w_prox * (prox + same)  # (6.4)
    cen = w.w_center * centre[:, None]  # (6.5)
    return -tra - vis + near + cen


def evader_terms(shadow: np.ndarray, prox: np.ndarray, same: np.ndarray, ground: np.ndarray,
                 centre: np.ndarray, stealth: np.ndarray, w: EvaderWeights) -> np.ndarray:
    """Eq. (6.16) from its terms (plus the stealth attraction); rows index pursuer
    strategies (or the pursuers' actual positions), columns evader cells."""
    tra = w.e_ground * w.e_evader * ground[None, :]  # (6.13)
    vis = w.e_shadow * w.e_evader * shadow  # (6.12)
    near = w.e_prox * (prox + same)  # (6.14)
    cen = w.e_center * centre[None, :]  # (6.15)
    return -tra + vis - near + cen + w.e_stealth * stealth[None, :]


def pursuer_matrix(game: BoardGame, w: PursuerWeights) -> np.ndarray:
    """A[i, j] = P_P (eq. 6.6) for pursuer cell i, evader cell j."""
    return pursuer_terms(game.shadow, game.proximity, game.same, game.nfz, game.centre, w)


def evader_matrix(game: BoardGame, w: EvaderWeights) -> np.ndarray:
    """B[i, j] = P_E (eq. 6.16) for pursuer cell i, evader cell j."""
    return evader_terms(game.shadow, game.proximity, game.same, game.ground,
                        game.evader_centre, game.stealth, w)


def zero_sum_factor(pw: PursuerWeights, ew: EvaderWeights, rtol: float = 1e-9
                    ) -> float | None:
    """The c > 0 with P_E = −c·P_P + u(i) + v(j) (eq. 6.16 against 6.6, and the team's
    6.7 likewise), or None when the weights do not make the game strategically zero-sum.

    The terms both payoffs share are visibility (6.2 / 6.12: S[i, j]) and proximity
    (6.4 / 6.14: D[i, j] + δ_ij), with opposite signs; the rest are one player's own cell
    terms. So the game is strategically zero-sum iff e_sh·e_E = c·w_sh·w_E and
    e_prox = c·w_prox for one c > 0 (the thesis's shared weights give c = 1)."""
    pairs = [(pw.w_shadow * pw.w_evader, ew.e_shadow * ew.e_evader), (pw.w_prox, ew.e_prox)]
    ratios = [e / p for p, e in pairs if p > 0]
    if any(p == 0 and e != 0 for p, e in pairs) or not ratios:
        return None if any(e != 0 for _, e in pairs) else 1.0
    c = ratios[0]
    if c <= 0 or any(abs(r - c) > rtol * max(1.0, c) for r in ratios):
        return None
    return c


def evader_cell_terms(game: BoardGame, w: EvaderWeights) -> np.ndarray:
    """v(j): the evader's own cell terms of P_E (6.16) — ground (6.13), centre (6.15),
    stealth (6.8) — which do not depend on the pursuer's strategy (m,)."""
    return (-w.e_ground * w.e_evader * game.ground + w.e_center * game.evader_centre
            + w.e_stealth * game.stealth)


def zero_sum_matrix(A: np.ndarray, game: BoardGame, w: EvaderWeights, c: float
                    ) -> np.ndarray:
    """Z = A − v(j)/c: the zero-sum game strategically equivalent to (A, B) when
    B = −c·A + u(i) + v(j) (:func:`zero_sum_factor`); A (m, m) or the team's (m·m, m)."""
    return A - evader_cell_terms(game, w)[None, :] / c


def team_matrix(game: BoardGame, w: PursuerWeights, evader_cell: int | None = None
                ) -> np.ndarray:
    """V_team (eq. 6.7–6.11): ``T[i1, i2, j]`` (m, m, m), or ``T[i1, i2]`` against one
    ``evader_cell``. OR traversability, AND visibility."""
    cols = slice(None) if evader_cell is None else evader_cell
    s = game.shadow[:, cols]
    near = game.proximity[:, cols] + game.same[:, cols]
    per = (-w.w_nfz * w.w_pursuer * game.nfz + w.w_center * game.centre)  # (6.8), (6.11)
    if evader_cell is None:
        per = per[:, None]
    # (per_1 + per_2 − w_sh·w_E·S_1·S_2) + w_prox·(near_1 + near_2), in this order, in
    # place: two (m, m, m) arrays instead of six
    out = np.multiply(s[:, None], s[None, :])  # (6.9)
    out *= w.w_shadow * w.w_evader
    np.subtract(per[:, None] + per[None, :], out, out=out)
    near2 = np.add(near[:, None], near[None, :])
    near2 *= w.w_prox  # (6.10)
    out += near2
    return out


def team_evader_matrix(game: BoardGame, w: EvaderWeights) -> np.ndarray:
    """P_E (6.16) against two pursuers, ``B[i1, i2, j]`` (m, m, m): hidden only from
    both (AND, as 6.9), near either (the sum of distance maps, as
    :func:`evader_utility`)."""
    s = game.shadow
    near = game.proximity + game.same
    return (w.e_shadow * w.e_evader * s[:, None] * s[None, :]
            - w.e_prox * (near[:, None] + near[None, :])
            + evader_cell_terms(game, w)[None, None, :])


def board_equilibrium(game: BoardGame, A: np.ndarray, pw: PursuerWeights, ew: EvaderWeights,
                      c: float | None, solver: str = "double-oracle", team: bool = False
                      ) -> tuple[np.ndarray, np.ndarray, float, str]:
    """``(x, y, value, method)``: a mixed Nash equilibrium of the board game whose pursuer
    payoff is ``A`` ((m, m), or the team's flattened (m·m, m) with ``team``). With
    ``c = zero_sum_factor(pw, ew)`` the zero-sum game Z = A − v(j)/c (:func:`zero_sum_matrix`,
    one LP or double oracle); with None the bimatrix game against the evader's P_E
    (6.16), by Lemke–Howson (:mod:`mpctrack.games.solvers.strategic`)."""
    del pw  # A already holds the pursuer's weights
    if c is not None:
        zs = (zero_sum_matrix(A, game, ew, c), c)
        return mixed_equilibrium(A, None, solver, zero_sum=zs)
    B = team_evader_matrix(game, ew).reshape(A.shape) if team else evader_matrix(game, ew)
    return mixed_equilibrium(A, B, solver)


def evader_utility(game: BoardGame, shadow_now: np.ndarray, pursuer_xy: np.ndarray,
                   w: EvaderWeights) -> np.ndarray:
    """P_E (6.16) of every evader cell against the pursuers' *current* positions (the
    evader's utility maximisation of 6.9.1): ``shadow_now`` (m,) hidden from all
    pursuers (the AND of eq. 6.1 maps), ``pursuer_xy`` (n, 2)."""
    board = game.board
    p = np.atleast_2d(np.asarray(pursuer_xy, dtype=float))
    prox = sum(distance_map(board, q) for q in p)
    same = np.zeros(board.m)
    for q in p:
        k = board.cell_of(q)
        if k >= 0:
            same[k] += 1.0
    return evader_terms(np.asarray(shadow_now, float)[None], prox[None], same[None],
                        game.ground, game.evader_centre, game.stealth, w)[0]


def payoff_matrices(board: Board, world: World, altitude: float, pw: PursuerWeights,
                    ew: EvaderWeights, camera: Camera | None = None, orbit_radius: float = 0.0,
                    samples: int = 8, heading_from: np.ndarray | None = None,
                    stealth: StealthMap | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)``: both players' payoffs over all (pursuer cell, evader cell) pairs, built
    in one vectorised pass (the (m × m) line-of-sight matrix included)."""
    game = build_game(board, world, altitude, camera, orbit_radius, samples, heading_from,
                      stealth, evader_anchor=ew.e_anchor)
    return pursuer_matrix(game, pw), evader_matrix(game, ew)


# --------------------------------------------------------------- plain reference


def payoff_matrices_loop(board: Board, world: World, altitude: float, pw: PursuerWeights,
                         ew: EvaderWeights, camera: Camera | None = None,
                         orbit_radius: float = 0.0, samples: int = 8,
                         heading_from: np.ndarray | None = None,
                         stealth: StealthMap | None = None, rows: int | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """The same matrices the slow, literal way: for every pair of cells, one-hot maps,
    per-cell shadow maps from one line-of-sight call per (observer, cell) and the
    thesis's sums over the cells. For tests and the benchmark. ``rows`` limits the
    pursuer cells computed (the rest stay NaN)."""
    m = board.m
    c = [tuple(map(float, board.centre_of(k))) for k in range(m)]
    diag = math.hypot(board.nx * board.cell, board.ny * board.cell)
    half = board.cell / 2
    mid = tuple(map(float, board.centre))

    def dist_map(p: tuple[float, float], scale: float = diag) -> np.ndarray:
        return np.array([max(0.0, 1.0 - math.hypot(x - p[0], y - p[1]) / scale)
                         for x, y in c])

    def one_hot(k: int) -> np.ndarray:
        e = np.zeros(m)
        e[k] = 1.0
        return e

    def is_ground(x: float, y: float) -> float:
        for occ in (world.cylinders, world.domes):
            for (ox, oy), r in zip(occ.centers, occ.radii, strict=True):
                qx, qy = min(max(ox, x - half), x + half), min(max(oy, y - half), y + half)
                if math.hypot(ox - qx, oy - qy) <= r:
                    return 1.0
        import shapely

        if any(shapely.box(x - half, y - half, x + half, y + half).intersects(p)
               for p in world.prisms):
            return 1.0
        x0, y0, x1, y1 = world.bounds
        return float(x - half < x0 or y - half < y0 or x + half > x1 or y + half > y1)

    clear_nfz = world.nfz_margin + orbit_radius + half * math.sqrt(2.0)
    c_nfz = np.array([float(world.nfz_clearance(np.array(p)) < clear_nfz) for p in c])
    c_ground = np.array([is_ground(*p) for p in c])
    c_centre = dist_map(mid)
    if ew.e_anchor == "arena":
        x0, y0, x1, y1 = map(float, world.bounds)
        c_centre_e = dist_map(((x0 + x1) / 2, (y0 + y1) / 2), math.hypot(x1 - x0, y1 - y0) / 2)
    else:
        c_centre_e = c_centre
    c_stealth = np.zeros(m) if stealth is None else np.array(
        [float(stealth.at(np.array(p))) / 9.0 for p in c])
    observers = orbit_observers(board, altitude, orbit_radius, samples, heading_from)
    e_dist = [dist_map(p) for p in c]  # the evader distance matrix of each evader cell
    A = np.full((m, m), np.nan)
    B = np.full((m, m), np.nan)
    for i in range(m if rows is None else rows):
        c_p = one_hot(i)
        c_sh = np.zeros(m)  # shadow map (6.1) cast from strategy i
        for k in range(m):
            hidden = 0
            for o in observers[i]:
                seen = bool(world.line_of_sight(o[[0, 1, 4]], np.array(c[k])))
                if camera is not None:
                    seen = seen and bool(camera.sees(o[:4], o[4], np.array(c[k])))
                hidden += not seen
            c_sh[k] = hidden / len(observers[i])
        for j in range(m):
            c_e = one_hot(j)
            c_e_dist = e_dist[j]
            p_vis = np.sum(pw.w_shadow * c_sh * pw.w_evader * c_e)  # (6.2)
            p_tra = np.sum(pw.w_nfz * c_nfz * pw.w_pursuer * c_p)  # (6.3)
            p_prox = np.sum(pw.w_prox * (c_e_dist + c_e) * c_p)  # (6.4)
            p_c = np.sum(pw.w_center * c_centre * c_p)  # (6.5)
            A[i, j] = -p_tra - p_vis + p_prox + p_c  # (6.6)
            e_vis = np.sum(ew.e_shadow * c_sh * ew.e_evader * c_e)  # (6.12)
            e_tra = np.sum(ew.e_ground * c_ground * ew.e_evader * c_e)  # (6.13)
            e_prox = np.sum(ew.e_prox * (c_e_dist + c_e) * c_p)  # (6.14)
            e_c = np.sum(ew.e_center * c_centre_e * c_e)  # (6.15)
            B[i, j] = -e_tra + e_vis - e_prox + e_c + np.sum(ew.e_stealth * c_stealth * c_e)
    return A, B


def team_matrix_loop(game: BoardGame, w: PursuerWeights) -> np.ndarray:
    """Eq. (6.7–6.11) literally, cell sums over one-hot maps, from ``game``'s per-cell
    maps (for tests)."""
    m = game.board.m
    T = np.empty((m, m, m))
    eye = np.eye(m)
    for i1 in range(m):
        for i2 in range(m):
            cp = eye[i1] + eye[i2]
            for j in range(m):
                ce = eye[j]
                tra = np.sum(cp * w.w_nfz * game.nfz * w.w_pursuer)  # (6.8)
                vis = np.sum(w.w_shadow * game.shadow[i1] * game.shadow[i2] * w.w_evader * ce)
                prox = np.sum(cp * w.w_prox * (game.proximity[:, j] + ce))  # (6.10)
                cen = np.sum(cp * w.w_center * game.centre)  # (6.11)
                T[i1, i2, j] = -tra - vis + prox + cen  # (6.7)
    return T
