"""Untrusted files: a formulation (or a results directory) is data, never code; names
never steer output paths; and a crash never leaves a half-written file in place of a
good one.

* the package source neither evaluates nor unpickles anything (an AST scan, so that
  docstrings mentioning ``eval`` do not count);
* a formulation naming a Python module anywhere (planner kind, behaviour, predictor…)
  never imports it;
* names that look like paths are refused; odd file stems are sanitised; ``mpctrack run
  --plot --gif --save-log`` and ``mpctrack plot`` write only inside their directory;
* a crafted ``.npz`` log carrying a pickle is not unpickled by ``mpctrack plot``;
* a real ``mpctrack bench`` killed with SIGKILL mid-sweep leaves a results.jsonl whose
  every complete line parses, keeps the previous good report.md, and ``--resume`` then
  runs exactly the missing runs.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import mpctrack
from mpctrack import load_formulation
from mpctrack.cli import main
from mpctrack.experiments.results import LOG_FIELDS, RESULTS, iter_records, write_atomic
from mpctrack.problem import registry
from mpctrack.problem.config import FormulationError
from mpctrack.problem.load import formulation_dir

PACKAGE = Path(mpctrack.__file__).parent
ROOT = PACKAGE.parent

FORBIDDEN_CALLS = {"eval", "exec", "compile", "__import__", "breakpoint", "input"}
FORBIDDEN_MODULES = {"pickle", "cPickle", "_pickle", "marshal", "shelve", "dill",
                     "cloudpickle", "joblib", "yaml"}
FORBIDDEN_ATTRS = {("os", "system"), ("os", "popen"), ("pd", "read_pickle"),
                   ("pandas", "read_pickle"), ("torch", "load"), ("yaml", "load"),
                   ("yaml", "unsafe_load"), ("yaml", "full_load")}
# import_module only where the user names a plugin on the command line or in
# $MPCTRACK_PLUGINS (registry.py); formulations never reach it (see the next tests)
IMPORT_MODULE_OK: dict[str, str] = {"registry.py": "--plugin / MPCTRACK_PLUGINS"}


def _sources() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _violations(path: Path, root: Path = PACKAGE) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    rel = path.relative_to(root)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""]
            out += [f"{rel}:{node.lineno}: import {n}" for n in names
                    if n.split(".")[0] in FORBIDDEN_MODULES]
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Name) and f.id in FORBIDDEN_CALLS:
            out.append(f"{rel}:{node.lineno}: {f.id}()")
        if isinstance(f, ast.Attribute):
            base = f.value.id if isinstance(f.value, ast.Name) else ""
            if (base, f.attr) in FORBIDDEN_ATTRS:
                out.append(f"{rel}:{node.lineno}: {base}.{f.attr}()")
            if f.attr == "import_module" and rel.name not in IMPORT_MODULE_OK:
                out.append(f"{rel}:{node.lineno}: import_module()")
            if f.attr == "load" and base in ("np", "numpy"):
                for kw in node.keywords:
                    if kw.arg == "allow_pickle" and not (isinstance(kw.value, ast.Constant)
                                                         and kw.value.value is False):
                        out.append(f"{rel}:{node.lineno}: np.load(allow_pickle=...)")
        for kw in node.keywords:
            if kw.arg == "shell" and not (isinstance(kw.value, ast.Constant) and
                                          kw.value.value is False):
                out.append(f"{rel}:{node.lineno}: shell=True")
    return out


def test_package_source_neither_evaluates_nor_unpickles():
    sources = _sources()
    assert len(sources) > 20
    bad = [v for p in sources for v in _violations(p)]
    assert not bad, "\n".join(bad)


def test_the_scan_would_catch_each_pattern(tmp_path):
    """The scanner is not vacuous: each forbidden pattern in a file is reported."""
    probe = tmp_path / "probe.py"
    lines = ["import pickle", "from yaml import load", "eval('1')", "exec('x=1')",
             "__import__('os')", "import os; os.system('true')", "import numpy as np",
             "np.load('x', allow_pickle=True)", "import subprocess",
             "subprocess.run('x', shell=True)", "import importlib",
             "importlib.import_module('os')", "np.load('x')", "yaml.safe_load('x')"]
    probe.write_text("\n".join(lines) + "\n")
    found = _violations(probe, tmp_path)
    assert [int(v.split(":")[1]) for v in found] == [1, 2, 3, 4, 5, 6, 8, 10, 12], found


def test_shipped_entry_points_name_only_package_modules():
    """This distribution's own planners, targets and tables are found through entry points
    that name modules of the package, and nothing else."""
    from importlib import metadata

    groups = (registry.PLANNER_GROUP, registry.TARGET_GROUP, registry.TABLE_GROUP)
    eps = [ep for g in groups for ep in metadata.entry_points(group=g)
           if ep.dist is not None and ep.dist.name == "mpctrack"]
    assert {ep.group for ep in eps} == set(groups), eps
    assert all(ep.value.startswith("mpctrack.") for ep in eps), eps


def test_a_formulation_naming_a_module_never_imports_it(tmp_path, monkeypatch):
    """Every place a formulation names a thing (planner, kind, behaviour, predictor,
    team member) is a registry or Literal lookup: a module of that name on sys.path is
    never imported."""
    marker = tmp_path / "imported"
    (tmp_path / "evil_mod.py").write_text(f"open({str(marker)!r}, 'w').write('x')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    base = (formulation_dir() / "demo-arena.toml").read_text()
    edits = [
        ('planner = "random-arcs"', 'planner = "evil_mod"'),
        ('planner = "random-arcs"', 'planner = "x"\n[planners.x]\nkind = "evil_mod"'),
        ('behaviour = "circle"', 'behaviour = "evil_mod"'),
        ('planner = "random-arcs"', 'planner = "x"\n[planners.x]\nkind = "greedy"\n'
                                    'predictor = "evil_mod"'),
        ('planner = "random-arcs"', 'planner = "x"\n[planners.x]\nkind = "hierarchical"\n'
                                    'leader = "evil_mod"'),
        ('kind = "disk"', 'kind = "evil_mod"'),
    ]
    for k, (old, new) in enumerate(edits):
        assert old in base
        path = tmp_path / f"f{k}.toml"
        path.write_text(base.replace(old, new, 1))
        with pytest.raises(FormulationError):
            form = load_formulation(path)
            mpctrack.simulate(form, duration=1.0)  # a team resolves members at start
    assert not marker.exists() and "evil_mod" not in sys.modules


# ------------------------------------------------------------------- output paths
def _snapshot(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in root.rglob("*") if p.is_file()}


def _main(*argv: str) -> tuple[int, str]:
    se = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(se):
        rc = main(list(argv))
    return rc, se.getvalue()


@pytest.mark.parametrize("edit", [
    ('name = "demo-arena"', 'name = "../../etc/x"', "name"),
    ('name = "demo-arena"', 'name = "/tmp/abs"', "name"),
    ('name = "demo-arena"', 'name = ".hidden"', "name"),
    ('planner = "random-arcs"', 'planner = "a/b"\n[planners."a/b"]\nkind = "random-arcs"',
     'planners."a/b"'),
    ('planner = "random-arcs"', 'planner = ".."\n[planners.".."]\nkind = "random-arcs"',
     'planners.".."'),
], ids=["dotdot-name", "absolute-name", "hidden-name", "slash-variant", "dotdot-variant"])
def test_path_like_names_are_refused_and_nothing_is_written(tmp_path, edit):
    old, new, field = edit
    sandbox = tmp_path / "sandbox"
    out = sandbox / "a" / "b" / "out"
    out.parent.mkdir(parents=True)
    path = sandbox / "f.toml"
    path.write_text((formulation_dir() / "demo-arena.toml").read_text().replace(old, new, 1))
    before = _snapshot(tmp_path)
    with pytest.raises(FormulationError) as err:
        load_formulation(path)
    assert err.value.field == field
    rc, stderr = _main("run", str(path), "--out", str(out), "--duration", "2", "--plot")
    assert rc == 2 and stderr.startswith(f"mpctrack: error: {path}: {field}: "), stderr
    assert _snapshot(tmp_path) == before and not out.exists()


def test_run_plot_gif_log_write_only_inside_out(tmp_path):
    """A file stem is not validated (it is the user's file name), but every output path
    built from it is sanitised: all writes land inside --out."""
    sandbox = tmp_path / "sandbox"
    sandbox.mkdir()
    text = (formulation_dir() / "demo-arena.toml").read_text().replace(
        'name = "demo-arena"\n', "", 1)
    path = sandbox / "..we ird;$(x) ~name.toml"
    path.write_text(text)
    out = sandbox / "deep" / "out"
    before = _snapshot(tmp_path)
    rc, stderr = _main("run", str(path), "--out", str(out), "--duration", "4", "--plot",
                       "--gif", "--save-log")
    assert rc == 0, stderr
    after = _snapshot(tmp_path)
    new = {k for k in after if k not in before or after[k] != before[k]}
    out_rel = str(out.relative_to(tmp_path))
    assert new and all(k.startswith(out_rel + os.sep) for k in new), new
    assert {Path(k).suffix for k in new} >= {".png", ".gif", ".npz", ".jsonl"}
    assert not any(Path(k).name.startswith(".") for k in new), new  # no temp file left
    rc, stderr = _main("plot", str(out))
    assert rc == 0, stderr
    newer = {k for k, v in _snapshot(tmp_path).items() if after.get(k) != v}
    assert newer and all(k.startswith(out_rel + os.sep) for k in newer), newer


class _Payload:
    """Unpickling this creates a marker file (the attack a pickle-based log allows)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _crafted_logs(marker: Path) -> dict[str, object]:
    evil = np.empty(1, dtype=object)
    evil[0] = _Payload(marker)
    good_meta = np.array(json.dumps({"formulation_path": "/nonexistent.toml"}))
    return {
        "pickle payload": {"meta": evil, "t": evil},
        "not an npz": b"\x80\x04garbage that is not a zip file",
        "meta not JSON": {"meta": np.array("{not json")},
        "arrays missing": {"meta": np.array(json.dumps({"formulation_path": "x"}))},
        "meta a list": {"meta": np.array("[1, 2]"), **{f: np.zeros(1) for f in LOG_FIELDS}},
        "no formulation": {"meta": good_meta, **{f: np.zeros(1) for f in LOG_FIELDS}},
    }


@pytest.mark.parametrize("case", sorted(_crafted_logs(Path("x"))))
def test_crafted_logs_are_bad_input_never_code(tmp_path, case):
    """``mpctrack plot`` on a results directory from elsewhere: a log carrying a pickle is
    never unpickled, and every malformed log is refused like a bad formulation (exit 2,
    one line naming the file), not with a traceback."""
    marker = tmp_path / "pwned"
    results = tmp_path / "results"
    (results / "logs").mkdir(parents=True)
    (results / RESULTS).write_text(json.dumps({"formulation": "x", "planner": "p",
                                               "seed": 0, "metrics": {}}) + "\n")
    log = results / "logs" / "x--p--seed0.npz"
    content = _crafted_logs(marker)[case]
    if isinstance(content, bytes):
        log.write_bytes(content)
    else:
        np.savez(log, **content)
    rc, stderr = _main("plot", str(results))
    assert not marker.exists(), "a log file executed code"
    assert rc == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert lines[0].startswith("mpctrack: error: "), stderr


def test_garbage_in_results_jsonl_is_skipped(tmp_path):
    (tmp_path / RESULTS).write_bytes(b'not json\n[1, 2]\n{"seed": 1}\n\xff\xfe\n'
                                     b'{"formulation": "f", "planner": "p", "seed": 0, '
                                     b'"metrics": {"score": 1.0}}\n{"torn": ')
    recs = list(iter_records(tmp_path))
    assert [r.get("seed") for r in recs] == [1, 0]


# ---------------------------------------------------------------- crash safety
def test_write_atomic_keeps_the_old_file_when_interrupted(tmp_path, monkeypatch):
    target = tmp_path / "report.md"
    write_atomic(target, "good\n")

    def crash(*a, **k):
        raise KeyboardInterrupt  # dies between writing the temp file and renaming it

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, "half")
    assert target.read_text() == "good\n"


