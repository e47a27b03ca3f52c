"""Decision makers. Every planner implements :class:`mpctrack.interfaces.Planner`."""

from mpctrack.interfaces import Context, Decision, Observation, Planner

__all__ = ["Context", "Decision", "Observation", "Planner"]
