"""Thesis chapter 5 result tables: predictive greedy and A* search (5.5), two UAVs (5.6).

* ``prelim-5.5`` — the preliminary run: a neutral target on a large circle (A* 142,
  Greedy 245);
* ``table-5.1`` / ``5.2`` / ``5.3`` — very simple, medium and complex road networks (and,
  in 5.1, the off-road evader), greedy vs A*, with and without target prediction;
* ``table-5.4`` — derived from 5.1–5.3 (see its notes: the thesis's printed Table 5.4 is
  the *benefit of prediction*, no-prediction − prediction, although captioned
  "Greedy − A*");
* ``table-5.5`` — visibility loss with one UAV, one plus a randomly moving one, and two
  hierarchical UAVs.

The thesis's score V_is = 100·T_lost/T_total + Σ flags (5.5.1) — lower is better — is
printed in two readings: ``score`` flags entries into the band around NFZs only;
``score_thesis_flags`` flags "every time the UAV comes too close to an obstacle", occluders
included (5.5.1; the thesis's UAV "met about 200 obstacles" an hour), which puts V_is in
the thesis's range (118–324), so the thesis's numbers sit beside that reading. T_lost %
and both flag counts are printed apart; the findings are decided on the thesis reading.
Rows marked "(ours)" go beyond the thesis.

``python -m mpctrack.reproduce.ch5`` measures the bifurcations and obstacles the target meets
per hour in each road world (the thesis's measure of road complexity).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mpctrack.reproduce.solvers import derive_with
from mpctrack.reproduce.spec import Cell, Samples, TableSpec, paired_check, register_table
from mpctrack.reproduce.stats import Verdict, paired_verdict, weakest

Means = Mapping[tuple[str, str], Mapping[str, float]]
# Method columns and the planner-variant prefix each uses in the ch5 formulations. To add
# a method (e.g. NMPC), add it here and give every ch5 formulation its "<prefix>-pred",
# "<prefix>-none", … variants (the thesis has numbers for Greedy and A* only).
METHODS = (("Greedy", "greedy"), ("A*", "astar"), ("NMPC", "nmpc"), ("LTV-MPC", "ltv"))
COLUMNS = tuple(label for label, _ in METHODS)
KIND = dict(METHODS)
THESIS_COLUMNS = ("Greedy", "A*")  # the order of the thesis's number pairs below
# 1 h runs in the formulations (thesis: "about one hour"); quick: 100 s, 1 seed, the
# thesis's rows (a first look for a newcomer: `reproduce all --quick` within 300 CPU-s, so
# its findings say "too small to decide")
RUNS = dict(seeds=5, quick_seeds=1, quick_duration=100.0)
VIS_IS = "score_thesis_flags"  # the V_is reading the thesis's numbers are compared with
# both V_is readings, their first term and their flag counts, apart (issue 16, item 3)
SCORES = (VIS_IS, "score", "lost_pct", "thesis_flags", "flags")

PRED, NONE = "Road + target prediction", "Road + no target prediction"
THESIS_MID = "Road + midpoint exactly as the thesis (ours: no dead reckoning)"
PATH = "Road + road-path prediction (ours)"
OFF_PRED, OFF_NONE = "Off-road + target prediction", "Off-road + no target prediction"
ROAD_ROWS = (PRED, NONE, THESIS_MID, PATH)
ROAD_VARIANT = {PRED: "pred", NONE: "none", THESIS_MID: "pred-thesis", PATH: "path"}

# thesis scores V_is: Tables 5.1-5.3 (Greedy, A*)
THESIS = {
    "simple": {PRED: (133.2, 118.2), NONE: (167.2, 145.7), OFF_PRED: (194.7, 139.2),
               OFF_NONE: (183.0, 120.0)},
    "medium": {PRED: (155.2, 143.2), NONE: (205.7, 206.1)},
    "complex": {PRED: (310.1, 150.2), NONE: (324.3, 221.5)},
}
WORLDS = {"simple": "ch5-road-simple", "medium": "ch5-road-medium",
          "complex": "ch5-road-complex"}

DEAD_RECKONING_NOTE = (
    "Our UAV knows only the target's last sighting (docs/architecture.md), where the thesis's was "
    "given \"the actual target position\" (5.5.1): a target lost behind a dome would "
    "otherwise be lost for good. So every variant dead-reckons a hidden target's "
    "sighting at its last seen velocity — along the roads for the road predictors, "
    "straight on (for at most 10 s off-road) for \"no prediction\"; the row \"midpoint "
    "exactly as the thesis\" switches that off.")
BIMODAL_NOTE = (
    "Runs are bimodal: the UAV either keeps the target (τ_vis ≈ 94–98%) or, now and "
    "then, loses it for good — a hidden target whose estimate went down the wrong road "
    "(1 crossroads in 5 is taken at random) — and one such run moves a cell's mean by "
    "several points; per-seed metrics are in results.jsonl.")


def _thesis_score(value: float | None) -> dict[str, float]:
    return {} if value is None else {VIS_IS: value}


def _thesis_pair(pair: tuple[float, float] | None, col: str) -> dict[str, float]:
    """The thesis's (Greedy, A*) number for column ``col`` (none for other methods)."""
    if pair is None or col not in THESIS_COLUMNS:
        return {}
    return _thesis_score(pair[THESIS_COLUMNS.index(col)])


