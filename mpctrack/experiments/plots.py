"""Matplotlib figures (Agg backend: files only, no screen needed).

:func:`trajectory` draws one run like thesis Fig. 4.9: the whole world (its bounds, every
NFZ with its safety blanket, every occluder, roads), the target path, and each UAV path
drawn where the team sees the target and marked with red dots where it does not, with
start (●) and end (■) markers; every kind of thing drawn has a legend entry.

Side by side: every figure function that draws into one axes takes ``ax=`` (and
:func:`visibility_timeline` ``axes=(top, bottom)``) and then draws there instead of making
its own figure; save the figure yourself with :func:`save`::

    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 6))
    plots.trajectory(run_a, ax=left)
    plots.trajectory(run_b, ax=right)
    plots.save(fig, "a-vs-b.png")
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Polygon, Rectangle  # noqa: E402

from mpctrack.experiments.results import write_atomic  # noqa: E402
from mpctrack.world.world import World  # noqa: E402

UAV_COLOURS = ("tab:blue", "tab:green", "tab:purple", "tab:orange")


def draw_world(ax: Any, world: World) -> list[Any]:
    """The world bounds (dashed black), NFZs (red, dashed safety blanket), occluders
    (grey, darker = taller) and roads. Returns legend handles, one per kind drawn."""
    handles: list[Any] = []
    x0, y0, x1, y1 = (float(v) for v in world.bounds)
    if all(np.isfinite([x0, y0, x1, y1])):
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", ec="k",
                               lw=0.8, zorder=1))
        handles.append(Line2D([], [], ls="--", color="k", lw=0.8, label="world bounds"))
    if world.roads is not None:
        pos = world.road_positions()
        for a, b in world.roads.edges():
            ax.plot(*zip(pos[a], pos[b], strict=True), color="0.75", lw=2.5, zorder=1)
        cr = world.crossroads()
        if cr:
            ax.plot(pos[cr, 0], pos[cr, 1], "s", color="0.55", ms=3, zorder=1)
        handles.append(Line2D([], [], color="0.75", lw=2.5, label="road"))
    for c, r in zip(world.nfz_centers, world.nfz_radii, strict=True):
        ax.add_patch(Circle(c, r, color="tab:red", alpha=0.25, zorder=2))
        if world.nfz_margin > 0:
            ax.add_patch(Circle(c, r + world.nfz_margin, fill=False, ls="--", ec="tab:red",
                                lw=0.8, zorder=2))
    for poly in world.nfz_polygons:
        ax.add_patch(Polygon(np.asarray(poly.exterior.coords), color="tab:red", alpha=0.25,
                             zorder=2))
        if world.nfz_margin > 0:
            blanket = poly.buffer(world.nfz_margin)
            ax.add_patch(Polygon(np.asarray(blanket.exterior.coords), fill=False, ls="--",
                                 ec="tab:red", lw=0.8, zorder=2))
    if len(world.nfz_radii) or len(world.nfz_polygons):
        handles.append(Patch(color="tab:red", alpha=0.25, label="no-fly zone"))
        if world.nfz_margin > 0:
            handles.append(Line2D([], [], ls="--", color="tab:red", lw=0.8,
                                  label=f"NFZ safety margin ({world.nfz_margin:g} m)"))
    hmax = max([1.0, *world.cylinders.heights, *world.domes.heights, *world.prism_heights])
    for occ in (world.cylinders, world.domes):
        for c, r, h in zip(occ.centers, occ.radii, occ.heights, strict=True):
            ax.add_patch(Circle(c, r, color=str(0.65 - 0.4 * h / hmax), zorder=3))
    for poly, h in zip(world.prisms, world.prism_heights, strict=True):
        ax.add_patch(Polygon(np.asarray(poly.exterior.coords), color=str(0.65 - 0.4 * h / hmax),
                             zorder=3))
    if world.n_occluders:
        handles.append(Patch(color="0.45", label="occluder (darker = taller)"))
    return handles


def world_extent(world: World) -> np.ndarray:
    """``(xmin, ymin, xmax, ymax)`` of the bounds and of every NFZ (with its safety
    blanket) and occluder: what a view must hold to show the whole world."""
    boxes = [np.asarray(world.bounds, dtype=float)]
    margin = world.nfz_margin
    for c, r in zip(world.nfz_centers, world.nfz_radii, strict=True):
        boxes.append(np.array([c[0] - r - margin, c[1] - r - margin, c[0] + r + margin,
                               c[1] + r + margin]))
    boxes += [np.asarray(p.buffer(margin).bounds) for p in world.nfz_polygons]
    for occ in (world.cylinders, world.domes):
        for c, r in zip(occ.centers, occ.radii, strict=True):
            boxes.append(np.array([c[0] - r, c[1] - r, c[0] + r, c[1] + r]))
    boxes += [np.asarray(p.bounds) for p in world.prisms]
    b = np.array([x for x in boxes if np.all(np.isfinite(x))])
    return np.array([b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()])


def fit_view(ax: Any, log: Any, world: World | None = None) -> None:
    """Equal-aspect axes framing every UAV and target position of a log and, given the
    world, its bounds and every NFZ and occluder."""
    allxy = np.concatenate([log.uav[:, :, :2].reshape(-1, 2), log.target[:, :2]])
    lo, hi = allxy.min(axis=0), allxy.max(axis=0)
    if world is not None:
        ext = world_extent(world)
        lo, hi = np.minimum(lo, ext[:2]), np.maximum(hi, ext[2:])
    pad = 0.03 * max(hi - lo) + 10
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")


def trajectory(result: Any, path: str | Path | None = None, ax: Any = None,
               title: str | None = None, legend: str = "right") -> Any:
    """Figure of one run (thesis Fig. 4.9 style), the whole world in view; saved to
    ``path`` if given. With ``ax=`` it draws into that axes (side-by-side figures, see the
    module docstring) and the caller saves the figure. Returns the axes.

    ``legend``: ``"right"`` beside the axes (outside the data area), ``"none"`` none drawn
    (the entries are kept for :func:`legend_handles`, for one figure legend of several
    panels, :func:`figure_legend`)."""
    log, world = result.log, result.formulation.world
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7, 7))
    handles = draw_world(ax, world)
    ax.plot(log.target[:, 0], log.target[:, 1], color="k", lw=1.2, zorder=4)
    handles.append(Line2D([], [], color="k", lw=1.2, label="target"))
    team = log.team_visible
    for i in range(log.uav.shape[1]):
        xy = log.uav[:, i, :2]
        seen = np.where(team[:, None], xy, np.nan)
        colour = UAV_COLOURS[i % 4]
        ax.plot(seen[:, 0], seen[:, 1], color=colour, lw=1.0, zorder=5)
        handles.append(Line2D([], [], color=colour, lw=1.0,
                              label=f"UAV {i + 1} (target seen)"))
        lost = xy[~team]
        if len(lost):
            step = max(1, len(lost) // 400)
            ax.plot(lost[::step, 0], lost[::step, 1], ".", color="tab:red", ms=3, zorder=6)
    if (~team).any():
        handles.append(Line2D([], [], ls="", marker=".", color="tab:red", ms=6,
                              label="target not seen"))
    # start ● and end ■ of every path
    paths = [(log.target[:, :2], "k")] + [(log.uav[:, i, :2], UAV_COLOURS[i % 4])
                                          for i in range(log.uav.shape[1])]
    for xy, colour in paths:
        ax.plot(*xy[0], "o", color=colour, mec="white", mew=0.8, ms=7, zorder=7)
        ax.plot(*xy[-1], "s", color=colour, mec="white", mew=0.8, ms=7, zorder=7)
    handles += [Line2D([], [], ls="", marker="o", color="0.3", ms=7, label="start"),
                Line2D([], [], ls="", marker="s", color="0.3", ms=7, label="end")]
    m = result.metrics
    ax.set_title(title or f"{result.formulation.name} · {result.planner.name} · seed "
                          f"{result.seed}\nτ_vis {100 * m['visibility_ratio']:.1f}%  score "
                          f"{m['score']:.1f}  NFZ incursions {m['nfz_incursions']}", fontsize=9)
    fit_view(ax, log, world)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax._mpctrack_handles = {h.get_label(): h for h in handles}  # for legend_handles
    if legend == "right":  # beside the world, outside the data area
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7,
                  borderaxespad=0.0)
    if own and path is not None:
        save(fig, path)
    return ax


def legend_handles(ax: Any) -> dict[str, Any]:
    """The legend entries of an axes, label → handle: those :func:`trajectory` drew (also
    with ``legend="none"``) and the labelled artists."""
    found = dict(getattr(ax, "_mpctrack_handles", {}))
    hs, labels = ax.get_legend_handles_labels()
    found.update(zip(labels, hs, strict=True))
    return found


def figure_legend(fig: Any, handles: dict[str, Any], ncols: int = 4) -> Any:
    """One legend for a figure of several panels, below them, outside every axes (the
    figure must use ``layout="constrained"``, which makes room for it)."""
    if not handles:
        return None
    return fig.legend(list(handles.values()), list(handles), loc="outside lower center",
                      ncols=min(ncols, len(handles)), fontsize=8, frameon=False)


def save(fig: Any, path: str | Path) -> Path:
    """Save a figure atomically as PNG and close it."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(p, buf.getvalue())
    return p


