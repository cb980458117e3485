"""The optional PARDISO direct solver (``numerics/solvers/sparse.py``): answers equal SuperLU's, the symbolic
analysis reused for a pattern, every answer checked and a bad one handed to SuperLU, and the case key."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import scipy.sparse as sp

from ehdflow.config.case import load_case
from ehdflow.errors import CaseError
from ehdflow.numerics.solvers import sparse
from tests.test_coupled import CASE, COARSE

pytestmark = pytest.mark.skipif(not sparse.pardiso_available(), reason="pypardiso not installed")


def _saddle(n=300, m=120, seed=0):
    """A saddle-point matrix [[A, B], [Bᵀ, 0]] (zeros on the diagonal, like the flow block; condition ≈ 50:
    the badly scaled case is the coupled Jacobian below)."""
    rng = np.random.default_rng(seed)
    A = sp.random(n, n, density=6 / n, random_state=seed) + sp.diags(4.0 + rng.random(n))
    B = 0.1 * sp.random(n, m, density=4 / n, random_state=seed + 1) + sp.eye(n, m)
    return sp.bmat([[A, B], [B.T, None]]).tocsc(), rng.standard_normal(n + m)


def _same_pattern_other_values(M, seed):
    M = M.tocsr().copy()
    M.data = M.data * (1.0 + 0.1 * np.random.default_rng(seed).standard_normal(M.nnz))
    return M


def test_pardiso_answers_equal_superlus_on_a_saddle_point_matrix():
    M, b = _saddle()
    x_ref = sparse.lu(M).solve(b)
    f = sparse.factorize(M, "pardiso")
    x = f.solve(b)
    assert f.fallback is None
    assert f.last_residual <= sparse.PARDISO_REFINE_TO * 10
    np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-12 * np.max(np.abs(x_ref)))
    # several right-hand sides at once, and a complex one (split into real and imaginary solves)
    B = np.column_stack([b, 2 * b])
    np.testing.assert_allclose(f.solve(B), np.column_stack([x_ref, 2 * x_ref]), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(f.solve(b + 1j * b), x_ref * (1 + 1j), rtol=1e-9, atol=1e-12)


def test_the_analysis_of_a_pattern_is_reused_by_later_matrices_of_that_pattern():
    M, b = _saddle(seed=3)
    f0 = sparse.PardisoLU(M)
    first = dict(sparse.PARDISO_STATS)
    del f0                                           # its handle is free again
    for seed in (1, 2):
        M2 = _same_pattern_other_values(M, seed)
        f = sparse.PardisoLU(M2)
        np.testing.assert_allclose(f.solve(b), sparse.lu(M2).solve(b), rtol=1e-9, atol=1e-12)
        del f
    assert sparse.PARDISO_STATS["reused_analyses"] == first["reused_analyses"] + 2
    assert sparse.PARDISO_STATS["analyses"] == first["analyses"]
    # two live factorisations of one pattern keep their own factors
    Ma, Mb = _same_pattern_other_values(M, 5), _same_pattern_other_values(M, 6)
    fa, fb = sparse.PardisoLU(Ma), sparse.PardisoLU(Mb)
    assert fa.handle is not fb.handle
    fallbacks = sparse.PARDISO_STATS["fallbacks"]
    np.testing.assert_allclose(fa.solve(b), sparse.lu(Ma).solve(b), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fb.solve(b), sparse.lu(Mb).solve(b), rtol=1e-9, atol=1e-12)
    assert fa.fallback is None and fb.fallback is None and sparse.PARDISO_STATS["fallbacks"] == fallbacks
    # a matrix with one more entry grows the pattern (a new analysis) while fa, of the old one, stays valid
    Mc = (Ma + sp.csr_matrix(([1e-3], ([0], [M.shape[0] - 1])), shape=M.shape)).tocsr()
    grown = dict(sparse.PARDISO_STATS)
    fc = sparse.PardisoLU(Mc)
    assert sparse.PARDISO_STATS["analyses"] == grown["analyses"] + 1
    np.testing.assert_allclose(fc.solve(b), sparse.lu(Mc).solve(b), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fa.solve(b), sparse.lu(Ma).solve(b), rtol=1e-9, atol=1e-12)
    assert fa.fallback is None and fc.fallback is None


def test_a_planted_bad_factorisation_falls_back_to_superlu(monkeypatch):
    M, b = _saddle(seed=7)
    f = sparse.PardisoLU(M)
    before = sparse.PARDISO_STATS["fallbacks"]
    monkeypatch.setattr(f, "_pardiso_solve", lambda r: 0.5 * sparse.lu(M).solve(r))   # half the answer: refines
    x = f.solve(b)                                   # towards it only slowly (residual halves per step)
    assert f.fallback is not None and sparse.PARDISO_STATS["fallbacks"] == before + 1
    np.testing.assert_allclose(x, sparse.lu(M).solve(b), rtol=1e-12, atol=1e-14)
    # a PARDISO error (an exception from the library) also falls back
    g = sparse.PardisoLU(M)

    def broken(r):
        raise RuntimeError("PARDISO error -4: zero pivot")

    monkeypatch.setattr(g, "_pardiso_solve", broken)
    np.testing.assert_allclose(g.solve(b), x, rtol=1e-12, atol=1e-14)
    assert g.fallback is not None


def test_refinement_is_counted_and_a_slightly_wrong_solve_is_refined_not_rejected(monkeypatch):
    M, b = _saddle(seed=9)
    f = sparse.PardisoLU(M)
    exact = sparse.lu(M)
    calls = []

    def off(r):
        calls.append(1)
        return exact.solve(r) * (1 + 1e-6)              # 1e-6 off each time: refinement recovers it

    monkeypatch.setattr(f, "_pardiso_solve", off)
    x = f.solve(b)
    assert f.fallback is None and f.last_residual <= sparse.PARDISO_REFINE_TO
    assert 2 <= len(calls) <= 1 + sparse.PARDISO_REFINE_STEPS
    np.testing.assert_allclose(x, exact.solve(b), rtol=1e-12, atol=1e-14)


def test_coupled_jacobian_of_the_pump_pair_equal_to_superlus():
    """The equilibrated two-way Jacobian of the coarse 1.2 mm pair cell at 1 kV (the saddle-point flow block
    with the charge and Poisson rows, scales twenty orders apart)."""
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model

    case = load_case(CASE, list(COARSE))
    pair = CoupledPair(build_problem(case), case, get_model(case.electric.model), stability=False, average=False)
    pair.steady("free", 1e3)
    sysm = pair.system
    x = pair.memory["free"][-1][1]
    _, J = sysm.evaluate(x, 1e3)
    r, c = 1.0 / sysm.scales(1e3), sysm.unknown_scales(1e3, x)
    b = np.random.default_rng(0).standard_normal(J.shape[0])
    ref = sparse.factorize(J, "superlu", row_scale=r, col_scale=c).solve(b)
    f = sparse.factorize(J, "pardiso", row_scale=r, col_scale=c)
    got = f.solve(b)
    assert f.lu.fallback is None
    res = np.max(np.abs(r * (J @ got - b))) / np.max(np.abs(r * b))
    assert res <= 1e-12
    np.testing.assert_allclose(got / c, ref / c, rtol=0, atol=1e-9 * np.max(np.abs(ref / c)))


def test_the_case_key_chooses_the_coupled_solver_and_refuses_pardiso_when_it_is_missing(monkeypatch):
    case = load_case(CASE, list(COARSE) + ["solver.direct_solver=pardiso"])
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model

    pair = CoupledPair(build_problem(case), case, get_model(case.electric.model))
    assert pair.solver == "pardiso"
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pypardiso" else real(name, *a))
    with pytest.raises(CaseError, match=r"solver\.direct_solver = 'pardiso' is invalid: allowed 'auto' or "
                                        r"'superlu' \(pypardiso is not installed"):
        load_case(CASE, ["solver.direct_solver=pardiso"])


def test_coupled_steady_states_with_pardiso_equal_superlus():
    """The coarse pair's free two-way state at 1 kV (Newton from rest, pseudo-time start) with
    ``[solver] direct_solver = 'pardiso'`` equal the SuperLU ones to Newton's tolerance."""
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model

    states = {}
    before = dict(sparse.PARDISO_STATS)
    for solver in ("superlu", "pardiso"):
        case = load_case(CASE, list(COARSE) + [f"solver.direct_solver={solver}"])
        pair = CoupledPair(build_problem(case), case, get_model(case.electric.model), stability=False,
                           average=False)
        states[solver] = [pair.steady("free", 1e3)[0]]
        scale = [pair.system.unknown_scales(1e3, x) for x in states[solver]]
    for xs, xp, c in zip(states["superlu"], states["pardiso"], scale):
        assert np.max(np.abs(xp - xs) / c) <= 1e-7 * np.max(np.abs(xs) / c)
    after = sparse.PARDISO_STATS
    assert after["analyses"] + after["reused_analyses"] > before["analyses"] + before["reused_analyses"]
    assert after["reused_analyses"] > before["reused_analyses"]          # the Newton steps reuse the analysis
    assert after["fallbacks"] == before["fallbacks"]                     # PARDISO answered, not SuperLU


