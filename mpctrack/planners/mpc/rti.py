"""The real-time iteration (Diehl et al. 2005) as one compiled QP step, not an NLP solver.

One RTI step at the guess w̄ (the shifted plan or a seed, multipliers λ̄ shifted with it) is
the SQP step with a full step length:

    min_d  ½ dᵀ H d + ∇f(w̄)ᵀ d
    s.t.   lbg − g(w̄) ≤ ∇g(w̄)ᵀ d ≤ ubg − g(w̄),   lbx − w̄ ≤ d ≤ ubx − w̄,

w = w̄ + d, the new multipliers the QP's. H is the Hessian of the Lagrangian f + λ̄ᵀg of the
NLP (eq. 5.11 with the model and NFZ constraints), made positive definite by CasADi's
``convexify`` (``eigen-reflect`` by default, margin 1e-7: the same as sqpmethod's), or the
generalised Gauss-Newton Hessian of the cost's residuals (:mod:`mpctrack.costs.residuals`,
``hessian = "gauss-newton"``). The NLP's Jacobians, gradient, Hessian and its
convexification are one generated C function (:mod:`.codegen`), the QP one ``conic`` call,
each through a ``FunctionBuffer``: the step of CasADi's ``sqpmethod`` with ``max_iter = 1``
and ``max_iter_ls = 0`` (to 1e-12, tests/test_rti_step.py), without its second evaluation of
derivatives at the new point, its line search and its bookkeeping (acados' SQP_RTI is the
same full step).

:class:`RealTimeIteration` is called like an ``nlpsol`` Function (``x0, p, lbx, ubx, lbg,
ubg, lam_x0, lam_g0`` → ``x, f, g, lam_x, lam_g``) and has its ``stats()`` (status,
iterations, timings), so the planner's solve path, its checks and its tests are the same for
every solver.
"""

from __future__ import annotations

import time
from typing import Any

import casadi
import numpy as np
import scipy.sparse as sp

from mpctrack.planners.mpc.buffered import registered
from mpctrack.planners.mpc.codegen import compiled_functions

CONVEXIFY_MARGIN = 1e-7  # sqpmethod's default convexify_margin
SQPMETHOD_EIG_ITER = 50  # sqpmethod's default max_iter_eig


class _Buffer:
    """A CasADi Function evaluated on numpy arrays of its inputs' and outputs' nonzeros
    (sparse inputs and outputs too), registered once with ``Function.buffer()``."""

    def __init__(self, f: casadi.Function) -> None:
        self.f = f
        self.buf, self._eval, self.args, self.res = registered(f)

    def __call__(self) -> None:
        self._eval()
        if self.buf.ret():
            raise RuntimeError(f"{self.f.name()}: evaluation failed (flag {self.buf.ret()})")


class _QP:
    """A ``conic`` over the rows ``keep`` of A (all when None): the nonzeros of A's kept
    rows (``nz``, in the sub-pattern's order) and the rows, to gather per call."""

    def __init__(self, h_sp: casadi.Sparsity, a_sp: casadi.Sparsity, keep: np.ndarray | None,
                 qpsol: str, qp_opts: dict[str, Any]) -> None:
        self.rows = None if keep is None else np.flatnonzero(keep)
        self.nz: np.ndarray | None = None
        sub = a_sp
        if self.rows is not None:  # the nonzeros of the kept rows, column-major as CasADi's
            m = sp.csc_matrix((np.arange(1.0, a_sp.nnz() + 1), a_sp.row(), a_sp.colind()),
                              shape=a_sp.shape)[self.rows].tocsc()
            m.sort_indices()
            self.nz = m.data.astype(int) - 1
            sub = casadi.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())
        self.f = casadi.conic("rti_qp", qpsol, {"h": h_sp, "a": sub},
                              {**qp_opts, "error_on_fail": True})
        self.buf = _Buffer(self.f)
        self.arg = {self.f.name_in(i): a for i, a in enumerate(self.buf.args)}
        self.out = {self.f.name_out(i): r for i, r in enumerate(self.buf.res)}


