"""Thesis chapter 6 result tables: board games against a utility-maximising evader.

* ``table-6.1`` — low obstacle density (Table 6.1, Fig. 6.17);
* ``table-6.2`` — high obstacle density (Table 6.2, Fig. 6.18);
* ``table-6.3`` — medium density, the first series of 6.9.2 (Fig. 6.15; the thesis gives
  it in the text, not as a table);
* ``table-6.4`` — two pursuers (6.9.3, Fig. 6.19) against one on the same map.

Each table has the thesis's columns, the random-arcs test case, and columns beyond the
thesis: the mixed Nash equilibrium of the strategically equivalent zero-sum game (sampled,
and played as the best response to the evader's mix) and, for one pursuer, the local
alpha-beta minimax of 6.5.2. Each single-pursuer table has a second row, a variant where
the rules can be told apart (``ch6-*-tall``: buildings at 0.5–0.75 of the flight altitude,
an evader that keeps its goal until reached or seen), with the ranking of every column
decided by paired tests, and the Nash cells' fallback shares. The thesis's numbers are
those of its Paparazzi simulations, whose arenas, airframe and weights it does not give;
ours come from the ``ch6-*`` formulations (every choice commented there). The ``figures``
hook draws a payoff landscape like Fig. 6.16.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from mpctrack.reproduce.game_solvers import derive_games
from mpctrack.reproduce.spec import Cell, Samples, TableSpec, register_table
from mpctrack.reproduce.stats import Verdict, paired_verdict, weakest

METRICS = ("visibility_ratio", "vis_loss_s")
VIS = "visibility_ratio"
# quick: a first look, not a result (1 seed of 60 s, the thesis's row: no verdicts)
QUICK = dict(seeds=10, quick_seeds=1, quick_duration=60.0)
SINGLE_COLUMNS = ("Nash", "Minimax", "Utility max", "Random (test case)", "Nash (mixed)",
                  "Nash (mixed, BR)", "Local minimax")
SINGLE_PLANNERS = dict(zip(SINGLE_COLUMNS, ("nash", "minimax", "utility", "random", "mixed",
                                            "mixed-br", "local-minimax"), strict=True))
GAME_RULES = ("Nash", "Minimax", "Utility max")
VARIANT = "tall buildings, committed evader"  # the second row of each single-pursuer table
Check = Callable[[Samples], tuple[str, Verdict]]


def _thesis(vis: float | None, loss: float | None) -> dict[str, float]:
    out = {}
    if vis is not None:
        out["visibility_ratio"] = vis
    if loss is not None:
        out["vis_loss_s"] = loss
    return out


def _above_random(row: str, col: str) -> Check:
    def check(samples: Samples) -> tuple[str, Verdict]:
        a, r = samples[(row, col)][VIS], samples[(row, "Random (test case)")][VIS]
        return f"{row}: {col} sees the evader more than the random test case ({a:.1%} vs " \
               f"{r:.1%})", samples.paired((row, col), (row, "Random (test case)"), VIS,
                                           "higher")
    return check


def _best(row: str, col: str, among: tuple[str, ...]) -> Check:
    """``col`` beats each other column of ``among`` (paired; the deciding comparison, the
    weakest or a reversed one, is printed)."""
    def check(samples: Samples) -> tuple[str, Verdict]:
        vals = {c: samples[(row, c)][VIS] for c in among}
        vs = {c: samples.paired((row, col), (row, c), VIS, "higher") for c in among if c != col}
        worst = weakest(list(vs.values()))
        against = next(c for c, v in vs.items() if v is worst)
        text = ", ".join(f"{c} {v:.1%}" for c, v in vals.items())
        return f"{row}: thesis, {col} is the best of {', '.join(among)} ({text}; deciding " \
               f"pair: {col} vs {against})", worst
    return check


def ranking(samples: Samples, row: str, columns: tuple[str, ...]) -> str:
    """The columns of ``row`` by mean visibility, each step decided by a paired test
    (">" significant at 5 %, "≈" not significant at this number of seeds)."""
    vals = sorted(((c, samples[(row, c)][VIS]) for c in columns), key=lambda cv: -cv[1])
    parts = [f"{vals[0][0]} {vals[0][1]:.1%}"]
    verdicts = []
    for (a, _), (b, vb) in zip(vals, vals[1:], strict=False):
        v = samples.paired((row, a), (row, b), VIS, "higher")
        verdicts.append(v)
        if not v.decided:
            parts.append(f"· {b} {vb:.1%}")
            continue
        sign = ">" if v.symbol == "✔" else "≈" if v.symbol == "≈" else "<"
        parts.append(f"{sign} {b} {vb:.1%} (p {v.p:.2g})")
    if any(not v.decided for v in verdicts):
        n = min(v.n for v in verdicts)
        return f"Ranking by means, {row} (too small to decide, n = {n}): " + " ".join(parts)
    return f"Ranking, {row}: " + " ".join(parts)


def fallback_shares(spec: TableSpec, statuses: Callable[[tuple[str, str]], Mapping[str, int]]
                    ) -> str:
    """Each Nash cell's share of game decisions that found no pure equilibrium and fell
    back to the least-regret profile: statuses ``nash-fallback-*`` over all ``nash*`` game
    plays, summed over the cell's seeds (``statuses(key)``)."""
    out = []
    for key, cell in spec.cells.items():
        if cell.planner != "nash":
            continue
        st = statuses(key)
        plays = sum(v for k, v in st.items() if k.startswith("nash"))
        fb = sum(v for k, v in st.items() if k.startswith("nash-fallback"))
        if plays:
            out.append(f"{key[0]} / {key[1]}: {fb / plays:.0%} of {plays}")
    return ("- Nash fallback share (game decisions with no pure equilibrium found, played "
            "as the least-regret profile): " + "; ".join(out)) if out else ""