def _bench(out: Path, *extra: str) -> list[str]:
    form = str(formulation_dir() / "demo-arena.toml")
    return [sys.executable, "-m", "mpctrack", "bench", form, "--out", str(out), *extra]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _complete_lines(path: Path) -> list[dict]:
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    complete, tail = lines[:-1], lines[-1]
    recs = [json.loads(line) for line in complete]  # every complete line parses
    assert tail == b"" or tail.startswith(b"{"), tail[:80]  # at most a torn last line
    return recs


def test_sigkill_mid_sweep_then_resume_runs_exactly_the_missing(tmp_path):
    out = tmp_path / "bench"
    sweep = ["--planners", "random-arcs,target-aim", "--seeds", "6", "--duration", "60"]
    n = 12
    # a finished sweep first: its report.md is the good file a crash must not spoil
    first = subprocess.run(_bench(out, "--planners", "target-aim", "--seeds", "1",
                                  "--duration", "20", "--workers", "1"),
                           env=_env(), capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    good_report = (out / "report.md").read_bytes()
    assert len(_complete_lines(out / RESULTS)) == 1

    proc = subprocess.Popen(_bench(out, *sweep, "--workers", "2"), env=_env(),
                            stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if len(_complete_lines(out / RESULTS)) >= 1 + 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker processes
        proc.wait(timeout=30)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    killed = _complete_lines(out / RESULTS)
    done = {(r["planner"], r["seed"]) for r in killed[1:]}
    assert 3 <= len(done) < n and len(killed) == 1 + len(done)  # no duplicate line
    assert (out / "report.md").read_bytes() == good_report  # not half-written
    assert all(r["metrics"]["nfz_incursions"] == 0 for r in killed)

    again = subprocess.run(_bench(out, *sweep, "--resume", "--workers", "1"), env=_env(),
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    final = _complete_lines(out / RESULTS)
    keys = [(r["planner"], r["seed"]) for r in final[1:]]
    assert len(keys) == n == len(set(keys)), keys  # every run once: nothing re-run
    assert keys[:len(done)] == [(r["planner"], r["seed"]) for r in killed[1:]]
    assert len(final) - len(killed) == n - len(done)  # exactly the missing ones
    report = (out / "report.md").read_text()
    assert "random-arcs" in report and "target-aim" in report
    assert not list(out.glob(".*.tmp*"))
