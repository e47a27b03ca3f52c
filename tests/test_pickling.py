"""Every exception type of the package survives a trip through pickle (issue 24, item 1).

Process-pool and Dask workers send a task's exception back pickled; an exception whose
``__init__`` takes other arguments than ``Exception``'s one message cannot be rebuilt, and
one such failure once broke every pending task of a run (``BrokenProcessPool``). The
exception classes are found by reading the package's source (no import of optional
extras), so a new one without an example below fails :func:`test_every_exception_has_an_example`.
"""

from __future__ import annotations

import ast
import builtins
import importlib
import pickle
from pathlib import Path
from typing import Any

import pytest

import mpctrack

ROOT = Path(mpctrack.__file__).parent

# module:Class → constructor arguments of one example
EXAMPLES: dict[str, tuple[Any, ...]] = {
    "mpctrack.problem.config:FormulationError": ("f.toml", "planners.a.horizon", "must be > 0"),
    "mpctrack.problem.config:ConfigValueError": ("horizon", "must be > 0", True),
    "mpctrack.cli:UsageError": ("--planners", "name at least one planner"),
    "mpctrack.games.solvers.result:GameSolverError": ("the LP is infeasible",),
    "mpctrack.games.solvers.pure:_BudgetExhausted": (),
    "mpctrack.experiments.sweep:TaskError": ("OddError", "plugin.OddError: odd 1 2",
                                             "Traceback (most recent call last): …"),
    "mpctrack.experiments.game_checks:SolverTimeout": ("lemke-howson ran past 5 s",),
    "mpctrack.experiments.game_compare:Skip": ("not zero-sum",),
    "mpctrack.reproduce.table:LeftOut": (("row", "col"),),
}


def _is_exception_base(base: ast.expr, local: set[str]) -> bool:
    name = base.attr if isinstance(base, ast.Attribute) else getattr(base, "id", "")
    known = getattr(builtins, name, None)
    return name in local or (isinstance(known, type) and issubclass(known, BaseException))


def exception_classes() -> list[str]:
    """``module:Class`` of every class in the package that derives from an exception."""
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        module = ".".join(("mpctrack", *path.relative_to(ROOT).with_suffix("").parts))
        module = module.removesuffix(".__init__")
        local: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and any(_is_exception_base(b, local)
                                                      for b in node.bases):
                local.add(node.name)
                found.append(f"{module}:{node.name}")
    return found


def test_every_exception_has_an_example() -> None:
    found = exception_classes()
    assert "mpctrack.problem.config:FormulationError" in found  # the discovery works
    assert set(found) == set(EXAMPLES), "add an example for each new exception type"


def _fields(err: BaseException) -> dict[str, Any]:
    return {k: v for k, v in vars(err).items() if not k.startswith("__")}


@pytest.mark.parametrize("where", sorted(EXAMPLES))
def test_round_trip(where: str) -> None:
    module, name = where.split(":")
    cls = getattr(importlib.import_module(module), name)
    err = cls(*EXAMPLES[where])
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is cls
    assert str(back) == str(err) and back.args == err.args
    assert _fields(back) == _fields(err)


def test_formulation_error_fields_and_notes_survive() -> None:
    from mpctrack.problem.config import ConfigValueError, FormulationError

    err = FormulationError("f", "x", "bad")
    err.add_note("raised in a worker")
    back = pickle.loads(pickle.dumps(err))
    assert (back.file, back.field, back.reason, str(back)) == ("f", "x", "bad", "f: x: bad")
    assert back.__notes__ == ["raised in a worker"]
    cve = pickle.loads(pickle.dumps(ConfigValueError("a.b", "too small", absolute=True)))
    assert (cve.field, cve.reason, cve.absolute) == ("a.b", "too small", True)
