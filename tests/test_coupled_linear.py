"""The coupled solver's linear algebra: flexible GMRES on reused LU factors (``coupled/linear.py``)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ehdflow.coupled.linear import ReusedFactorisation, fgmres


def _system(n=400, seed=0, drift=0.05):
    """A sparse nonsymmetric matrix A, a nearby A0 (entries moved by ``drift``) whose LU preconditions it."""
    rng = np.random.default_rng(seed)
    A0 = (sp.random(n, n, density=8 / n, random_state=seed) + sp.diags(4.0 + rng.random(n))).tocsc()
    A = (A0 + drift * sp.random(n, n, density=8 / n, random_state=seed + 1)).tocsc()
    return A, A0, rng.standard_normal(n)


def test_fgmres_reaches_the_max_norm_tolerance_with_one_solve_per_iteration():
    """On A preconditioned by the LU of a perturbed A0: the returned residual is the true one, below atol,
    and the preconditioner is applied exactly once per iteration (no solve of b or of r0)."""
    A, A0, b = _system()
    lu = spla.splu(A0)
    calls = [0]

    def psolve(v):
        calls[0] += 1
        return lu.solve(v)

    x0 = lu.solve(b)
    atol = 1e-10 * np.max(np.abs(b))
    x, its, res = fgmres(lambda y: A @ y, psolve, b, x0, atol, 30)
    assert res == np.max(np.abs(b - A @ x)) <= atol
    assert 1 <= its < 30 and calls[0] == its
    np.testing.assert_allclose(x, spla.spsolve(A, b), rtol=0, atol=1e-8 * np.max(np.abs(x)))


def test_fgmres_with_the_exact_preconditioner_takes_one_iteration_and_none_from_the_answer():
    A, _, b = _system()
    lu = spla.splu(A)
    x, its, res = fgmres(lambda y: A @ y, lu.solve, b, np.zeros_like(b), 1e-9 * np.max(np.abs(b)), 10)
    assert its == 1 and res <= 1e-9 * np.max(np.abs(b))
    _, its, _ = fgmres(lambda y: A @ y, lu.solve, b, x, 1e-9 * np.max(np.abs(b)), 10)
    assert its == 0


def test_fgmres_stops_at_its_iteration_limit_and_reports_the_residual():
    """A preconditioner too far from A (drift 3): the limit is hit and the residual returned is above atol,
    so ``ReusedFactorisation`` factorises A itself and still solves it."""
    A, A0, b = _system(drift=3.0)
    lu = spla.splu(A0)
    atol = 1e-12 * np.max(np.abs(b))
    x, its, res = fgmres(lambda y: A @ y, lu.solve, b, lu.solve(b), atol, 3)
    assert its == 3 and res == np.max(np.abs(b - A @ x)) > atol
    lin = ReusedFactorisation("superlu", max_krylov=3)
    n = b.size
    lin.factorize(A0, np.ones(n), np.ones(n))
    y = lin.solve(A, b, np.ones(n), np.ones(n), rtol=1e-12)
    assert lin.factorisations == 2 and np.max(np.abs(A @ y - b)) <= 1e-10 * np.max(np.abs(b))
