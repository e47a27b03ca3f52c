"""Out of the ideal simulator: the flight-test table and a robustness table (ours).

* ``table-4.4.3-flight-test`` — thesis 4.4.3 (Figs. 4.12–4.14): 80 m, 10 m/s, a static
  target, the front-180° camera, in a mean wind of 0 / 3 / 5 / 7 m/s with Dryden
  turbulence (formulations ``ch4-flight-test``, ``ch4-flight-test-w3/-w5/-w7``), every
  chapter-4 planner; the thesis flew the spiral and reports visibility "up to 70 %".
* ``robustness`` — every chapter-4 and chapter-5 planner, NMPC and LTV-MPC included, under
  wind 0 / 3 / 7 m/s with detection noise off and on (``ch4-flight-test-w*[-noisy]``:
  Kalman filter; ``ch5-wind-w*[-noisy]``: particle filter on the road graph). Seeds are
  paired: seed s draws the same gusts and detections whatever the planner, and the same
  target in every condition, so the figure ``robustness-paired`` shows each condition's
  paired difference to calm air without noise (mean and 95 % Student-t interval).

Both run with ``mpctrack reproduce NAME`` (``--quick`` for a first look); the figures are
the trajectories in wind (seed 0) and the paired differences.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.reproduce.spec import Cell, TableSpec, register_table

Means = Mapping[tuple[str, str], Mapping[str, float]]
VIS = "visibility_ratio"

CH4 = (("Spiral (thesis)", "spiral"), ("SpiralIn [Rysdyk 2003]", "spiral-in"),
       ("Two Arcs [Stolle & Rysdyk 2003]", "two-arcs"), ("Circle", "circle"),
       ("Rose loitering [Lee et al. 2003]", "rose"), ("Target aim", "target-aim"),
       ("NMPC, ch. 5 cost with J_f (ours)", "nmpc"), ("LTV-MPC, ch. 5 cost with J_f (ours)", "ltv"))
CH5 = (("ch. 5 greedy + prediction", "greedy-pred"), ("ch. 5 A* + prediction", "astar-pred"),
       ("ch. 5 NMPC + prediction (ours)", "nmpc-pred"),
       ("ch. 5 LTV-MPC + prediction (ours)", "ltv-pred"))
WINDS = (0, 3, 5, 7)
# the flight-test table adds wind-aware variants (the planners' own model knows the wind)
FT_ROWS = CH4 + (("Spiral, L1 wind triangle, known wind (ours)", "spiral-wind"),
                 ("NMPC, known wind in its model (ours)", "nmpc-wind"))


def flight_test_form(w: int, noisy: bool = False) -> str:
    """Name of the flight-test formulation in ``w`` m/s wind."""
    base = "ch4-flight-test" if w == 0 and not noisy else f"ch4-flight-test-w{w}"
    return base + ("-noisy" if noisy else "")


# ------------------------------------------------------------------ flight-test table
FT_COLS = tuple(f"{w} m/s" for w in WINDS)


def _paired(samples: Any, ours: tuple[str, str], theirs: tuple[str, str], metric: str,
            better: str) -> Any:
    """The paired (same-seed) verdict when the table runner offers one, else the means."""
    if hasattr(samples, "paired"):
        return samples.paired(ours, theirs, metric, better)
    a, b = samples[ours][metric], samples[theirs][metric]
    return a > b if better == "higher" else a < b


def costs_visibility(row: str, calm: str, harsh: str) -> Any:
    """Finding: ``row`` sees the target less in condition ``harsh`` than in ``calm``."""
    def check(samples: Any) -> tuple[str, Any]:
        a, b = samples[(row, calm)][VIS], samples[(row, harsh)][VIS]
        return (f"{row}: {harsh} costs visibility against {calm} ({b:.1%} vs {a:.1%})",
                _paired(samples, (row, calm), (row, harsh), VIS, "higher"))
    return check


def _spiral_near_70(means: Means) -> tuple[str, bool]:
    vals = [means[(CH4[0][0], c)][VIS] for c in FT_COLS[1:]]
    best = max(vals)
    return (f"the spiral in 3-7 m/s wind reaches 'up to 70 %' (best {best:.1%}, range "
            f"{min(vals):.1%}-{best:.1%}; held if the best lies in 60-80 %)", 0.6 <= best <= 0.8)


def knowing_helps(aware: str, unaware: str, col: str) -> Any:
    """Finding (ours): the wind-aware variant ``aware`` sees more than ``unaware``."""
    def check(samples: Any) -> tuple[str, Any]:
        a, b = samples[(aware, col)][VIS], samples[(unaware, col)][VIS]
        return (f"at {col}, {aware} sees more than {unaware} ({a:.1%} vs {b:.1%})",
                _paired(samples, (aware, col), (unaware, col), VIS, "higher"))
    return check


def _no_incursion(means: Means) -> tuple[str, bool]:
    worst = max(means[key].get("nfz_incursions", 0.0) for key in list(means))
    return f"no NFZ incursion in any cell (most: {worst:g})", worst == 0


FT_QUICK = 100.0  # s, --quick
FT_QUICK_COLS = (FT_COLS[0], FT_COLS[-1])  # calm and 7 m/s
# --quick leaves out the MPC rows: 18 of its 60 runs cost two thirds of its CPU
FT_QUICK_ROWS = tuple(r for r, v in FT_ROWS if not v.startswith(("nmpc", "ltv")))


def figures_flight_test(out: Any, quick: bool) -> list[tuple[Path, str]]:
    """The spiral in each wind of the run (seed 0 of the table): ground paths (the target
    is static)."""
    from matplotlib.lines import Line2D

    from mpctrack.experiments.plots import figure_legend, plt, save
    from mpctrack.reproduce.runner import figure_run

    out = Path(out)
    duration = FT_QUICK if quick else None
    winds = [w for w, c in zip(WINDS, FT_COLS, strict=True) if not quick or c in FT_QUICK_COLS]
    fig, axes = plt.subplots(1, len(winds), figsize=(5 * len(winds), 6), squeeze=False,
                             layout="constrained")
    for k, w in enumerate(winds):
        res, how = figure_run(out, flight_test_form(w), "spiral", duration)
        _wind_panel(axes[0, k], res, f"{w} m/s")
    figure_legend(fig, {"UAV, target seen": Line2D([], [], color="tab:blue", lw=0.7),
                        "UAV, target not seen": Line2D([], [], ls="", marker=".",
                                                       color="tab:red", ms=6),
                        "target (static)": Line2D([], [], ls="", marker="*", color="k", ms=8),
                        "mean wind (arrow)": Line2D([], [], color="tab:green", lw=2)})
    fig.suptitle("Spiral in wind with Dryden turbulence (thesis 4.4.3 flight-test scenario)",
                 fontsize=11)
    return [(save(fig, out / "flight-test-spiral-in-wind.png"),
             f"The spiral in each wind of the run: {how}.")]


def _wind_panel(ax_ground: Any, res: Any, label: str) -> None:
    log = res.log
    seen = log.team_visible
    xy = log.uav[:, 0, :2]
    ax_ground.plot(*np.where(seen[:, None], xy, np.nan).T, color="tab:blue", lw=0.7)
    ax_ground.plot(xy[~seen, 0], xy[~seen, 1], ".", color="tab:red", ms=2)
    ax_ground.set_aspect("equal", adjustable="datalim")
    ax_ground.plot(log.target[:, 0], log.target[:, 1], "k*", ms=8)
    w = res.formulation.wind.mean
    if math.hypot(*w) > 0:
        c = np.nanmean(xy, axis=0)
        ax_ground.annotate("", xy=(c[0] + 8 * w[0], c[1] + 8 * w[1]), xytext=tuple(c),
                           arrowprops={"arrowstyle": "->", "color": "tab:green", "lw": 2})
    ax_ground.set_xlabel("x (m)")
    ax_ground.set_ylabel("y (m)")
    ax_ground.set_title(f"{label}: ground path\nτ_vis {100 * res.metrics[VIS]:.1f} %",
                        fontsize=9)


register_table(TableSpec(
    name="table-4.4.3-flight-test",
    title="Flight-test scenario in wind: 80 m, 10 m/s, static target, front-180° camera",
    thesis_ref="4.4.3, Figs. 4.12–4.14 (visibility 'up to 70 %' in wind of up to 7 m/s)",
    metrics=(VIS, "score", "track_loss_episodes"),
    rows=tuple(r for r, _ in FT_ROWS),
    columns=FT_COLS,
    cells={(row, col): Cell(flight_test_form(w), variant,
                            {VIS: 0.97} if variant == "spiral" and w == 0 else {})
           for row, variant in FT_ROWS for col, w in zip(FT_COLS, WINDS, strict=True)},
    checks=(costs_visibility(CH4[0][0], FT_COLS[0], FT_COLS[-1]), _spiral_near_70,
            _no_incursion, knowing_helps(FT_ROWS[-1][0], CH4[6][0], FT_COLS[-1]),
            knowing_helps(FT_ROWS[-2][0], CH4[0][0], FT_COLS[-1])),
    seeds=5, quick_seeds=3, quick_duration=FT_QUICK, quick_columns=FT_QUICK_COLS,
    quick_rows=FT_QUICK_ROWS,
    figures=figures_flight_test,
    notes=("Table 4.1's static case (`ch4-static`: every planner parameter inherited) in a "
           "mean wind towards +x with Dryden turbulence (MIL-HDBK-1797 low-altitude model at "
           "h = 80 m, W₂₀ from the mean wind by the MIL-F-8785C log profile, gusts clipped "
           "at 3 m/s). The thesis's rows ignore the wind (option `wind = \"ignored\"`, the "
           "default), as the thesis's laws do; the last two rows know the mean wind. "
           "Thesis column: 97 % is Table 4.1's calm simulation; its "
           "flight tests give no table, only visibility \"up to 70 %\" (checked below). "
           "Turbulence is seeded, so seeds differ; seed s draws the same gusts for every "
           "planner."),
))


# ------------------------------------------------------------------- robustness table
CONDITIONS = tuple((w, noisy) for w in (0, 3, 7) for noisy in (False, True))
R_COLS = tuple(f"{w} m/s{' noisy' if noisy else ''}" for w, noisy in CONDITIONS)


def _robust_form(chapter: int, w: int, noisy: bool) -> str:
    if chapter == 4:
        return flight_test_form(w, noisy)
    return f"ch5-wind-w{w}" + ("-noisy" if noisy else "")


def _robust_cells() -> dict[tuple[str, str], Cell]:
    cells = {}
    for chapter, rows in ((4, CH4), (5, CH5)):
        for row, variant in rows:
            for col, (w, noisy) in zip(R_COLS, CONDITIONS, strict=True):
                cells[(row, col)] = Cell(_robust_form(chapter, w, noisy), variant)
    return cells


ROBUST_CELLS = _robust_cells()


def paired_effects(records: list[dict[str, Any]], metric: str = VIS
                   ) -> dict[tuple[str, str], tuple[float, float, int]]:
    """Per cell: mean and 95 % half-width of the paired (same seed) difference of ``metric``
    to the row's calm, noise-free cell."""
    from mpctrack.experiments.report import mean_ci

    by = {(r["formulation"], r["planner"], r["seed"]): r["metrics"].get(metric) for r in records}
    out = {}
    for (row, col), cell in ROBUST_CELLS.items():
        ref = ROBUST_CELLS[(row, R_COLS[0])]
        diffs = []
        for (f, p, s), v in by.items():
            if f == cell.formulation and p == cell.planner:
                base = by.get((ref.formulation, ref.planner, s))
                if v is not None and base is not None:
                    diffs.append(v - base)
        out[(row, col)] = mean_ci(diffs)
    return out


