"""Figures fit for a paper (issue 25, item 3): every figure kind the reproduction draws is
rendered through its real hook, and checked through matplotlib's API — every data axis and
colour bar labelled, no legend over any axes' data area, no line drawn through one point —
and intervals on a difference of ratios stay within what is possible."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from scipy import stats  # noqa: E402

from mpctrack.experiments import plots  # noqa: E402
from mpctrack.problem.load import find_formulation  # noqa: E402
from mpctrack.reproduce import robustness as rb  # noqa: E402
from mpctrack.reproduce import runner  # noqa: E402
from mpctrack.reproduce.spec import Samples, tables  # noqa: E402
from mpctrack.sim.build import load_formulation  # noqa: E402
from mpctrack.sim.loop import simulate  # noqa: E402

SECONDS = 12.0  # each figure's run: short, the drawing is what is tested


@cache
def _run(formulation: str, planner: str, seed: int) -> object:
    return simulate(load_formulation(find_formulation(formulation)), planner, seed=seed,
                    duration=SECONDS)


def _short_run(out, formulation, planner, duration, seed=0):
    return _run(formulation, planner, seed), "a short test run"


def _overlap(a, b) -> float:
    """Area (px²) where two window extents overlap."""
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return max(w, 0.0) * max(h, 0.0)


def check_figure(fig, name: str) -> None:
    """The paper rules, through matplotlib's API (after a draw: constrained layout done)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    axes = [ax for ax in fig.axes if ax.get_visible()]
    bars = [ax for ax in axes if hasattr(ax, "_colorbar")]
    data = [ax for ax in axes if ax not in bars]
    assert data, name
    for ax in data:
        where = f"{name}: panel {ax.get_title()!r}"
        assert ax.get_xlabel().strip(), f"{where} has no x label"
        assert ax.get_ylabel().strip(), f"{where} has no y label"
        for line in ax.get_lines():
            if line.get_linestyle() in ("None", "", " ") or not line.get_visible():
                continue
            xy = np.column_stack([np.asarray(line.get_xdata(), float),
                                  np.asarray(line.get_ydata(), float)])
            assert np.isfinite(xy).all(axis=1).sum() >= 2, f"{where}: a line through one point"
        (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
        for patch in ax.patches:  # an obstacle in view is drawn whole, never cut at the edge
            if isinstance(patch, Circle):
                (cx, cy), r = patch.center, patch.radius
                if cx + r > x0 and cx - r < x1 and cy + r > y0 and cy - r < y1:
                    assert (x0 <= cx - r + 0.5 and cx + r - 0.5 <= x1 and y0 <= cy - r + 0.5
                            and cy + r - 0.5 <= y1), f"{where}: a disc cut at the edge"
    for ax in bars:
        cb = ax._colorbar
        label = cb.ax.get_ylabel() if cb.orientation == "vertical" else cb.ax.get_xlabel()
        assert label.strip(), f"{name}: an unlabelled colour bar"
    legends = list(fig.legends) + [ax.get_legend() for ax in axes if ax.get_legend()]
    for leg in legends:
        box = leg.get_window_extent(renderer)
        for ax in axes:
            over = _overlap(box, ax.get_window_extent(renderer))
            assert over <= 1.0, f"{name}: a legend covers {over:.0f} px² of {ax.get_title()!r}"


@pytest.fixture
def checked(monkeypatch):
    """Every figure saved through plots.save is checked first; returns the names seen."""
    seen: list[str] = []

    def save(fig, path):  # checked at a low resolution (extents scale alike), not written
        fig.set_dpi(40)
        try:
            check_figure(fig, str(path))
        finally:
            plots.plt.close(fig)
        seen.append(str(path))
        return Path(path)

    monkeypatch.setattr(plots, "save", save)
    monkeypatch.setattr(runner, "figure_run", _short_run)
    return seen


def _samples(spec, quick=True, seeds=3):
    """Samples of a table with made-up but plausible per-seed metrics (seeded)."""
    rng = np.random.default_rng(7)
    recs = []
    for cell in spec.cells_of(quick).values():
        base = rng.uniform(0.3, 0.9)
        for s in range(seeds):
            recs.append({"formulation": cell.formulation, "planner": cell.planner, "seed": s,
                         "metrics": {m: float(np.clip(base + rng.normal(0, 0.2), 0, 1))
                                     for m in spec.metrics}})
    return Samples(spec, recs, quick)


def test_every_reproduction_figure_kind_is_fit_for_a_paper(checked, tmp_path):
    """All tables' figure hooks (re-simulation hooks fed short runs) and result figures."""
    done: set[object] = set()  # one call per hook's code (ch6's tables share theirs)
    for spec in tables().values():
        for hook, args in ((spec.figures, (tmp_path, True)),
                           (spec.result_figures, (None, tmp_path))):
            if hook is None or hook.__code__ in done:
                continue
            done.add(hook.__code__)
            hook(*(_samples(spec) if a is None else a for a in args))
    drawn = {p.rsplit("/", 1)[-1] for p in checked}
    for want in ("table-4.1-fig4.9-spiral.png", "table-4.1-fig4.11-static.png",
                 "table-4.1-fig4.10-spiral.png", "table-4.1-dmax.png", "robustness-paired.png",
                 "table-6.1-landscape.png", "fig-5.15-road.png", "flight-test-spiral-in-wind.png",
                 "table-6.4-landscape.png", "robustness-astar-wind.png"):
        assert want in drawn, sorted(drawn)


def test_plot_functions_are_fit_for_a_paper(checked, tmp_path):
    run = _run("demo-arena", "target-aim", 0)
    plots.save(plots.trajectory(run).figure, tmp_path / "t.png")
    plots.visibility_timeline(run, tmp_path / "v.png")
    recs = [{"formulation": f, "duration_s": 60.0, "formulation_hash": f, "planner": p,
             "seed": s, "metrics": {"visibility_ratio": 0.5 + 0.1 * s + 0.05 * k,
                                    "decision_ms_median": 1.0 + k}}
            for f in ("a", "b", "c") for k, p in enumerate(("greedy", "astar", "nmpc"))
            for s in range(3)]
    for metric in ("visibility_ratio", "score"):
        plots.score_vs_decision_time(recs, tmp_path / f"s-{metric}.png", metric)
    assert len(checked) == 4


def test_a_figure_with_a_legend_over_data_is_caught():
    """The check can fail: a legend inside the axes is refused."""
    fig, ax = plots.plt.subplots()
    ax.plot([0, 1], [0, 1], label="a")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper left")
    with pytest.raises(AssertionError, match="legend covers"):
        check_figure(fig, "inside")
    ax.get_legend().remove()
    ax.set_ylabel("")
    with pytest.raises(AssertionError, match="no y label"):
        check_figure(fig, "unlabelled")
    plots.plt.close(fig)


def test_paired_difference_interval_is_clipped_to_what_is_possible():
    """Δτ of a condition to calm air lies in [−τ̄_calm, 1 − τ̄_calm]: the Student-t interval
    is clipped to it, computed here independently with scipy."""
    spec = tables()["robustness"]
    row = rb.CH4[0][0]
    calm, harsh = (0.95, 0.96, 0.97), (0.0, 0.95, 0.2)
    recs = [{"formulation": spec.cells[(row, c)].formulation,
             "planner": spec.cells[(row, c)].planner, "seed": s, "metrics": {rb.VIS: v}}
            for c, vals in ((rb.R_COLS[0], calm), (rb.R_COLS[4], harsh))
            for s, v in enumerate(vals)]
    samples = Samples(spec, recs, quick=False)
    mean, low, high, ref, n = rb.paired_bounds(samples, (row, rb.R_COLS[4]))
    d = np.subtract(harsh, calm)
    half = stats.t.ppf(0.975, 2) * d.std(ddof=1) / math.sqrt(3)
    assert n == 3 and mean == pytest.approx(d.mean()) and ref == pytest.approx(np.mean(calm))
    assert d.mean() - half < -ref  # the raw interval leaves what is possible ...
    assert low == pytest.approx(-ref) and high == pytest.approx(min(d.mean() + half, 1 - ref))
    one = Samples(spec, [r for r in recs if r["seed"] == 0], quick=False)
    assert all(math.isnan(x) for x in rb.paired_bounds(one, (row, rb.R_COLS[4]))[1:3])
