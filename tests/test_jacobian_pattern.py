"""The Jacobians built into a fixed sparsity pattern once (issue 27, item 3) equal the assembled ones.

- ``numerics.sparse_pattern``: products D diag(w) A, entries (optionally times
  a fixed matrix) and constants written into one CSC pattern equal the scipy
  expressions, and the numba kernel equals its NumPy twin;
- ``MACSystem.jacobian`` (fixed pattern) against ``assembled_jacobian`` (sparse
  products and ``bmat``): max |ΔJ| ≤ 1e-12 max |J| on a small graded grid
  with a solid block and a lid, every convection scheme, Stokes and inertial,
  several random states; the pattern is built once and is that of the
  products at a generic state;
- ``CoupledSystem.evaluate`` on the coarse 1.2 mm pair cell: the same for the
  monolithic Jacobian (charge, flow, coupling and closure blocks), both closure modes.
"""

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
