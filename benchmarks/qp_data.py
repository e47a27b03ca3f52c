"""The recorded QPs of benchmarks/qp_accuracy.py: storage over one sparsity per configuration.

Light on purpose (numpy and scipy only): the solver workers of qp_accuracy.py load it without
importing mpctrack. Recording is :mod:`qp_record`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

QP_FIELDS = ("h", "g", "a", "lbx", "ubx", "lba", "uba", "x0", "lam_x0", "lam_a0")


def pack(qps: list[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Arrays over the union sparsity of H and A (one pattern per configuration)."""
    out: dict[str, np.ndarray] = {}
    for f in ("h", "a"):
        shape = qps[0][f][0]
        pattern = sorted({(int(r), int(c)) for qp in qps
                          for r, c in zip(qp[f][1], qp[f][2], strict=True)},
                         key=lambda rc: (rc[1], rc[0]))  # column-major, as CasADi's
        where = {rc: i for i, rc in enumerate(pattern)}
        vals = np.zeros((len(qps), len(pattern)))
        for k, qp in enumerate(qps):
            if qp[f][0] != shape:
                raise ValueError(f"QP {k}: {f} has shape {qp[f][0]}, not {shape}")
            idx = [where[(int(r), int(c))] for r, c in zip(qp[f][1], qp[f][2], strict=True)]
            vals[k, idx] = qp[f][3]
        rc = np.array(pattern, int).reshape(-1, 2)
        out[f"{f}_shape"] = np.array(shape, int)
        out[f"{f}_rows"], out[f"{f}_cols"], out[f"{f}_vals"] = rc[:, 0], rc[:, 1], vals
    for f in QP_FIELDS:
        if f not in ("h", "a"):
            out[f] = np.stack([qp[f] for qp in qps])
    return out


def qp_list(data: Any) -> list[dict[str, Any]]:
    """The QPs of one saved configuration as dicts of dense/sparse pieces (numpy/scipy)."""
    n_qp = data["g"].shape[0]
    out = []
    for k in range(n_qp):
        qp: dict[str, Any] = {}
        for f in ("h", "a"):
            shape = tuple(int(v) for v in data[f"{f}_shape"])
            vals = np.asarray(data[f"{f}_vals"][k], float)
            qp[f] = sp.csc_matrix((vals, (data[f"{f}_rows"], data[f"{f}_cols"])), shape=shape)
            qp[f"{f}_vals"] = vals  # in the pattern's (column-major) order
        for f in QP_FIELDS:
            if f not in ("h", "a"):
                qp[f] = np.asarray(data[f][k], float)
        out.append(qp)
    return out


def load(path: Any, quick: bool = False) -> dict[str, np.ndarray]:
    """One saved configuration (``quick``: every 4th QP)."""
    data = dict(np.load(path))
    if quick:
        n = data["g"].shape[0]
        for k in list(data):
            if (k.endswith("_vals") or k in QP_FIELDS or k == "step") and data[k].ndim \
                    and data[k].shape[0] == n:
                data[k] = data[k][::4]
    return data


__all__ = ["QP_FIELDS", "load", "pack", "qp_list"]
