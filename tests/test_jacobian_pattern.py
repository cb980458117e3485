"""The Jacobians built into a fixed sparsity pattern once equal the assembled ones.

- ``numerics.sparse_pattern``: products D diag(w) A, entries (optionally times
  a fixed matrix) and constants written into one CSC pattern equal the scipy
  expressions, and the numba kernel equals its NumPy twin;
- ``MACSystem.jacobian`` (fixed pattern) against ``assembled_jacobian`` (sparse
  products and ``bmat``): max |ΔJ| ≤ 1e-12 max |J| on a small graded grid
  with a solid block and a lid, every convection scheme, Stokes and inertial,
  several random states; the pattern is built once and is that of the
  products at a generic state;
- ``CoupledSystem.evaluate`` on the coarse 1.2 mm pair cell (78 × 13 cells): the same for the
  monolithic Jacobian (charge, flow, coupling and closure blocks), both closure modes.
"""

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from ehdflow.flow.convection import SCHEMES
from ehdflow.flow.discretisation import MACSystem
from ehdflow.numerics.grid import StructuredGrid
from ehdflow.numerics.kernels import scatter, scatter_reference
from ehdflow.numerics.sparse_pattern import PatternBuilder

TOL = 1e-12


def assert_same(J, ref):
    """max |J − ref| ≤ TOL · max |ref|, and J in CSC with sorted indices, no duplicates."""
    J, ref = sp.csc_matrix(J), sp.csc_matrix(ref)
    assert J.shape == ref.shape
    scale = float(abs(ref).max())
    diff = float(abs(J - ref).max()) if (J - ref).nnz else 0.0
    assert diff <= TOL * scale, f"max |ΔJ| = {diff:.3g}, max |J| = {scale:.3g}"
    K = J.copy()
    K.sum_duplicates()
    assert K.nnz == J.nnz


def assert_covers(J, ref):
    """Every stored entry of ``ref`` is in the pattern of ``J``."""
    ones = lambda A: sp.csc_matrix((np.ones(A.nnz), A.indices, A.indptr), shape=A.shape)  # noqa: E731
    missing = ones(sp.csc_matrix(ref)) - ones(sp.csc_matrix(J))
    assert missing.max() <= 0, "the fixed pattern misses entries of the assembled Jacobian"


def test_scatter_kernel_matches_its_numpy_twin():
    rng = np.random.default_rng(0)
    n, m = 50, 400
    target = np.sort(rng.integers(0, n, m)).astype(np.intp)
    source = rng.integers(0, 30, m).astype(np.intp)
    coef, w = rng.standard_normal(m), rng.standard_normal(30)
    a = scatter.scatter_values(target, source, coef, w, np.full(n, np.nan))
    b = scatter_reference.scatter_values(target, source, coef, w, np.full(n, np.nan))
    np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)
    ref = np.zeros(n)
    np.add.at(ref, target, coef * w[source])
    np.testing.assert_allclose(a, ref, rtol=1e-13, atol=1e-13)


def test_builder_terms_equal_their_scipy_expressions():
    rng = np.random.default_rng(1)
    D = sp.random(7, 5, 0.4, random_state=1, format="csr")
    A = sp.random(5, 6, 0.4, random_state=2, format="csr")
    M = sp.random(7, 6, 0.3, random_state=3)
    P = sp.random(4, 6, 0.5, random_state=4)
    rows, cols = rng.integers(0, 9, 10), rng.integers(0, 4, 10)
    b = PatternBuilder((9, 8))
    b.product("p", D, A, 1, 2)
    b.constant("c", M)
    b.values("v", rows, cols, 0, 2, right=P)
    b.values("e", rows, cols)
    pat = b.build()
    with pytest.raises(ValueError, match="twice"):
        b.constant("c", M)
    for _ in range(3):
        w = pat.weights()
        wp, vv, ee = rng.standard_normal(5), rng.standard_normal(10), rng.standard_normal(10)
        w[pat.slots["p"]], w[pat.slots["c"]], w[pat.slots["v"]], w[pat.slots["e"]] = wp, 2.5, vv, ee
        ref = sp.lil_matrix((9, 8))
        ref[1:8, 2:8] = (D @ sp.diags(wp) @ A).toarray()
        dense = ref.toarray()
        dense[:7, :6] += 2.5 * M.toarray()
        dense[:, 2:8] += (sp.csr_matrix((vv, (rows, cols)), shape=(9, 4)) @ P).toarray()
        dense += sp.csr_matrix((ee, (rows, cols)), shape=(9, 8)).toarray()
        for backend in ("numba", "numpy"):
            J = pat.matrix(pat.data(w, backend))
            assert J.has_sorted_indices
            np.testing.assert_allclose(J.toarray(), dense, rtol=0, atol=1e-14 * np.abs(dense).max())
    with pytest.raises(ValueError, match="weights"):
        pat.data(np.zeros(pat.n_weights + 1))


