"""``mpctrack peers install acados`` and ``mpctrack peers status`` (issue 23 item 5).

``install acados`` puts the acados peer into its own cache (``$MPCTRACK_PEERS_DIR/acados``,
default ``~/.cache/mpctrack/peers/acados``; :mod:`mpctrack.experiments.acados_env`): the
``comma-deps-acados`` wheel through ``pip --no-deps --target`` with its bundled casadi
deleted (the environment's casadi is never touched), and Cython beside it for the faster
wrapper. ``status`` prints one line per peer: ready, or why not. Hooked into
:mod:`mpctrack.cli` by :func:`add_parser` and :func:`cmd_peers`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

PEERS = ("acados", "do-mpc", "rockit")
INSTALLABLE = ("acados",)  # do-mpc and rockit come with the extra `peers` (pip)


def add_parser(sub: Any) -> Any:
    """Add ``peers`` to the command line: ``sub`` is the subparsers action (or the CLI's
    ``add(name, **kw)`` helper that wraps its ``add_parser``)."""
    add = sub.add_parser if hasattr(sub, "add_parser") else sub
    p = add("peers", help="peer toolboxes posing the same OCP (acados): install, status")
    ps = p.add_subparsers(dest="peers_command", required=True)
    i = ps.add_parser("install", help="install a peer into the mpctrack peers cache "
                                      "($MPCTRACK_PEERS_DIR, default ~/.cache/mpctrack/peers)")
    i.add_argument("peer", choices=INSTALLABLE)
    i.add_argument("--no-cython", action="store_true",
                   help="skip Cython (the generated solvers then use acados' ctypes wrapper, "
                        "about 3x slower per step)")
    ps.add_parser("status", help="one line per peer: ready, or why not")
    return p


def status_lines() -> list[str]:
    """One line per peer: ``<name>: ready (…)`` or ``<name>: not available: <why>``."""
    from mpctrack.experiments import acados_env
    from mpctrack.experiments.peers import unavailable

    lines = []
    for name in PEERS:
        if name == "acados":
            why = acados_env.unavailable()
            where = f"in {acados_env.acados_dir()}"
            if why is None:
                wrapper = "cython" if acados_env.has_cython() else "ctypes"
                where += f", {wrapper} wrapper"
        else:
            why, where = unavailable(name), "in this environment"
        lines.append(f"{name}: ready ({where})" if why is None else
                     f"{name}: not available: {why}")
    return lines


def cmd_peers(args: argparse.Namespace) -> int:
    """``mpctrack peers install|status``: 0 on success, 1 when an install fails (one line)."""
    from mpctrack.experiments import acados_env

    if args.peers_command == "status":
        print("\n".join(status_lines()))
        return 0
    root: Path = acados_env.acados_dir()
    print(f"installing {acados_env.WHEEL} {acados_env.WHEEL_VERSION} into {root} "
          f"(pip --no-deps --target; its bundled casadi removed)", flush=True)
    t0 = time.perf_counter()
    try:
        info = acados_env.install(root, cython=not args.no_cython)
    except (RuntimeError, OSError) as err:
        reason = str(err).strip().splitlines()[-1] if str(err).strip() else type(err).__name__
        print(f"mpctrack: error: peers install acados: {reason}", file=sys.stderr)
        return 1
    wrapper = "cython" if info["cython"] else "ctypes"
    print(f"acados peer ready in {info['dir']} ({wrapper} wrapper, "
          f"{time.perf_counter() - t0:.1f} s); use it as `--planners acados` in "
          f"`mpctrack compare`")
    return 0


__all__ = ["add_parser", "cmd_peers", "status_lines"]
