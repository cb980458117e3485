"""Geometric (aggregation) multigrid for the 5-point cell-centred operator.

The hierarchy aggregates 2 × 2 cells; the coarse operator is the Galerkin
product ``½ PᵀAP`` with piecewise-constant P, which on a uniform grid equals
the rediscretised operator (the factor ½ is the classic over-correction of
additive-correction multigrid, Hutchinson & Raithby 1986). Smoothing is
alternating zebra line Gauss–Seidel (point multicolour Gauss–Seidel on
request), forward before and reverse after the coarse correction, so one
V-cycle is a symmetric positive-definite preconditioner for conjugate
gradients. Variable coefficients, graded grids, periodic x, and fixed
(Dirichlet) cells need nothing special: they live in the operator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehdflow.errors import ConvergenceError
from ehdflow.numerics.kernels import get_backend
from ehdflow.numerics.solvers.sparse import lu


@dataclass(eq=False)
class _Level:
    cx: np.ndarray
    cy: np.ndarray
    diag: np.ndarray
    periodic: bool
    r: np.ndarray = field(init=False)

    def __post_init__(self):
        self.r = np.zeros_like(self.diag)


def anisotropy(cx, cy) -> float:
    """Largest ratio of x- to y-coupling strength (or its inverse) over the cells.

    Point smoothers fail where one direction dominates (stretched cells of
    graded grids); above a ratio of about 4 line relaxation is used.
    """
    sx = cx[:-1] + cx[1:]
    sy = cy[:, :-1] + cy[:, 1:]
    m = (sx > 0) & (sy > 0)
    if not np.any(m):
        return 1.0
    r = sx[m] / sy[m]
    return float(max(r.max(), 1.0 / r.min()))


class MultigridPreconditioner:
    """V-cycle preconditioner built once for a fixed operator.

    ``pre``/``post``: Gauss–Seidel sweeps per level; ``coarse_size``: the
    hierarchy stops when a level has at most this many cells (or one
    direction has a single cell) and that level is solved by sparse LU.
    """

    def __init__(self, cx, cy, diag, periodic: bool, backend: str = "numba",
                 pre: int = 1, post: int = 1, coarse_size: int = 400, smoother: str = "auto"):
        self.k = get_backend(backend)
        self.pre, self.post = pre, post
        if smoother == "auto":
            smoother = "line" if anisotropy(cx, cy) > 4.0 else "point"
        self.smoother = smoother
        self.smooth = self.k.line_gauss_seidel if smoother == "line" else self.k.gauss_seidel
        self.levels = [_Level(np.ascontiguousarray(cx), np.ascontiguousarray(cy),
                              np.ascontiguousarray(diag), periodic)]
        while True:
            L = self.levels[-1]
            nx, ny = L.diag.shape
            if nx * ny <= coarse_size or nx < 2 or ny < 2:
                break
            cxc, cyc, dc = self.k.coarsen_operator(L.cx, L.cy, L.diag, periodic, 2, 2, 0.5)
            self.levels.append(_Level(cxc, cyc, dc, periodic))
        C = self.levels[-1]
        from ehdflow.numerics.diffusion import five_point_sparse

        self._coarse_lu = lu(five_point_sparse(C.cx, C.cy, C.diag, periodic))

    def _cycle(self, lev: int, b: np.ndarray, x: np.ndarray) -> None:
        L = self.levels[lev]
        k = self.k
        if lev == len(self.levels) - 1:
            x[...] = self._coarse_lu.solve(b.ravel()).reshape(b.shape)
            return
        for _ in range(self.pre):
            self.smooth(L.cx, L.cy, L.diag, x, b, L.periodic, False)
        k.residual(L.cx, L.cy, L.diag, x, b, L.periodic, L.r)
        C = self.levels[lev + 1]
        bc = np.empty_like(C.diag)
        k.restrict_sum(L.r, 2, 2, bc)
        ec = np.zeros_like(C.diag)
        self._cycle(lev + 1, bc, ec)
        k.prolong_add(ec, 2, 2, x)
        for _ in range(self.post):
            self.smooth(L.cx, L.cy, L.diag, x, b, L.periodic, True)

    def __call__(self, r: np.ndarray) -> np.ndarray:
        """Apply one V-cycle to ``r`` from a zero initial guess: z ≈ A⁻¹ r."""
        z = np.zeros_like(r)
        self._cycle(0, r, z)
        return z


@dataclass(frozen=True)
class SolveInfo:
    """How a linear solve went: iterations, relative residual history."""

    iterations: int
    residuals: tuple
    converged: bool
    method: str


def solve_pcg(cx, cy, diag, b, periodic: bool, x0=None, tol: float = 1e-10,
              maxiter: int = 200, backend: str = "numba", precond: MultigridPreconditioner | None = None,
              bnorm: float | None = None):
    """Solve A x = b by multigrid-preconditioned conjugate gradients.

    Stops when ``||b - A x|| <= tol ||b||`` (2-norm; ``bnorm`` replaces
    ``||b||`` when given, e.g. the norm over the free cells only). Raises ConvergenceError
    with the residual history if ``maxiter`` is reached.
    Returns (x, SolveInfo, precond).
    """
    k = get_backend(backend)
    M = precond or MultigridPreconditioner(cx, cy, diag, periodic, backend)
    x = np.zeros_like(b) if x0 is None else np.array(x0, dtype=float, copy=True)
    r = np.empty_like(b)
    k.residual(cx, cy, diag, x, b, periodic, r)
    bnorm = bnorm or float(np.sqrt(k.dot(b, b))) or 1.0
    hist = [float(np.sqrt(k.dot(r, r))) / bnorm]
    if hist[-1] <= tol:
        return x, SolveInfo(0, tuple(hist), True, "mg-pcg"), M
    z = M(r)
    p = z.copy()
    rz = k.dot(r, z)
    Ap = np.empty_like(b)
    for it in range(1, maxiter + 1):
        k.apply_operator(cx, cy, diag, p, periodic, Ap)
        alpha = rz / k.dot(p, Ap)
        rr = k.axpy_pair(x, p, r, Ap, alpha)
        hist.append(float(np.sqrt(rr)) / bnorm)
        if not np.isfinite(hist[-1]):
            break
        if hist[-1] <= tol:
            # guard against drift of the recursive residual
            k.residual(cx, cy, diag, x, b, periodic, r)
            hist[-1] = float(np.sqrt(k.dot(r, r))) / bnorm
            if hist[-1] <= tol:
                return x, SolveInfo(it, tuple(hist), True, "mg-pcg"), M
        z = M(r)
        rz_new = k.dot(r, z)
        k.xpby(z, p, rz_new / rz)
        rz = rz_new
    raise ConvergenceError("multigrid-preconditioned CG", hist, tol, state=x)