def _beats(row: str, col: str, thesis_col: str, thesis: float, among: tuple[str, ...]
           ) -> list[Check]:
    """Issue 16 item 9: ``col`` (a rule of ours) sees the evader more than the thesis's
    best figure ``thesis`` (each seed against that one number, a one-sample t-test: the
    thesis gives no per-run data) and more than each of our columns ``among`` (paired)."""
    def vs_thesis(samples: Samples) -> tuple[str, Verdict]:
        ours = samples.values((row, col), VIS)
        mean = samples[(row, col)][VIS]
        return f"{row}: {col} sees the evader more than the thesis's best ({thesis_col} " \
               f"{thesis:.0%}; ours {mean:.1%}; each seed against the thesis's figure)", \
            paired_verdict(ours, [thesis] * len(ours), "higher")

    def vs_ours(samples: Samples) -> tuple[str, Verdict]:
        vs = {c: samples.paired((row, col), (row, c), VIS, "higher") for c in among}
        worst = weakest(list(vs.values()))
        against = next(c for c, v in vs.items() if v is worst)
        text = ", ".join(f"{c} {samples[(row, c)][VIS]:.1%}" for c in (col, *among))
        return f"{row}: {col} beats every other rule of this row ({text}; deciding pair: " \
               f"{col} vs {against})", worst
    return [vs_thesis, vs_ours]