def test_complex_matrices_go_to_superlu_and_complex_right_hand_sides_keep_their_imaginary_part():
    """The shift-invert eigenvalue search factorises complex shifted matrices: PARDISO (real only) hands
    them to SuperLU, and a complex right-hand side is solved whole (no cast to real)."""
    M, b = _saddle(seed=11)
    C = (M + 0.5j * sp.eye(M.shape[0])).tocsc()
    f = sparse.PardisoLU(C)
    assert f.fallback is not None
    x = f.solve(b + 2j * b)
    np.testing.assert_allclose(C @ x, b + 2j * b, rtol=0, atol=1e-10 * np.max(np.abs(b)))


def test_a_complex_right_hand_side_after_a_fallback_on_a_real_matrix(monkeypatch):
    M, b = _saddle(seed=13)
    f = sparse.PardisoLU(M)
    monkeypatch.setattr(f, "_pardiso_solve", lambda r: 0.0 * r)
    f.solve(b)                                           # rejected: SuperLU (real factors) from now on
    assert f.fallback is not None
    x = f.solve(b - 3j * b)
    np.testing.assert_allclose(M @ x, b - 3j * b, rtol=0, atol=1e-10 * np.max(np.abs(b)))
    np.testing.assert_allclose(M @ f.solve_unrefined(1j * b), 1j * b, rtol=0, atol=1e-10 * np.max(np.abs(b)))


def test_the_direct_solver_does_not_change_a_points_hash():
    from ehdflow.pump.curve import point_inputs_hash

    assert point_inputs_hash(load_case(CASE, ["solver.direct_solver=pardiso"])) == point_inputs_hash(load_case(CASE))
