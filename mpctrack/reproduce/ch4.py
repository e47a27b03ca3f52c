"""Thesis chapter 4 result tables: reactive guidance with poor sideways visibility.

* ``table-4.1`` — visibility ratio of the spiral strategy and the literature baselines,
  target static or on a straight line at 0.5 and 0.9 V_d (4.4.1, Table 4.1);
* ``table-4.2`` — the spiral's visibility ratio against the SNR of white noise on η
  (4.4.2, Table 4.2, eq. 4.10).

Rows are built from :data:`METHODS` (Table 4.1) so that other methods join the table
with one line each: add a planner variant of that name to the three ``ch4-static``,
``ch4-line-50`` and ``ch4-line-90`` formulations and an entry ``(row, variant, None)``.
The thesis's orderings are checked among the thesis's own rows only.

The ``figures`` hooks draw Fig. 4.9 (the spiral at the three speeds: ground path over a
window and the whole run in the target's frame, red dots where the target is not seen),
Fig. 4.10 (visibility ratio and distance over time, static target), Fig. 4.11 (the
baselines around a static target) and the noisy trajectories of Table 4.2.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.reproduce.spec import Cell, Samples, TableSpec, register_table
from mpctrack.reproduce.stats import Verdict, weakest

Means = Mapping[tuple[str, str], Mapping[str, float]]
Check = Callable[[Samples], tuple[str, Verdict]]
VIS = "visibility_ratio"

# ---------------------------------------------------------------------- Table 4.1

SPEEDS = (("V_t = 0", "ch4-static"), ("V_t = 0.5 V_d", "ch4-line-50"),
          ("V_t = 0.9 V_d", "ch4-line-90"))
# (row, planner variant of the ch4 formulations, thesis visibility at the three speeds)
METHODS: tuple[tuple[str, str, tuple[float, float, float] | None], ...] = (
    ("Spiral (thesis)", "spiral", (0.97, 0.91, 0.82)),
    ("SpiralIn [Rysdyk 2003]", "spiral-in", (0.97, 0.91, 0.82)),  # one row in the thesis
    ("Two Arcs [Stolle & Rysdyk 2003]", "two-arcs", (0.78, 0.81, 0.97)),
    ("Circle [Stolle & Rysdyk; Quigley; Rafi]", "circle", (0.67, 0.69, 0.81)),
    ("Rose loitering mode [Lee et al. 2003]", "rose", (0.55, 0.60, 0.66)),
    ("Target aim (η* = 0)", "target-aim", (0.51, 0.52, 0.55)),
    # beyond the thesis's table
    ("Spiral, last sighting only (4.1.1 as written)", "spiral-last-seen", None),
    ("Rose with sinusoidal mode ≥ 0.7 V_d [Lee et al.]", "rose-sine", None),
    ("NMPC, converged (fatrop), chapter-5 cost with J_f (ours)", "nmpc", None),
    ("LTV-MPC, chapter-5 cost with J_f (ours)", "ltv", None),
)
THESIS_ROWS = tuple(row for row, _, thesis in METHODS if thesis is not None)
SPIRAL, TWO_ARCS, AIM = THESIS_ROWS[0], THESIS_ROWS[2], THESIS_ROWS[-1]


def _ranked(means: Means, col: str) -> list[tuple[str, float]]:
    vals = [(row, means[(row, col)][VIS]) for row in THESIS_ROWS]
    return sorted(vals, key=lambda rv: -rv[1])


def _listing(ranked: list[tuple[str, float]]) -> str:
    return "; ".join(f"{row.split(' [')[0].split(' (')[0]} {v:.1%}" for row, v in ranked)


def best_at(row: str, col: str) -> Check:
    """Thesis finding: ``row`` has the highest visibility in ``col`` among its rows (paired
    against each other row; the deciding comparison is printed)."""
    def check(samples: Samples) -> tuple[str, Verdict]:
        ranked = _ranked(samples, col)
        vs = {o: samples.paired((row, col), (o, col), VIS, "higher")
              for o in THESIS_ROWS if o != row}
        v = weakest(list(vs.values()))
        other = next(o for o, w in vs.items() if w is v)
        return (f"{row.split(' [')[0]} best at {col} ({_listing(ranked)}; deciding: vs "
                f"{other.split(' [')[0]})", v)
    return check


def worst_at(row: str, col: str) -> Check:
    """Thesis finding: ``row`` has the lowest visibility in ``col`` among its rows."""
    def check(samples: Samples) -> tuple[str, Verdict]:
        ranked = _ranked(samples, col)
        vs = {o: samples.paired((o, col), (row, col), VIS, "higher")
              for o in THESIS_ROWS if o != row}
        v = weakest(list(vs.values()))
        other = next(o for o, w in vs.items() if w is v)
        return (f"{row} worst at {col} (last: {_listing(ranked[-2:])}; deciding: vs "
                f"{other.split(' [')[0]})", v)
    return check


# the static-circle cell sits on the FOV edge: its conditioning band (issue 16, item 2)
FOV_BAND = (("Circle, half-FOV 89.8° (−0.2°): band of the static cell", "ch4-static-fov-minus"),
            ("Circle, half-FOV 90.2° (+0.2°): band of the static cell", "ch4-static-fov-plus"))


def _cells_41() -> dict[tuple[str, str], Cell]:
    cells = {}
    for row, variant, thesis in METHODS:
        for k, (col, form) in enumerate(SPEEDS):
            cells[(row, col)] = Cell(form, variant, {VIS: thesis[k]} if thesis else {})
    for row, form in FOV_BAND:
        cells[(row, SPEEDS[0][0])] = Cell(form, "circle")
    return cells


QUICK_DMAX_S = 120.0  # s: the D_max table in --quick (Table 4.1 keeps its 600 s: see below)
# --quick: the thesis's rows (and the FOV band) at the full 600 s — deterministic runs, so
# the quick run's one seed is the full run's answer — without the costlier rows of ours
QUICK_ROWS_41 = THESIS_ROWS + tuple(row for row, _ in FOV_BAND)


def _caption(what: str, how: str) -> str:
    return f"{what}: {how}."


def figures_41(out: Any, quick: bool) -> list[tuple[Path, str]]:
    """Fig. 4.9, 4.10 and 4.11 from the table's own seed-0 runs (the same duration)."""
    from mpctrack.experiments import plots
    from mpctrack.reproduce.runner import figure_run

    out = Path(out)
    duration = None  # the table's runs are the formulations' own 600 s, quick or not
    got = [figure_run(out, f, "spiral", duration) for _, f in SPEEDS]
    runs = [r for r, _ in got]
    paths = [(spiral_speeds_figure(runs, [c for c, _ in SPEEDS],
                                   out / "table-4.1-fig4.9-spiral.png"),
              _caption("Fig. 4.9, the spiral at the three speeds", got[0][1]))]
    paths.append((plots.visibility_timeline(runs[0], out / "table-4.1-fig4.10-spiral.png"),
                  _caption("Fig. 4.10, the spiral around the static target", got[0][1])))
    fig, axes = plots.plt.subplots(2, 3, figsize=(15, 10.5), layout="constrained")
    handles: dict[str, Any] = {}
    for ax, (row, variant, _) in zip(axes.flat, METHODS[:6], strict=True):
        res, how = figure_run(out, "ch4-static", variant, duration)
        plots.trajectory(res, ax=ax, title=f"{row}\nτ_vis {100 * res.metrics[VIS]:.1f} %",
                         legend="none")
        handles |= plots.legend_handles(ax)
    plots.figure_legend(fig, handles)
    fig.suptitle("Static target, front-180° camera (thesis Fig. 4.11)", fontsize=11)
    paths.append((plots.save(fig, out / "table-4.1-fig4.11-static.png"),
                  _caption("Fig. 4.11, the baselines around the static target", how)))
    return paths


