"""Sparse direct solvers: the one home of LU factorisation in ehdflow.

``lu(A)`` is the plain SuperLU factorisation (COLAMD column ordering) of a
matrix; ``factorize(A, solver, row_scale, col_scale)`` returns an object with
``solve(b)`` from the registry (``solver_names()``):

- ``"superlu"``: scipy's SuperLU (always available);
- ``"pardiso"``: Intel MKL PARDISO through the optional ``pypardiso`` package
  (``pip install ehdflow[pardiso]``): the symbolic analysis of a sparsity pattern
  is done once and reused by every later matrix of that pattern (``PardisoLU``),
  and every answer is refined and checked by its residual, with SuperLU taking
  over a factorisation whose answers fail it;
- ``"auto"``: SuperLU (``benchmarks/bench_pardiso.py`` measures both).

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
import weakref

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: the built-in names ``factorize`` accepts; ``solver_names()`` adds the registered ones
SOLVERS = ("auto", "superlu", "pardiso")


#: the relative residual ‖b − A x‖∞ / ‖b‖∞ a PARDISO answer is refined to (SuperLU's answers on the
#: equilibrated coupled Jacobians of the shipped pair have 2e-14 to 2e-12; ``benchmarks/bench_pardiso.py``)
PARDISO_REFINE_TO = 1e-12
#: refinement steps (one solve and one product each) before the residual is judged
PARDISO_REFINE_STEPS = 3
#: the relative residual above which a refined PARDISO answer is rejected: the matrix is then factorised
#: by SuperLU, which answers from then on
PARDISO_RESIDUAL = 1e-10
#: PARDISO handles kept per matrix size (each holds one analysis and one set of numeric factors): a pump point
#: keeps one factorisation per branch (up to 12 characteristic points) and its tangent's alive, plus the new one
#: made while the old is still held
PARDISO_HANDLES_PER_PATTERN = 16
#: matrix sizes whose patterns and analyses are kept (least recently used dropped first)
PARDISO_PATTERNS = 4


def pardiso_available() -> bool:
    return importlib.util.find_spec("pypardiso") is not None


class _PardisoHandle:
    """One MKL PARDISO instance (pypardiso's ctypes wrapper) for real nonsymmetric matrices: METIS
    ordering, scaling and weighted matching, pivot perturbation 1e-6, no internal refinement (PardisoLU
    refines and checks); ``factor(M)`` runs phase 12 (analysis + numeric factorisation) the first time
    and phase 22 (numeric only, on the analysed pattern) after; ``solve(M, b)`` phase 33."""

    def __init__(self):
        import pypardiso

        self.solver = pypardiso.PyPardisoSolver(mtype=11)
        iparm = self.solver.iparm
        iparm[:] = 0
        iparm[0] = 1          # the values below, not PARDISO's defaults
        iparm[1] = 2          # METIS nested dissection
        iparm[7] = 0          # no refinement inside PARDISO: PardisoLU refines, checking every step
        iparm[9] = 6          # pivot perturbation 1e-6
        iparm[10] = 1         # nonsymmetric scaling
        iparm[12] = 1         # weighted matching
        iparm[34] = 0         # one-based indices (pypardiso adds the one)
        self.owner = None     # weakref to the PardisoLU using the factors
        self.analysed = False
        self.pooled = False

    def busy(self) -> bool:
        return self.owner is not None and self.owner() is not None

    def _call(self, phase, M, b):
        self.solver.set_phase(phase)
        return self.solver._call_pardiso(M, b)

    def factor(self, M):
        self._call(22 if self.analysed else 12, M, np.zeros((M.shape[0], 1)))
        self.analysed = True

    def solve(self, M, b):
        return self._call(33, M, np.asfortranarray(b, dtype=float))

    def free(self):
        try:
            self.solver.free_memory(everything=True)
        except Exception:  # noqa: BLE001 - best effort (interpreter exit, library gone)
            pass


class _Pattern:
    """The union of the sparsity patterns of the matrices of one size factorised so far, and the PARDISO
    handles analysed for it. (SciPy's sparse sums drop entries that come out exactly zero, so the Jacobians
    of one system, all of one fixed pattern, reach the solver with patterns that differ by a few entries:
    each is written into the union pattern, with explicit zeros, and reuses its analysis.)"""

    def __init__(self, n, keys):
        self.n, self.keys = n, keys
        self.indices = (keys % n).astype(np.int32)
        self.indptr = np.searchsorted(keys // n, np.arange(n + 1)).astype(np.int32)
        self.handles = []

    def positions(self, keys):
        """Indices of ``keys`` in the pattern, or None if one is not in it."""
        pos = np.searchsorted(self.keys, keys)
        if pos.size and (pos[-1] >= self.keys.size or not np.array_equal(self.keys[np.minimum(pos, self.keys.size - 1)],
                                                                          keys)):
            return None
        return pos

    def embed(self, A, pos):
        data = np.zeros(self.keys.size)
        data[pos] = A.data
        return sp.csr_matrix((data, self.indices, self.indptr), shape=A.shape)

    def free_handle(self):
        for h in self.handles:
            if not h.busy():
                return h
        h = _PardisoHandle()
        if len(self.handles) < PARDISO_HANDLES_PER_PATTERN:
            self.handles.append(h)
            h.pooled = True
        return h

    def drop(self):
        """Forget the handles (free the idle ones; a busy one is freed by its owner)."""
        for h in self.handles:
            h.pooled = False
            if not h.busy():
                h.free()
        self.handles = []


#: matrix size -> _Pattern (insertion order = least recently used first)
_PARDISO_POOL: dict = {}
PARDISO_STATS = {"analyses": 0, "reused_analyses": 0, "fallbacks": 0}


def _pardiso_pattern(A):
    """(pattern, positions of A's entries in it): the pooled pattern of A's size if it holds A's entries,
    else a new one, the union of it and A's."""
    n = A.shape[0]
    keys = np.repeat(np.arange(n, dtype=np.int64), np.diff(A.indptr)) * n + A.indices
    pat = _PARDISO_POOL.pop(n, None)
    pos = pat.positions(keys) if pat is not None else None
    if pos is None:
        union = keys if pat is None else np.union1d(pat.keys, keys)
        if pat is not None:
            pat.drop()
        pat = _Pattern(n, union)
        pos = pat.positions(keys)
    _PARDISO_POOL[n] = pat                      # most recently used last
    while len(_PARDISO_POOL) > PARDISO_PATTERNS:
        _PARDISO_POOL.pop(next(iter(_PARDISO_POOL))).drop()
    return pat, pos


class PardisoLU:
    """PARDISO factors of ``A`` with ``.solve(b)``, reusing the symbolic analysis of the earlier matrices of
    its size whose pattern holds its entries (a Newton or BDF2 run factorises matrices of one fixed pattern).

    Every answer is refined (x += A⁻¹(b − A x) with the same factors) until its relative residual is at
    most ``PARDISO_REFINE_TO``, a step no longer halves it, or ``PARDISO_REFINE_STEPS`` steps are done;
    if it then exceeds
    ``PARDISO_RESIDUAL`` the matrix is factorised by SuperLU, which answers from then on
    (``fallback`` is True, ``PARDISO_STATS["fallbacks"]`` counts it)."""

    def __init__(self, A):
        self.fallback = self.handle = None
        self.real = not np.iscomplexobj(A.data if sp.issparse(A) else A)
        if not self.real:
            self.fallback = lu(sp.csc_matrix(A))   # real PARDISO only (mtype 11): SuperLU factorises complex
            return
        self.A = sp.csr_matrix(A, dtype=float, copy=True)
        self.A.sum_duplicates()
        self.A.sort_indices()
        pattern, pos = _pardiso_pattern(self.A)
        self.M = pattern.embed(self.A, pos)         # A in the pooled pattern (explicit zeros added)
        self.handle = pattern.free_handle()
        PARDISO_STATS["reused_analyses" if self.handle.analysed else "analyses"] += 1
        self.handle.owner = weakref.ref(self)
        try:
            self.handle.factor(self.M)
        except Exception:  # noqa: BLE001 - a PARDISO error code (singular, out of memory): SuperLU decides
            self._fall_back()

    def _fall_back(self):
        PARDISO_STATS["fallbacks"] += 1
        self.fallback = lu(self.A)

    def _pardiso_solve(self, b):
        """PARDISO's answer to the real ``b``, shaped as ``b``."""
        return np.asarray(self.handle.solve(self.M, b), dtype=float).reshape(np.shape(b))

    def relative_residual(self, x, b) -> float:
        """‖b − A x‖∞ / ‖b‖∞ of an answer x (0 for b = 0 = x, inf if not finite)."""
        return self._relative(b, b - self.A @ x)

    @staticmethod
    def _relative(b, r) -> float:
        e, d = np.max(np.abs(r), initial=0.0), np.max(np.abs(b), initial=0.0)
        if not np.isfinite(e):
            return float("inf")
        return float(e / d) if d > 0 else (0.0 if e == 0 else float("inf"))

    def solve(self, b):
        b = np.asarray(b)
        if np.iscomplexobj(b) and self.real:
            return self.solve(b.real) + 1j * self.solve(b.imag)
        if self.fallback is None:
            x = self._refined(b.astype(float, copy=False))
            if x is not None:
                return x
            self._fall_back()
        return self.fallback.solve(b)

    def solve_unrefined(self, b):
        """PARDISO's answer as it comes, neither refined nor checked: the preconditioner of a Krylov solve,
        which checks its own true residual (SuperLU's once a solve has failed the check)."""
        b = np.asarray(b)
        if np.iscomplexobj(b) and self.real:
            return self.solve_unrefined(b.real) + 1j * self.solve_unrefined(b.imag)
        if self.fallback is not None:
            return self.fallback.solve(b)
        return self._pardiso_solve(b.astype(float, copy=False))

    def _refined(self, b):
        """PARDISO's answer refined up to ``PARDISO_REFINE_STEPS`` times; None if it fails the check."""
        try:
            x = np.asarray(self._pardiso_solve(b), dtype=float).reshape(b.shape)
            r = b - self.A @ x                       # one product a step: the check's residual is the correction's
            err, previous = self._relative(b, r), np.inf
            for _ in range(PARDISO_REFINE_STEPS):
                if err <= PARDISO_REFINE_TO or not err < 0.5 * previous:
                    break                            # refined, stagnating, or not finite
                x_new = x + np.asarray(self._pardiso_solve(r), dtype=float).reshape(b.shape)
                r_new = b - self.A @ x_new
                previous, err_new = err, self._relative(b, r_new)
                if err_new < err:
                    x, r, err = x_new, r_new, err_new
        except Exception:  # noqa: BLE001 - a PARDISO error code: SuperLU decides
            return None
        self.last_residual = err
        return x if err <= PARDISO_RESIDUAL else None

    def __del__(self):
        h = getattr(self, "handle", None)
        if h is not None and not h.pooled:
            h.free()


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
_DIRECT = {"superlu": lu, "pardiso": PardisoLU}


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
        psolve = getattr(f.lu, "solve_unrefined", f.lu.solve)   # PARDISO: no refinement inside the Krylov loop
        if not np.all(np.isfinite(bs)):
            return None                           # the direct solve on fresh factors reports it
        try:
            y0 = psolve(bs)                       # the old factors' direct answer as the initial guess
        except Exception:  # noqa: BLE001 - a PARDISO error code on the old factors: factorise afresh
            return None
        # aim at half the accepted residual, as the scipy GMRES this replaces did: Newton and pseudo-time
        # steps solved just at their forcing tolerance converged less well (a coarse blocked branch
        # stalled at 2.83 kV that converges with the margin)
        y, its, res = fgmres(lambda y: r * (A @ (c * y)), psolve, bs, y0, 0.5 * rtol * bnorm, self.max_krylov)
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
