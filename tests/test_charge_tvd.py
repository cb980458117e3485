"""The limited second-order (TVD) charge transport: kernels, limiter bounds, exact Jacobian, order, plates.

Scheme and numbers: docs/charge_transport.md. Tolerances:
* numba against NumPy kernels: 1e-13 relative (round-off);
* Jacobians against central differences: 1e-6 relative to the largest entry (the differences' own
  truncation and round-off are ~1e-9 here);
* observed order on a smooth manufactured field: fitted slope in [1.8, 2.2] (the exponentially fitted
  scheme: [0.8, 1.2]);
* plate injection limits: 0.5 % (as tests/test_charge_plates.py for the exponentially fitted scheme).
"""

import doctest

import numpy as np
import pytest
from scipy.constants import epsilon_0

from ehdflow.config.case import case_from_dict, load_case
from ehdflow.domain.geometry import EMITTER
from ehdflow.electric.charge.injection import ConstantInjection, LinearOnsetInjection
from ehdflow.electric.charge.system import ChargeSystem, Species
from ehdflow.electric.registry import get_model
from ehdflow.numerics.kernels import charge_tvd as nb
from ehdflow.numerics.kernels import charge_tvd_reference as ref
from ehdflow.verification.exact import PlateInjection
from ehdflow.verification.plates import plate_problem

PSI_MAX = 1.0752439988532676   # max of ψ(r) = 2r²(1+r)/(1+r²)², at r = 1.343 (computed on a 1e-4 grid in r)


def test_reference_doctests():
    res = doctest.testmod(ref)
    assert res.attempted >= 4 and res.failed == 0