def spiral_speeds_figure(runs: list[Any], labels: list[str], path: Path,
                         window: tuple[float, float] = (150.0, 270.0)) -> Path:
    """Thesis Fig. 4.9: top, the ground path over ``window`` (s; the whole run when it is
    shorter); bottom, the whole run in the target's frame; red dots where the target is
    not seen. One legend below the panels."""
    from matplotlib.lines import Line2D

    from mpctrack.experiments.plots import figure_legend, plt, save

    fig, axes = plt.subplots(2, len(runs), figsize=(5 * len(runs), 10.5), squeeze=False,
                             layout="constrained")
    for k, (res, label) in enumerate(zip(runs, labels, strict=True)):
        log = res.log
        seen = log.team_visible
        t0, t1 = window if log.t[-1] > window[1] else (0.0, float(log.t[-1]))
        sel = (log.t >= t0) & (log.t <= t1)
        for ax, xy, title, frame in (
                (axes[0, k], log.uav[:, 0, :2], f"ground, t ∈ [{t0:.0f}, {t1:.0f}] s", False),
                (axes[1, k], log.uav[:, 0, :2] - log.target[:, :2], "target's frame, whole run",
                 True)):
            mask = np.ones_like(sel) if frame else sel
            path_xy = np.where((seen & mask)[:, None], xy, np.nan)
            ax.plot(path_xy[:, 0], path_xy[:, 1], color="tab:blue", lw=0.8)
            lost = xy[~seen & mask]
            ax.plot(lost[:, 0], lost[:, 1], ".", color="tab:red", ms=2.5)
            if frame:
                ax.plot(0, 0, "k*", ms=10)
                ax.set_xlabel("x − x_target (m)")
                ax.set_ylabel("y − y_target (m)")
            else:
                ax.plot(log.target[sel, 0], log.target[sel, 1], "k-", lw=1.2)
                ax.set_xlabel("x (m)")
                ax.set_ylabel("y (m)")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"{label}: {title}\nτ_vis {100 * res.metrics[VIS]:.1f} % "
                         f"(whole run, {log.t[-1] + log.t[1] - log.t[0]:.0f} s)", fontsize=9)
    figure_legend(fig, {"UAV path, target seen": Line2D([], [], color="tab:blue", lw=0.8),
                        "UAV, target not seen": Line2D([], [], ls="", marker=".",
                                                       color="tab:red", ms=6),
                        "target path": Line2D([], [], color="k", lw=1.2),
                        "target (its frame)": Line2D([], [], ls="", marker="*", color="k",
                                                     ms=10)})
    fig.suptitle("Spiral strategy at three target speeds (thesis Fig. 4.9)", fontsize=11)
    return save(fig, path)