def _road_cells(world: str) -> dict[tuple[str, str], Cell]:
    cells = {}
    for row in ROAD_ROWS:
        for col in COLUMNS:
            cells[(row, col)] = Cell(WORLDS[world], f"{KIND[col]}-{ROAD_VARIANT[row]}",
                                     _thesis_pair(THESIS[world].get(row), col))
    return cells


# ------------------------------------------------------------------------ checks
def _astar_beats_greedy(row: str, metric: str = VIS_IS):  # noqa: ANN202 - a check
    return paired_check((row, "A*"), (row, "Greedy"), metric, "lower",
                        f"A* below Greedy, {row} ({{ours:.2f}} vs {{theirs:.2f}})")


def _prediction_helps(pred: str, none: str, col: str, better: bool = True):  # noqa: ANN202
    if better:
        return paired_check((pred, col), (none, col), VIS_IS, "lower",
                            f"{col}: prediction helps ({pred} {{ours:.2f}} < {none} "
                            "{theirs:.2f})")
    return paired_check((none, col), (pred, col), VIS_IS, "lower",
                        f"{col}, off-road: no prediction beats prediction (thesis; "
                        "{ours:.2f} vs {theirs:.2f})")


def _road_checks(rows: tuple[str, ...]) -> tuple[Any, ...]:
    return tuple([_astar_beats_greedy(r) for r in rows]
                 + [_prediction_helps(PRED, NONE, c) for c in COLUMNS])


# ------------------------------------------------------------------------ figures
def _figure(formulation: str, planner: str, out: Path, duration: float | None, title: str
            ) -> tuple[Path, str]:
    """One run of the table (seed 0, the table's duration) drawn with its world."""
    from mpctrack.experiments import plots
    from mpctrack.reproduce.runner import figure_run

    res, how = figure_run(out.parent, formulation, planner, duration)
    m = res.metrics
    length = res.log.t[-1] + res.log.t[1] - res.log.t[0]
    plots.trajectory(res, out, title=f"{title}\n{formulation} · {planner} · seed 0 · "
                                     f"{length:.0f} s · τ_vis {100 * m['visibility_ratio']:.1f} %"
                                     f" · NFZ incursions {m['nfz_incursions']}")
    return out, f"{title}: {how}."


def _fig_5_15(out_dir: Any, quick: bool) -> list[tuple[Path, str]]:
    return [_figure("ch5-road-simple", "greedy-pred", Path(out_dir) / "fig-5.15-road.png",
                    RUNS["quick_duration"] if quick else None,
                    "Fig. 5.15: the UAV pursuing the target on a road (greedy)")]


def _fig_5_18(out_dir: Any, quick: bool) -> list[tuple[Path, str]]:
    return [_figure("ch5-team-2uav", "hierarchical", Path(out_dir) / "fig-5.18-two-uavs.png",
                    RUNS["quick_duration"] if quick else T55_DURATION,
                    "Fig. 5.18: two UAVs (hierarchical) chasing an evasive target")]


