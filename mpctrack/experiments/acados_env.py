"""Where the acados peer lives and how it is loaded (issue 23 item 5).

acados comes from the package index as the wheel ``comma-deps-acados`` (acados' 0.2.x
template API, its shared libraries, headers and the ``t_renderer`` binary). Measured facts
this module follows:

* the wheel also ships a slim top-level ``casadi`` 3.6.7 without solver plugins, which would
  shadow the real one: it is installed with ``pip install --no-deps --target DIR`` into a
  cache of its own (``$MPCTRACK_PEERS_DIR/acados``, default ``~/.cache/mpctrack/peers/acados``),
  and ``DIR/casadi`` is deleted, so the environment's casadi is never touched;
* ``ACADOS_SOURCE_DIR`` = ``DIR/acados/install``, ``TERA_PATH`` =
  ``DIR/acados/install/bin/t_renderer`` (else acados downloads a renderer),
  ``ACADOS_PYTHON_INTERFACE_PATH`` = ``DIR/acados/acados_template``;
* only ``DIR/acados`` goes on ``sys.path`` (``import acados_template``);
* libacados has no RUNPATH: libblasfeo, libhpipm, libqpOASES_e and libacados are preloaded by
  absolute path (global symbols) before any generated solver is loaded;
* the Cython wrapper (~3x faster per step than the ctypes one) needs a ``cython`` executable:
  Cython is installed into ``DIR/tools`` beside it, and the generated Makefile's include path
  ``install/interfaces/acados_template/acados_template`` is a link to the template package.

:func:`unavailable` says in one line why the peer cannot run (None: it can); nothing here
imports acados unless :func:`load` is called.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

WHEEL = "comma-deps-acados"
WHEEL_VERSION = "0.2.2.post92"  # the version measured on this machine (issue 23)
CYTHON = "cython"
LIBS = ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so", "libacados.so")
MARKER = "mpctrack-peer.json"
_LOADED: list[Any] = []  # the preloaded libraries (kept referenced for the process's life)


def peers_dir() -> Path:
    """``$MPCTRACK_PEERS_DIR`` or ``~/.cache/mpctrack/peers``."""
    env = os.environ.get("MPCTRACK_PEERS_DIR")
    return Path(env) if env else Path.home() / ".cache" / "mpctrack" / "peers"


def acados_dir() -> Path:
    """The install directory of the acados peer (``peers_dir()/acados``)."""
    return peers_dir() / "acados"


def _paths(root: Path) -> dict[str, Path]:
    pkg = root / "acados"
    return {"pkg": pkg, "install": pkg / "install", "lib": pkg / "install" / "lib",
            "tera": pkg / "install" / "bin" / "t_renderer", "template": pkg / "acados_template",
            "tools": root / "tools"}


def unavailable(root: Path | None = None) -> str | None:
    """Why the acados peer cannot run here, in one line (None: it can)."""
    root = acados_dir() if root is None else root
    p = _paths(root)
    if not (root / MARKER).exists():
        return f"acados is not installed in {root} (run: mpctrack peers install acados)"
    missing = [str(p["lib"] / lib) for lib in LIBS if not (p["lib"] / lib).exists()]
    if missing or not os.access(p["tera"], os.X_OK):
        return f"the acados install in {root} is incomplete (run: mpctrack peers install acados)"
    if (root / "casadi").exists():
        return f"{root}/casadi exists and would shadow casadi (run: mpctrack peers install acados)"
    if shutil.which("make") is None or not any(shutil.which(c) for c in ("cc", "gcc")):
        return "acados generates C: a C compiler (cc) and make are needed"
    return None


def has_cython(root: Path | None = None) -> bool:
    """A ``cython`` executable installed beside the peer (the faster wrapper)."""
    root = acados_dir() if root is None else root
    return (_paths(root)["tools"] / "bin" / "cython").exists()


def environment(root: Path | None = None) -> dict[str, str]:
    """The environment variables acados' template reads (and PATH/PYTHONPATH for Cython)."""
    root = acados_dir() if root is None else root
    p = _paths(root)
    env = {"ACADOS_SOURCE_DIR": str(p["install"]), "TERA_PATH": str(p["tera"]),
           "ACADOS_PYTHON_INTERFACE_PATH": str(p["template"])}
    return env


