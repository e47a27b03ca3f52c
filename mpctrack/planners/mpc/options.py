"""Options shared by the MPC planners (:mod:`mpctrack.planners.mpc.core`, re-exported there):
the horizon, costs and guard of the search planners plus the optimiser's constraints, initial
guesses, the answer checks' tolerances (:mod:`mpctrack.planners.mpc.checks`) and code
generation (:mod:`mpctrack.planners.mpc.codegen`)."""

from __future__ import annotations

from dataclasses import dataclass

from mpctrack.planners.search import SearchOptions
from mpctrack.problem.config import option


# ------------------------------------------------------------------------- options
@dataclass(frozen=True)
class MPCOptions(SearchOptions):
    """What NMPC and LTV-MPC share on top of the search options (horizon N, step δT,
    predictor, cost weights, guard). Defaults are our choices; the thesis has no MPC."""

    smooth_m: float = option(
        "μ of the smooth hinges inside the optimiser when cost.smooth_m = 0, m (the "
        "reported cost is always the exact J_p)",
        gt=0, default=1.0)
    fov_smooth_m: float = option(
        "δ of the smooth J_f inside the optimiser, m: the target distance in J_f (eq. 5.6) "
        "becomes √(d² + δ²), so the bearing term fades out near the target instead of "
        "flipping as the UAV passes over it (converged solvers stall on that flip; the "
        "reported cost is always the exact J_p); 0: the exact J_f",
        ge=0, default=0.0)
    fov_smooth_moving_m: float = option(
        "δ of the smooth J_f while the target is seen moving, m: the planner chooses δ from "
        "the last observed target speed, fov_smooth_m below fov_smooth_speed and this one "
        "above (hysteresis fov_smooth_band); δ is then a parameter of the compiled NLP "
        "(needs weights_as_params and fov_smooth_m > 0), so switching never recompiles; 0: "
        "off, δ = fov_smooth_m always",
        ge=0, default=0.0)
    fov_smooth_speed: float = option(
        "observed target speed above which δ = fov_smooth_moving_m, m/s", gt=0, default=2.5)
    fov_smooth_band: float = option(
        "hysteresis of the δ switch, m/s: back to fov_smooth_m only once the observed speed "
        "drops below fov_smooth_speed − band (a noisy speed near the threshold does not "
        "flip δ every decision)",
        ge=0, default=0.5)
    nfz_margin: float = option(
        "hard constraint d_i ≥ R_i + margin at the constraint points, m", ge=0, default=5.0)
    nfz_substeps: int = option(
        "constraint points per interval (the last is the node)", ge=1, le=20, default=2)
    nfz_slots: int = option(
        "NFZs constrained at once: the nearest within reach", ge=0, le=64, default=4)
    nfz_slack: float = option(
        "weight w_s of the slack s ≥ 0 on the NFZ constraints: w_s·(s + s²/2), exact for "
        "w_s above the multipliers; 0: hard constraints, no slack",
        ge=0, default=0.0)
    occ_slots: int = option(
        "occluders whose shadow term J_sh^d is optimised: the most relevant within reach", ge=0,
        le=256, default=8)
    bank_rate_max: float | None = option(
        "bank-rate bound on the plan, per second (the aircraft's own limit applies too)",
        angle=True, gt=0, default=None)
    greedy_init: bool = option(
        "start from the best constant-bank path when it beats the shifted plan on J_p",
        default=True)
    greedy_init_every: int = option(
        "k: the greedy initial guess (greedy_init) at every k-th decision only, and "
        "whenever no shifted plan is left; in between the shifted plan alone (1: every "
        "decision)",
        ge=1, le=10000, default=1)
    astar_init: int = option(
        "b > 0: also seed from the A* plan with b bank values per node (the search "
        "planners' tree on the same J_p) when it beats the other guesses on J_p; 0: off",
        ge=0, le=101, default=0)
    fallback_bank_values: int = option(
        "D of the greedy fallback and of the greedy initial guess", ge=1, le=1001, default=41)
    max_iter: int = option(
        "solver iteration limit (0 forces a failure, for tests)", ge=0, le=100000, default=100)
    check_bound_tol: float = option(
        "tolerance of the answer check on the bank bounds and bank-rate bound (rad), the "
        "pinned X_0 and the slacks ≥ 0 (mpctrack.planners.mpc.checks); the default covers "
        "OSQP's eps = 1e-4 (LTV-MPC), converged NLP solvers keep their bounds to ~1e-8",
        ge=0, default=1e-3)
    check_defect_tol: float = option(
        "tolerance of the answer check on the dynamics defects, m / rad: the returned "
        "shooting-node states against the returned commands re-rolled with the shared model "
        "(where the solver returns states; RTI: against the dynamics linearised at its "
        "guess, which its one SQP step satisfies); measured on ch4/ch5 closed loops: fatrop "
        "≤ 1.8e-6, ipopt ≤ 2.1e-5, sqpmethod ≤ 3.7e-4, RTI ≤ 1e-12; a wrong answer is off by "
        "metres",
        ge=0, default=1e-2)
    check_nfz_tol: float = option(
        "tolerance of the answer check on the NFZ constraints d_i + s ≥ R_i + nfz_margin at "
        "the constraint points of the re-rolled plan, m",
        ge=0, default=0.5)
    weights_as_params: bool = option(
        "the cost weights (w_e, w_o, w_sh, w_f, w_track, the user terms', w_ov, the slack's "
        "w_s, the depth weights of α) enter the compiled functions as parameters, so one "
        "compile serves every value of them (which terms exist is still decided by weight "
        "> 0); false: constants of the graph (one compile per value)",
        default=True)
    compile: bool = option(
        "generate C for the CasADi functions and build it with the system compiler (cached "
        "on disk per problem structure, mpctrack.planners.mpc.codegen); without a compiler, "
        "one warning and the interpreted functions",
        default=True)


__all__ = ["MPCOptions"]