def _fig_prelim(out_dir: Any, quick: bool) -> list[tuple[Path, str]]:
    return [_figure("ch5-prelim", "astar", Path(out_dir) / "prelim-5.5-astar.png",
                    PRELIM_QUICK if quick else None, "5.5.1 preliminary run: A*")]


PRELIM_QUICK = 150.0  # s
T55_DURATION = 900.0  # s


# ------------------------------------------------------------------------ tables
register_table(TableSpec(
    name="prelim-5.5",
    title="preliminary run: neutral target on a large circle",
    thesis_ref="5.5.1 \"Preliminary Simulations\" (90 min; A* 142, Greedy 245)",
    metrics=SCORES,
    rows=("Target on a circle, UAV within 100 m",),
    columns=COLUMNS,
    cells={("Target on a circle, UAV within 100 m", c): Cell("ch5-prelim", KIND[c],
                                                            _thesis_pair((245.0, 142.0), c))
           for c in COLUMNS},
    checks=(_astar_beats_greedy("Target on a circle, UAV within 100 m"),),
    notes=("Greedy: D = 41 constant-bank paths; A*: b = 6 bank values per node (the "
           "thesis's \"cropped to 6\"), both over N = 6 steps of 2 s, the same J_i^d "
           "(R_max = 100 m, camera range 100 m). 90 min runs (quick: 150 s). The run is "
           "deterministic — the circle target and the planners draw no random numbers (the "
           "full run's seeds 0 and 1 give the same metrics in every column) — so one run "
           "is the answer: the full run's two seeds repeat it (CI ± 0), the quick run has "
           "one."),
    figures=_fig_prelim, deterministic=True, ours=True,
    duration=None, seeds=2, quick_seeds=1, quick_duration=PRELIM_QUICK,
))

_t51_cells = _road_cells("simple")
for _row, _v in ((OFF_PRED, "pred"), (OFF_NONE, "none")):
    for _c in COLUMNS:
        _t51_cells[(_row, _c)] = Cell("ch5-offroad", f"{KIND[_c]}-{_v}",
                                      _thesis_pair(THESIS["simple"][_row], _c))

def _solvers(world: str, *extra: tuple[str, str, str]) -> Any:
    """The "solvers on identical instances" section (reproduce/solvers.py) of a table;
    not in a quick run, whose 300 CPU-s budget it would exceed on its own."""
    rows = tuple((r, WORLDS[world], ROAD_VARIANT[r]) for r in ROAD_ROWS) + extra
    full = derive_with(rows, None)

    def derive(samples: Samples) -> str:
        if getattr(samples, "quick", False):
            return ("### Solvers on identical instances\n\nNot in the quick run (its solves "
                    "alone exceed the quick run's CPU budget): the full `mpctrack reproduce "
                    "table-5.x` has it, and `mpctrack compare` draws it for any instance set.")
        return full(samples)
    return derive


register_table(TableSpec(
    name="table-5.1",
    title="very simple road network, and the off-road evader",
    thesis_ref="Table 5.1 (about 60 bifurcations and 200 obstacles met per hour)",
    metrics=SCORES,
    rows=(*ROAD_ROWS, OFF_PRED, OFF_NONE),
    columns=COLUMNS,
    cells=_t51_cells,
    checks=(*_road_checks((PRED, NONE, OFF_PRED, OFF_NONE)),
            _prediction_helps(OFF_PRED, OFF_NONE, "Greedy", better=False),
            _prediction_helps(OFF_PRED, OFF_NONE, "A*", better=False)),
    notes=("Road rows: ch5-road-simple (stealthy target, eq. 5.13; ~60 bifurcations and "
           "~210 obstacles met per hour, measured by `python -m mpctrack.reproduce.ch5`). "
           "Off-road rows: ch5-offroad (evader doing greedy on J_i^t, eq. 5.9); its "
           "prediction is greedy on the target's own J_i^t with the target's weights (the "
           "thesis's rational-player assumption). " + DEAD_RECKONING_NOTE + " "
           + BIMODAL_NOTE),
    figures=_fig_5_15,
    derive=_solvers("simple", (OFF_PRED, "ch5-offroad", "pred"), (OFF_NONE, "ch5-offroad", "none")),
    quick_rows=(PRED, NONE, OFF_PRED, OFF_NONE),
    **RUNS,
))

