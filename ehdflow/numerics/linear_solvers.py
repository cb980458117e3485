"""Linear solvers for the 5-point operator, selected by name.

``multigrid``: ehdflow's numba multigrid-preconditioned CG (ehdflow.numerics.multigrid);
``spsolve``: scipy's sparse direct solver (SuperLU through ``numerics.solvers.sparse.lu``) on the same
matrix (the baseline);
``pyamg``: Ruge–Stüben AMG + CG from pyamg, if it is installed.
All return (x, SolveInfo) and raise ConvergenceError when not converged. An unknown name is a
ValueError and a missing pyamg an ImportError; the model layer (``ehdflow.electric.potential``)
turns them into the CaseError naming ``[solver] linear_solver``.
"""

from __future__ import annotations

import numpy as np

from ehdflow.config.sections import LINEAR_SOLVERS
from ehdflow.errors import ConvergenceError
from ehdflow.numerics.multigrid import SolveInfo, solve_pcg

__all__ = ["LINEAR_SOLVERS", "solve_five_point", "solve_linear"]


def solve_linear(op, method: str = "multigrid", backend: str = "numba", tol: float = 1e-10,
                 maxiter: int = 200, x0=None):
    """Solve ``op`` (a DiffusionOperator) for its boundary right-hand side.

    The tolerance is relative to the right-hand side of the free cells (the
    identity rows of fixed solid cells would otherwise dominate the norm),
    and fixed cells start at their values.
    """
    b = op.rhs_bc
    fixed_vals = np.where(op.fixed, b / op.diag, 0.0)
    if x0 is None:
        x0 = fixed_vals
    else:
        x0 = np.where(op.fixed, fixed_vals, x0)
    bnorm = float(np.linalg.norm(np.where(op.fixed, 0.0, b))) or None
    return solve_five_point(op.cx, op.cy, op.diag, b, op.periodic, method, backend, tol, maxiter, x0, bnorm)


def solve_five_point(cx, cy, diag, b, periodic, method="multigrid", backend="numba", tol=1e-10,
                     maxiter=200, x0=None, bnorm=None):
    """Solve A x = b for the 5-point storage (cx, cy, diag)."""
    if method == "multigrid":
        x, info, _ = solve_pcg(cx, cy, diag, b, periodic, x0=x0, tol=tol, maxiter=maxiter, backend=backend,
                               bnorm=bnorm)
        return x, info
    from ehdflow.numerics.diffusion import five_point_sparse

    A = five_point_sparse(cx, cy, diag, periodic)
    bnorm = bnorm or float(np.linalg.norm(b)) or 1.0
    if method == "spsolve":
        from ehdflow.numerics.solvers.sparse import lu

        x = lu(A).solve(b.ravel()).reshape(b.shape)
        res = float(np.linalg.norm(b.ravel() - A @ x.ravel())) / bnorm
        if not np.isfinite(res) or res > max(tol, 1e-8):
            raise ConvergenceError("spsolve", [res], tol, state=x)
        return x, SolveInfo(1, (res,), True, "spsolve")
    if method == "pyamg":
        try:
            import pyamg
        except ImportError:
            raise ImportError("linear solver 'pyamg' needs pyamg, which is not installed: pip install pyamg") \
                from None
        ml = pyamg.ruge_stuben_solver(A.tocsr())
        hist: list[float] = []
        x = ml.solve(b.ravel(), x0=None if x0 is None else x0.ravel(), tol=tol, accel="cg",
                     maxiter=maxiter, residuals=hist)
        rel = [h / bnorm for h in hist]
        if not rel or rel[-1] > tol * 1.0001:
            raise ConvergenceError("pyamg", rel, tol, state=x.reshape(b.shape))
        return x.reshape(b.shape), SolveInfo(len(rel) - 1, tuple(rel), True, "pyamg")
    raise ValueError(f"unknown linear solver {method!r}: allowed {' or '.join(repr(m) for m in LINEAR_SOLVERS)}")
