"""CasADi functions called through their ``FunctionBuffer``: no DM objects per call.

A plain call ``f(a, b)`` of a CasADi Function from Python converts every numpy input into
a DM and every output back (≈ 40 µs for a small function, ≈ 0.2 ms for the NLP solver's
eight inputs and six outputs), more than the compiled function itself takes. A
:class:`Buffered` function keeps one numpy array per input and output, registered once
with CasADi's ``Function.buffer()``; a call copies the inputs in, evaluates the same
(compiled or interpreted) function on those arrays, and returns copies of the outputs —
the same numbers as the plain call, bit for bit (tests/test_nmpc_python.py). Inputs left
out take the function's defaults (``Function.default_in``), as in the plain call.
"""

from __future__ import annotations

from typing import Any

import casadi
import numpy as np

ACCUMULATED = ("n_call_", "t_proc_", "t_wall_")  # stats the buffer's memory adds up


def registered(f: casadi.Function) -> tuple[Any, Any, list[np.ndarray], list[np.ndarray]]:
    """``f``'s FunctionBuffer, its evaluate callable, and one numpy array per input and per
    output (their nonzeros, sparse ones too), registered with the buffer once."""
    buf, evaluate = f.buffer()
    args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
    res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
    for i, a in enumerate(args):
        if a.size:
            buf.set_arg(i, memoryview(a))
    for i, r in enumerate(res):
        if r.size:
            buf.set_res(i, memoryview(r))
    return buf, evaluate, args, res


class Buffered:
    """``f`` evaluated through one FunctionBuffer (dense inputs and outputs only).

    ``fb(*args)`` returns the outputs as a list of 2-D numpy arrays, as ``np.asarray(DM)``
    of the plain call; ``fb(name=value, ...)`` returns a dict by output
    name (the ``nlpsol`` calling convention). :meth:`stats` are the buffer's own, per
    evaluation.
    """

    def __init__(self, f: casadi.Function) -> None:
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense():
                raise ValueError(f"{f.name()}: input {f.name_in(i)} is not dense")
        for i in range(f.n_out()):
            if not f.sparsity_out(i).is_dense():
                raise ValueError(f"{f.name()}: output {f.name_out(i)} is not dense")
        self.f = f
        self.names_in = [f.name_in(i) for i in range(f.n_in())]
        self.names_out = [f.name_out(i) for i in range(f.n_out())]
        self.defaults = [float(f.default_in(i)) for i in range(f.n_in())]
        self.shapes_out = [tuple(f.size_out(i)) for i in range(f.n_out())]
        self._buf, self._eval, self.args, self.res = registered(f)
        self._totals: dict[str, float] = {}
        self._keys: list[str] | None = None

    def _set(self, i: int, value: Any) -> None:
        a = self.args[i]
        if value is None:
            a.fill(self.defaults[i])
        else:
            v = np.asarray(value, float)
            a[:] = v.ravel(order="F") if v.ndim > 1 else v

    def evaluate(self) -> list[np.ndarray]:
        """Evaluate on the inputs already in ``args``; copies of the outputs. A non-zero
        return flag raises RuntimeError, as the plain call does."""
        self._eval()
        if self._buf.ret():
            raise RuntimeError(f"{self.f.name()}: evaluation failed (flag {self._buf.ret()})")
        return [np.array(r.reshape(s, order="F"), order="C")  # a copy, laid out as numpy's
                for r, s in zip(self.res, self.shapes_out, strict=True)]

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if kwargs:
            for i, name in enumerate(self.names_in):
                self._set(i, kwargs.get(name))
            return dict(zip(self.names_out, self.evaluate(), strict=True))
        for i in range(len(self.args)):  # inputs left out: the defaults
            self._set(i, args[i] if i < len(args) else None)
        return self.evaluate()

    def stats(self) -> dict[str, Any]:
        """``Function.stats`` of the evaluations since the previous ``stats()`` (call it after
        every evaluation for per-call figures). The buffer's memory adds its call counters
        and timers (``n_call_*``, ``t_proc_*``, ``t_wall_*``) up over evaluations, where the
        plain call starts them from zero; the rest (status, iterations) is the last call's."""
        st = self._buf.stats()
        if self._keys is None:  # the counters and timers of this function (fixed per solver)
            self._keys = [k for k, v in st.items() if k.startswith(ACCUMULATED)
                          and isinstance(v, int | float) and not isinstance(v, bool)]
        totals = {k: st[k] for k in self._keys if k in st}
        for k, v in totals.items():
            st[k] = v - self._totals.get(k, 0)
        self._totals = totals
        return st


__all__ = ["Buffered", "registered"]
