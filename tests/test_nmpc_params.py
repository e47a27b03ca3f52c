"""Issue 23 item 4: cost weights are parameters of the compiled NMPC/LTV functions.

The NLP graph (what codegen's cache key is made of) is the same for every value of a weight,
so a sweep compiles once; with ``weights_as_params = false`` each value is a new graph (the
old behaviour, kept as the reference). Plans with the weights as parameters are bit-identical
to plans with them as constants. A compile announces itself on stderr and is counted.
"""

from __future__ import annotations

import dataclasses
import re

import casadi
import numpy as np
import pytest
from test_nmpc import _formulation, _obs, _planner

from mpctrack.planners.mpc import codegen

SWEEPS = {  # option path → five values (a cost weight, the depth discount, w_s)
    "cost.w_e": (0.5, 1.0, 2.0, 4.0, 8.0),
    "cost.w_o": (1.0, 5.0, 10.0, 20.0, 40.0),
    "cost.w_sh": (0.5, 1.0, 2.0, 3.0, 4.0),
    "cost.alpha": (0.6, 0.7, 0.8, 0.9, 1.0),
    "nfz_slack": (10.0, 50.0, 100.0, 200.0, 400.0),
}


@pytest.fixture(scope="module")
def form(tmp_path_factory):
    return _formulation(tmp_path_factory.mktemp("params"))


def _changes(pl_form, key: str, value: float, **extra) -> dict:
    cost = pl_form.planners["nmpc"].options.cost
    if key.startswith("cost."):
        return {"cost": dataclasses.replace(cost, **{key[5:]: value}), **extra}
    return {key: value, **extra}


def _graph(pl) -> str:
    """The serialised (f, g) of the NLP: what codegen.compiled_nlpsol keys its cache on."""
    nlp, _ = pl._build_nlp()
    return casadi.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).serialize()


@pytest.mark.parametrize("key", list(SWEEPS))
def test_one_graph_serves_a_sweep_of_a_weight(form, key):
    graphs = {_graph(_planner(form, compile=False, solver="rti", **_changes(form, key, v)))
              for v in SWEEPS[key]}
    assert len(graphs) == 1
    consts = {_graph(_planner(form, compile=False, solver="rti", weights_as_params=False,
                              **_changes(form, key, v))) for v in SWEEPS[key][:2]}
    assert len(consts) == 2  # as constants, each value is a new graph (a new compile)


@pytest.mark.parametrize("solver, variant", [("rti", "nmpc"), ("ipopt", "nmpc"),
                                             (None, "ltv")])
@pytest.mark.parametrize("key, value", [("cost.w_e", 3.0), ("cost.alpha", 0.7),
                                        ("nfz_slack", 50.0)])
def test_plans_with_weight_parameters_equal_plans_with_constants(form, solver, variant, key,
                                                                 value):
    """Three decisions in a row (shifted warm starts) bit for bit the same."""
    extra = {} if solver is None else {"solver": solver}
    plans = []
    for as_params in (True, False):
        pl = _planner(form, variant, compile=False, weights_as_params=as_params,
                      **_changes(form, key, value, **extra))
        out = []
        for t, state in ((0.0, [-300.0, 0.0, 0.0, 0.0]), (2.0, [-270.0, -5.0, -0.2, 0.1]),
                         (4.0, [-240.0, -15.0, -0.4, 0.2])):
            p = pl.plan(_obs(state, [0.0, -80.0], t))
            out.append((p.bank, p.info["cost"], p.path.copy()))
        plans.append(out)
    for a, b in zip(*plans, strict=True):
        assert a[0] == b[0] and a[1] == b[1]
        np.testing.assert_array_equal(a[2], b[2])


def test_weight_values_reach_the_nlp(form):
    """The parameter tail carries the weights: the NLP's cost at one point scales with w_e
    exactly as the constant-weight NLP's does (J_e alone: w_o = w_sh = 0)."""
    costs = {}
    for w_e in (1.0, 3.0):
        cost = dataclasses.replace(form.planners["nmpc"].options.cost, w_e=w_e, w_o=0.0,
                                   w_sh=0.0)
        for as_params in (True, False):
            pl = _planner(form, compile=False, cost=cost, weights_as_params=as_params,
                          greedy_init=False)
            step = pl.prepare(_obs([-300.0, 0.0, 0.0, 0.0], [0.0, -80.0]))
            nlp, _ = pl._build_nlp()
            f = casadi.Function("f", [nlp["x"], nlp["p"]], [nlp["f"]])
            w = pl.pack(pl.sub_states(step.state, step.guess_u), step.guess_u, step.nfz)
            costs[w_e, as_params] = float(f(w, step.p))
    assert costs[1.0, True] == costs[1.0, False] > 0
    assert costs[3.0, True] == costs[3.0, False] == pytest.approx(3.0 * costs[1.0, True])


def test_a_compile_is_announced_and_counted(tmp_path, monkeypatch, capsys):
    if codegen.compiler() is None:
        pytest.skip("no C compiler: nothing is compiled")
    monkeypatch.setenv("MPCTRACK_CACHE", str(tmp_path))
    x = casadi.SX.sym("x")
    f = casadi.Function("tiny_double", [x], [2 * x])
    n0 = codegen.compile_count()
    lib = codegen.compiled_functions("tiny", [f])
    assert lib is not None and float(lib[0](1.5)) == 3.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.fullmatch(
        r"mpctrack: compiled tiny \(\d+\.\d s, cached at .*tiny_[0-9a-f]{24}\.so\)", err[0]), err
    assert codegen.compile_count() == n0 + 1
    codegen.compiled_functions("tiny", [f])  # cached: silent, not counted
    assert capsys.readouterr().err == "" and codegen.compile_count() == n0 + 1
