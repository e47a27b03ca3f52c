"""Formulation fuzzing: every shipped formulation, mutated by hypothesis, through both
``load_formulation`` and ``mpctrack run``.

Mutations: fields removed, wrong types, NaN and ±inf, negative, zero, subnormal and huge
numbers, φmax ≥ 90°, dt ≤ 0, unknown keys (any text, control characters included),
unknown planners and behaviours, a UAV start inside a NFZ, an empty road network,
path-like names, deeply nested tables and arrays, truncated, byte-flipped, binary,
UTF-16 and non-UTF-8 files.

The contract (docs/architecture.md): a bad file gives one :class:`FormulationError` naming the
file, the field and the reason in one line, and ``mpctrack run`` exits 2 with the one
line ``mpctrack: error: <file>: <field>: <reason>`` on stderr, no traceback and no
``--out`` directory. Any other exception is a bug. A file that loads must run (a few
steps) or be refused by its planner's factory with a FormulationError.

Hand-written bad cases live in test_formulation.py; this file generates them.
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import functools
import io
import json
import math
import re
import tomllib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import scenarios as sc
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpctrack import load_formulation, simulate
from mpctrack.cli import main
from mpctrack.experiments.results import iter_records
from mpctrack.problem import registry
from mpctrack.problem.config import ConfigValueError, FormulationError, join, key_text
from mpctrack.problem.load import formulation_dir

SEEDS = {p.stem: tomllib.loads(p.read_text()) for p in sorted(formulation_dir().glob("*.toml"))}
TOP_KEYS = {"sim", "world", "uav", "target", "planner", "name", "description", "thesis",
            "metrics", "planners"}
EXAMPLE_S = 30.0  # watchdog per example: a hang is a bug
EXTRA_MEMORY = 3 << 30  # runaway allocations fail instead of swamping the machine

# --------------------------------------------------------------------- mutations
BAD_VALUES = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0, 0.0, -0.0, -1, -1.0, 5e-324, 1e-300,
                     -1e300, 1e300, 1e308, 2**63 - 1, -(2**63), 2**64, 10**30, 1000, 5000,
                     20000, True, False, "", "x", "../../etc/x", "a/b", "\n", "é\u202e",
                     [], {}, [1, "a"], [[]], [[1.0, 2.0]], {"a": {"b": {}}},
                     datetime.datetime(2020, 1, 1, 12, 0), datetime.date(2020, 1, 1),
                     datetime.time(1, 2, 3)]),
    st.floats(), st.integers(), st.text(max_size=12),
    st.lists(st.floats(allow_nan=True), max_size=4),
)
KEY_TEXT = st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=12)


def nodes(tree, limit: int = 40):
    """Every (path, value) below ``tree`` (dict keys and list indices), to ``limit``
    levels, depth first in a fixed order."""
    stack = [((), tree)]
    while stack:
        path, node = stack.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node) \
            if isinstance(node, list) else ()
        children = [(path + (k,), v) for k, v in items]
        yield from children
        if len(path) < limit:
            stack.extend(reversed(children))


def parent(tree, path):
    for k in path[:-1]:
        tree = tree[k]
    return tree


def first(data, *path, default=None):
    try:
        for k in path:
            data = data[k]
        return data
    except (KeyError, IndexError, TypeError):
        return default


@st.composite
def tree_mutation(draw, data):
    """Mutate the parsed formulation ``data`` in place; returns a description."""
    op = draw(st.sampled_from(["delete", "replace", "scale", "unknown-key", "start-in-nfz",
                               "bank", "dt", "planner", "behaviour", "roads", "name",
                               "deep-value"]))
    paths = [p for p, _ in nodes(data)]
    if op == "delete" and paths:
        p = draw(st.sampled_from(paths))
        del parent(data, p)[p[-1]]
    elif op == "replace" and paths:
        p = draw(st.sampled_from(paths))
        parent(data, p)[p[-1]] = draw(BAD_VALUES)
    elif op == "scale":
        nums = [p for p, v in nodes(data) if isinstance(v, int | float) and not
                isinstance(v, bool)]
        if not nums:
            return "scale: none"
        p = draw(st.sampled_from(nums))
        f = draw(st.sampled_from([-1, 0, 0.01, 0.5, 2, 10, 100, 1e-9, 1e9, 1e300, 10**20]))
        v = parent(data, p)[p[-1]]
        parent(data, p)[p[-1]] = v * f if not (isinstance(v, int) and isinstance(f, float)
                                               and abs(v * f) > 1e18) else float(v) * f
    elif op == "unknown-key":
        tables = [()] + [p for p, v in nodes(data) if isinstance(v, dict)]
        t = data
        for k in draw(st.sampled_from(tables)):
            t = t[k]
        t[draw(KEY_TEXT)] = draw(BAD_VALUES)
    elif op == "start-in-nfz":
        zones = first(data, "world", "nfz", default=[]) or []
        circles = [z for z in zones if isinstance(z, dict) and "center" in z]
        if not circles or not isinstance(data.get("uav"), list):
            data.setdefault("world", {})["nfz"] = [{"kind": "circle", "center": [0.0, 0.0],
                                                    "radius": 1e4}]
        else:
            data["uav"][0]["position"] = list(draw(st.sampled_from(circles))["center"])
    elif op == "bank":
        if isinstance(data.get("uav"), list) and data["uav"]:
            data["uav"][0]["bank_max_deg"] = draw(st.sampled_from(
                [90, 90.0, 90.0000001, 180.0, -30.0, 1e6]))
    elif op == "dt":
        data.setdefault("sim", {})["dt"] = draw(st.sampled_from(
            [0.0, -0.0, -0.5, -1e-300, 5e-324, 1e-12, 10.0000001, 1e9]))
    elif op == "planner":
        names = list(registry.planners()) + list(first(data, "planners", default={}) or {})
        data["planner"] = draw(st.sampled_from(names) | KEY_TEXT)
        if draw(st.booleans()):
            data.setdefault("planners", {})[draw(KEY_TEXT)] = {
                "kind": draw(st.sampled_from(list(registry.planners())) | KEY_TEXT),
                draw(KEY_TEXT): draw(BAD_VALUES)}
    elif op == "behaviour":
        data.setdefault("target", {})["behaviour"] = draw(
            st.sampled_from(list(registry.targets())) | KEY_TEXT)
    elif op == "roads":
        w = data.setdefault("world", {})
        w.pop("generate", None)
        w["roads"] = draw(st.sampled_from([{"nodes": [], "edges": []}, {},
                                           {"nodes": [[0.0, 0.0]], "edges": [[0, 0]]},
                                           {"nodes": [[0.0, 0.0], [0.0, 0.0]],
                                            "edges": [[0, 1]]},
                                           {"nodes": [[0.0, 0.0], [1.0, 0.0]],
                                            "edges": [[0, 5]]}]))
        if draw(st.booleans()):
            data.setdefault("target", {})["behaviour"] = "road-random"
    elif op == "name":
        data["name"] = draw(st.sampled_from(["../../etc/x", "/abs", "a/b", "..", ".", "",
                                             "ok-name_1.2", "x" * 300, "a\nb"]) | KEY_TEXT)
    elif op == "deep-value":
        depth = draw(st.sampled_from([5, 50, 500, 5000]))
        value: object = 1
        for _ in range(depth):
            value = [value] if draw(st.booleans()) else {"k": value}
        where = draw(st.sampled_from([("target", "options"), ("planners",), ("world",), ()]))
        t = data
        for k in where:
            t = t.setdefault(k, {}) if isinstance(t, dict) else t
        if isinstance(t, dict):
            t["deep"] = value
    return op


TEXT_OPS = ["none"] * 8 + ["truncate", "flip", "binary", "utf16", "latin1", "bom", "nul",
                          "deep-array", "deep-table", "dup-key"]


@st.composite
def mutated_file(draw):
    """``(seed name, description, file bytes)``."""
    name = draw(st.sampled_from(sorted(SEEDS)))
    data = copy.deepcopy(SEEDS[name])
    ops = [draw(tree_mutation(data)) for _ in range(draw(st.integers(1, 3)))]
    try:
        text = sc.to_toml(data)
    except RecursionError:  # our writer on a very deep value: write the text by hand
        text = sc.to_toml(SEEDS[name]) + "deep = " + "[" * 5000 + "]" * 5000 + "\n"
    raw = text.encode("utf-8")
    op = draw(st.sampled_from(TEXT_OPS))
    if op == "truncate":
        raw = raw[: draw(st.integers(0, max(0, len(raw) - 1)))]
    elif op == "flip" and raw:
        i = draw(st.integers(0, len(raw) - 1))
        raw = raw[:i] + bytes([raw[i] ^ draw(st.integers(1, 255))]) + raw[i + 1:]
    elif op == "binary":
        raw = draw(st.binary(min_size=1, max_size=200))
    elif op == "utf16":
        raw = text.encode("utf-16")
    elif op == "latin1":
        raw = raw + "\nname = \"caf\xe9\"\n".encode("latin-1")
    elif op == "bom":
        raw = b"\xef\xbb\xbf" + raw
    elif op == "nul":
        raw = raw.replace(b"\n", b"\n\x00", 1)
    elif op == "deep-array":
        n = draw(st.sampled_from([100, 1000, 100_000]))
        raw += b"\ndeep = " + b"[" * n + b"]" * n + b"\n"
    elif op == "deep-table":
        n = draw(st.sampled_from([100, 1000, 5000]))
        where = draw(st.sampled_from(["target.options.", "planners.x.", "world.", ""]))
        raw += f"\n[{where}{'.'.join(['a'] * n)}]\nx = 1\n".encode()
    elif op == "dup-key":
        raw += b"\n[sim]\ndt = 1.0\n"
    return name, f"{name}: {', '.join(ops)}; text: {op}", raw


def _file_keys(path: Path) -> set[str]:
    try:
        return set(tomllib.loads(path.read_text(encoding="utf-8")))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        return set()


def check_error(err: FormulationError, path: Path) -> None:
    """The FormulationError contract: file, a field, a reason, one line; the field is
    rooted at a formulation key or at a key of the file."""
    assert err.file == str(path), err
    assert isinstance(err.field, str) and err.field, err
    assert isinstance(err.reason, str) and err.reason, err
    assert "\n" not in str(err) and "\r" not in str(err), repr(str(err))
    assert err.field.isascii() or not err.field.startswith('"'), err.field
    assert field_root(err.field) in TOP_KEYS | {"<file>", "<toml>", "<top level>"} | {
        key_text(k) for k in _file_keys(path)}, f"implausible field {err.field!r}: {err}"


def field_root(field: str) -> str:
    """The first component of a dotted field name (a quoted key kept quoted)."""
    if field.startswith('"'):
        _, end = json.JSONDecoder().raw_decode(field)
        return field[:end]
    return re.split(r"[.\[]", field, maxsplit=1)[0]


def load_or_error(path: Path) -> object:
    with sc.time_limit(EXAMPLE_S, "load_formulation"), sc.memory_limit(EXTRA_MEMORY):
        try:
            return load_formulation(path)
        except FormulationError as err:
            return err


def cli_run(path: Path, out: Path, *extra: str) -> tuple[int, str, str]:
    """``mpctrack run`` in this process (same code as the console script)."""
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se), \
            sc.time_limit(EXAMPLE_S, "mpctrack run"), sc.memory_limit(EXTRA_MEMORY):
        rc = main(["run", str(path), "--out", str(out), *extra])
    return rc, so.getvalue(), se.getvalue()


def split_field(rest: str) -> tuple[str, str]:
    """``(field, reason)`` of ``"<field>: <reason>"``; quoted keys may hold ': '."""
    i = 0
    while i < len(rest):
        if rest[i] == '"':
            _, i = json.JSONDecoder().raw_decode(rest, i)
            continue
        if rest.startswith(": ", i):
            return rest[:i], rest[i + 2:]
        i += 1
    raise AssertionError(f"no ': ' after the field in {rest!r}")


def check_cli_error(rc: int, stderr: str, path: Path, out: Path) -> dict[str, str]:
    """Exit 2, one line ``mpctrack: error: <file>: <field>: <reason>``, no --out dir."""
    assert rc == 2, f"exit {rc}: {stderr}"
    assert "Traceback" not in stderr, stderr
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    prefix = f"mpctrack: error: {path}: "
    assert lines[0].startswith(prefix), lines[0]
    field, reason = split_field(lines[0][len(prefix):])
    assert field and reason, lines[0]
    assert not out.exists(), "a refused run left an --out directory"
    return {"field": field, "reason": reason}


# ------------------------------------------------------------------------- tests
OUTCOMES: Counter[str] = Counter()


@pytest.fixture(scope="module", autouse=True)
def _print_outcomes(request):
    yield
    total = sum(OUTCOMES.values())
    lines = [f"formulation fuzz: {total} mutated files; outcomes (field root or result):"]
    lines += [f"  {n:>5}  {what}" for what, n in OUTCOMES.most_common()]
    sc.report(request.config, lines)


@settings(suppress_health_check=list(HealthCheck))
@given(mutated_file())
def test_mutated_formulations_load_or_fail_cleanly_and_the_cli_agrees(tmp_path_factory, case):
    _, what, raw = case
    d = tmp_path_factory.mktemp("fuzz")
    path = d / "mutant.toml"
    path.write_bytes(raw)
    out = d / "out"
    loaded = load_or_error(path)
    rc, stdout, stderr = cli_run(path, out, "--duration", "1")
    if isinstance(loaded, FormulationError):
        OUTCOMES[f"refused: {field_root(loaded.field)}"] += 1
        check_error(loaded, path)
        check_cli_error(rc, stderr, path, out)
        assert stderr.strip() == f"mpctrack: error: {loaded}", (what, stderr)
        return
    # it loads: a few steps run, or the planner's factory / the duration refuses
    form = loaded
    with sc.time_limit(EXAMPLE_S, "simulate"):
        try:
            res = simulate(form, duration=form.sim.dt * min(form.n_steps, 3))
            assert res.metrics["duration_s"] > 0
        except FormulationError as err:
            check_error(err, path)
        except ConfigValueError as err:
            pytest.fail(f"{what}: option checked only mid-run: {err}")
    OUTCOMES[f"loaded; cli exit {rc}"] += 1
    if rc == 2:
        check_cli_error(rc, stderr, path, out)
    else:
        assert rc == 0, f"{what}: exit {rc}: {stderr}"
        (rec,) = list(iter_records(out))
        assert rec["formulation"] == form.name
        assert {"score", "nfz_incursions"} <= set(rec["metrics"])


@pytest.mark.parametrize("seed", sorted(SEEDS))
def test_every_field_mistyped_is_named(tmp_path, seed):
    """Systematically (not at random): each leaf of each shipped formulation given a
    wrong type (a table) is refused, naming that very field. Planner variants of the
    same kind share their option leaves: each option is mistyped once per kind."""
    data = SEEDS[seed]
    kinds = {name: t.get("kind", name) for name, t in data.get("planners", {}).items()}
    seen, leaves = set(), []
    for p, v in nodes(data):
        if isinstance(v, dict) or (isinstance(v, list) and (not v or isinstance(v[0], dict))):
            continue
        shape = tuple(kinds.get(k, k) if i == 1 and p[0] == "planners" else k
                      for i, k in enumerate(p))
        shape = tuple(k if isinstance(k, str) else 0 for k in shape)
        if shape not in seen:
            seen.add(shape)
            leaves.append(p)
    for p in leaves:
        mutant = copy.deepcopy(data)
        parent(mutant, p)[p[-1]] = {"not": "a value"}
        path = sc.write_formulation(tmp_path, mutant, "m")
        got = load_or_error(path)
        assert isinstance(got, FormulationError), f"{seed}: a table at {p} was accepted"
        check_error(got, path)
        where = functools.reduce(join, [k for k in p if isinstance(k, str)], "")
        named = re.sub(r"\[\d+\]", "", got.field)
        assert where.startswith(named) or named.startswith(where), (p, str(got))


@pytest.mark.parametrize("case", [
    ("binary", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe"),
    ("non-utf8", b'name = "caf\xe9"\n'),
    ("truncated", None),
    ("deep", None),
], ids=lambda c: c[0])
def test_cli_subprocess_refuses_unreadable_files(tmp_path, cli, case):
    """The real console entry point (a subprocess), on files that are not formulations."""
    label, raw = case
    text = (formulation_dir() / "demo-arena.toml").read_bytes()
    if label == "truncated":
        raw = text[: len(text) // 3]
    elif label == "deep":
        raw = text + b"\n[target.options" + b".a" * 3000 + b"]\n"
    path = tmp_path / f"{label}.toml"
    path.write_bytes(raw)
    out = tmp_path / "out"
    proc = cli("run", str(path), "--out", str(out))
    check_cli_error(proc.returncode, proc.stderr, path, out)


@pytest.mark.parametrize("duration", ["1e12", "0.01"])
def test_cli_duration_outside_the_step_limits_is_refused(tmp_path, duration):
    """``--duration`` is checked like ``sim.duration``: at least one step, at most the
    step limit (found by this suite: 1e12 allocated a log of 5e12 ticks, 0.01 ran zero
    steps)."""
    path = formulation_dir() / "demo-arena.toml"
    out = tmp_path / "out"
    rc, _, stderr = cli_run(path, out, "--duration", duration)
    m = check_cli_error(rc, stderr, path, out)
    assert m["field"] == "sim.duration"


def test_deep_nesting_under_free_tables_is_a_formulation_error(tmp_path):
    """Tables typed ``Mapping[str, Any]`` (target.options, planners) accept any depth
    from TOML; the loader must still answer with a FormulationError, not RecursionError."""
    base = (formulation_dir() / "demo-arena.toml").read_text()
    for where in ("target.options", "planners.x"):
        path = tmp_path / "deep.toml"
        path.write_text(base + f"\n[{where}{'.a' * 3000}]\nx = 1\n")
        got = load_or_error(path)
        assert isinstance(got, FormulationError), got
        check_error(got, path)


def _edit(seed: str, old: str, new: str) -> str:
    text = (formulation_dir() / f"{seed}.toml").read_text()
    assert old in text, (seed, old)
    return text.replace(old, new, 1)


# Minimal reproducers of what the fuzzer found (each fixed at its root; see git log), so
# that CI's derandomised profile always replays them.
REGRESSIONS = {
    "deep table under target.options": (
        lambda: (formulation_dir() / "demo-arena.toml").read_text()
        + "\n[target.options" + ".a" * 3000 + "]\n", "target.options.a"),
    "unknown key with a carriage return": (
        lambda: '"\\r" = 1\n' + (formulation_dir() / "demo-arena.toml").read_text(),
        '"\\r"'),
    "subnormal dt": (lambda: _edit("demo-arena", "dt = 0.2", "dt = 5e-324"), "sim.duration"),
    "generated NFZ wider than the world": (
        lambda: _edit("demo-roads", "nfz_radius = [40.0, 70.0]", "nfz_radius = [40.0, 1.4e10]"),
        "world.generate.nfz"),
    "occluder radius 1.5e301": (
        lambda: _edit("demo-arena", "radius = 15.0", "radius = 1.5e301"),
        "world.occluders[0].radius"),
    "road grid of a 1e11 m world": (
        lambda: _edit("demo-roads", "bounds = [0.0, 0.0, 2000.0, 2000.0]",
                      "bounds = [0.0, 0.0, 1e11, 1e11]"), "world.generate.road_spacing"),
    "road_spacing 1e-300": (
        lambda: _edit("demo-roads", "road_spacing = 400.0", "road_spacing = 1e-300"),
        "world.generate.road_spacing"),
}


@pytest.mark.parametrize("case", sorted(REGRESSIONS))
def test_regressions_found_by_fuzzing(tmp_path, case):
    make, field = REGRESSIONS[case]
    path = tmp_path / "r.toml"
    path.write_text(make())
    got = load_or_error(path)
    assert isinstance(got, FormulationError), got
    check_error(got, path)
    assert got.field.startswith(field), str(got)
    out = tmp_path / "out"
    rc, _, stderr = cli_run(path, out)
    assert check_cli_error(rc, stderr, path, out)["field"] == got.field


# ---------------------------------------------- valid but extreme: run or refuse
def _extreme(kind: str, variant: str, tmp: Path) -> Path:
    rng = np.random.default_rng(1)
    flavour = sc.scenario_flavours(kind)[0]
    data = sc.random_scenario(rng, kind, duration=5.0, **flavour)
    for u in data["uav"]:
        if variant == "fast-sluggish":  # ρ_min ≈ 300 m
            u.update(speed=30.0, bank_max_deg=17.0)
        elif variant == "slow-agile":  # ρ_min ≈ 5 m
            u.update(speed=7.0, bank_max_deg=45.0)
        elif variant == "narrow-camera":
            u["camera"] = {"kind": "fov", "aperture_deg": 1.0, "aperture_v_deg": 1.0,
                           "range": 20.0}
        u.pop("bank_rate_max_deg", None)
    if variant == "fast-target":
        data["target"].update(behaviour="line", speed=60.0)
    return sc.write_formulation(tmp, data, f"{kind}-{variant}")


# Planners that check an option only once the run has started (the factory accepts, a
# later decide() raises ConfigValueError: `mpctrack run` would exit 1 with a traceback
# instead of 2): kind → reason, xfail strict. Empty since circle and two-arcs check their
# radii in the constructor.
OPTIONS_CHECKED_MID_RUN: dict[str, str] = {}


def _extreme_params():
    out = []
    for kind in registry.planners():
        marks = [pytest.mark.xfail(strict=True, reason=OPTIONS_CHECKED_MID_RUN[kind])] \
            if kind in OPTIONS_CHECKED_MID_RUN else []
        out.append(pytest.param(kind, marks=marks))
    return out


@pytest.mark.parametrize("kind", _extreme_params())
def test_valid_extremes_run_or_are_refused_before_the_run(tmp_path, kind):
    """Aircraft at the edges of the valid ranges: each planner runs or its factory
    refuses (FormulationError on planners.*); nothing else escapes."""
    outcomes = {}
    for variant in ("fast-sluggish", "slow-agile", "narrow-camera", "fast-target"):
        form = load_formulation(_extreme(kind, variant, tmp_path))
        with sc.time_limit(120, f"{kind} {variant}"):
            try:
                m = simulate(form, seed=0).metrics
                outcomes[variant] = "ran"
                assert np.isfinite(m["score"]) and m["n_decisions"] > 0
            except FormulationError as err:
                assert sc.planner_error(err), str(err)
                outcomes[variant] = f"refused: {err.field}"
    assert outcomes, kind
    json.dumps(outcomes)