register_table(TableSpec(
    name="table-4.1",
    title="Visibility ratio with poor sideways visibility, three target speeds",
    thesis_ref="4.4.1, Table 4.1",
    metrics=(VIS,),
    rows=tuple(row for row, _, _ in METHODS) + tuple(row for row, _ in FOV_BAND),
    columns=tuple(col for col, _ in SPEEDS),
    cells=_cells_41(),
    deterministic=True,
    checks=(best_at(SPIRAL, SPEEDS[0][0]), best_at(SPIRAL, SPEEDS[1][0]),
            best_at(TWO_ARCS, SPEEDS[2][0]),
            *(worst_at(AIM, col) for col, _ in SPEEDS)),
    seeds=3, quick_seeds=1, quick_rows=QUICK_ROWS_41,
    figures=figures_41,
    notes=("Camera: front 180° (α_max + ‖FOV‖/2 = π/2), D_max = 150 m; UAV 10 m/s, 80 m, "
           "φmax = 30°; 600 s from 120 m off the target (formulations `ch4-static`, "
           "`ch4-line-50`, `ch4-line-90`, every choice commented there). Each method's "
           "parameters: best mean over the three speeds on a small grid of its own (listed "
           "in the formulations). Without sensor noise every run is deterministic, so one "
           "run is the answer: the full run's 3 seeds repeat it (CI 0), the quick run has "
           "one, and the findings compare exact differences. The "
           "thesis gives Spiral and SpiralIn one row; the NMPC, LTV-MPC and two other rows "
           "are beyond the thesis's table. D_max is not stated in the thesis: table-4.1-dmax "
           "runs every row at 60–150 m. This table keeps 150 m (= h0/tan 28°, chosen "
           "before any run): no range in 60–150 m makes Two Arcs best at 0.9 V_d, so "
           "picking another would tune D_max to some cells, not reproduce the setup; the "
           "spiral's cells hardly move from 110 m up, while Target aim at 0.9 V_d jumps "
           "between 110 and 130 m (it re-acquires the target, ~100 m ahead after its "
           "overflight loop, only when D_max exceeds that gap). **The static Circle cell "
           "is ill-conditioned**: the 30 m circle keeps the target exactly on the FOV "
           "edge (bearing 90°), so a half-FOV of 90° ± 0.2° moves it across its whole "
           "range (the two band rows, static column); read it as the band, not as one "
           "number."),
))