def _single_table(name: str, title: str, ref: str, formulation: str, row: str,
                  thesis: Mapping[str, dict[str, float]], best: str,
                  extra: Mapping[str, Cell] | None = None, extra_checks: tuple[Check, ...] = (),
                  extra_note: str = "") -> TableSpec:
    """``extra``: columns of ours beyond SINGLE_COLUMNS, first row only (their own
    formulations extending ``formulation``), with ``extra_checks`` and ``extra_note``."""
    variant = f"{formulation}-tall"
    rows = (row, VARIANT)
    extra = dict(extra or {})
    columns = SINGLE_COLUMNS + tuple(extra)
    cells = {(row, col): Cell(formulation, SINGLE_PLANNERS[col], thesis.get(col, {}))
             for col in SINGLE_COLUMNS}
    cells |= {(row, col): cell for col, cell in extra.items()}
    cells |= {(VARIANT, col): Cell(variant, SINGLE_PLANNERS[col]) for col in SINGLE_COLUMNS}
    checks = [_above_random(r, c) for r in rows for c in GAME_RULES] + \
        [_best(r, best, GAME_RULES) for r in rows] + list(extra_checks)

    games = derive_games(formulation, QUICK["quick_duration"])

    def derive(samples: Samples) -> str:
        lines = [f"- {ranking(samples, r, columns if r == row else SINGLE_COLUMNS)}"
                 for r in rows]
        return "\n".join([*lines, fallback_shares(spec, samples.statuses), "",
                          games(samples)])

    spec = TableSpec(
        name=name, title=title, thesis_ref=ref, metrics=METRICS, rows=rows,
        columns=columns, cells=cells, checks=tuple(checks), derive=derive,
        figures=lambda out, quick: [landscape(formulation, Path(out) /
                                              f"{name}-landscape.png", quick)],
        quick_rows=(row,),
        notes=("Board of 10 × 10 cells of 5 m (6.9.2), a strategy realised as an orbit of "
               "1.25 ρ_min about its cell; the evader maximises its own payoff (6.9.1). "
               "Nash: tabu search for a pure equilibrium, else the least-regret profile "
               "(its share is printed below the table). Nash (mixed): the mixed "
               "equilibrium of the strategically equivalent zero-sum game A − v(j) "
               "(the evader's own cell terms v), sampled; Nash (mixed, BR): the best "
               "response to the evader's equilibrium mix. Mixed and local minimax are "
               f"beyond the thesis's table, and so is the row *{VARIANT}* (`{variant}`: "
               "buildings of 20–30 m, 0.5–0.75 of the flight altitude, and an evader that "
               "keeps its goal until reached or seen), where the rules can be told apart."
               + extra_note),
        **QUICK)
    return register_table(spec)


_single_table(
    "table-6.1", "Visibility ratios, low obstacle density", "6.9.2, Table 6.1 (Fig. 6.17)",
    "ch6-light", "low density",
    {"Nash": _thesis(0.96, 15), "Minimax": _thesis(0.93, 30), "Utility max": _thesis(0.92, 32),
     "Random (test case)": _thesis(0.83, 66)}, "Nash")

GUARD = "Escape guard (ours)"  # issue 16 item 9: planners/board_guard.py
_single_table(
    "table-6.2", "Visibility ratios, high obstacle density", "6.9.2, Table 6.2 (Fig. 6.18)",
    "ch6-high", "high density",
    {"Nash": _thesis(0.98, 5), "Minimax": _thesis(0.97, 12), "Utility max": _thesis(0.95, 19),
     "Random (test case)": _thesis(0.93, 23)}, "Nash",
    extra={GUARD: Cell("ch6-high-guard", "guard")},
    extra_checks=tuple(_beats("high density", GUARD, "Nash", 0.98,
                              ("Local minimax", "Utility max", "Nash", "Minimax",
                               "Nash (mixed)", "Nash (mixed, BR)"))),
    extra_note=(f" Column *{GUARD}* (`ch6-high-guard` · `guard`, first row only): "
                "`board-guard`, the pursuer's best worst case over the cells the evader can "
                "reach in one king move (6.5.2) of the zero-sum equivalent game A − v(j), "
                "any NFZ-clear cell of an 18 × 18 board of 5 m, keeping its orbit unless "
                "another is better by 2, routed over cells that see the evader where it can; "
                "beyond the thesis."))

_single_table(
    "table-6.3", "Visibility ratios, medium obstacle density",
    "6.9.2 first series (Fig. 6.15; numbers from the text)", "ch6-medium", "medium density",
    {"Nash": _thesis(0.96, None), "Minimax": _thesis(0.98, 9),
     "Utility max": _thesis(0.92, None)}, "Minimax")


# ----------------------------------------------------------------- two pursuers (6.9.3)

TEAM_COLUMNS = ("Cooperative Nash", "Hierarchical utility max", "Pareto", "Team utility (6.19)",
                "Team Nash (mixed)", "Random arcs (2 UAVs)", "One pursuer (utility max)")