# ---- limiter ---------------------------------------------------------------------------------------------
def test_limiter_is_second_order_and_tvd():
    """ψ(r) = g(r, 1): ψ(1) = 1, ψ'(1) = 1/2, ψ = 0 for r ≤ 0, 0 ≤ ψ ≤ min(2r, PSI_MAX) (Sweby's TVD region)."""
    r = np.concatenate([np.linspace(-5, 0, 101), np.geomspace(1e-6, 1e6, 2001)])
    psi, _, _ = ref.limiter(r, np.ones_like(r))
    assert np.all(psi[r <= 0] == 0.0)
    assert np.all(psi >= 0.0) and np.all(psi <= 2 * np.maximum(r, 0) + 1e-15) and np.all(psi <= PSI_MAX + 1e-15)
    g1, ga, gb = ref.limiter(np.array([1.0]), np.array([1.0]))
    assert g1[0] == 1.0 and ga[0] == 0.5 and gb[0] == 0.5
    # symmetric: g(a, b) = g(b, a), and homogeneous of degree 1 (without ε)
    a, b = np.random.default_rng(0).normal(size=(2, 50))
    np.testing.assert_allclose(ref.limiter(a, b)[0], ref.limiter(b, a)[0], rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(ref.limiter(3 * a, 3 * b)[0], 3 * ref.limiter(a, b)[0], rtol=1e-13, atol=1e-300)


@pytest.mark.parametrize("e4", [0.0, 0.3])
def test_limiter_derivatives_and_c1_across_the_clipping_line(e4):
    rng = np.random.default_rng(1)
    a = rng.normal(size=200)
    b = rng.normal(size=200)
    # near the line ab = 0 on both sides (a tiny), where minmod or van Albada have a kink
    a[:40] = 1e-4 * rng.normal(size=40)
    g, ga, gb = ref.limiter(a, b, e4)
    h = 1e-7
    fa = (ref.limiter(a + h, b, e4)[0] - ref.limiter(a - h, b, e4)[0]) / (2 * h)
    fb = (ref.limiter(a, b + h, e4)[0] - ref.limiter(a, b - h, e4)[0]) / (2 * h)
    np.testing.assert_allclose(ga, fa, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(gb, fb, rtol=1e-6, atol=1e-7)
    # C¹: on the line a = 0 both the value and the gradient vanish
    g0, ga0, gb0 = ref.limiter(np.zeros(5), np.linspace(-2, 2, 5), e4)
    assert np.all(g0 == 0) and np.all(ga0 == 0) and np.all(gb0 == 0)


def test_face_values_are_bounded_by_their_neighbours():
    """Positivity of the reconstruction: on stretched stencils (ratios up to 3), every face value lies
    between the upwind and downwind densities (hence ≥ 0), and the one-sided value stays ≥ 0."""
    rng = np.random.default_rng(2)
    n = 20000
    hU, hD, hUU = rng.uniform(1, 3, (3, n))
    q = rng.exponential(size=(3, n)) * (rng.random((3, n)) < 0.8)  # zeros included
    qUU, qU, qD = q
    bz = np.zeros(n, dtype=np.int64)
    val, *_ = ref._reconstruct(qU, qD, qUU, 0.5 * (hU + hD), 0.5 * (hU + hUU), 0.5 * hU, bz, bz, np.zeros(n))
    lo, hi = np.minimum(qU, qD), np.maximum(qU, qD)
    assert np.all(val >= lo - 1e-14 * hi) and np.all(val <= hi * (1 + 1e-14))
    v, _, _ = ref.one_sided(qU, -rng.exponential(1e3, n), 0.5 * hU)
    assert np.all(v >= 0)


# ---- kernels: numba against NumPy, derivatives against differences --------------------------------------
def _face_inputs(rng, nf=300):
    w = rng.normal(scale=3.0, size=nf)
    w[:5] = 0.0
    h = rng.uniform(0.5, 2.0, nf)
    dl = 0.5 * h * rng.uniform(0.7, 1.3, nf)
    dr = h - dl
    area = rng.uniform(0.1, 1.0, nf)
    qL, qR, qLL, qRR = rng.uniform(0.05, 2.0, (4, nf))
    hLL = np.where(rng.random(nf) < 0.8, rng.uniform(0.5, 2.0, nf), 0.0)
    hRR = np.where(rng.random(nf) < 0.8, rng.uniform(0.5, 2.0, nf), 0.0)
    bL = (rng.random(nf) < 0.15).astype(np.int64)
    bR = ((rng.random(nf) < 0.15) & (bL == 0)).astype(np.int64)
    dl[bL == 1] = 0.0
    dr[bR == 1] = 0.0
    e4 = rng.uniform(0, 1e-3, nf)
    return [w, 0.0, h, dl, dr, area, qL, qR, qLL, qRR, hLL, hRR, bL, bR, e4]


@pytest.mark.parametrize("D", [0.0, 0.7])
def test_numba_matches_numpy(D):
    rng = np.random.default_rng(3)
    args = _face_inputs(rng)
    args[1] = D
    nf = args[0].size
    outs = []
    for mod in (ref, nb):
        out = [np.empty(nf) for _ in range(6)]
        mod.tvd_fluxes(*args, *out)
        outs.append(out)
    for a, b in zip(*outs):
        np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-15)
    a, b = rng.normal(size=(2, 100))
    e4 = rng.uniform(0, 0.1, 100)
    for x, y in zip(ref.limiter(a, b, e4), nb.limiter(a, b, e4)):
        np.testing.assert_allclose(y, x, rtol=1e-13, atol=1e-15)
    q, s, d = rng.uniform(-0.1, 1, 100), rng.normal(size=100), rng.uniform(0.1, 1, 100)
    for x, y in zip(ref.one_sided(q, s, d), nb.one_sided(q, s, d)):
        np.testing.assert_allclose(y, x, rtol=1e-13, atol=1e-15)
    # triplets: identical entries in identical order
    n_cells = 60
    left = rng.integers(-1, n_cells, nf)
    right = rng.integers(-1, n_cells, nf)
    cLL, cRR = rng.integers(-1, n_cells, (2, nf))
    F, dqL, dqR, dqLL, dqRR, dw = outs[0]
    dwdphi = rng.normal(size=nf)
    trip = []
    for mod in (ref, nb):
        r, c, v = np.empty(12 * nf, np.int64), np.empty(12 * nf, np.int64), np.empty(12 * nf)
        k = mod.tvd_triplets(left, right, left, right, cLL, cRR, dqL, dqR, dqLL, dqRR, dw, dwdphi, n_cells, 0,
                             r, c, v)
        trip.append((r[:k], c[:k], v[:k]))
    assert trip[0][0].size == trip[1][0].size > 0
    for a, b in zip(*trip):
        np.testing.assert_array_equal(a, b) if a.dtype.kind == "i" else np.testing.assert_allclose(b, a, rtol=0)


@pytest.mark.parametrize("D", [0.0, 0.7])
def test_flux_derivatives_match_central_differences(D):
    rng = np.random.default_rng(4)
    args = _face_inputs(rng)
    args[1] = D
    nf = args[0].size
    w = args[0]
    w[:5] = 0.3  # away from the upwind switch at w = 0 (a kink)
    out = [np.empty(nf) for _ in range(6)]
    ref.tvd_fluxes(*args, *out)
    h = 1e-7
    for slot, k in ((6, 1), (7, 2), (8, 3), (9, 4), (0, 5)):
        p = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
        m = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
        p[slot] = p[slot] + h
        m[slot] = m[slot] - h
        Fp, Fm = np.empty(nf), np.empty(nf)
        ref.tvd_fluxes(*p, Fp, *[np.empty(nf) for _ in range(5)])
        ref.tvd_fluxes(*m, Fm, *[np.empty(nf) for _ in range(5)])
        np.testing.assert_allclose(out[k], (Fp - Fm) / (2 * h), rtol=1e-6, atol=1e-7)


# ---- the charge system: exact Jacobians ------------------------------------------------------------------
D_GAP, V = 1e-3, 1000.0
EPS, K = 2.0 * epsilon_0, 1e-8
QS = EPS * V / D_GAP ** 2


@pytest.mark.parametrize("D", [0.0, 1e-9])
@pytest.mark.parametrize("law", ["constant", "linear_onset"])
def test_charge_jacobian_matches_central_differences(D, law):
    """Plates (3 periodic columns), random positive densities and potentials, random face velocities: the
    full Jacobian and ∂R/∂(u·n) against central differences, column by column."""
    p = plate_problem(8, D_GAP)
    inj = ConstantInjection(QS) if law == "constant" else LinearOnsetInjection(QS, V / D_GAP, 0.0)
    s = ChargeSystem(p.grid, p.electrode_bc(1.0), EPS, [Species("q", 1.0, K, D)], D_GAP,
                     injection={0: (EMITTER, inj)}, scheme="tvd")
    rng = np.random.default_rng(5)
    n = s.n
    x = s.initial(V)
    x[n:] = QS * rng.uniform(0.2, 2.0, n)
    x[:n] += 0.05 * V * rng.normal(size=n)
    un = 0.3 * K * V / D_GAP * rng.normal(size=s.faces.left.size)
    R, J, Jw = s.evaluate(x, V, un, velocity_jacobian=True)
    Jd, Jwd = J.toarray(), Jw.toarray()
    fd = np.zeros_like(Jd)
    for j in range(x.size):
        h = 1e-6 * (V if j < n else QS)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd[:, j] = (s.evaluate(xp, V, un, jacobian=False)[0] - s.evaluate(xm, V, un, jacobian=False)[0]) / (2 * h)
    assert np.max(np.abs(Jd - fd)) <= 1e-6 * np.max(np.abs(fd))
    fdw = np.zeros_like(Jwd)
    hw = 1e-6 * K * V / D_GAP
    for j in range(un.size):
        up, um = un.copy(), un.copy()
        up[j] += hw
        um[j] -= hw
        fdw[:, j] = (s.evaluate(x, V, up, jacobian=False)[0] - s.evaluate(x, V, um, jacobian=False)[0]) / (2 * hw)
    assert np.max(np.abs(Jwd)) > 0
    assert np.max(np.abs(Jwd - fdw)) <= 1e-6 * np.max(np.abs(fdw))


def test_coupled_jacobian_with_tvd_transport():
    """The monolithic pair-cell system (1.2 mm pump, coarse grid, raised electrodes, walls, periodic seam) with
    TVD transport (diffusion on: the flux is smooth in w across w = 0): J d against central differences
    along random directions in each block, to 1e-7 of the largest entry (the tolerance of the
    exponentially fitted scheme's test in tests/test_coupled.py)."""
    from ehdflow.coupled.system import CoupledSystem
    from ehdflow.domain.problem import build_problem

    case = load_case("cases/paper_pump_curve.toml", ["grid.h_min_mm=0.1", "grid.h_max_mm=0.4",
                                                     "output.peak_field_distance_mm=0.1",
                                                     "charge.transport_scheme='tvd'"])
    problem = build_problem(case)
    model = get_model(case.electric.model)
    electric = model.solve(problem, case, V)
    ch = model.system(problem, case, V)
    assert ch.scheme == "tvd"
    cs = CoupledSystem(ch, ~problem.tags.fluid, case.liquid.density_kg_m3, case.liquid.viscosity_Pa_s)
    x = cs.pack(electric.state["x"])
    rng = np.random.default_rng(6)
    x[ch.n:ch.nvar] += np.where(np.tile(ch.free, len(ch.species)), 1e-3 * rng.random(ch.n * len(ch.species)), 0)
    x[cs.sl_f] = 1e-3 * rng.standard_normal(cs.nf)
    x[cs.ig] = 5.0
    cs.set_closure("flow", 1e-7)
    R, J = cs.evaluate(x, V)
    s = cs.scales(V)
    # each block separately (as tests/test_coupled.py), so no coupling block hides behind a diagonal one
    blocks = {"potential": slice(0, ch.n), "charge": slice(ch.n, ch.nvar), "flow": cs.sl_f, "G": slice(cs.ig, cs.n)}
    size = {"potential": 1.0, "charge": 1e-4, "flow": 1e-3, "G": 1e4}   # G: ~ the force scale εV²/d³
    for name, sl in blocks.items():
        d = np.zeros(cs.n)
        d[sl] = size[name] * rng.standard_normal(d[sl].size)
        eps = 1e-5
        Rp = cs.evaluate(x + eps * d, V, jacobian=False)[0]
        Rm = cs.evaluate(x - eps * d, V, jacobian=False)[0]
        fd = (Rp - Rm) / (2 * eps)
        an = J @ d
        ref_ = np.max(np.abs(an / s))
        assert ref_ > 0, name
        assert np.max(np.abs((fd - an) / s)) <= 1e-7 * ref_, name


# ---- order on a smooth manufactured field ----------------------------------------------------------------
A_MMS = 0.5
K_MMS = np.pi / D_GAP
E0_MMS = V / D_GAP - (QS / EPS) * (D_GAP / 2 + 2 * A_MMS / (K_MMS ** 2 * D_GAP))


def _q(y):
    return QS * (1 + A_MMS * np.cos(K_MMS * y))


def _E(y):
    return E0_MMS + (QS / EPS) * (y + A_MMS * np.sin(K_MMS * y) / K_MMS)


def _phi(y):
    return V - E0_MMS * y - (QS / EPS) * (y ** 2 / 2 + A_MMS * (1 - np.cos(K_MMS * y)) / K_MMS ** 2)


def _source(y):
    """S = d(K q E)/dy with E' = q/ε (Gauss): the drift equation's manufactured source."""
    return K * (-QS * A_MMS * K_MMS * np.sin(K_MMS * y) * _E(y) + _q(y) ** 2 / EPS)


def _mms_errors(ny, scheme, stretch):
    """q = q_s(1 + ½ cos(π y/d)) with the potential that solves Gauss's law for it exactly (no diffusion,
    emitter density q(0), absorbing collector): max errors of q/q_s and φ/V at the cell centres."""
    s = np.linspace(0.0, 1.0, ny + 1)
    p = plate_problem(ny, D_GAP, yf=D_GAP * (s + stretch * s * (1 - s)))
    yc = p.grid.yc
    S = np.tile(_source(yc), p.grid.nx)
    sysm = ChargeSystem(p.grid, p.electrode_bc(1.0), EPS, [Species("q", 1.0, K, 0.0)], D_GAP,
                        injection={0: (EMITTER, ConstantInjection(_q(0.0)))},
                        source=lambda qs, Emag: ([S], [[np.zeros_like(S)]]), scheme=scheme)
    x, _ = sysm.solve_steady(V, tol=1e-11)
    n = sysm.n
    q = x[n:].reshape(p.grid.shape)
    phi = x[:n].reshape(p.grid.shape)
    return float(np.max(np.abs(q - _q(yc)))) / QS, float(np.max(np.abs(phi - _phi(yc)))) / V, float(q.min())


MMS_GRIDS = (40, 80, 160, 320)


@pytest.mark.parametrize("stretch", [0.0, 0.3])
@pytest.mark.parametrize("scheme, lo, hi", [("tvd", 1.8, 2.2), ("exponential_fitting", 0.8, 1.2)])
def test_observed_order_on_a_manufactured_field(stretch, scheme, lo, hi):
    """Fitted slope of log(max error) against log(h) over 40-320 cells, uniform and stretched (cell sizes
    varying ±30 %) grids: TVD in [1.8, 2.2], exponential fitting (upwind at infinite Péclet) in [0.8, 1.2]."""
    errs = np.array([_mms_errors(n, scheme, stretch) for n in MMS_GRIDS])
    h = 1.0 / np.array(MMS_GRIDS)
    for k, name in ((0, "q"), (1, "phi")):
        slope = float(np.polyfit(np.log(h), np.log(errs[:, k]), 1)[0])
        print(f"MMS {scheme} stretch {stretch} {name}: errors " + ", ".join(f"{e:.3e}" for e in errs[:, k])
              + f"; fitted order {slope:.3f}")
        assert lo <= slope <= hi, (name, slope)
    assert np.all(errs[:, 2] > 0)


# ---- plates: the exact injection limits ------------------------------------------------------------------
def _plates(ny, C, diffusion=False):
    case = case_from_dict({"charge": {"diffusion": diffusion, "injection_strength_C": C, "transport_scheme": "tvd"},
                           "solver": {"max_nonlinear": 200}})
    eps = case.liquid.permittivity_rel * epsilon_0
    Kl = case.liquid.mobility_m2_Vs
    p = plate_problem(ny, D_GAP)
    r = get_model("unipolar_injection").solve(p, case, V)
    ex = PlateInjection(C, D_GAP, V, eps, Kl)
    width = p.grid.length
    return dict(J=r.currents["collector"] / width / ex.current_density - 1,
                dp=r.scalars["force_y_N_m"] / width / ex.pressure_rise - 1,
                phi=float(np.max(np.abs(r.phi - ex.potential(p.grid.yc)[None, :]))) / V,
                sum=(r.currents["emitter"] + r.currents["collector"]) / (ex.current_density * width),
                q=r.charge, q0=C * eps * V / D_GAP ** 2)


def test_space_charge_limited_current():
    """C = 1e4 (j within 2e-8 of 9/8): J = (9/8) εKV²/d³, the pressure (9/8) εV²/d² and φ = V(1 − (z/d)^{3/2})
    within 0.5 % on 800 cells (the q ~ z^{-1/2} singularity at the emitter keeps the order near 1 here);
    emitter and collector currents balance to 1e-9."""
    e = _plates(800, 1e4)
    assert abs(e["J"]) < 5e-3 and abs(e["dp"]) < 5e-3 and e["phi"] < 5e-3, e
    assert abs(e["sum"]) < 1e-9
    assert np.min(e["q"]) > 0


@pytest.mark.parametrize("C", [0.3, 1.0, 3.0, 10.0])
def test_finite_injection_strength(C):
    """Finite C (weak to strong injection) against the closed form on 400 cells: J, pressure, φ within 0.5 %."""
    e = _plates(400, C)
    assert abs(e["J"]) < 5e-3 and abs(e["dp"]) < 5e-3 and e["phi"] < 5e-3, e
    assert np.min(e["q"]) > 0


def test_weak_injection_is_second_order():
    """C = 0.3 (smooth field, no singularity): the current error falls by ≥ 3.2 per halving of h (order ≥ 1.7)."""
    errs = [abs(_plates(n, 0.3)["J"]) for n in (25, 50, 100)]
    assert errs[0] / errs[1] > 3.2 and errs[1] / errs[2] > 3.2, errs


@pytest.mark.parametrize("C", [10.0, 1e4])
def test_positivity_and_no_overshoot_on_the_injection_layer(C):
    """With diffusion (Einstein D), strong injection: the density falls monotonically from the injected
    q0 through the thin injection layer to the collector, stays > 0 and never exceeds q0 (no TVD
    over- or undershoot; clipping at 0 in the solver is not what keeps it positive: every cell is > 0)."""
    e = _plates(200, C, diffusion=True)
    q = e["q"][0]
    assert np.all(q > 0)
    assert np.max(q) <= e["q0"] * (1 + 1e-12)
    assert np.all(np.diff(q) < 0)


# ---- the whole coupled system on a 2-D manufactured solution ---------------------------------------------
@pytest.fixture()
def tvd_mms(monkeypatch):
    """tests/test_coupled_mms.py (graded 2-D plate cell, flow in the drift, Coulomb force, prescribed flow)
    with the TVD transport."""
    import dataclasses

    import test_coupled_mms as mms

    monkeypatch.setattr(mms, "CASE", dataclasses.replace(
        mms.CASE, charge=dataclasses.replace(mms.CASE.charge, transport_scheme="tvd")))
    return mms


@pytest.mark.slow
def test_coupled_manufactured_solution_is_second_order_without_diffusion(tvd_mms):
    """D = 0, where the exponentially fitted flux is upwind and every field first order
    (tests/test_coupled_mms.py): with TVD transport φ, q, u, p and G are second order, max and L2 norms,
    slopes in [1.8, 2.3] over ny = 12, 18, 24 (nx = 2 ny, cell-size ratios 1.9 and 3). ~10 s alone."""
    mms = tvd_mms
    rows = mms.report("tvd drift", [mms.errors(n, 0.0) for n in mms.GRIDS])
    mms._assert_orders(rows, 1.8, 2.3)


def test_coupled_manufactured_solution_with_a_resolved_diffusion_layer(tvd_mms):
    """D = KV/10 (cell Péclet ~1, q → 0 at the absorbing collector through a resolved layer): φ, u, p, G
    second order (L2 slopes in [1.8, 2.3]); q only ≈ 1.5 (L2; max 1.4): the positivity-preserving one-sided
    value at the outflow electrode face, q_U²/(q_U + δ|a|), is q_U/2 where q falls linearly to 0 at the wall
    (an O(h) face value on one row of cells; docs/charge_transport.md)."""
    mms = tvd_mms
    rows = mms.report("tvd diffusive", [mms.errors(n, mms.D_DIFFUSIVE) for n in mms.GRIDS])
    mms._assert_orders(rows, 1.8, 2.3, norms=("_l2",), fields=("phi", "u", "p", "G"))
    q = mms.orders(rows, "_l2")["q"]
    assert 1.3 <= q <= 1.7, q


def test_scheme_as_switches_the_fluxes_and_restores_the_scheme():
    """``ChargeSystem.scheme_as``: inside the block the residual is the exponentially fitted one (equal to
    a system built with that scheme), after it the TVD one again, also when the block raises."""
    over = ["grid.h_min_mm=0.1", "grid.h_max_mm=0.4", "output.peak_field_distance_mm=0.1"]
    case_sg = load_case("cases/paper_pump_curve.toml", over)
    case_tvd = load_case("cases/paper_pump_curve.toml", [*over, "charge.transport_scheme='tvd'"])
    from ehdflow.domain.problem import build_problem

    problem = build_problem(case_sg)
    x = get_model(case_sg.electric.model).solve(problem, case_sg, V).state["x"]
    sg = get_model(case_sg.electric.model).system(problem, case_sg, V)
    R_sg = sg.evaluate(x, V, jacobian=False)[0].copy()
    tvd = get_model(case_tvd.electric.model).system(build_problem(case_tvd), case_tvd, V)
    R_tvd = tvd.evaluate(x, V, jacobian=False)[0]
    assert np.max(np.abs(R_tvd - R_sg)) > 1e-6 * np.max(np.abs(R_sg))      # the schemes differ here
    with tvd.scheme_as("exponential_fitting"):
        assert np.array_equal(tvd.evaluate(x, V, jacobian=False)[0], R_sg)
    assert tvd.scheme == "tvd"
    with pytest.raises(KeyError), tvd.scheme_as("exponential_fitting"):
        raise KeyError("inside")
    assert np.array_equal(tvd.evaluate(x, V, jacobian=False)[0], R_tvd)
    with pytest.raises(ValueError, match="transport scheme"), tvd.scheme_as("central"):
        pass


@pytest.mark.slow
def test_tvd_cold_start_converges_on_the_shipped_pump_grid():
    """The coupled TVD Newton from a cold start did not converge on the shipped 1.2 mm grid (0.25 kV);
    from the exponentially fitted state it does (about 40 s), to the solver tolerance."""
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.domain.problem import build_problem
    from ehdflow.numerics.solvers.newton import scaled_norm

    case = load_case("cases/paper_pump_curve.toml", ["charge.transport_scheme='tvd'"])
    problem = build_problem(case)
    pair = CoupledPair(problem, case, get_model(case.electric.model), solver="superlu", stability=False,
                       average=False)
    x, _ = pair.steady("free", 250.0)
    cs = pair.system
    assert cs.charge.scheme == "tvd"
    cs.set_closure("gradient", 0.0)
    assert scaled_norm(cs.evaluate(x, 250.0, jacobian=False)[0], cs.scales(250.0)) <= pair.tol