R_QUICK_ROWS = tuple(r for r, v in (*CH4, *CH5) if not v.startswith(("nmpc", "ltv")))
R_QUICK_COLS = (R_COLS[0], R_COLS[1], R_COLS[4])  # calm, calm noisy, 7 m/s: the checks'


def paired_bounds(samples: Any, key: tuple[str, str], metric: str = VIS
                  ) -> tuple[float, float, float, float, int]:
    """The paired difference of ``metric`` of cell ``key`` to its row's calm noise-free
    cell over the seeds both ran: ``(mean, low, high, ref_mean, n)``, the 95 % Student-t
    interval clipped to what a difference of two ratios in [0, 1] can be, [−ref, 1 − ref]
    with ref the calm cell's mean over those seeds (NaN interval with fewer than 2 seeds)."""
    from mpctrack.experiments.report import mean_ci
    from mpctrack.reproduce.stats import clip_interval

    ref_key = (key[0], R_COLS[0])
    seeds = sorted(set(samples.seeds(key)) & set(samples.seeds(ref_key)))
    a, b = samples.values(key, metric, seeds), samples.values(ref_key, metric, seeds)
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if math.isfinite(x) and math.isfinite(y)]
    if not pairs:
        return math.nan, math.nan, math.nan, math.nan, 0
    mean, half, n = mean_ci(x - y for x, y in pairs)
    ref = float(np.mean([y for _, y in pairs]))
    if not math.isfinite(half):
        return mean, math.nan, math.nan, ref, n
    low, high = clip_interval(mean, half, -ref, 1.0 - ref)
    return mean, low, high, ref, n


