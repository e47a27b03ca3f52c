"""Build a :class:`~mpctrack.world.world.World` from a formulation, generating what it asks for.

The generator (``[world.generate]``) is reproducible from its seed alone, so a formulation
names one world however many run seeds are swept over it. It makes:

* a road network — a jittered grid of blocks thinned at random, never cutting a bridge
  and never leaving a dead end, until exactly ``crossroads`` nodes have degree ≥ 3 (the
  decision waypoints of thesis 5.4.2; the thesis's simple / medium / complex networks
  differ in how many of them the target meets, Tables 5.1–5.3);
* occluders (domes by default, as in thesis 5.1) beside the roads, never on them, so that
  a road target can slip into a shadow;
* circular no-fly zones kept clear of each other, of the roads and of the UAV starts, so
  that the world "leaves room to turn" (thesis Fig. 5.2).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import networkx as nx
import numpy as np
import shapely

from mpctrack.problem.config import ConfigValueError, FormulationError
from mpctrack.world.geometry import point_segment_distance
from mpctrack.world.world import DiscOccluders, World

if TYPE_CHECKING:
    from mpctrack.problem.schema import Formulation, GenerateConfig


def build_world(form: Formulation) -> World:
    """The formulation's world: explicit shapes plus generated ones."""
    cfg = form.world_cfg
    bounds = np.array(cfg.bounds, dtype=float)
    gen = cfg.generate
    rng = np.random.default_rng(np.random.SeedSequence([gen.seed if gen else 0, 0x5E1D]))

    # roads
    if cfg.roads is not None:
        pos = np.array(cfg.roads.nodes, dtype=float)
        edges = [tuple(e) for e in cfg.roads.edges]
    elif gen is not None and gen.crossroads > 0:
        try:
            pos, edges = generate_roads(rng, bounds, gen)
        except ConfigValueError as err:
            raise FormulationError(form.path, f"world.generate.{err.field}", err.reason) from None
    else:
        pos, edges = np.zeros((0, 2)), []
    roads = None
    if len(edges):
        roads = nx.Graph()
        for i, p in enumerate(pos):
            roads.add_node(i, pos=(float(p[0]), float(p[1])))
        for a, b in edges:
            roads.add_edge(int(a), int(b), length=float(np.linalg.norm(pos[a] - pos[b])))
    seg_a = np.array([pos[a] for a, _ in edges]).reshape(-1, 2)
    seg_b = np.array([pos[b] for _, b in edges]).reshape(-1, 2)

    # occluders
    kinds: dict[str, list[tuple[float, float, float, float]]] = {"cylinder": [], "dome": []}
    prisms, prism_h = [], []
    for occ in cfg.occluders:
        if occ.kind == "prism":
            prisms.append(shapely.Polygon(occ.vertices))
            prism_h.append(occ.height)
        else:
            kinds[occ.kind].append((*occ.center, occ.radius, occ.height))
    if gen is not None and gen.occluders > 0:
        existing = [(x, y, r) for rows in kinds.values() for x, y, r, _ in rows]
        try:
            placed = generate_occluders(rng, bounds, gen, seg_a, seg_b, existing)
        except ConfigValueError as err:
            raise FormulationError(form.path, f"world.generate.{err.field}", err.reason) from None
        kinds[gen.occluder_kind].extend(placed)

    # no-fly zones
    circles = [(*z.center, z.radius) for z in cfg.nfz if z.kind == "circle"]
    polygons = tuple(shapely.Polygon(z.vertices) for z in cfg.nfz if z.kind == "polygon")
    if gen is not None and gen.nfz > 0:
        starts = np.array([u.position for u in form.uavs], dtype=float)
        try:
            circles.extend(generate_nfz(rng, bounds, gen, seg_a, seg_b, starts, circles))
        except ConfigValueError as err:
            raise FormulationError(form.path, f"world.generate.{err.field}", err.reason) from None

    def discs(rows: list[tuple[float, float, float, float]]) -> DiscOccluders:
        arr = np.array(rows, dtype=float).reshape(-1, 4)
        return DiscOccluders(arr[:, :2].copy(), arr[:, 2].copy(), arr[:, 3].copy())

    nfz = np.array(circles, dtype=float).reshape(-1, 3)
    return World(
        bounds=bounds,
        nfz_margin=cfg.nfz_margin,
        nfz_centers=nfz[:, :2].copy(),
        nfz_radii=nfz[:, 2].copy(),
        nfz_polygons=polygons,
        cylinders=discs(kinds["cylinder"]),
        domes=discs(kinds["dome"]),
        prisms=tuple(prisms),
        prism_heights=np.array(prism_h, dtype=float),
        roads=roads,
    )