class RealTimeIteration:
    """One full SQP step per call on ``nlp`` (SX ``x, p, f, g``), module docstring.

    ``hess`` is None for the exact Lagrangian Hessian convexified with ``convexify``
    (strategy), ``margin`` (the smallest eigenvalue kept; NMPC option ``convexify_margin``)
    and ``eig_iter`` (0: sqpmethod's 50), or a Function ``(x, p, lam_f, lam_g)
    → H`` (the Gauss-Newton Hessian, used as it is). ``qpsol``/``qp_opts`` as sqpmethod's
    ``qpsol``/``qpsol_options``."""

    def __init__(self, nlp: dict[str, Any], qpsol: str, qp_opts: dict[str, Any], *,
                 hess: casadi.Function | None = None, convexify: str = "eigen-reflect",
                 margin: float = CONVEXIFY_MARGIN, eig_iter: int = 0,
                 compile: bool = True) -> None:
        x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
        self.nx, self.ng = x.shape[0], g.shape[0]
        lam = casadi.SX.sym("lam_g", self.ng)
        grad, jac = casadi.gradient(f, x), casadi.jacobian(g, x)
        if hess is None:
            h_sx = casadi.hessian(f + casadi.dot(lam, g), x)[0]
        else:
            h_sx = hess(x, p, 1.0, lam)
        derivs = casadi.Function("rti_derivs", [x, p, lam], [h_sx, grad, jac, g, f])
        X, P, LAM = (casadi.MX.sym(n, s.shape[0]) for n, s in (("x", x), ("p", p),
                                                              ("lam_g", lam)))
        H, G, A, g0, f0 = derivs(X, P, LAM)
        if hess is None:
            H = casadi.convexify(H, {"strategy": convexify, "margin": margin,
                                     "max_iter_eig": eig_iter or SQPMETHOD_EIG_ITER})
        self.h_sp, self.a_sp = H.sparsity(), A.sparsity()
        qp_data = casadi.Function("rti_qp_data", [X, P, LAM], [H, G, A, g0, f0],
                                  ["x", "p", "lam_g"], ["h", "g", "a", "g0", "f0"])
        fg = casadi.Function("rti_fg", [x, p], [f, g], ["x", "p"], ["f", "g"])
        lib = compiled_functions("nlp_rti", [qp_data, fg]) if compile else None
        self.compiled = lib is not None
        qp_data, fg = lib if lib is not None else (qp_data, fg)
        self._data, self._fg = _Buffer(qp_data), _Buffer(fg)
        self._qpsol, self._qp_opts = qpsol, qp_opts
        self._qps: dict[bytes, _QP] = {}  # one QP per set of rows kept (built on first use)
        self.qp = self._qp_for(None).f
        self._stats: dict[str, Any] = {}

    def _qp_for(self, keep: np.ndarray | None) -> _QP:
        """The QP over the constraint rows ``keep`` (None: every row), built once."""
        key = b"" if keep is None else np.packbits(keep).tobytes()
        if key not in self._qps:
            self._qps[key] = _QP(self.h_sp, self.a_sp, keep, self._qpsol, self._qp_opts)
        return self._qps[key]

    def __call__(self, *, x0: Any, p: Any, lbx: Any, ubx: Any, lbg: Any, ubg: Any,
                 lam_x0: Any = None, lam_g0: Any = None, keep_g: np.ndarray | None = None
                 ) -> dict[str, np.ndarray]:
        """One RTI step from the guess ``x0`` (multipliers ``lam_g0`` in the Hessian; the
        bound multipliers ``lam_x0`` enter no Hessian and are not needed). ``keep_g``: the
        constraint rows the QP keeps (the planner leaves out rows that cannot bind, a parked
        NFZ slot's); the others get multiplier 0."""
        del lam_x0
        w0 = np.asarray(x0, float).ravel()
        wall, cpu = time.perf_counter, time.thread_time
        t0, c0 = wall(), cpu()
        d = self._data
        d.args[0][:], d.args[1][:] = w0, np.asarray(p, float).ravel()
        d.args[2][:] = 0.0 if lam_g0 is None else np.asarray(lam_g0, float).ravel()
        d()
        h, grad, a, g0, _ = d.res
        qp = self._qp_for(None if keep_g is None or keep_g.all() else keep_g)
        q = qp.arg
        q["h"][:], q["g"][:] = h, grad
        np.subtract(lbx, w0, out=q["lbx"])
        np.subtract(ubx, w0, out=q["ubx"])
        if qp.rows is None:
            q["a"][:] = a
            np.subtract(lbg, g0, out=q["lba"])
            np.subtract(ubg, g0, out=q["uba"])
        else:
            np.take(a, qp.nz, out=q["a"])
            np.subtract(np.take(lbg, qp.rows), np.take(g0, qp.rows), out=q["lba"])
            np.subtract(np.take(ubg, qp.rows), np.take(g0, qp.rows), out=q["uba"])
        t1, c1 = wall(), cpu()
        try:  # the QP raises on failure (error_on_fail): no stats to read on success
            qp.buf()
            status = None
        except RuntimeError:
            status = qp.buf.buf.stats().get("return_status", "failed")
        t2, c2 = wall(), cpu()
        w = w0 + qp.out["x"]
        if qp.rows is None:
            lam_g = qp.out["lam_a"].copy()
        else:
            lam_g = np.zeros(self.ng)
            lam_g[qp.rows] = qp.out["lam_a"]
        fg = self._fg
        fg.args[0][:], fg.args[1][:] = w, d.args[1]
        fg()
        t3, c3 = wall(), cpu()
        self._stats = {
            "success": status is None, "iter_count": 1,
            "return_status": "Solve_Succeeded" if status is None else f"QP_{status}",
            "qp_status": status, "t_wall_nlp_derivs": (t1 - t0) + (t3 - t2),
            "t_proc_nlp_derivs": (c1 - c0) + (c3 - c2), "t_wall_QP": t2 - t1,
            "t_proc_QP": c2 - c1}
        return {"x": w, "f": fg.res[0].copy(), "g": fg.res[1].copy(),
                "lam_x": qp.out["lam_x"].copy(), "lam_g": lam_g}

    def stats(self) -> dict[str, Any]:
        """The last step's: ``success`` (the QP's), ``return_status`` (``Solve_Succeeded`` or
        ``QP_<the QP solver's status>``), ``iter_count`` 1, the QP's own status on failure,
        and the wall/CPU times of the derivatives (``t_*_nlp_derivs``) and the QP."""
        return dict(self._stats)


__all__ = ["RealTimeIteration"]
