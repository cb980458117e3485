"""Shift-invert eigenvalues: the one home of eigenvalue searches in ehdflow.

``shift_invert(factor, rhs, n, k, v0)`` runs ARPACK (``scipy.sparse.linalg.eigs``)
on y ↦ A⁻¹ B y, given the factors of A (any ``sparse.factorize`` result) and
B as a sparse matrix or a diagonal vector, and returns the eigenvalues of
largest modulus. ``leading_eigenvalues`` uses it for the linear stability of a
steady state: the leading eigenvalues of σ M y = −J y.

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

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ehdflow.numerics.solvers.sparse import factorize

#: |Im σ| at or below this fraction of |σ| is round-off of a real mode found in complex arithmetic
REAL_MODE_TOL = 1e-8


def oscillation_Hz(sigma) -> float:
    """Frequency |Im σ|/2π [Hz] of the eigenvalue ``sigma`` [1/s]; 0 for a real mode (|Im σ| ≤ REAL_MODE_TOL |σ|:
    a real eigenvalue found from a complex shift carries an imaginary part of round-off size, e.g. 1e-13)."""
    sigma = complex(sigma)
    return abs(sigma.imag) / (2 * np.pi) if abs(sigma.imag) > REAL_MODE_TOL * abs(sigma) else 0.0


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
        return oscillation_Hz(self.eigenvalues[0]) if self.eigenvalues.size else 0.0

    @property
    def stable(self) -> bool:
        return self.growth_rate < 0.0


def shift_invert(factor, rhs, n: int, k: int, v0=None, tol: float = 0.0, maxiter: int | None = None,
                 dtype=float):
    """The ``k`` eigenvalues μ of largest modulus of y ↦ A⁻¹ B y, and their eigenvectors: (μ, Y).

    ``factor`` is a factorisation of A with ``.solve(b)``; ``rhs`` is B, a sparse matrix or the vector of
    its diagonal. For a shift s, A = −J − s M and B = M give μ = 1/(σ − s) for σ M y = −J y."""
    apply_b = (lambda v: rhs * v) if isinstance(rhs, np.ndarray) and rhs.ndim == 1 else (lambda v: rhs @ v)
    op = spla.LinearOperator((n, n), matvec=lambda v: factor.solve(apply_b(v)), dtype=dtype)
    return spla.eigs(op, k=k, which="LM", v0=v0, tol=tol, maxiter=maxiter)


def leading_eigenvalues(J, mass, shifts=(0.0,), k: int = 6, tol: float = 1e-8, solver: str = "superlu",
                        seed: int = 0, row_scale=None, col_scale=None) -> Stability:
    """Eigenvalues σ of σ M y = −J y nearest each shift [1/s] (real or complex), merged; ``mass`` is M's diagonal.

    ``row_scale``/``col_scale`` equilibrate the shifted matrix before it is factorised (see
    ``linear.factorize``); eigenpairs whose residual ‖(J + σM) y‖ exceeds 1e-6 of ‖J y‖ are dropped."""
    n = J.shape[0]
    M = sp.diags(mass)
    vals, vecs = [], []
    rng = np.random.default_rng(seed)
    v0 = rng.standard_normal(n)
    for s in shifts:
        cplx = bool(np.iscomplexobj(s) and np.imag(s) != 0.0)
        A = (-J - s * M) if cplx else (-J - float(np.real(s)) * M)
        lu = factorize(A.astype(complex if cplx else float).tocsc(), solver, row_scale, col_scale)
        mu, y = shift_invert(lu, mass, n, min(k, n - 2), v0=v0.astype(complex) if cplx else v0, tol=tol,
                             maxiter=20 * n, dtype=complex if cplx else float)
        ok = np.abs(mu) > 1e-14 * np.max(np.abs(mu))
        sig, Y = s + 1.0 / mu[ok], y[:, ok]
        good = []
        for i in range(sig.size):
            yi = Y[:, i]
            res = np.linalg.norm(J @ yi + sig[i] * (mass * yi))
            good.append(res <= 1e-6 * max(np.linalg.norm(J @ yi), 1e-300))
        good = np.array(good, bool)
        vals.append(sig[good])
        vecs.append(Y[:, good])
    sig = np.concatenate(vals)
    Y = np.concatenate(vecs, axis=1)
    keep = []                                   # one copy of an eigenvalue found from two shifts
    for i in range(sig.size):
        if all(abs(sig[i] - sig[j]) > 1e-8 * max(abs(sig[i]), 1e-300) for j in keep):
            keep.append(i)
    sig, Y = sig[keep], Y[:, keep]
    order = np.argsort(-sig.real)
    return Stability(sig[order], Y[:, order[0]] if order.size else np.zeros(n), Y[:, order])