register_table(TableSpec(
    name="table-5.2",
    title="medium complexity road network",
    thesis_ref="Table 5.2 (120 bifurcations and 200 obstacles)",
    metrics=SCORES,
    rows=ROAD_ROWS,
    columns=COLUMNS,
    cells=_road_cells("medium"),
    checks=_road_checks((PRED, NONE)),
    derive=_solvers("medium"), quick_rows=(PRED, NONE),
    notes=("ch5-road-medium: every node of the 9 × 9 grid kept (~115 bifurcations and "
           "~195 obstacles met per hour, measured). " + DEAD_RECKONING_NOTE + " "
           + BIMODAL_NOTE),
    **RUNS,
))

register_table(TableSpec(
    name="table-5.3",
    title="complex road network",
    thesis_ref="Table 5.3 (120 bifurcations and 300 obstacles)",
    metrics=SCORES,
    rows=ROAD_ROWS,
    columns=COLUMNS,
    cells=_road_cells("complex"),
    checks=_road_checks((PRED, NONE)),
    derive=_solvers("complex"), quick_rows=(PRED, NONE),
    notes=("ch5-road-complex: the medium network with more domes (~115 bifurcations and "
           "~300 obstacles met per hour, measured). " + DEAD_RECKONING_NOTE + " "
           + BIMODAL_NOTE),
    **RUNS,
))


# ------------------------------------------------------------------- table 5.4
T54_ROWS = tuple(f"{w.capitalize()} · {lab}" for w in WORLDS for lab in ("prediction",
                                                                         "no prediction"))
# printed Table 5.4 (captioned "Greedy − A*"); it equals no-prediction − prediction
T54_PRINTED = {"simple": (34.0, 27.5), "medium": (50.5, 64.9), "complex": (14.2, 71.3)}


def _t54_cells() -> dict[tuple[str, str], Cell]:
    cells = {}
    for w in WORLDS:
        for lab, row in (("prediction", PRED), ("no prediction", NONE)):
            for col in COLUMNS:
                cells[(f"{w.capitalize()} · {lab}", col)] = Cell(
                    WORLDS[w], f"{KIND[col]}-{ROAD_VARIANT[row]}",
                    _thesis_pair(THESIS[w][row], col))
    return cells


def _benefit(means: Means, w: str, col: str) -> float:
    return means[(f"{w.capitalize()} · no prediction", col)][VIS_IS] - \
        means[(f"{w.capitalize()} · prediction", col)][VIS_IS]


def _benefits(samples: Samples, w: str, col: str) -> list[float]:
    """Per seed (seeds 0…N−1 of the table): the benefit of prediction on world ``w``."""
    keys = (f"{w.capitalize()} · no prediction", col), (f"{w.capitalize()} · prediction", col)
    seeds = sorted(set(samples.seeds(keys[0])) & set(samples.seeds(keys[1])))
    a, b = (samples.values(k, VIS_IS, seeds) for k in keys)
    return [x - y for x, y in zip(a, b, strict=True)]


def _more_benefit(samples: Samples, w1: str, w2: str, col: str) -> Verdict:
    """Benefit on ``w1`` above benefit on ``w2``, paired by seed (the worlds differ, so
    the pairing is nominal: a paired test on independent samples stays valid)."""
    a, b = _benefits(samples, w1, col), _benefits(samples, w2, col)
    n = min(len(a), len(b))
    return paired_verdict(a[:n], b[:n], "higher")