def visibility_timeline(result: Any, path: str | Path | None = None,
                        axes: tuple[Any, Any] | None = None) -> Any:
    """Cumulative visibility ratio and UAV–target distance over time (thesis Fig. 4.10).
    ``axes=(top, bottom)`` draws into two existing axes (side-by-side figures); otherwise
    a new figure, saved to ``path`` if given (returns the path, else the figure)."""
    log = result.log
    if axes is None:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True,
                                     layout="constrained")
    else:
        fig, (a1, a2) = None, axes
    k = np.arange(1, len(log.t) + 1)
    a1.plot(log.t, 100 * np.cumsum(log.team_visible) / k, color="tab:blue",
            label="τ_vis so far")
    a1.fill_between(log.t, 0, 100 * log.team_visible.astype(float), step="post",
                    color="tab:blue", alpha=0.15, label="target seen")
    a1.set_ylim(0, 105)
    a1.set_ylabel("τ_vis (%)")
    a1.set_xlabel("t (s)")
    a1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)
    for i in range(log.uav.shape[1]):
        d = np.linalg.norm(log.uav[:, i, :2] - log.target[:, :2], axis=1)
        a2.plot(log.t, d, color=UAV_COLOURS[i % 4], lw=1, label=f"UAV {i + 1}")
    a2.set_ylabel("ρ, ground distance (m)")
    a2.set_xlabel("t (s)")
    a2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)
    a1.set_title(f"{result.formulation.name} · {result.planner.name} · seed {result.seed}",
                 fontsize=9)
    if fig is None:
        return axes
    if path is not None:
        return save(fig, path)
    return fig


