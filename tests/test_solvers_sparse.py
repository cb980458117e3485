"""The coupled solver's linear algebra: flexible GMRES on reused LU factors (``numerics/solvers/sparse.py``)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ehdflow.numerics.solvers.sparse import ReusedFactorisation, fgmres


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


def test_reused_factors_meet_the_scaled_max_norm_contract():
    """Rows and columns scaled over twelve decades (as the coupled Jacobian's are): the answer on reused
    factors meets max|D_r (A x − b)| ≤ rtol max|D_r b| without a new factorisation; a tighter rtol
    that GMRES cannot reach in ``max_krylov`` iterations factorises A and meets it too."""
    A0s, _, b = _system(drift=0.0)
    n = b.size
    rng = np.random.default_rng(3)
    r_scale, c_scale = 10.0 ** rng.uniform(-6, 6, n), 10.0 ** rng.uniform(-6, 6, n)
    # the physical matrices: A = D_r⁻¹ As D_c⁻¹, so that D_r A D_c is the well-conditioned As
    A0 = (sp.diags(1 / r_scale) @ A0s @ sp.diags(1 / c_scale)).tocsc()
    drift = 0.05 * sp.random(n, n, density=8 / n, random_state=9)
    A = (A0 + sp.diags(1 / r_scale) @ drift @ sp.diags(1 / c_scale)).tocsc()
    lin = ReusedFactorisation("superlu", max_krylov=8)
    lin.factorize(A0, r_scale, c_scale)

    def scaled_residual(x):
        return np.max(np.abs(r_scale * (A @ x - b))) / np.max(np.abs(r_scale * b))

    x = lin.solve(A, b, r_scale, c_scale, rtol=1e-6)
    assert lin.factorisations == 1 and 0 < lin.krylov_iterations <= 8
    assert scaled_residual(x) <= 1e-6
    lin_tight = ReusedFactorisation("superlu", max_krylov=1)
    lin_tight.factorize(A0, r_scale, c_scale)
    x = lin_tight.solve(A, b, r_scale, c_scale, rtol=1e-13)
    assert lin_tight.factorisations == 2 and scaled_residual(x) <= 1e-12