def _graded(n, a):
    s = np.linspace(0.0, 1.0, n + 1)
    return s - a * np.sin(2 * np.pi * s) / (2 * np.pi)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("periodic", [True, False])
@pytest.mark.parametrize("rho", [0.0, 2.0])
def test_flow_jacobian_in_a_fixed_pattern_equals_the_assembled_one(scheme, periodic, rho):
    grid = StructuredGrid(_graded(12, 0.5), _graded(9, -0.4), periodic_x=periodic)
    solid = np.zeros(grid.shape, bool)
    solid[4:6, 0:2] = True
    m = MACSystem(grid, solid, lid_velocity=0.0 if periodic else 1.0, convection_scheme=scheme)
    mn = MACSystem(grid, solid, lid_velocity=0.0 if periodic else 1.0, convection_scheme=scheme, backend="numpy")
    rng = np.random.default_rng(7)
    mu = 0.01   # cell Reynolds numbers 1-20 at rho = 2: both branches of the hybrid scheme
    for trial in range(4):
        x = rng.standard_normal(m.n_unknowns) * (0.1, 1.0, 3.0, 10.0)[trial]
        mass = (0.0, 0.0, 5.0, 1e3)[trial]
        ref = m.assembled_jacobian(x, rho, mu, mass)
        J = m.jacobian(x, rho, mu, mass)
        assert_same(J, ref)
        Jn = mn.jacobian(x, rho, mu, mass)
        np.testing.assert_array_equal(Jn.indices, J.indices)
        np.testing.assert_allclose(Jn.data, J.data, rtol=1e-14, atol=1e-14 * abs(J.data).max())
        assert_covers(J, ref)
        if scheme == "central" or rho == 0.0:
            # a generic state: the fixed pattern is the products' pattern (no extra fill for the LU); the
            # upwind corrections cancel central entries exactly, on the side the flow's sign selects
            assert J.nnz == ref.nnz, (J.nnz, ref.nnz)
    assert len(m._patterns) == 1, "the pattern is built once per structure"
    assert m.jacobian(x, rho, mu, mass, assembly="products").nnz == ref.nnz
    with pytest.raises(ValueError, match="assembly"):
        m.jacobian(x, rho, mu, assembly="bmat")


def test_flow_pattern_follows_the_scheme_attribute():
    """``convection_scheme`` is read at every evaluation: each family gets its pattern, all equal the reference."""
    grid = StructuredGrid(_graded(10, 0.3), _graded(8, 0.2), periodic_x=True)
    m = MACSystem(grid)
    x = np.random.default_rng(2).standard_normal(m.n_unknowns)
    for scheme in ("central", "upwind", "van_albada", "central"):
        m.convection_scheme = scheme
        assert_same(m.jacobian(x, 1.0, 0.02), m.assembled_jacobian(x, 1.0, 0.02))
    assert set(m._patterns) == {(True, "central"), (True, "narrow"), (True, "wide")}


def test_flow_jacobian_at_rest_keeps_its_pattern():
    """At zero velocity the products drop their exact zeros; the fixed pattern keeps them as explicit zeros."""
    grid = StructuredGrid.uniform(8, 6, periodic_x=True)
    m = MACSystem(grid)
    x = np.zeros(m.n_unknowns)
    J, ref = m.jacobian(x, 1.0, 0.1), m.assembled_jacobian(x, 1.0, 0.1)
    assert_same(J, ref)
    assert_covers(J, ref)
    assert J.nnz > ref.nnz
    assert J.nnz == m.jacobian(np.ones(m.n_unknowns), 1.0, 0.1).nnz


def _coupled(overrides=(), voltage=1000.0, backend="numba", model_name=None):
    from ehdflow.config.case import load_case
    from ehdflow.coupled.system import CoupledSystem
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model

    root = Path(__file__).resolve().parents[1]
    case = load_case(root / "cases" / "paper_pump_curve.toml",
                     ["grid.h_min_mm=0.05", "grid.h_max_mm=0.4", *overrides])
    problem = build_problem(case)
    model = get_model(model_name or case.electric.model)
    ch = model.system(problem, case, voltage)
    rho = case.liquid.density_kg_m3 if case.flow.inertia else 0.0
    cs = CoupledSystem(ch, ~problem.tags.fluid, rho, case.liquid.viscosity_Pa_s, backend=backend)
    return cs, cs.pack(model.cold(ch, voltage))


