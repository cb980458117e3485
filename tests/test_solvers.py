"""The solver toolkit (``ehdflow/numerics/solvers/``) against exact solutions.

Each Newton strategy on a nonlinear system with a known root (and its
convergence order), the BDF2 weights on polynomials, the tangent predictor on
a branch known in closed form, shift-invert eigenvalues of a matrix with known
spectrum, the direct-solver registry, and the two protocols (solver system,
two-way charge model)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from ehdflow.errors import ConvergenceError
from ehdflow.numerics.solvers import bdf, continuation, eigen, newton, sparse
from ehdflow.numerics.solvers.system import SteadySystem, TimeDependentSystem, check_system

A = np.array([2.0, 3.0, 5.0, 7.0])
ROOT = A ** (1.0 / 3.0)


def cubic(x):
    """R = x³ − a (componentwise), J = diag(3x²): the root a^(1/3)."""
    return x ** 3 - A, sp.diags(3.0 * x ** 2).tocsc()


class Cubic:
    """R(x; p) = x³ − p a on a SteadySystem (the pseudo-time mass 1, time scale 1, no projection)."""

    nonnegative = slice(0, 4)

    def evaluate(self, x, p, jacobian=True):
        return x ** 3 - p * A, (sp.diags(3.0 * x ** 2).tocsc() if jacobian else None)

    def scales(self, p):
        return np.ones(4)

    def unknown_scales(self, p, x):
        return np.ones(4)

    def pseudo_mass(self, p):
        return np.ones(4)

    def time_scale(self, p):
        return 1.0

    def project(self, x):
        return np.array(x, float)

    def mass(self):
        return np.ones(4)


def test_newton_damped_finds_the_root_then_takes_chord_steps():
    jac_calls = []

    def jac(x):
        jac_calls.append(1)
        return cubic(x)[1]

    x, hist, ok = newton.newton_damped(lambda x: cubic(x)[0], jac, lambda r: float(np.max(np.abs(r))),
                                       np.full(4, 3.0), 1e-13, 40, [])
    assert ok and np.allclose(x, ROOT, rtol=1e-13, atol=0)
    r = np.array(hist)
    ratio = r[1:] / r[:-1]
    # Newton steps until one contracts by 0.05 (here 0.23 -> 0.008), then chord steps on those factors,
    # each gaining at least the factor 5 it must (the root is simple: linear rate |1 - J(x_k)/J(x*)|)
    first_chord = int(np.argmax(ratio <= 0.05)) + 1
    assert np.all(ratio[first_chord:] < 0.2)
    assert len(jac_calls) == first_chord < len(hist) - 1


def test_newton_plain_and_pseudo_transient_find_the_root():
    x, info = newton.newton_plain(cubic, lambda x, dx: float(np.max(np.abs(dx / x))), np.full(4, 2.0), tol=1e-14)
    assert np.allclose(x, ROOT, rtol=1e-13) and info.iterations < 12
    x, info = newton.newton_pseudo_transient(cubic, lambda R: float(np.max(np.abs(R))),
                                             lambda x, xn, dx: float(np.max(np.abs(dx / xn))), np.full(4, 0.1),
                                             np.ones(4), 1.0, slice(0, 4), tol=1e-14)
    assert np.allclose(x, ROOT, rtol=1e-13)


def test_newton_plain_reports_non_convergence():
    with pytest.raises(ConvergenceError, match="plain test"):
        newton.newton_plain(cubic, lambda x, dx: float(np.max(np.abs(dx))), np.full(4, 2.0), tol=0.0, max_iter=3,
                            what="plain test")


def test_newton_steady_on_the_protocol_reaches_the_root_and_names_the_parameter():
    sysm = Cubic()
    x, info = newton.newton_steady(sysm, 8.0, np.full(4, 1.0), tol=1e-12)
    assert np.allclose(x, (8.0 * A) ** (1.0 / 3.0), rtol=1e-11)
    assert info.residuals[-1] <= 1e-12
    with pytest.raises(ConvergenceError, match=r"at p = 8\b") as exc:
        newton.newton_steady(sysm, 8.0, np.full(4, 1.0), tol=1e-30, max_iter=2, hint="try less")
    assert exc.value.hint == "try less"


def test_protocol_checks():
    from ehdflow.coupled.system import CoupledSystem

    assert check_system(Cubic()) == [] and isinstance(Cubic(), SteadySystem)
    assert isinstance(Cubic(), TimeDependentSystem)

    class NoMass:
        nonnegative = slice(0, 0)

        def evaluate(self, x, p, jacobian=True): ...

        def scales(self, p): ...

        def unknown_scales(self, p, x): ...

    assert check_system(NoMass(), TimeDependentSystem) == ["mass"]

    class Bare:                       # nonnegative is an annotation of the base protocol: found through the MRO
        def evaluate(self, x, p, jacobian=True): ...

    assert not isinstance(Bare(), TimeDependentSystem)
    assert check_system(Bare(), TimeDependentSystem) == ["mass", "nonnegative", "scales", "unknown_scales"]
    assert set(check_system(NoMass())) == {"project", "pseudo_mass", "time_scale"}
    # the production system implements both protocols (checked on the class: no instance needed)
    for proto in (SteadySystem, TimeDependentSystem):
        assert check_system(CoupledSystem, proto) == []
    assert isinstance(CoupledSystem.nonnegative, property)


@pytest.mark.parametrize("h_prev", [None, 0.5, 1.0, 2.0])
def test_bdf2_coefficients_differentiate_quadratics_exactly(h_prev):
    h, t1 = 0.7, 1.3
    c, a1, a2 = bdf.bdf2_coefficients(h, h_prev)
    f = (lambda t: 3.0 * t + 1.0) if h_prev is None else (lambda t: 2.0 * t * t - 3.0 * t + 1.0)
    df = (lambda t: 3.0) if h_prev is None else (lambda t: 4.0 * t - 3.0)
    t0 = t1 - (h_prev or 1.0)
    approx = c * f(t1 + h) - (a1 * f(t1) - a2 * f(t0)) / h
    assert approx == pytest.approx(df(t1 + h), rel=1e-12)


def test_parameter_tangent_and_secant_on_a_known_branch():
    sysm = Cubic()
    p = 8.0
    x = (p * A) ** (1.0 / 3.0)
    t = continuation.parameter_tangent(sysm, x, p, sparse.ReusedFactorisation())
    exact = A ** (1.0 / 3.0) / (3.0 * p ** (2.0 / 3.0))     # d/dp (p a)^(1/3)
    assert np.allclose(t, exact, rtol=1e-5)
    x0, x1 = np.array([1.0, 2.0]), np.array([2.0, 4.0])
    assert np.allclose(continuation.secant(1.0, x0, 2.0, x1, 3.0), [3.0, 6.0])
    assert list(continuation.geometric_ramp(250.0, 1000.0, 1.6)) == pytest.approx([400.0, 640.0, 1000.0])
    assert list(continuation.geometric_ramp(1000.0, 1000.0, 1.6)) == []
    with pytest.raises(ValueError, match="factor > 1"):
        list(continuation.geometric_ramp(1.0, 2.0, 1.0))


def test_shift_invert_finds_the_eigenvalues_nearest_the_shift():
    n = 40
    lam = np.arange(1.0, n + 1.0)                   # σ M y = −J y with J = −diag(λ), M = I: σ = λ
    J = sp.diags(-lam).tocsc()
    st = eigen.leading_eigenvalues(J, np.ones(n), shifts=(10.2,), k=4)
    assert np.allclose(np.sort(st.eigenvalues.real), [9.0, 10.0, 11.0, 12.0])
    # the generic search: μ = 1/(λ − s) of largest modulus
    s = 20.4
    f = sparse.factorize((-J - s * sp.identity(n)).tocsc(), "superlu")
    mu, _ = eigen.shift_invert(f, np.ones(n), n, 2, v0=np.ones(n))
    assert np.allclose(np.sort((s + 1.0 / mu).real), [20.0, 21.0])


def test_direct_solver_registry():
    rng = np.random.default_rng(0)
    M = sp.random(30, 30, density=0.2, random_state=1) + sp.identity(30) * 5
    b = rng.standard_normal(30)
    x_ref = sparse.factorize(M, "superlu").solve(b)
    assert np.allclose(M @ x_ref, b, atol=1e-12)
    calls = []

    class Dense:
        def __init__(self, A):
            calls.append(A.shape)
            self.A = A.toarray()

        def solve(self, b):
            return np.linalg.solve(self.A, b)

    try:
        sparse.register("dense_test", Dense)
        assert "dense_test" in sparse.solver_names()
        x = sparse.factorize(M, "dense_test", row_scale=np.full(30, 2.0), col_scale=np.full(30, 0.5)).solve(b)
        assert np.allclose(x, x_ref, rtol=1e-10) and calls
        # the reused factorisation (GMRES on its factors) takes it too
        lin = sparse.ReusedFactorisation("dense_test")
        assert np.allclose(lin.solve(M, b, np.ones(30), np.ones(30)), x_ref, rtol=1e-10)
    finally:
        sparse.unregister("dense_test")
    assert "dense_test" not in sparse.solver_names()
    with pytest.raises(ValueError, match="one of"):
        sparse.factorize(M, "no_such_solver")
    for name in ("auto", "superlu", ""):
        with pytest.raises(ValueError, match="new name"):
            sparse.register(name, Dense)
    with pytest.raises(ValueError, match="callable"):
        sparse.register("x", None)
    with pytest.raises(ValueError, match="built-in"):
        sparse.unregister("superlu")


def test_two_way_charge_models_must_implement_the_protocol():
    from ehdflow.electric.protocol import check_model
    from ehdflow.electric.registry import MODELS, register

    for name, cls in MODELS.items():
        assert check_model(cls) == [], name

    class Incomplete:
        name = "incomplete_test"
        convects_charge = True

        def solve(self, problem, case, voltage, state=None, velocity=None): ...

    with pytest.raises(TypeError, match=r"method system\(\).*method result\(\)"):
        register(Incomplete)

    class NoVelocity(Incomplete):
        def solve(self, problem, case, voltage, state=None): ...

        def system(self, problem, case, voltage): ...

        def result(self, *args): ...

    with pytest.raises(TypeError, match="velocity"):
        register(NoVelocity)
    assert "incomplete_test" not in MODELS


def test_newton_chord_keeps_its_factors_across_solves():
    kept = newton.KeptFactors()
    jac = lambda x: cubic(x)[1]        # noqa: E731
    res = lambda x: cubic(x)[0]        # noqa: E731
    norm = lambda r: float(np.max(np.abs(r)))  # noqa: E731
    x, hist, ok = newton.newton_chord(res, jac, norm, np.full(4, 1.5), 1e-14, 40, kept, 1.0)
    assert ok and np.allclose(x, ROOT, rtol=1e-13) and kept.count >= 1
    n1 = kept.count
    # a second solve from the root with the same key reuses the factors: no factorisation
    x, hist, ok = newton.newton_chord(res, jac, norm, x + 1e-9, 1e-14, 40, kept, 1.0, reference=lambda r0: 1.0)
    assert ok and kept.count == n1
    # a new key refactorises
    newton.newton_chord(res, jac, norm, x + 1e-3, 1e-14, 40, kept, 2.0)
    assert kept.count > n1
    _, hist, ok = newton.newton_chord(res, jac, norm, np.full(4, 1.5), 0.0, 3, newton.KeptFactors(), 1.0)
    assert not ok and len(hist) == 4
