"""Sparse direct solvers: the one home of LU factorisation in ehdflow.

``lu(A)`` is the plain SuperLU factorisation (COLAMD column ordering) of a
matrix; ``factorize(A, solver, row_scale, col_scale)`` returns an object with
``solve(b)`` from the registry (``solver_names()``):

- ``"superlu"``: scipy's SuperLU (always available);
- ``"pardiso"``: Intel MKL PARDISO through the optional ``pypardiso`` package
  (``pip install ehdflow[fast]``), multithreaded;
- ``"auto"``: SuperLU. (On the shipped pair grid PARDISO factorises no faster on
  two cores, 0.60 s against 0.53 s, and without iterative refinement its solves
  of the saddle-point Jacobian were less accurate: ``benchmarks/bench_coupled.py``.)

The ordering matters for SuperLU: the saddle-point flow block has zeros on
its diagonal, so COLAMD column ordering with partial pivoting is used.
With ``row_scale``/``col_scale`` the matrix is equilibrated first
(``EquilibratedLU``: factors of D_r A D_c).

``ReusedFactorisation`` solves a sequence of nearby systems (the Newton steps
of one continuation step, the time steps of a BDF2 run): GMRES on the
equilibrated matrix, preconditioned by the LU factors of an earlier one, and
a fresh factorisation only when GMRES needs more than ``max_krylov``
iterations. The GMRES is ``fgmres`` below (one LU solve per iteration and
none besides; scipy's ``gmres`` also solves with b and with r0 in every call,
which nearly doubled the solves at the one to three iterations a reused
factorisation needs: ``benchmarks/bench_krylov.py``).
"""

from __future__ import annotations

import importlib.util
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: the built-in names ``factorize`` accepts; ``solver_names()`` adds the registered ones
SOLVERS = ("auto", "superlu", "pardiso")


def pardiso_available() -> bool:
    return importlib.util.find_spec("pypardiso") is not None


class _Pardiso:
    def __init__(self, A):
        import pypardiso

        self.solver = pypardiso.PyPardisoSolver()
        self.solver.set_phase(12)
        self.A = A.tocsr()
        self.solver.factorize(self.A)

    def solve(self, b):
        x = self.solver.solve(self.A, np.asarray(b, dtype=float))
        return x

    def __del__(self):
        try:
            self.solver.free_memory(everything=True)
        except Exception:  # noqa: BLE001 - best effort at interpreter exit
            pass


def resolve(solver: str) -> str:
    if solver not in solver_names():
        raise ValueError(f"linear solver must be one of {solver_names()}, not {solver!r}")
    if solver == "auto":
        return "superlu"
    return solver


class EquilibratedLU:
    """Factors of D_r A D_c; ``solve`` returns A⁻¹ b = D_c (D_r A D_c)⁻¹ D_r b."""

    def __init__(self, A, row_scale, col_scale, name):
        self.r, self.c = np.asarray(row_scale, float), np.asarray(col_scale, float)
        As = (sp.diags(self.r) @ A @ sp.diags(self.c)).tocsc()
        self.lu = _DIRECT[name](As)

    def solve(self, b):
        b = np.asarray(b)
        return self.c * self.lu.solve(self.r * b.astype(np.result_type(b.dtype, float), copy=False))


def lu(A):
    """SuperLU factors of the sparse matrix ``A`` (COLAMD column ordering, partial pivoting) with ``.solve(b)``."""
    return spla.splu(A.tocsc(), permc_spec="COLAMD")


#: name -> factorisation (a callable of a sparse matrix returning an object with ``.solve(b)``)
_DIRECT = {"superlu": lu, "pardiso": _Pardiso}


def solver_names() -> tuple:
    """The names ``factorize`` accepts: "auto" and every direct solver, built in or registered."""
    return ("auto", *_DIRECT)


def register(name: str, factor) -> None:
    """Add a direct solver: ``factor(A)`` returns an object whose ``solve(b)`` gives A⁻¹b. It is then a
    valid ``solver`` of ``factorize``, ``ReusedFactorisation`` and the eigenvalue searches (in this
    process: worker processes of a sweep register their own). The built-in names cannot be replaced."""
    if not isinstance(name, str) or not name or name in SOLVERS:
        raise ValueError(f"a direct solver needs a new name, not one of {SOLVERS} or empty: {name!r}")
    if not callable(factor):
        raise ValueError(f"direct solver {name!r}: factor must be callable (A -> object with .solve(b))")
    _DIRECT[name] = factor


def unregister(name: str) -> None:
    """Remove a solver added by ``register`` (the built-in ones stay)."""
    if name in SOLVERS:
        raise ValueError(f"the built-in direct solver {name!r} cannot be removed")
    _DIRECT.pop(name, None)


def factorize(A, solver: str = "auto", row_scale=None, col_scale=None):
    """A factorisation of the sparse matrix ``A`` with ``.solve(b)``.

    ``row_scale``/``col_scale`` equilibrate it first (D_r A D_c): the rows of the coupled Jacobian
    (Poisson ~ ε, momentum ~ μ/h², continuity ~ 1) and its columns differ by some twenty orders of
    magnitude, and threshold pivoting on the raw matrix loses accuracy on fine grids.
    """
    name = resolve(solver)
    if row_scale is not None or col_scale is not None:
        n = A.shape[0]
        return EquilibratedLU(A, np.ones(n) if row_scale is None else row_scale,
                             np.ones(n) if col_scale is None else col_scale, name)
    return _DIRECT[name](A)