def _t54_derive(means: Means) -> str:
    lines = ["Benefit of prediction, V_is(no prediction) − V_is(prediction), thesis flags "
             "reading — what the thesis's Table 5.4 prints:", "",
             "| road network | Greedy thesis | Greedy ours | A* thesis | A* ours |",
             "|---|---|---|---|---|"]
    for w in WORLDS:
        g, a = T54_PRINTED[w]
        lines.append(f"| {w} | {g:.1f} | {_benefit(means, w, 'Greedy'):.2f} | {a:.1f} | "
                     f"{_benefit(means, w, 'A*'):.2f} |")
    lines += ["", "Greedy − A* score, derived from Tables 5.1–5.3 (what the caption says):",
              "", "| road network | with prediction thesis | ours | without prediction "
                  "thesis | ours |", "|---|---|---|---|---|"]
    for w in WORLDS:
        row = [w]
        for lab, trow in (("prediction", PRED), ("no prediction", NONE)):
            g, a = THESIS[w][trow]
            key = f"{w.capitalize()} · {lab}"
            ours = means[(key, "Greedy")][VIS_IS] - means[(key, "A*")][VIS_IS]
            row += [f"{g - a:.1f}", f"{ours:.2f}"]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def _benefit_grows(col: str):  # noqa: ANN202 - a check
    def check(samples: Samples) -> tuple[str, Verdict]:
        b = [_benefit(samples, w, col) for w in WORLDS]
        v = weakest([_more_benefit(samples, "medium", "simple", col),
                     _more_benefit(samples, "complex", "medium", col)])
        return (f"{col}: the benefit of prediction grows with road complexity (simple "
                f"{b[0]:.2f}, medium {b[1]:.2f}, complex {b[2]:.2f})", v)
    return check


def _benefit_complex_over_simple(col: str):  # noqa: ANN202 - a check
    def check(samples: Samples) -> tuple[str, Verdict]:
        s, c = _benefit(samples, "simple", col), _benefit(samples, "complex", col)
        return (f"{col}: prediction helps more on the complex network than on the simple "
                f"one ({c:.2f} vs {s:.2f})", _more_benefit(samples, "complex", "simple", col))
    return check


register_table(TableSpec(
    name="table-5.4",
    title="Greedy − A* and the benefit of prediction across road complexities",
    thesis_ref="Table 5.4, derived from Tables 5.1–5.3",
    metrics=(VIS_IS, "score"),
    rows=T54_ROWS,
    columns=COLUMNS,
    cells=_t54_cells(),
    derive=_t54_derive,
    checks=(_benefit_complex_over_simple("Greedy"), _benefit_complex_over_simple("A*"),
            _benefit_grows("A*")),
    notes=("The thesis captions Table 5.4 \"Greedy − A* score differences\", but its "
           "numbers are the *no-prediction − prediction* differences of Tables 5.1–5.3 "
           "per method (e.g. simple, greedy: 167.2 − 133.2 = 34.0; complex, A*: 221.5 − "
           "150.2 = 71.3; medium, A*: 206.1 − 143.2 = 62.9, printed 64.9). We print both: "
           "the benefit of prediction, beside the printed numbers, and greedy − A*, beside "
           "the values derived from 5.1–5.3. The cells are those of Tables 5.1–5.3 (the "
           "runs are shared when tables run together)."),
    **RUNS,
))


# ------------------------------------------------------------------- table 5.5
T55_ROW = "Vis Loss (sec)"
T55_COLS = ("1 UAV", "2 UAVs (UAV2: Random)", "2 UAVs (UAV2: Hierarchical)",
            "1 UAV (NMPC)", "2 UAVs (Hierarchical, NMPC)", "1 UAV (LTV-MPC)",
            "2 UAVs (Hierarchical, LTV-MPC)")  # the last four: ours, beyond the thesis


def _less_loss(a: str, b: str):  # noqa: ANN202 - a check
    return paired_check((T55_ROW, a), (T55_ROW, b), "vis_loss_s", "lower",
                        f"{a} loses the target for less time than {b} ({{ours:.1f}} s vs "
                        "{theirs:.1f} s)")