@pytest.mark.parametrize("inertia", [True, False])
def test_coupled_jacobian_in_a_fixed_pattern_equals_the_assembled_one(inertia):
    """Random charges, velocities, pressures and G; both closure modes; numba and NumPy kernels."""
    V = 1000.0
    cs, x0 = _coupled([f"flow.inertia={str(inertia).lower()}"], V)
    csn, _ = _coupled([f"flow.inertia={str(inertia).lower()}"], V, backend="numpy")
    ch = cs.charge
    rng = np.random.default_rng(5)
    for trial in range(3):
        x = x0.copy()
        x[ch.n:ch.nvar] += np.where(np.tile(ch.free, len(ch.species)),
                                    1e-4 * rng.random(ch.n * len(ch.species)), 0)
        x[cs.sl_f] = 10.0 ** (trial - 3) * rng.standard_normal(cs.nf)
        x[cs.ig] = rng.standard_normal()
        for mode in ("gradient", "flow"):
            cs.set_closure(mode, 1e-7)
            csn.set_closure(mode, 1e-7)
            R, J = cs.evaluate(x, V)
            R0, J0 = cs.evaluate(x, V, assembly="products")
            np.testing.assert_array_equal(R, R0)
            assert_same(J, J0)
            assert_covers(J, J0)
            _, Jn = csn.evaluate(x, V)
            np.testing.assert_array_equal(Jn.indices, J.indices)
            np.testing.assert_allclose(Jn.data, J.data, rtol=1e-14, atol=1e-14 * abs(J.data).max())
    assert set(cs._patterns) == {"gradient", "flow"}, "one pattern per closure mode, built once"
    with pytest.raises(ValueError, match="assembly"):
        cs.evaluate(x, V, assembly="bmat")


def test_coupled_pattern_is_rebuilt_when_the_charge_structure_changes():
    """The pattern is keyed on the charge blocks' index arrays: the same structure reuses it, another gets its own."""
    V = 1000.0
    cs, x = _coupled(voltage=V)
    ch = cs.charge
    _, Jee, Jew = ch.evaluate(x[cs.sl_e], V, cs.normal_velocity(x[cs.sl_f]), velocity_jacobian=True)
    p1 = cs.jacobian_pattern(Jee, Jew)
    assert cs.jacobian_pattern(Jee.copy(), Jew.copy()) is p1
    indptr = Jee.indptr.copy()
    indptr[1:] -= 1                               # without the first entry of column 0
    Jee2 = sp.csc_matrix((Jee.data[1:], Jee.indices[1:], indptr), shape=Jee.shape)
    p2 = cs.jacobian_pattern(Jee2, Jew)
    assert p2 is not p1 and p2.nnz == p1.nnz - 1
    assert cs.jacobian_pattern(Jee, Jew) is not p2


def test_bdf2_steps_are_unchanged_by_the_fixed_pattern():
    """A few BDF2 steps of the switch-on from rest, fixed pattern against products: the same states to solver
    round-off, the same Newton iterations and factorisations."""
    from ehdflow.numerics.solvers.bdf import bdf2

    class Products:
        def __init__(self, system):
            self._system = system

        def __getattr__(self, name):
            return getattr(self._system, name)

        def evaluate(self, x, voltage, jacobian=True):
            return self._system.evaluate(x, voltage, jacobian, assembly="products")

    V = 2000.0
    cs, x0 = _coupled(voltage=V)
    cs.set_closure("gradient", 0.0)
    dt = cs.time_scale(V) / 20
    xa, _, ha = bdf2(cs, V, x0, dt, 4, lambda y: 0.0)
    xb, _, hb = bdf2(Products(cs), V, x0, dt, 4, lambda y: 0.0)
    assert ha.iterations == hb.iterations and ha.factorisations == hb.factorisations
    fl = cs.flow
    u = slice(cs.ne, cs.ne + fl.n_u + fl.n_v)
    assert np.max(np.abs(xa[u])) > 0
    np.testing.assert_allclose(xa[u], xb[u], rtol=0, atol=1e-9 * np.max(np.abs(xb[u])))
    np.testing.assert_allclose(xa[:cs.ne], xb[:cs.ne], rtol=0, atol=1e-9 * np.max(np.abs(xb[:cs.ne])))