# ---------------------------------------------------------------------- Table 4.2

SNRS = (("none", "no-noise", 0.69), ("25.8", "snr-25.8", 0.63), ("10", "snr-10", None),
        ("3", "snr-3", None), ("1", "snr-1", None), ("0.7", "snr-0.7", 0.51),
        ("0.4", "snr-0.4", 0.41))
# (row, formulation, thesis numbers shown?, variant prefix of the noisy columns)
NOISE_ROWS = (("spiral, V_t = 0.5 V_d, uniform noise (the thesis's setup, our choice)",
               "ch4-noise-50", True, "snr-"),
              ("spiral, V_t = 0.5 V_d, Gaussian noise (the first reading)", "ch4-noise-50",
               False, "gauss-snr-"),
              ("spiral, V_t = 0, uniform noise (Table 4.1 static target)", "ch4-noise-static",
               False, "snr-"))


def _noise_variant(prefix: str, variant: str) -> str:
    return variant if variant == "no-noise" else prefix + variant.removeprefix("snr-")


def decreasing(row: str) -> Check:
    """Thesis finding: visibility falls as the SNR falls (over the thesis's columns)."""
    cols = [c for c, _, thesis in SNRS if thesis is not None]

    def check(samples: Samples) -> tuple[str, Verdict]:
        vals = [samples[(row, c)][VIS] for c in cols]
        text = ", ".join(f"SNR {c}: {v:.1%}" for c, v in zip(cols, vals, strict=True))
        steps = [samples.paired((row, a), (row, b), VIS, "higher")
                 for a, b in zip(cols, cols[1:], strict=False)]
        v = weakest(steps)
        k = steps.index(v)
        return (f"{row.split(' (')[0]}: visibility decreases with the SNR at every step "
                f"({text}; deciding step: {cols[k]} → {cols[k + 1]})", v)
    return check


def below_one_collapses(row: str) -> Check:
    """Thesis finding (4.4.2): under SNR 1 the pursuit deteriorates (here: loses over a
    quarter of the noise-free visibility at SNR 0.4)."""
    def check(samples: Samples) -> tuple[str, Verdict]:
        clean, worst = samples[(row, "none")][VIS], samples[(row, "0.4")][VIS]
        return (f"{row.split(' (')[0]}: SNR 0.4 loses more than a quarter of the noise-free "
                f"visibility ({worst:.1%} vs {clean:.1%}; Δ = 0.75·clean − noisy)",
                samples.paired((row, "0.4"), (row, "none"), VIS, "lower",
                               scale_theirs=0.75))
    return check