def figure_paired(samples: Any, out: Any) -> list[tuple[Path, str]]:
    """Each condition minus the calm noise-free run of the same seed, per row of the run:
    mean paired Δτ_vis (points) with its clipped 95 % Student-t interval."""
    from mpctrack.experiments.plots import figure_legend, legend_handles, plt, save

    rows = [r for r, _ in (*CH4, *CH5) if samples.has((r, R_COLS[0]))]
    cols = [c for c in R_COLS[1:] if any(samples.has((r, c)) for r in rows)]
    fig, ax = plt.subplots(figsize=(11, 0.45 * len(rows) + 2.6), layout="constrained")
    n_max = 0
    for j, col in enumerate(cols):
        got = [paired_bounds(samples, (r, col)) if samples.has((r, col)) else
               (math.nan,) * 4 + (0,) for r in rows]
        m = np.array([g[0] for g in got])
        lo = np.array([g[1] for g in got])
        hi = np.array([g[2] for g in got])
        n_max = max([n_max, *(g[4] for g in got)])
        y = np.arange(len(rows)) + (j - (len(cols) - 1) / 2) * 0.14
        err = np.nan_to_num(np.vstack([m - lo, hi - m]))
        ax.errorbar(100 * m, y, xerr=100 * err, fmt="o", ms=4, capsize=2, label=col)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(np.arange(len(rows)), rows, fontsize=8)
    ax.set_ylabel("planner")
    ax.invert_yaxis()
    ax.set_xlim(-100, 100)
    ax.set_xlabel("paired Δτ_vis against calm air without noise (percentage points)")
    figure_legend(fig, legend_handles(ax), ncols=5)
    ax.set_title("Robustness: each condition minus the calm, noise-free run of the same seed",
                 fontsize=10)
    how = ("95 % Student-t interval of the mean paired difference, clipped to what a "
           "difference of two visibility ratios can be ([−τ̄_calm, 100 − τ̄_calm] points)"
           if n_max >= 2 else "one seed per cell: no interval (quick run)")
    return [(save(fig, Path(out) / "robustness-paired.png"),
             f"Paired Δτ_vis per condition, this table's runs; {how}.")]