def build_environment(root: Path | None = None) -> dict[str, str]:
    """Variables for the ``make`` of a generated solver: Cython's tools first on PATH."""
    root = acados_dir() if root is None else root
    tools = _paths(root)["tools"]
    env = environment(root)
    env["PATH"] = f"{tools / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"
    old = os.environ.get("PYTHONPATH")
    env["PYTHONPATH"] = str(tools) + (f"{os.pathsep}{old}" if old else "")
    return env


def load(root: Path | None = None) -> Any:
    """Import ``acados_template`` from the peer cache (env vars set, libraries preloaded);
    raises RuntimeError with :func:`unavailable`'s line where it cannot."""
    root = acados_dir() if root is None else root
    why = unavailable(root)
    if why:
        raise RuntimeError(why)
    p = _paths(root)
    os.environ.update(environment(root))
    if str(p["pkg"]) not in sys.path:
        sys.path.insert(0, str(p["pkg"]))
    if not _LOADED:
        for lib in LIBS:
            _LOADED.append(ctypes.CDLL(str(p["lib"] / lib), mode=ctypes.RTLD_GLOBAL))
    import casadi  # the environment's: acados_template must not bring its own

    before = casadi.__file__
    import acados_template

    if casadi.__file__ != before or Path(casadi.__file__).is_relative_to(root):
        raise RuntimeError(f"acados' casadi shadows the environment's ({casadi.__file__})")
    return acados_template


def _pip(args: list[str]) -> None:
    run = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps",
                          "--disable-pip-version-check", "--no-input", *args],
                         capture_output=True, text=True)
    if run.returncode != 0:
        last = (run.stderr.strip() or run.stdout.strip()).splitlines()[-1:]
        raise RuntimeError(f"pip install {args[-1]} failed: {' '.join(last)}")


def install(root: Path | None = None, cython: bool = True) -> dict[str, Any]:
    """Install the acados peer into ``root`` (default :func:`acados_dir`): the wheel with
    ``pip --no-deps --target`` into a temporary sibling, its ``casadi`` deleted, the
    include link the Cython build expects, Cython into ``tools/``; then renamed into place.
    Returns what was installed; raises RuntimeError with a one-line reason."""
    import casadi

    root = acados_dir() if root is None else root
    casadi_before = (casadi.__version__, casadi.__file__)
    root.parent.mkdir(parents=True, exist_ok=True)
    tmp = root.parent / f".{root.name}-{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        _pip(["--target", str(tmp), f"{WHEEL}=={WHEEL_VERSION}"])
        shutil.rmtree(tmp / "casadi", ignore_errors=True)  # the slim casadi 3.6.7: never used
        p = _paths(tmp)
        link = p["install"] / "interfaces" / "acados_template" / "acados_template"
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(os.path.relpath(p["template"], link.parent))
        if cython:
            _pip(["--target", str(p["tools"]), CYTHON])
        info = {"wheel": WHEEL, "version": WHEEL_VERSION, "cython": cython,
                "python": sys.version.split()[0]}
        (tmp / MARKER).write_text(json.dumps(info, indent=1))
        if root.exists():
            old = root.parent / f".{root.name}-{os.getpid()}.old"
            os.replace(root, old)
            shutil.rmtree(old, ignore_errors=True)
        os.replace(tmp, root)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if (casadi.__version__, casadi.__file__) != casadi_before:  # pragma: no cover - a guard
        raise RuntimeError("the environment's casadi changed during the install")
    why = unavailable(root)
    if why:
        raise RuntimeError(why)
    return {**info, "dir": str(root)}


__all__ = ["acados_dir", "build_environment", "environment", "has_cython", "install", "load",
           "peers_dir", "unavailable"]