def axis_label(metric: str) -> tuple[str, float]:
    """An axis label naming the quantity and its unit, and the factor a value is drawn
    with (a visibility ratio in %)."""
    from mpctrack.experiments.report import METRICS

    if metric == "visibility_ratio":
        return "τ_vis (%)", 100.0
    label = METRICS.get(metric, (metric.replace("_", " "),))[0]
    if "(" not in label:
        label += " (dimensionless)" if metric.startswith("score") or "flags" in metric \
            else ""
    return label, 1.0


def score_vs_decision_time(records: list[dict[str, Any]], path: str | Path,
                           metric: str = "score") -> Path:
    """Each planner's mean ``metric`` (± 95% Student-t CI over seeds, clipped to the
    metric's range; no bar with one seed) against its median decision time — what a solver
    comparison wants to see. One panel per formulation, duration and formulation version:
    runs that differ in either are never pooled into one point. One legend for all panels
    (a planner keeps its colour and marker in every panel), below them."""
    from mpctrack.experiments.report import METRIC_RANGE, mean_ci
    from mpctrack.experiments.results import group

    by_form = group(records, "formulation", "duration_s", "formulation_hash")
    several = {f for f, _, _ in by_form if sum(k[0] == f for k in by_form) > 1}
    n = max(1, len(by_form))
    cols = min(2, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 4.2 * rows + 1.2),
                             squeeze=False, layout="constrained")
    colours = plt.get_cmap("tab20").colors
    markers = "osD^v<>P*X"
    planners = sorted({str(r.get("planner")) for r in records})
    style = {p: (colours[j % len(colours)], markers[j % len(markers)])
             for j, p in enumerate(planners)}
    label, scale = axis_label(metric)
    handles: dict[str, Any] = {}
    for ax, ((form, duration, digest), recs) in zip(
            axes.ravel(), sorted(by_form.items(), key=lambda kv: str(kv[0])), strict=False):
        for (planner,), prs in sorted(group(recs, "planner").items()):
            y, yh, _ = mean_ci(r["metrics"].get(metric) for r in prs)
            x, xh, _ = mean_ci(r["metrics"].get("decision_ms_median") for r in prs)
            yh = 0.0 if np.isnan(yh) else yh
            lo, hi = METRIC_RANGE.get(metric, (None, None))  # the interval, clipped
            below = yh if lo is None else max(0.0, min(yh, y - lo))
            above = yh if hi is None else max(0.0, min(yh, hi - y))
            colour, marker = style[str(planner)]
            handles[str(planner)] = ax.errorbar(
                [max(x, 1e-3)], [scale * y], yerr=[[scale * below], [scale * above]],
                fmt=marker, color=colour, capsize=3, label=planner)
        ax.set_xscale("log")
        plain = matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}")
        ax.xaxis.set_major_formatter(plain)  # tick labels at every decade ...
        ax.xaxis.set_minor_locator(matplotlib.ticker.LogLocator(subs=(2.0, 5.0)))
        ax.xaxis.set_minor_formatter(plain)  # ... and at 2 and 5 between them
        ax.tick_params(axis="x", which="minor", labelsize=7)
        ax.set_xlabel("median decision time (ms)")
        ax.set_ylabel(f"{label}, mean ± 95 % CI")
        title = form + (f" · {duration:g} s" if isinstance(duration, int | float) else "")
        ax.set_title(title + (f" · {str(digest)[:8]}" if form in several else ""), fontsize=9)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    figure_legend(fig, handles, ncols=4)
    return save(fig, path)


