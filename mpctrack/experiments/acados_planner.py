"""Plugin: the acados peer as the public planner kind ``acados`` (issue 23 item 5).

``mpctrack run F --plugin mpctrack.experiments.acados_planner`` lets a formulation's
variant say ``kind = "acados"`` (options: :class:`~mpctrack.experiments.acados_peer.
AcadosOptions`) and fly acados' RTI or SQP on the same OCP as ``nmpc`` in closed loop.
It is a plugin rather than a shipped entry point because the suites that fly every listed
planner on random worlds would generate and compile one acados solver per world.
"""

from __future__ import annotations

from mpctrack.experiments.acados_peer import AcadosOptions, acados_planner
from mpctrack.problem.registry import register_planner

register_planner("acados", AcadosOptions)(acados_planner)

__all__: list[str] = []
