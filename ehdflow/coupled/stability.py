"""Linear stability of a steady coupled state: leading eigenvalues of σ M y = −J y.

A perturbation y e^{σt} of a steady state of M ẋ = −R(x) grows when Re σ > 0.
Shift-invert Arnoldi (ARPACK through ``scipy.sparse.linalg.eigs``) on the
operator (−J − s M)⁻¹ M returns the eigenvalues μ = 1/(σ − s) of largest
modulus, i.e. the σ nearest the shift s; the infinite eigenvalues of the
algebraic rows (Poisson, continuity, closure; momentum in Stokes flow) map to
μ = 0 and are never returned. The real shift s = 0 finds the slow modes, the
ones that cross the imaginary axis at a stationary or low-frequency
(Hopf) instability; complex shifts s = a + iω (complex arithmetic) find the
oscillatory modes near iω, which a search about 0 misses when more stable
modes lie nearer 0 (the blocked 1.2 mm pump at 2 kV: σ = 1.15 + 12.6i s⁻¹
behind a dozen stable modes of |σ| < 5 s⁻¹).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ehdflow.coupled.linear import factorize, resolve


@dataclass(frozen=True, eq=False)
class Stability:
    """Leading eigenvalues σ [1/s] (sorted by real part, largest first), the eigenvector of the first
    and (``vectors``, one column each) those of all."""

    eigenvalues: np.ndarray
    vector: np.ndarray
    vectors: np.ndarray | None = None

    def growing_modes(self) -> list:
        """Eigenvectors of the modes with Re σ > 0, leading first, one of each complex-conjugate pair."""
        if self.vectors is None:
            return [self.vector] if self.growth_rate > 0 else []
        out, seen = [], []
        for i, sig in enumerate(self.eigenvalues):
            if sig.real > 0 and not any(abs(sig - np.conj(t)) <= 1e-8 * abs(sig) for t in seen):
                seen.append(sig)
                out.append(self.vectors[:, i])
        return out

    @property
    def growth_rate(self) -> float:
        return float(self.eigenvalues[0].real) if self.eigenvalues.size else float("-inf")

    @property
    def frequency_Hz(self) -> float:
        return float(abs(self.eigenvalues[0].imag) / (2 * np.pi)) if self.eigenvalues.size else 0.0

    @property
    def stable(self) -> bool:
        return self.growth_rate < 0.0


def _search(J, mass, s, k, tol, solver, v0, row_scale, col_scale):
    """Eigenpairs (σ, Y) of σ M y = −J y nearest the shift ``s`` whose residual passes (one shift-invert run)."""
    n = J.shape[0]
    cplx = bool(np.iscomplexobj(s) and np.imag(s) != 0.0)
    M = sp.diags(mass)
    A = (-J - s * M) if cplx else (-J - float(np.real(s)) * M)
    lu = factorize(A.astype(complex if cplx else float).tocsc(), solver, row_scale, col_scale)
    op = spla.LinearOperator((n, n), matvec=lambda v: lu.solve(mass * v), dtype=complex if cplx else float)
    mu, y = spla.eigs(op, k=min(k, n - 2), which="LM", tol=tol, v0=v0.astype(complex) if cplx else v0,
                      maxiter=20 * n)
    ok = np.abs(mu) > 1e-14 * np.max(np.abs(mu))
    sig, Y = s + 1.0 / mu[ok], y[:, ok]
    good = np.array([np.linalg.norm(J @ Y[:, i] + sig[i] * (mass * Y[:, i]))
                     <= 1e-6 * max(np.linalg.norm(J @ Y[:, i]), 1e-300) for i in range(sig.size)], bool)
    return sig[good], Y[:, good]


def search_threads(count: int) -> int:
    """Threads for ``count`` independent shift-invert runs: one per shift, at most the CPUs this process may use."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:                      # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(count, cpus))


def leading_eigenvalues(J, mass, shifts=(0.0,), k: int = 6, tol: float = 1e-8, solver: str = "superlu",
                        seed: int = 0, row_scale=None, col_scale=None, threads: int | None = None) -> Stability:
    """Eigenvalues σ of σ M y = −J y nearest each shift [1/s] (real or complex), merged; ``mass`` is M's diagonal.

    ``row_scale``/``col_scale`` equilibrate the shifted matrix before it is factorised (see
    ``linear.factorize``); eigenpairs whose residual ‖(J + σM) y‖ exceeds 1e-6 of ‖J y‖ are dropped.
    The shifts are independent runs from the same start vector, computed on ``threads`` threads
    (default: one per shift, at most the CPUs available; SuperLU releases the GIL in its
    factorisation and solves) and merged in the order of ``shifts``, so the result does not
    depend on the thread count."""
    n = J.shape[0]
    mass = np.asarray(mass, dtype=float)
    v0 = np.random.default_rng(seed).standard_normal(n)
    J = J.tocsr()
    threads = search_threads(len(shifts)) if threads is None else max(1, int(threads))
    if resolve(solver) != "superlu":            # PARDISO runs its own threads
        threads = 1
    run = lambda s: _search(J, mass, s, k, tol, solver, v0, row_scale, col_scale)  # noqa: E731
    if threads > 1:
        with ThreadPoolExecutor(threads) as pool:
            found = list(pool.map(run, shifts))
    else:
        found = [run(s) for s in shifts]
    vals, vecs = [f[0] for f in found], [f[1] for f in found]
    sig = np.concatenate(vals)
    Y = np.concatenate(vecs, axis=1)
    keep = []                                   # one copy of an eigenvalue found from two shifts
    for i in range(sig.size):
        if all(abs(sig[i] - sig[j]) > 1e-8 * max(abs(sig[i]), 1e-300) for j in keep):
            keep.append(i)
    sig, Y = sig[keep], Y[:, keep]
    order = np.argsort(-sig.real)
    return Stability(sig[order], Y[:, order[0]] if order.size else np.zeros(n), Y[:, order])