TEAM_CELLS = {
    "Cooperative Nash": Cell("ch6-four-occluders", "coop-nash", _thesis(None, 7)),
    "Hierarchical utility max": Cell("ch6-four-occluders", "hierarchical", _thesis(None, 7)),
    "Pareto": Cell("ch6-four-occluders", "pareto"),
    "Team utility (6.19)": Cell("ch6-four-occluders", "team-utility"),
    "Team Nash (mixed)": Cell("ch6-four-occluders", "team-mixed"),
    "Random arcs (2 UAVs)": Cell("ch6-four-occluders", "random"),
    "One pursuer (utility max)": Cell("ch6-four-occluders-solo", "utility", _thesis(None, 22)),
}
TEAM_ROW = "four occluders"


def _fewer_losses(col: str) -> Check:
    def check(samples: Samples) -> tuple[str, Verdict]:
        one_cell = (TEAM_ROW, "One pursuer (utility max)")
        two, one = samples[(TEAM_ROW, col)]["vis_loss_s"], samples[one_cell]["vis_loss_s"]
        return f"{col} (two pursuers) loses the evader for less time than one pursuer " \
               f"({two:.1f} s vs {one:.1f} s)", samples.paired((TEAM_ROW, col), one_cell,
                                                                "vis_loss_s", "lower")
    return check


def _pareto_lower(samples: Samples) -> tuple[str, Verdict]:
    p = samples[(TEAM_ROW, "Pareto")][VIS]
    others = ("Cooperative Nash", "Hierarchical utility max")
    text = ", ".join(f"{c} {samples[(TEAM_ROW, c)][VIS]:.1%}" for c in others)
    vs = [samples.paired((TEAM_ROW, "Pareto"), (TEAM_ROW, c), VIS, "lower") for c in others]
    return f"thesis: Pareto scores lower ({p:.1%}; {text})", weakest(vs)


register_table(TableSpec(
    name="table-6.4", title="Two pursuers against one, four occluders",
    thesis_ref="6.9.3 (Fig. 6.19; numbers from the text)", metrics=METRICS, rows=(TEAM_ROW,),
    columns=TEAM_COLUMNS, cells={(TEAM_ROW, c): cell for c, cell in TEAM_CELLS.items()},
    checks=(_fewer_losses("Cooperative Nash"), _fewer_losses("Hierarchical utility max"),
            _pareto_lower),
    figures=lambda out, quick: [landscape("ch6-four-occluders",
                                          Path(out) / "table-6.4-landscape.png", quick,
                                          planner="hierarchical")],
    notes=("Team payoff 6.7–6.11 (OR traversability, AND visibility). The one-pursuer "
           "column flies the hierarchical leader's rule alone on the same map (the thesis "
           "does not name its mono-pursuer method)."),
    **QUICK))


# ------------------------------------------------------------ Fig. 6.16 payoff landscape


def landscape_figure(formulation: str, path: Path, quick: bool, planner: str = "utility",
                     seed: int = 0) -> Path:
    """Fig. 6.16 (see :func:`landscape`), its path."""
    return landscape(formulation, path, quick, planner, seed)[0]