QUICK_42 = 150.0  # s, --quick
THESIS_SNRS = tuple(c for c, _, thesis in SNRS if thesis is not None)


def figures_42(out: Any, quick: bool) -> list[tuple[Path, str]]:
    """The spiral's paths in the target's frame at the thesis's four SNRs (the table's
    seed-0 runs)."""
    from matplotlib.lines import Line2D

    from mpctrack.experiments.plots import figure_legend, plt, save
    from mpctrack.reproduce.runner import figure_run

    out = Path(out)
    duration = QUICK_42 if quick else None
    paths = []
    for k, (row, form_name, _, prefix) in enumerate(NOISE_ROWS):
        shown = [(c, _noise_variant(prefix, v)) for c, v, thesis in SNRS if thesis is not None]
        fig, axes = plt.subplots(1, len(shown), figsize=(5 * len(shown), 5.6),
                                 layout="constrained")
        for ax, (col, variant) in zip(axes, shown, strict=True):
            res, how = figure_run(out, form_name, variant, duration)
            log = res.log
            rel = log.uav[:, 0, :2] - log.target[:, :2]
            seen = log.team_visible
            ax.plot(*np.where(seen[:, None], rel, np.nan).T, color="tab:blue", lw=0.7)
            ax.plot(rel[~seen, 0], rel[~seen, 1], ".", color="tab:red", ms=2)
            ax.plot(0, 0, "k*", ms=10)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x − x_target (m)")
            ax.set_ylabel("y − y_target (m)")
            ax.set_title(f"SNR {col}: τ_vis {100 * res.metrics[VIS]:.1f} %", fontsize=9)
        figure_legend(fig, {"UAV, target seen": Line2D([], [], color="tab:blue", lw=0.7),
                            "UAV, target not seen": Line2D([], [], ls="", marker=".",
                                                           color="tab:red", ms=6),
                            "target": Line2D([], [], ls="", marker="*", color="k", ms=10)})
        fig.suptitle(f"{row}: UAV path in the target's frame (Table 4.2)", fontsize=10)
        paths.append((save(fig, out / f"table-4.2-{k}-{form_name}-{prefix.rstrip('-')}.png"),
                      _caption(f"Table 4.2, {row}", how)))
    return paths


register_table(TableSpec(
    name="table-4.2",
    title="Spiral visibility ratio against the sensor's SNR (white noise on η)",
    thesis_ref="4.4.2, Table 4.2, eq. 4.10",
    metrics=(VIS,),
    rows=tuple(row for row, _, _, _ in NOISE_ROWS),
    columns=tuple(col for col, _, _ in SNRS),
    cells={(row, col): Cell(form, _noise_variant(prefix, variant),
                            {VIS: thesis} if thesis is not None and own else {})
           for row, form, own, prefix in NOISE_ROWS for col, variant, thesis in SNRS},
    checks=tuple(c(row) for row, _, _, _ in NOISE_ROWS
                 for c in (decreasing, below_one_collapses)),
    seeds=10, quick_seeds=3, quick_duration=QUICK_42, quick_columns=THESIS_SNRS,
    figures=figures_42,
    notes=("Noise: white noise added to the measured η at SNR = (A_signal/A_noise)² "
           "(eq. 4.10), A_signal the running mean of |η|, the last sighting placed from the "
           "noisy η (the noisy memory kept); η comes from the image coordinates (eq. 4.4) of "
           "a camera with a focal length. Default reading (the thesis's numbers sit beside "
           "it): uniform on ±A_noise, A_noise the peak amplitude. The Gaussian row is the "
           "first reading, mean |noise| = A_noise (σ = 1.25·A_noise, 2.5× the uniform "
           "noise's mean |noise|), shown beside it. 4.4.2 does not say which setup gave "
           "its noise-free 69% (Table 4.1 has 97%); we use the Table 4.1 target at 0.5 V_d, "
           "whose noise-free spiral is the nearest to 69% (formulation `ch4-noise-50`), and "
           "show the static target beside it. Columns 10, 3 and 1 are ours."),
))


