"""Compiled CasADi functions for the MPC planners, cached on disk.

CasADi generates C for the functions an NLP solver evaluates (objective, constraints, their
derivatives, the Lagrangian Hessian: ``Function.generate_dependencies``) or for plain
functions (``CodeGenerator``); the system C compiler builds a shared library; ``nlpsol`` or
``casadi.external`` load it. The library is cached under a key of the generated source (which
spells out the whole problem structure: sparsity, expression graph, baked-in constants;
for an NLP the serialised SX graph of its objective and constraints with the solver plugin
and options, from which CasADi derives what it generates), the CasADi version and the
compiler flags, in ``$MPCTRACK_CACHE`` or ``~/.cache/mpctrack``,
so the compiler runs once per structure and machine, not once per run. Concurrent runs
(the sweep executors) compile into a temporary name and rename atomically.

Every compile (a cache miss) prints one line on stderr, ``mpctrack: compiled <what> (7.1 s,
cached at <path>)``, and :func:`compile_count` counts them. The cost weights are parameters
of the compiled functions (``weights_as_params``, :mod:`~mpctrack.planners.mpc.core`), not
constants baked into the source, so a sweep of a weight reuses one library.

Without a C compiler (``$CC``, ``cc``, ``gcc``, ``clang``): one warning line on stderr per
process, and the interpreted functions are used.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi

FLAGS = ("-O1", "-fPIC", "-shared")  # choice: -O1 compiles 4x faster than -O2, runs as fast
_WARNED: list[bool] = []
_LOCK = threading.Lock()
COMPILES: list[str] = []  # keys compiled by this process (tests count compiler runs)


def cache_dir() -> Path:
    """``$MPCTRACK_CACHE`` or ``~/.cache/mpctrack``."""
    env = os.environ.get("MPCTRACK_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "mpctrack"


def compiler() -> str | None:
    """The system C compiler (``$CC`` first), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _warn(reason: str) -> None:
    if not _WARNED:
        _WARNED.append(True)
        print(f"mpctrack: warning: {reason}; the MPC planners run interpreted", file=sys.stderr)


def _key(text: str) -> str:
    return hashlib.sha256("\n".join([casadi.__version__, *FLAGS, text]).encode()).hexdigest()


def compile_count() -> int:
    """How many times this process ran the C compiler (cache misses), e.g. 1 for a sweep of
    one cost weight over 5 values (the weights are parameters of the compiled code)."""
    return len(COMPILES)


def _library(key: str, stem: str, source: Any, t0: float | None = None) -> Path | None:
    """The shared library of ``key``: from the cache, or compiled into it from the C text
    that ``source()`` returns (only called on a cache miss), announced on stderr with the
    time it took since ``t0`` (default: from here)."""
    cc = compiler()
    if cc is None:
        _warn("no C compiler found ($CC, cc, gcc, clang)")
        return None
    folder = cache_dir()
    lib = folder / f"{stem}_{key[:24]}.so"
    if lib.exists():
        return lib
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter() if t0 is None else t0
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        src = Path(tmp) / f"{stem}.c"
        src.write_text(source())
        out = Path(tmp) / f"{stem}.so"
        run = subprocess.run([cc, *FLAGS, str(src), "-o", str(out), "-lm"], capture_output=True,
                             text=True)
        if run.returncode != 0:
            _warn(f"the C compiler failed ({run.stderr.strip().splitlines()[-1:]})")
            return None
        os.replace(out, lib)
    COMPILES.append(key)
    print(f"mpctrack: compiled {stem} ({time.perf_counter() - t0:.1f} s, cached at {lib})",
          file=sys.stderr)
    return lib


def _source(generate: Any) -> str:
    """The C text that ``generate(directory)`` writes as ``gen.c``."""
    with tempfile.TemporaryDirectory() as tmp:
        generate(tmp)
        return (Path(tmp) / "gen.c").read_text()


def compiled_nlpsol(name: str, plugin: str, nlp: dict[str, Any], opts: dict[str, Any]
                    ) -> casadi.Function | None:
    """``nlpsol(name, plugin, <compiled NLP functions>, opts)`` for ``nlp`` (a dict of SX
    x, p, f, g), or None (no compiler: the caller builds the interpreted solver).

    The key is the serialised SX graph of (f, g) with the plugin and its options, from
    which CasADi derives every function it generates: 20x cheaper than generating the C
    text, which (with the interpreted solver it comes from) only happens on a miss; the key
    then links to the library of that text, so solvers whose options change nothing in
    the generated code (sqpmethod with another QP solver) share one compile."""
    if compiler() is None:
        _warn("no C compiler found ($CC, cc, gcc, clang)")
        return None
    graph = casadi.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).serialize()
    key = _key("\n".join([plugin, repr(sorted(opts.items(), key=str)), graph]))

    def generate(d: str) -> None:  # generate_dependencies writes into the working directory
        interpreted = casadi.nlpsol(name, plugin, nlp, opts)
        with _LOCK:
            here = os.getcwd()
            os.chdir(d)
            try:
                interpreted.generate_dependencies("gen.c", {"with_header": False})
            finally:
                os.chdir(here)

    alias = cache_dir() / f"nlp_{plugin}_{key[:24]}.so"  # → the library of its C text
    if not alias.exists():
        t0 = time.perf_counter()
        source = _source(generate)
        lib = _library(_key(source), "nlp", lambda: source, t0)  # identical C compiles once
        if lib is None:
            return None
        tmp = alias.with_name(f"{alias.name}.{os.getpid()}.tmp")
        os.symlink(lib.name, tmp)
        os.replace(tmp, alias)
    return casadi.nlpsol(name, plugin, str(alias), opts)


def compiled_functions(stem: str, functions: Sequence[casadi.Function]
                       ) -> list[casadi.Function] | None:
    """The ``functions`` compiled into one library (same names, same signatures), or None."""
    if compiler() is None:
        _warn("no C compiler found ($CC, cc, gcc, clang)")
        return None

    def generate(d: str) -> None:
        gen = casadi.CodeGenerator("gen.c", {"with_header": False})
        for f in functions:
            gen.add(f)
        gen.generate(d + os.sep)

    source = _source(generate)
    lib = _library(_key(source), stem, lambda: source)
    if lib is None:
        return None
    return [casadi.external(f.name(), str(lib)) for f in functions]


__all__ = ["cache_dir", "compile_count", "compiled_functions", "compiled_nlpsol", "compiler"]