register_table(TableSpec(
    name="table-5.5",
    title="one UAV, one plus a random UAV, two hierarchical UAVs",
    thesis_ref="Table 5.5 (5.6.3: losses of 93, 69 and 48 s)",
    metrics=("vis_loss_s", "lost_pct", "leader_lost_s", "partner_only_s",
             "partner_nearest_pct"),
    rows=(T55_ROW,),
    columns=T55_COLS,
    cells={
        (T55_ROW, T55_COLS[0]): Cell("ch5-team-1uav", "astar", {"vis_loss_s": 93.0}),
        (T55_ROW, T55_COLS[1]): Cell("ch5-team-2uav", "leader-random", {"vis_loss_s": 69.0}),
        (T55_ROW, T55_COLS[2]): Cell("ch5-team-2uav", "hierarchical", {"vis_loss_s": 48.0}),
        (T55_ROW, T55_COLS[3]): Cell("ch5-team-1uav", "nmpc"),
        (T55_ROW, T55_COLS[4]): Cell("ch5-team-2uav", "hierarchical-nmpc"),
        (T55_ROW, T55_COLS[5]): Cell("ch5-team-1uav", "ltv"),
        (T55_ROW, T55_COLS[6]): Cell("ch5-team-2uav", "hierarchical-ltv"),
    },
    checks=(_less_loss(T55_COLS[2], T55_COLS[1]), _less_loss(T55_COLS[1], T55_COLS[0]),
            _less_loss(T55_COLS[2], T55_COLS[0])),
    notes=("The off-road arena of ch5-offroad with an evader hiding from the nearest UAV "
           "(J_sh^t, eq. 5.15); team visibility is the OR (eq. 5.17). UAV I: A* "
           "without prediction; hierarchical UAV II: A* against UAV I's plan with the "
           "no-overlap term w_ov·J_ov (5.6.1); random UAV II: pseudo-random arcs. "
           "**Duration: 900 s runs** (quick: 150 s), the span of the thesis's loss-against-"
           "time graph (Fig. 5.17, about 15 min); the formulations' own 1 h runs lose "
           "more, the loss growing about linearly with time. Why UAV II at random helps "
           "or not: `leader_lost_s` is UAV I's own loss in the team, `partner_only_s` the "
           "seconds only UAV II sees the target (the team's whole gain over UAV I), "
           "`partner_nearest_pct` the share of time UAV II is the nearer UAV (our evader "
           "hides from the *nearest* UAV). A random UAV II is seldom the nearer one, so "
           "the evader keeps hiding from UAV I as when alone, and UAV II seldom sees the "
           "target alone: what separates its column from one UAV's is UAV I's own loss, "
           "which varies from run to run (the runs diverge), not UAV II's cover; a "
           "hierarchical UAV II is the nearer one most of the time, draws the evader's "
           "hiding and covers UAV I's longer losses. " + DEAD_RECKONING_NOTE),
    figures=_fig_5_18,
    **{**RUNS, "seeds": 8},
    duration=T55_DURATION,
))


# ---------------------------------------------------------- road complexity measure
def encounters(result: Any, obstacle_gap: float = 30.0) -> dict[str, float]:
    """Bifurcations and obstacles the target meets per hour in a run (thesis 5.5.1).

    A bifurcation is met when the target passes within 3 m of a crossroads node; an
    obstacle when the target comes within ``obstacle_gap`` m of its edge (each approach
    counted once).
    """
    world, log = result.formulation.world, result.log
    xy = log.target[:, :2]
    hours = len(log.t) * result.formulation.sim.dt / 3600.0

    def approaches(near: np.ndarray) -> int:
        return int(near[0].sum() + np.sum(near[1:] & ~near[:-1]))

    out: dict[str, float] = {}
    cross = world.crossroads()
    if cross:
        pos = world.road_positions()[cross]
        out["bifurcations_per_h"] = approaches(
            np.linalg.norm(xy[:, None] - pos[None], axis=2) < 3.0) / hours
    centers, radii, _ = world.occluder_discs()
    if len(radii):
        gap = np.linalg.norm(xy[:, None] - centers[None], axis=2) - radii[None]
        out["obstacles_per_h"] = approaches(gap < obstacle_gap) / hours
    return out


def main() -> None:  # pragma: no cover - a measuring script
    from mpctrack.problem.load import find_formulation
    from mpctrack.sim.build import load_formulation
    from mpctrack.sim.loop import simulate

    for name in WORLDS.values():
        form = load_formulation(find_formulation(name))
        w = form.world
        for seed in range(3):
            res = simulate(form, "astar-pred", seed=seed, duration=3600.0)
            enc = encounters(res)
            print(f"{name} seed {seed}: {len(w.crossroads())} crossroads, "
                  f"{w.n_occluders} domes, {len(w.nfz_radii)} NFZs; met per hour: "
                  f"{enc['bifurcations_per_h']:.0f} bifurcations, "
                  f"{enc['obstacles_per_h']:.0f} obstacles", flush=True)


if __name__ == "__main__":  # pragma: no cover
    main()