class ReusedFactorisation:
    """Solve ``A x = b`` for a sequence of nearby matrices, reusing one LU factorisation.

    ``solve(A, b, rtol)`` runs restarted-free GMRES (at most ``max_krylov`` iterations) on
    D_r A D_c, with D_r, D_c and the preconditioner (D_r A₀ D_c)⁻¹ of the last factorised
    matrix A₀; if the scaled ∞-norm residual max|D_r (A x − b)| is not below ``rtol`` of
    max|D_r b| by then, A itself is factorised and solved directly. Counters:
    ``factorisations``, ``krylov_iterations``, ``solves``, ``factor_time`` [s].
    """

    def __init__(self, solver: str = "auto", max_krylov: int = 8):
        self.solver, self.max_krylov = resolve(solver), int(max_krylov)
        self.lu = None
        self.factorisations = self.krylov_iterations = self.solves = 0
        self.factor_time = 0.0

    def reset(self):
        """Forget the factors (the next solve factorises)."""
        self.lu = None

    def factorize(self, A, row_scale, col_scale):
        t0 = time.perf_counter()
        self.lu = EquilibratedLU(A, row_scale, col_scale, self.solver)
        self.factor_time += time.perf_counter() - t0
        self.factorisations += 1
        return self.lu

    def solve(self, A, b, row_scale, col_scale, rtol: float = 1e-8, reuse: bool = True):
        """x with max|D_r (A x − b)| ≤ ``rtol`` max|D_r b| (GMRES on the old factors, else a new LU;
        ``reuse=False``: a new LU at once)."""
        self.solves += 1
        b = np.asarray(b, float)
        if reuse and self.max_krylov > 0 and self.lu is not None and self.lu.r.size == b.size:
            x = self._krylov(A, b, rtol)
            if x is not None:
                return x
        return self.factorize(A, row_scale, col_scale).solve(b)

    def _krylov(self, A, b, rtol):
        f = self.lu
        r, c = f.r, f.c
        bs = r * b
        bnorm = float(np.max(np.abs(bs)))
        if bnorm == 0.0:
            return np.zeros_like(b)
        A = sp.csr_matrix(A)
        y0 = f.lu.solve(bs)                       # the old factors' direct answer as the initial guess
        if not np.all(np.isfinite(bs)):
            return None                           # the direct solve on fresh factors reports it
        # aim at half the accepted residual, as the scipy GMRES this replaces did: Newton and pseudo-time
        # steps solved just at their forcing tolerance converged less well (a coarse blocked branch
        # stalled at 2.83 kV that converges with the margin)
        y, its, res = fgmres(lambda y: r * (A @ (c * y)), f.lu.solve, bs, y0, 0.5 * rtol * bnorm, self.max_krylov)
        self.krylov_iterations += its
        return c * y if res <= rtol * bnorm else None


def fgmres(matvec, psolve, b, x0, atol: float, max_iter: int):
    """Right-preconditioned (flexible) GMRES without restart: (x, iterations, max|b − A x|), stopping as
    soon as max|b − A x| ≤ ``atol`` (the true residual, checked every iteration), else after
    ``max_iter`` iterations with the minimal-residual x of the last Krylov space.

    One preconditioner solve ``psolve`` per iteration and none besides: the preconditioned
    directions z_k = P⁻¹v_k are kept, so x = x0 + Z y needs no final solve, and the start
    r0 = b − A x0 needs none either. (``scipy.sparse.linalg.gmres`` also applies the
    preconditioner to b and to r0 in every call: three solves where this takes one, at the one
    to three iterations a reused factorisation needs; ``benchmarks/bench_krylov.py``.) Modified
    Gram–Schmidt; the small least-squares problem is solved every iteration."""
    x = x0 = np.asarray(x0, float)
    r0 = b - matvec(x)
    res = float(np.max(np.abs(r0)))
    beta = float(np.linalg.norm(r0))
    if not np.isfinite(beta) or res <= atol or max_iter <= 0:
        return x, 0, res if np.isfinite(beta) else float("inf")
    V, Z = [r0 / beta], np.empty((x.size, max_iter))
    H = np.zeros((max_iter + 1, max_iter))
    for k in range(max_iter):
        Z[:, k] = psolve(V[k])
        w = matvec(Z[:, k])
        for j in range(k + 1):
            H[j, k] = float(np.dot(w, V[j]))
            w = w - H[j, k] * V[j]
        H[k + 1, k] = float(np.linalg.norm(w))
        e = np.zeros(k + 2)
        e[0] = beta
        if not np.all(np.isfinite(H[:k + 2, k])):
            return x, k + 1, float("inf")         # a non-finite direction: the caller factorises afresh
        y = np.linalg.lstsq(H[:k + 2, :k + 1], e, rcond=None)[0]
        x = x0 + Z[:, :k + 1] @ y
        res = float(np.max(np.abs(b - matvec(x))))
        if not np.isfinite(res):
            return x, k + 1, float("inf")
        if res <= atol or not H[k + 1, k] > 0.0:
            return x, k + 1, res
        V.append(w / H[k + 1, k])
    return x, max_iter, res
