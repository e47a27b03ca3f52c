"""Plots show the whole world with a legend entry for everything drawn (issue 13, item 9)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from mpctrack.experiments import plots  # noqa: E402
from mpctrack.problem.load import find_formulation  # noqa: E402
from mpctrack.sim.build import load_formulation  # noqa: E402
from mpctrack.sim.loop import simulate  # noqa: E402


@pytest.fixture(scope="module")
def arena_run():
    # 20 s of target-aim: the UAV never comes near the NFZ at (180, 180)
    return simulate(load_formulation(find_formulation("demo-arena")), "target-aim", seed=0,
                    duration=20.0)


def _contains(ax, box) -> bool:
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return x0 <= box[0] and y0 <= box[1] and x1 >= box[2] and y1 >= box[3]


def test_trajectory_shows_the_world_and_labels_it(arena_run, tmp_path):
    world = arena_run.formulation.world
    ax = plots.trajectory(arena_run, tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 10_000
    assert _contains(ax, world.bounds)
    # every NFZ (safety blanket included) and occluder, wherever the run went
    r, c = world.nfz_radii[0] + world.nfz_margin, world.nfz_centers[0]
    assert _contains(ax, (c[0] - r, c[1] - r, c[0] + r, c[1] + r))
    assert _contains(ax, plots.world_extent(world))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    for want in ("world bounds", "no-fly zone", "occluder (darker = taller)", "target",
                 "UAV 1 (target seen)", "start", "end"):
        assert want in labels, labels
    assert any(lab.startswith("NFZ safety margin") for lab in labels)


def test_plots_draw_side_by_side_into_given_axes(arena_run):
    fig, (left, right) = plt.subplots(1, 2)
    assert plots.trajectory(arena_run, ax=left) is left
    plots.trajectory(arena_run, ax=right, title="other")
    assert right.get_title() == "other" and left.get_legend() is not None
    assert len(fig.axes) == 2  # nothing else created
    plt.close(fig)
    fig, axes = plt.subplots(2, 2)
    assert plots.visibility_timeline(arena_run, axes=(axes[0, 1], axes[1, 1])) is not None
    assert axes[0, 1].lines and not axes[0, 0].lines
    plt.close(fig)