def animate(result: Any, path: str | Path, frames: int = 150, fps: int = 15) -> Path:
    """A GIF of one run: the world, the paths so far, UAVs and target moving."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    log, world = result.log, result.formulation.world
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_world(ax, world)
    fit_view(ax, log, world)
    n_uav = log.uav.shape[1]
    tpath, = ax.plot([], [], "k-", lw=1)
    tdot, = ax.plot([], [], "ko", ms=5)
    upaths = [ax.plot([], [], "-", color=UAV_COLOURS[i % 4], lw=1)[0] for i in range(n_uav)]
    udots = [ax.plot([], [], "^", color=UAV_COLOURS[i % 4], ms=7)[0] for i in range(n_uav)]
    title = ax.set_title("", fontsize=9)
    idx = np.linspace(1, len(log.t) - 1, min(frames, len(log.t) - 1)).astype(int)

    def frame(k: int) -> list[Any]:
        tpath.set_data(log.target[:k, 0], log.target[:k, 1])
        tdot.set_data([log.target[k, 0]], [log.target[k, 1]])
        for i in range(n_uav):
            upaths[i].set_data(log.uav[:k, i, 0], log.uav[:k, i, 1])
            udots[i].set_data([log.uav[k, i, 0]], [log.uav[k, i, 1]])
            udots[i].set_color(UAV_COLOURS[i % 4] if log.visible[k, i] else "tab:red")
        title.set_text(f"t = {log.t[k]:.0f} s  τ_vis so far "
                       f"{100 * log.team_visible[:k + 1].mean():.0f}%")
        return [tpath, tdot, *upaths, *udots, title]

    anim = FuncAnimation(fig, frame, frames=idx, blit=False)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp.gif")
    anim.save(tmp, writer=PillowWriter(fps=fps))
    plt.close(fig)
    tmp.replace(p)
    return p