def figures_robustness(out: Any, quick: bool) -> list[tuple[Path, str]]:
    """A* + prediction in calm air and in 7 m/s wind with noisy detections (seed 0 of the
    table's runs)."""
    from mpctrack.experiments.plots import figure_legend, legend_handles, plt, save, trajectory
    from mpctrack.reproduce.runner import figure_run

    out = Path(out)
    duration = R_QUICK if quick else R_DURATION
    fig, axes = plt.subplots(1, 2, figsize=(14, 7.8), layout="constrained")
    handles: dict[str, Any] = {}
    for ax, name in zip(axes, ("ch5-wind-w0", "ch5-wind-w7-noisy"), strict=True):
        res, how = figure_run(out, name, "astar-pred", duration)
        rmse = res.metrics["est_rmse_hidden_m"] or 0.0
        trajectory(res, ax=ax, legend="none",
                   title=f"A* + prediction, {name}: τ_vis {100 * res.metrics[VIS]:.1f} %, "
                         f"est. RMSE hidden {rmse:.0f} m")
        handles |= legend_handles(ax)
    figure_legend(fig, handles)
    return [(save(fig, out / "robustness-astar-wind.png"), f"A* + prediction in wind: {how}.")]


R_DURATION, R_QUICK = 600.0, 60.0  # s


register_table(TableSpec(
    name="robustness",
    title="Robustness: every ch. 4 and ch. 5 planner in wind and with noisy detections (ours)",
    thesis_ref="beyond the thesis (4.4.3 winds; 6.10 estimator instead of full information)",
    metrics=(VIS, "score", "est_rmse_seen_m", "est_rmse_hidden_m"),
    rows=tuple(r for r, _ in (*CH4, *CH5)),
    columns=R_COLS,
    cells=ROBUST_CELLS,
    checks=(_no_incursion, costs_visibility(CH4[0][0], R_COLS[0], R_COLS[4]),
            costs_visibility(CH5[1][0], R_COLS[0], R_COLS[4]),
            costs_visibility(CH5[1][0], R_COLS[0], R_COLS[1]),
            costs_visibility(CH4[0][0], R_COLS[0], R_COLS[1])),
    seeds=5, quick_seeds=1, duration=R_DURATION, quick_duration=R_QUICK, ours=True,
    quick_rows=R_QUICK_ROWS, quick_columns=R_QUICK_COLS,
    figures=figures_robustness, result_figures=figure_paired,
    notes=("Chapter-4 rows: the flight-test scenario (`ch4-flight-test-w*`); chapter-5 rows: "
           "Table 5.1's world (`ch5-wind-w*`, NFZs and domes, the NFZ guard assuming the mean "
           "wind plus 3 m/s gusts). Noisy: p_d = 0.95·(1 − (L/D_max)⁴), σ = 2 m + 2 % of the "
           "range, a false alarm every 50 s; the planners are told the estimate of a "
           "constant-velocity Kalman filter (ch. 4) or a road particle filter (ch. 5), "
           "never the truth. The planners ignore the wind (default). est. RMSE: the "
           "estimate against the true position while seen / hidden (with full information "
           "the error of the last sighting). The figure `robustness-paired` gives each "
           "condition's paired difference to the calm noise-free run of the same seed."),
))