# ------------------------------------------------------- Table 4.1, D_max sensitivity

DMAX = (60, 90, 110, 130, 150)  # m; 150 is the main table's (ch4-static, ch4-line-*)


def _dmax_form(d: int, form: str) -> str:
    return form if d == 150 else form.replace("ch4-", f"ch4-dmax{d}-", 1)


def _dmax_cells() -> dict[tuple[str, str], Cell]:
    cells = {}
    for row, variant, thesis in METHODS:
        for k, (col, form) in enumerate(SPEEDS):
            for d in DMAX:
                cells[(f"{row} · {col}", f"{d} m")] = Cell(
                    _dmax_form(d, form), variant, {VIS: thesis[k]} if thesis else {})
    return cells


QUICK_DMAX = ("60 m", "110 m", "150 m")  # --quick: three ranges, the thesis's rows


def figure_dmax(samples: Samples, out: Any) -> list[tuple[Path, str]]:
    """τ_vis against D_max, one panel per target speed, one line per method (measured)."""
    from mpctrack.experiments.plots import figure_legend, legend_handles, plt, save

    fig, axes = plt.subplots(1, len(SPEEDS), figsize=(6 * len(SPEEDS), 5.2), sharey=True,
                             layout="constrained")
    handles: dict[str, Any] = {}
    for ax, (col, _) in zip(axes, SPEEDS, strict=True):
        for j, (row, _, _) in enumerate(METHODS):
            keys = [(f"{row} · {col}", f"{d} m") for d in DMAX]
            pts = [(d, 100 * samples[k][VIS]) for d, k in zip(DMAX, keys, strict=True)
                   if samples.has(k)]
            if len(pts) < 2:  # a method the run left out, or one range only: no line
                continue
            ax.plot(*zip(*pts, strict=True), marker="osD^v<>P*X"[j % 10], lw=1,
                    label=row.split(" [")[0])
        ax.set_xlabel("camera range D_max (m)")
        ax.set_ylabel("τ_vis (%)")
        ax.set_title(col, fontsize=10)
        ax.set_ylim(0, 102)
        ax.grid(alpha=0.3)
        handles |= legend_handles(ax)
    figure_legend(fig, handles, ncols=3)
    fig.suptitle("Table 4.1 against the camera range D_max (not stated in the thesis)")
    return [(save(fig, Path(out) / "table-4.1-dmax.png"),
             "τ_vis against D_max for every Table 4.1 row the run has, from this table's "
             "runs (deterministic, one run per point).")]


register_table(TableSpec(
    name="table-4.1-dmax",
    title="Table 4.1 against the camera range D_max (60–150 m), every row",
    thesis_ref="4.4.1, Table 4.1 (D_max not stated; the thesis numbers repeat in every column)",
    metrics=(VIS,),
    rows=tuple(f"{row} · {col}" for row, _, _ in METHODS for col, _ in SPEEDS),
    columns=tuple(f"{d} m" for d in DMAX),
    cells=_dmax_cells(),
    deterministic=True, seeds=1, quick_seeds=1, quick_duration=QUICK_DMAX_S, ours=True,
    quick_rows=tuple(f"{row} · {col}" for row, _, _ in METHODS[:6] for col, _ in SPEEDS),
    quick_columns=QUICK_DMAX,
    result_figures=figure_dmax,
    notes=("Every Table 4.1 row at five camera ranges (formulations `ch4-dmax<D>-*`, which "
           "change only `uav.camera.range`; 150 m is the main table's). The spiral's mode "
           "switch scales with D_max (d_max_frac · D_max). Runs without noise are "
           "deterministic: one seed per cell."),
))