def landscape(formulation: str, path: Path, quick: bool, planner: str = "utility",
              seed: int = 0) -> tuple[Path, str]:
    """Fig. 6.16: a snapshot of the pursuer's and the evader's evaluation landscapes over
    the board (100 cells), from the table's own run of ``planner`` on ``formulation``
    (seed 0, the table's duration).

    Left: A[i, j_now], the pursuer's payoff (6.6) of each of its cells against the
    evader's current cell. Right: the evader's payoff (6.16) of each of its cells against
    the pursuer's current position. The snapshot is the first moment after 20 s when the
    evader is hidden (else the end of the run). Every obstacle the view touches is drawn
    whole.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    from mpctrack.dynamics.camera import Camera
    from mpctrack.experiments.plots import draw_world, figure_legend, plt, save
    from mpctrack.games.payoffs import pursuer_matrix
    from mpctrack.interfaces import Context
    from mpctrack.planners.board import BoardModel, _orbit_radius
    from mpctrack.reproduce.runner import figure_run
    from mpctrack.sim.loop import aircraft_of

    res, how = figure_run(path.parent, formulation, planner,
                          QUICK["quick_duration"] if quick else None, seed)
    form = res.formulation
    log = res.log
    late = np.flatnonzero((log.t >= 20.0) & ~log.team_visible)
    k = int(late[0]) if len(late) else len(log.t) - 1
    spec = form.planner_spec("utility" if "utility" in form.planners else planner)
    opts = spec.options
    ctx = Context(form, form.world, aircraft_of(form), tuple(Camera(u.camera) for u in
                                                              form.uavs),
                  np.random.default_rng(0), (0,))
    model = BoardModel(ctx, opts, _orbit_radius(ctx, opts, 0))
    uav, target = log.uav[k], log.target[k, :2]
    game = model.game(target, uav[0, :2])
    board = game.board
    A = pursuer_matrix(game, opts)[:, board.middle]
    E = model.evader_view(game, uav)
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.6), layout="constrained")
    x0, y0, x1, y1 = board.bbox()
    pad = 10.0
    lo = np.minimum([x0, y0], uav[:, :2].min(axis=0)) - pad
    hi = np.maximum([x1, y1], uav[:, :2].max(axis=0)) + pad
    # grow the view to hold whole every occluder and NFZ it touches (none cut at the edge)
    w = form.world
    discs = [(c, r) for occ in (w.cylinders, w.domes) for c, r in zip(occ.centers, occ.radii,
                                                                       strict=True)]
    discs += [(c, r + w.nfz_margin) for c, r in zip(w.nfz_centers, w.nfz_radii, strict=True)]
    grown = True
    while grown:  # until no disc is cut (each pass can only add discs: it ends)
        grown = False
        for c, r in discs:
            c = np.asarray(c, dtype=float)
            if np.all(c + r >= lo) and np.all(c - r <= hi) and (
                    np.any(c - r < lo) or np.any(c + r > hi)):
                lo, hi = np.minimum(lo, c - r - 2), np.maximum(hi, c + r + 2)
                grown = True
    # NFZ cells (pursuer) and ground obstacles (evader) in grey
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.35")
    for ax, values, mask, title, bar in (
            (axes[0], A, game.nfz > 0, "pursuer's payoff vs the evader's cell; grey: NFZ",
             "pursuer payoff P_P (eq. 6.6)"),
            (axes[1], E, game.ground > 0, "evader's payoff vs the pursuer now; grey: ground",
             "evader payoff P_E (eq. 6.16)")):
        shown = np.ma.masked_array(values, mask).reshape(board.ny, board.nx)
        im = ax.imshow(shown, origin="lower", extent=(x0, x1, y0, y1), cmap=cmap, zorder=0)
        fig.colorbar(im, ax=ax, shrink=0.8, label=bar)
        draw_world(ax, form.world)
        for c, r in zip(form.world.cylinders.centers, form.world.cylinders.radii, strict=True):
            ax.add_patch(Circle(c, r, fill=False, ec="white", lw=0.8, zorder=4))
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="k", lw=1.0,
                                   zorder=4))
        ax.plot(*target, "r*", ms=12, zorder=5)
        for u in uav:
            ax.plot(u[0], u[1], "^", color="white", mec="k", ms=9, zorder=5)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(title, fontsize=9)
    figure_legend(fig, {"evader": Line2D([], [], ls="", marker="*", color="r", ms=12),
                        "pursuer": Line2D([], [], ls="", marker="^", color="white", mec="k",
                                          ms=9),
                        "board": Line2D([], [], color="k", lw=1.0),
                        "occluder": Line2D([], [], ls="", marker="o", color="0.45", ms=9)})
    hidden = "hidden" if not log.team_visible[k] else "visible"
    fig.suptitle(f"{formulation}, {planner}, t = {log.t[k]:.0f} s (evader {hidden}): "
                 f"{board.m} cells of {board.cell:g} m (thesis Fig. 6.16)", fontsize=10)
    return save(fig, path), f"Fig. 6.16, payoff landscapes at one moment of {how}."


__all__ = ["landscape", "landscape_figure"]
