"""mpctrack — UAV ground-target tracking research toolbox.

Reactive guidance (thesis ch. 4), predictive greedy / A* search and NMPC (ch. 5) and
matrix games on a board (ch. 6), compared on one world model, one closed-loop simulator
and one set of metrics. Source: Theodorakopoulos, "On autonomous target tracking for
UAVs", LAAS-CNRS, 2009. The layers are described in ``docs/architecture.md``; this module
only re-exports the public API.

>>> import mpctrack
>>> form = mpctrack.load_formulation(mpctrack.find_formulation("ch4-static"))
>>> result = mpctrack.simulate(form, planner="target-aim", seed=0, duration=60)
>>> sorted(result.metrics)[:3]
['decision_ms_median', 'decision_ms_p95', 'duration_s']
"""

from mpctrack.experiments import results
from mpctrack.experiments.compare import compare
from mpctrack.interfaces import Context, Decision, Observation, Planner
from mpctrack.problem.config import FormulationError, option
from mpctrack.problem.load import find_formulation
from mpctrack.problem.registry import (
    register_cost_term,
    register_planner,
    register_predictor,
    register_target,
)
from mpctrack.problem.schema import Formulation
from mpctrack.sim.build import formulation_from_dict, load_formulation, loads_formulation
from mpctrack.sim.loop import RunResult, simulate
from mpctrack.world.world import World

__all__ = [
    "Context",
    "Decision",
    "Formulation",
    "FormulationError",
    "Observation",
    "Planner",
    "RunResult",
    "World",
    "compare",
    "find_formulation",
    "formulation_from_dict",
    "load_formulation",
    "loads_formulation",
    "option",
    "register_cost_term",
    "register_planner",
    "register_predictor",
    "register_target",
    "results",
    "simulate",
]
__version__ = "0.1.0"