MAX_GRID_NODES = 40_000  # road grid size limit (memory)
MAX_THINNING = 2_000_000  # (nodes to thin) × edges: about a minute of thinning (time)


def _crossroad_count(g: nx.Graph) -> int:
    return sum(1 for _, d in g.degree() if d >= 3)


def generate_roads(
    rng: np.random.Generator, bounds: np.ndarray, gen: GenerateConfig
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """A connected road graph without dead ends and with exactly ``gen.crossroads`` nodes
    of degree ≥ 3: a jittered grid, thinned one non-bridge edge at a time."""
    x0, y0, x1, y1 = bounds
    s = gen.road_spacing
    cols, rows = float((x1 - x0) // s + 1), float((y1 - y0) // s + 1)  # inf if s is tiny
    if cols < 2 or rows < 2:
        raise ConfigValueError("road_spacing", "larger than the world: no block fits")
    # each thinning step scans every edge for bridges: bound the work before building
    work = (cols * rows - gen.crossroads) * (2 * cols * rows - cols - rows)
    if not (cols * rows <= MAX_GRID_NODES and work <= MAX_THINNING):
        raise ConfigValueError("road_spacing", f"a {cols:.3g}×{rows:.3g} grid thinned to "
                                               f"{gen.crossroads} crossroads is too large to "
                                               "generate: use a larger road_spacing, smaller "
                                               "bounds or more crossroads")
    nx_, ny_ = int(cols), int(rows)
    g = nx.grid_2d_graph(nx_, ny_)
    available = _crossroad_count(g)
    if gen.crossroads > available:
        raise ConfigValueError("crossroads", f"{gen.crossroads} asked, but a {nx_}×{ny_} grid of "
                                             f"{s:g} m blocks has only {available}")
    ox = x0 + (x1 - x0 - (nx_ - 1) * s) / 2
    oy = y0 + (y1 - y0 - (ny_ - 1) * s) / 2
    for _ in range(100_000):
        excess = _crossroad_count(g) - gen.crossroads
        if excess <= 0:
            break
        bridges = {frozenset(e) for e in nx.bridges(g)}
        best: dict[int, list[tuple]] = {0: [], 1: [], 2: []}
        for u, v in g.edges():
            du, dv = g.degree(u), g.degree(v)
            if du < 3 or dv < 3 or frozenset((u, v)) in bridges:
                continue
            drop = (du == 3) + (dv == 3)
            if drop <= excess:
                best[drop].append((u, v))
        # the largest drop that does not overshoot, chosen at random
        pool = best[min(excess, 2)] or best[1] or best[0]
        if pool:
            u, v = pool[int(rng.integers(len(pool)))]
            g.remove_edge(u, v)
            continue
        # no such edge left: cut a road into a dead end and remove the dead-end chain
        if not _cut_chain(g, rng, gen.crossroads, bridges):
            raise ConfigValueError("crossroads", "cannot thin the grid to that many crossroads "
                                                 "without dead ends")
    g.remove_nodes_from([n for n in list(g.nodes) if g.degree(n) == 0])
    nodes = sorted(g.nodes)
    index = {n: i for i, n in enumerate(nodes)}
    jitter = gen.road_jitter * s
    pos = np.array([(ox + i * s, oy + j * s) for i, j in nodes], dtype=float)
    pos += rng.uniform(-jitter, jitter, size=pos.shape)
    pos[:, 0] = np.clip(pos[:, 0], x0, x1)
    pos[:, 1] = np.clip(pos[:, 1], y0, y1)
    edges = sorted((min(index[u], index[v]), max(index[u], index[v])) for u, v in g.edges())
    return pos, edges


def _prune_dead_ends(g: nx.Graph) -> None:
    leaves = [n for n in g.nodes if g.degree(n) <= 1]
    while leaves:
        g.remove_nodes_from(leaves)
        leaves = [n for n in g.nodes if g.degree(n) <= 1]


def _cut_chain(g: nx.Graph, rng: np.random.Generator, target: int, bridges: set) -> bool:
    """Remove one non-bridge edge next to a degree-2 node and prune the dead-end chain it
    leaves, if that keeps at least ``target`` crossroads (tries a few at random)."""
    cands = [(u, v) for u, v in g.edges() if frozenset((u, v)) not in bridges
             and min(g.degree(u), g.degree(v)) == 2]
    for k in rng.permutation(len(cands))[:40]:
        trial = g.copy()
        trial.remove_edge(*cands[int(k)])
        _prune_dead_ends(trial)
        if trial.number_of_nodes() and nx.is_connected(trial) and \
                _crossroad_count(trial) >= target:
            g.clear()
            g.update(trial)
            return True
    return False


def generate_occluders(
    rng: np.random.Generator, bounds: np.ndarray, gen: GenerateConfig,
    seg_a: np.ndarray, seg_b: np.ndarray, existing: list[tuple[float, float, float]],
) -> list[tuple[float, float, float, float]]:
    """``gen.occluders`` non-overlapping disc occluders ``(x, y, R, H)`` beside the roads."""
    x0, y0, x1, y1 = bounds
    placed: list[tuple[float, float, float, float]] = []
    circles = list(existing)
    lengths = np.linalg.norm(seg_b - seg_a, axis=1)
    off_lo, off_hi = gen.occluder_offset
    for _ in range(gen.occluders):
        for _attempt in range(500):
            r = rng.uniform(*gen.occluder_radius)
            h = rng.uniform(*gen.occluder_height)
            if len(lengths):
                k = rng.choice(len(lengths), p=lengths / lengths.sum())
                t = rng.uniform(0.1, 0.9)
                a, b = seg_a[k], seg_b[k]
                normal = np.array([-(b - a)[1], (b - a)[0]]) / lengths[k]
                side = 1.0 if rng.random() < 0.5 else -1.0
                c = a + t * (b - a) + side * normal * (rng.uniform(off_lo, off_hi) + r)
                if np.min(point_segment_distance(c, seg_a, seg_b)) < r + off_lo:
                    continue
            else:
                if 2 * r > min(x1 - x0, y1 - y0):
                    continue  # does not fit in the world
                c = rng.uniform([x0 + r, y0 + r], [x1 - r, y1 - r])
            if not (x0 + r <= c[0] <= x1 - r and y0 + r <= c[1] <= y1 - r):
                continue
            if any(np.hypot(c[0] - x, c[1] - y) < r + rr + 2.0 for x, y, rr in circles):
                continue
            placed.append((float(c[0]), float(c[1]), float(r), float(h)))
            circles.append((float(c[0]), float(c[1]), float(r)))
            break
        else:
            raise ConfigValueError("occluders", f"placed only {len(placed)} of {gen.occluders}: "
                                                "the world is too crowded")
    return placed


def generate_nfz(
    rng: np.random.Generator, bounds: np.ndarray, gen: GenerateConfig,
    seg_a: np.ndarray, seg_b: np.ndarray, starts: np.ndarray,
    existing: list[tuple[float, float, float]],
) -> list[tuple[float, float, float]]:
    """``gen.nfz`` circular NFZs ``(x, y, R)`` at least ``nfz_gap`` from each other, the
    roads and the UAV starts."""
    x0, y0, x1, y1 = bounds
    out: list[tuple[float, float, float]] = []
    gap = gen.nfz_gap
    for _ in range(gen.nfz):
        for _attempt in range(2000):
            r = rng.uniform(*gen.nfz_radius)
            if 2 * r > min(x1 - x0, y1 - y0):
                continue  # does not fit in the world
            c = rng.uniform([x0 + r, y0 + r], [x1 - r, y1 - r])
            if len(seg_a) and np.min(point_segment_distance(c, seg_a, seg_b)) < r + gap:
                continue
            if len(starts) and np.min(np.linalg.norm(starts - c, axis=1)) < r + gap:
                continue
            if any(np.hypot(c[0] - x, c[1] - y) < r + rr + gap for x, y, rr in existing + out):
                continue
            out.append((float(c[0]), float(c[1]), float(r)))
            break
        else:
            raise ConfigValueError("nfz", f"placed only {len(out)} of {gen.nfz} NFZs: "
                                          "the world is too crowded for nfz_gap")
    return out
