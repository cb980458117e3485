"""Convection schemes of the momentum equation (``flow.convection_scheme``): central, upwind, hybrid, van_albada.

- the Newton Jacobian of each scheme matches central finite differences of its residual;
- the corrected flux is the upwind flux exactly (upwind) and the hybrid flux is
  central below cell Reynolds number 2 and upwind above;
- boundedness: the 1-D advection-diffusion step at cell Péclet number 50 has no
  over- or undershoot with upwind, hybrid and van Albada and oscillates with
  central, and the MAC operator of the advected velocity (v convected by a
  uniform u) is an M-matrix (positive coefficients, the discrete maximum
  principle) with the bounded schemes, not with central;
- orders, measured: Poiseuille flow is unchanged (convection vanishes), the
  manufactured solution and the Taylor-Green vortex converge at first order with
  upwind and at second order with hybrid (which is the central scheme once the
  cell Reynolds number is below 2 everywhere) and with van Albada.
"""

import numpy as np
import pytest
import sympy as sym
from scipy.optimize import root

from ehdflow.config.flow import FlowSection
from ehdflow.errors import CaseError
from ehdflow.flow import solve_steady_flow, solve_transient_flow
from ehdflow.flow.convection import SCHEMES, flux_correction, upwind_coefficient
from ehdflow.flow.discretisation import MACSystem
from ehdflow.numerics.grid import StructuredGrid

SCHEME_CHOICES = [f for f in FlowSection.__dataclass_fields__.values() if f.name == "convection_scheme"][0]


def _graded(n, a):
    s = np.linspace(0.0, 1.0, n + 1)
    return s - a * np.sin(2 * np.pi * s) / (2 * np.pi)


def test_case_key_lists_the_schemes():
    assert SCHEME_CHOICES.metadata["choices"] == SCHEMES
    assert FlowSection().convection_scheme == "central"
    grid = StructuredGrid.uniform(4, 4)
    with pytest.raises(CaseError, match="convection_scheme"):
        MACSystem(grid, convection_scheme="quick")


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("periodic", [True, False])
def test_jacobian_matches_central_differences(scheme, periodic):
    """Graded grid, a solid block, a moving lid (walled case), random state: J d against (R(x+εd) − R(x−εd))/2ε."""
    grid = StructuredGrid(_graded(12, 0.5), _graded(9, -0.4), periodic_x=periodic)
    solid = np.zeros(grid.shape, bool)
    solid[4:6, 0:2] = True
    m = MACSystem(grid, solid, lid_velocity=0.0 if periodic else 1.0, convection_scheme=scheme)
    rng = np.random.default_rng(3)
    rho, mu = 2.0, 0.01   # cell Reynolds numbers 1-20: both branches of the hybrid scheme are visited
    fu, fv = m.forcing(None, None, 1.0)
    for _ in range(3):
        x = rng.standard_normal(m.n_unknowns)
        d = rng.standard_normal(m.n_unknowns)
        J = m.jacobian(x, rho, mu)
        eps = 1e-6
        fd = (m.residual(x + eps * d, rho, mu, fu, fv) - m.residual(x - eps * d, rho, mu, fu, fv)) / (2 * eps)
        an = J @ d
        assert np.max(np.abs(fd - an)) <= 1e-8 * np.max(np.abs(an))


def test_schemes_differ_and_central_is_the_default():
    grid = StructuredGrid(_graded(8, 0.5), _graded(6, -0.4), periodic_x=True)
    x = np.random.default_rng(0).standard_normal(MACSystem(grid).n_unknowns)
    fu, fv = MACSystem(grid).forcing()
    r = {s: MACSystem(grid, convection_scheme=s).residual(x, 1.0, 1e-3, fu, fv) for s in SCHEMES}
    assert np.array_equal(r["central"], MACSystem(grid).residual(x, 1.0, 1e-3, fu, fv))
    assert np.max(np.abs(r["upwind"] - r["central"])) > 1e-2
    assert np.max(np.abs(r["hybrid"] - r["central"])) > 1e-2
    # Stokes (rho = 0): no convection, every scheme the same
    s0 = {s: MACSystem(grid, convection_scheme=s).residual(x, 0.0, 1e-3, fu, fv) for s in SCHEMES}
    assert np.array_equal(s0["upwind"], s0["central"]) and np.array_equal(s0["hybrid"], s0["central"])


def test_flux_correction_is_the_upwind_flux():
    """U φ_c − c Δφ = U φ_upwind (upwind), and the hybrid total diffusion is max(ν/Δ, c_upwind)."""
    rng = np.random.default_rng(5)
    n = 1000
    U = rng.standard_normal(n)
    wb = rng.uniform(0.2, 0.8, n)
    wa = 1.0 - wb
    lo, hi = rng.standard_normal(n), rng.standard_normal(n)
    phi_c = wb * lo + wa * hi
    c, _ = upwind_coefficient(U, wb, wa, 0.0, "upwind")
    assert np.allclose(U * phi_c - c * (hi - lo), U * np.where(U > 0, lo, hi), rtol=0, atol=1e-14)
    nu_delta = rng.uniform(0.0, 1.0, n)
    ch, _ = upwind_coefficient(U, wb, wa, nu_delta, "hybrid")
    assert np.allclose(ch + nu_delta, np.maximum(nu_delta, c), rtol=0, atol=1e-15)
    assert np.all(upwind_coefficient(U, wb, wa, nu_delta, "central")[0] == 0.0)


def advection_diffusion_step(scheme, n=20, peclet=50.0):
    """Steady U φ' = ν φ'' on [0, 1], φ(0) = 0, φ(1) = 1, n cells, cell Péclet U h / ν = ``peclet``.

    Nodes at the cell edges; the flux between nodes i and i+1 is the momentum
    scheme's, U φ_c − K − (ν/h)(φ_{i+1} − φ_i) with K from
    ``flow.convection.flux_correction`` (upstream jumps 0 beyond the ends).
    Solved by scipy's hybrid Powell method; returns (φ, max residual).
    """
    h, U = 1.0 / n, 1.0
    nu = U * h / peclet

    def residual(inner):
        phi = np.r_[0.0, inner, 1.0]
        d = np.diff(phi)
        K = flux_correction(np.full(n, U), d, np.r_[0.0, d[:-1]], np.r_[d[1:], 0.0], 0.5, 0.5, nu / h, scheme)[0]
        F = U * 0.5 * (phi[:-1] + phi[1:]) - K - nu / h * d
        return F[1:] - F[:-1]

    sol = root(residual, np.linspace(0.0, 1.0, n + 1)[1:-1], method="hybr", tol=1e-14)
    return np.r_[0.0, sol.x, 1.0], float(np.max(np.abs(residual(sol.x))))


def test_step_at_cell_peclet_50_bounded_or_wiggling():
    central, r = advection_diffusion_step("central")
    assert r < 1e-12
    assert central.min() < -0.5                                  # undershoot below the inflow value 0
    signs = np.sign(np.diff(central))
    assert np.count_nonzero(signs[1:] != signs[:-1]) >= 10        # odd-even oscillations, not a layer
    for scheme in ("upwind", "hybrid", "van_albada"):
        phi, r = advection_diffusion_step(scheme)
        assert r < 1e-12, scheme
        assert phi.min() >= -1e-14 and phi.max() <= 1.0 + 1e-14, scheme    # bounded to round-off
        assert np.all(np.diff(phi) >= -1e-14), scheme
    # the discrete solution of first-order upwind: φ_i = ((1 + Pe)^i − 1) / ((1 + Pe)^n − 1)
    phi, _ = advection_diffusion_step("upwind")
    q = 1.0 + 50.0
    assert np.allclose(phi, (q ** np.arange(21) - 1) / (q ** 20 - 1), rtol=0, atol=1e-12)
    # hybrid drops ν at Pe > 2: pure upwind without diffusion, φ = 0 up to the last node
    phi, _ = advection_diffusion_step("hybrid")
    assert np.max(np.abs(phi[:-1])) < 1e-12
    # the exact solution (e^{Pe_L x} − 1)/(e^{Pe_L} − 1), Pe_L = 1000, is below 1e-20 except in the last cell;
    # the limited scheme is bounded and steeper than upwind there
    phi, _ = advection_diffusion_step("van_albada")
    assert phi[-2] < (q ** 19 - 1) / (q ** 20 - 1)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_mac_operator_of_the_advected_velocity_at_cell_reynolds_50(scheme):
    """v convected by a uniform u = U along a periodic channel (graded grid), cell Re = U Δx / ν ≈ 50.

    At v = 0 the v-rows of the Jacobian are the linear advection-diffusion
    operator of v. Positive diagonal, non-positive off-diagonal entries and
    (weak) diagonal dominance make it an M-matrix: a bounded scheme. Central
    has positive off-diagonal entries on the downstream side.
    """
    grid = StructuredGrid(np.linspace(0, 1, 41) + 0.0, _graded(8, -0.3), periodic_x=True)
    m = MACSystem(grid, convection_scheme=scheme)
    U, rho = 1.0, 1.0
    mu = rho * U * (1 / 40) / 50.0
    uf = np.full((grid.nx, grid.ny), U)
    x = m.pack(uf, np.zeros((grid.nx, grid.ny + 1)))
    J = m.jacobian(x, rho, mu).tocsr()
    sv = slice(m.n_u, m.n_u + m.n_v)
    A = J[sv, sv].toarray()
    off = A - np.diag(np.diag(A))
    if scheme == "central":
        assert off.max() > 0.3 * rho * U / (1 / 40)       # the downstream neighbour: ρU/2Δx − μ/Δx² > 0
    else:
        assert off.max() <= 1e-12 * np.abs(A).max()
        assert np.all(np.diag(A) + off.sum(axis=1) >= -1e-9 * np.abs(A).max())
        # so a positive source gives a positive v (discrete maximum principle)
        f = np.zeros(m.n_v)
        f[: m.n_v // 2] = 1.0
        vv = np.linalg.solve(A, f)
        assert vv.min() >= -1e-12 * vv.max()


# ---- orders ----------------------------------------------------------------------------------

H, L, MU_P, RHO_P, G = 1e-3, 3e-3, 1.2e-3, 950.0, 40.0


@pytest.mark.parametrize("scheme", SCHEMES)
def test_poiseuille_unchanged(scheme):
    """u = u(y), v = 0: every face flux correction vanishes; the uniform grid is exact for every scheme."""
    grid = StructuredGrid.uniform(5, 16, L, H, periodic_x=True)
    sol = solve_steady_flow(grid, RHO_P, MU_P, pressure_gradient=G, convection_scheme=scheme)
    u_ref = G / (2 * MU_P) * grid.yc * (H - grid.yc)
    assert np.max(np.abs(sol.u_faces - u_ref[None, :])) <= 1e-12 * u_ref.max()
    assert sol.flow_rate == pytest.approx(G * H ** 3 / (12 * MU_P), rel=1e-12)


_x, _y = sym.symbols("x y")
_psi = sym.sin(sym.pi * _x) ** 2 * sym.sin(sym.pi * _y) ** 2
_u, _v = sym.diff(_psi, _y), -sym.diff(_psi, _x)
_p = sym.cos(sym.pi * _x) * sym.sin(sym.pi * _y)
_UE = sym.lambdify((_x, _y), _u, "numpy")
_VE = sym.lambdify((_x, _y), _v, "numpy")


def _mms_errors(rho, mu, scheme, ns):
    """Closed box, ψ = sin²πx sin²πy, p = cos πx sin πy (as tests/test_flow_manufactured.py), uniform grids."""
    def force(c):
        return rho * (_u * sym.diff(c, _x) + _v * sym.diff(c, _y)) - mu * (sym.diff(c, _x, 2) + sym.diff(c, _y, 2))
    fx = sym.lambdify((_x, _y), force(_u) + sym.diff(_p, _x), "numpy")
    fy = sym.lambdify((_x, _y), force(_v) + sym.diff(_p, _y), "numpy")
    errs = []
    for n in ns:
        grid = StructuredGrid.uniform(n, n)
        X, Y = grid.centres()
        sol = solve_steady_flow(grid, rho, mu, body_force=(fx(X, Y), fy(X, Y)), convection_scheme=scheme)
        Xu, Yu = np.meshgrid(grid.xf, grid.yc, indexing="ij")
        Xv, Yv = np.meshgrid(grid.xc, grid.yf, indexing="ij")
        errs.append(max(np.max(np.abs(sol.u_faces - _UE(Xu, Yu))), np.max(np.abs(sol.v_faces - _VE(Xv, Yv)))))
    return np.array(errs)


def test_manufactured_upwind_first_order():
    """ρ = 0.1, μ = 0.05 (cell Re ≤ 0.4): the upwind error is its numerical viscosity, order → 1."""
    e = _mms_errors(0.1, 0.05, "upwind", (16, 32, 64))
    orders = np.log2(e[:-1] / e[1:])
    print("MMS upwind errors", e, "orders", orders)
    assert 0.85 <= orders[-1] <= 1.15 and orders[0] < 1.5
    central = _mms_errors(0.1, 0.05, "central", (64,))
    assert central[0] < 0.05 * e[-1]              # and it is the convection scheme's error, not the rest


def test_manufactured_hybrid_second_order():
    """ρ = 1, μ = 0.05: the 16² grid has cell Re up to 3.9 (partly upwind); from 32² on Re_Δ < 2: central."""
    e = _mms_errors(1.0, 0.05, "hybrid", (16, 32, 64))
    c = _mms_errors(1.0, 0.05, "central", (16, 32, 64))
    orders = np.log2(e[:-1] / e[1:])
    print("MMS hybrid errors", e, "orders", orders, "central", c)
    assert e[0] > 2 * c[0]                        # upwinded somewhere on the coarse grid
    assert np.allclose(e[1:], c[1:], rtol=1e-8, atol=0)
    assert 1.85 <= orders[-1] <= 2.3


def test_manufactured_van_albada_second_order():
    """ρ = 1, μ = 0.05 (cell Re up to 3.9): the limited scheme converges at second order (measured 2.40, 2.57)."""
    e = _mms_errors(1.0, 0.05, "van_albada", (16, 32, 64))
    c = _mms_errors(1.0, 0.05, "central", (64,))
    orders = np.log2(e[:-1] / e[1:])
    print("MMS van Albada errors", e, "orders", orders, "central 64²", c)
    assert orders[-1] >= 1.8
    assert e[-1] <= 5.0 * c[0]


def _taylor_green_errors(scheme, ns=(16, 32, 64), nu=0.1):
    out = []
    for n in ns:
        grid = StructuredGrid.uniform(n, n, 2 * np.pi, 2 * np.pi, periodic_x=True)
        res = solve_transient_flow(grid, 1.0, nu, dt=0.8 / n, t_end=1.0, periodic_y=True, convection_scheme=scheme,
                                   initial=(lambda x, y: np.sin(x) * np.cos(y), lambda x, y: -np.cos(x) * np.sin(y)))
        decay = np.exp(-2 * nu * res.final.time)
        X, Y = np.meshgrid(grid.xf, grid.yc, indexing="ij")
        eu = np.max(np.abs(res.final.u_faces - np.sin(X) * np.cos(Y) * decay))
        X, Y = np.meshgrid(grid.xc, grid.yf, indexing="ij")
        ev = np.max(np.abs(res.final.v_faces + np.cos(X) * np.sin(Y) * decay))
        out.append(max(eu, ev) / decay)
    return np.array(out)


@pytest.mark.parametrize("scheme, lo, hi", [("upwind", 0.85, 1.15), ("hybrid", 1.85, 2.3),
                                          pytest.param("van_albada", 1.8, 3.0, marks=pytest.mark.slow)])
def test_taylor_green_order(scheme, lo, hi):
    """ν = 0.1, grids 16-64, dt ∝ h (cell Re 3.9 → 1): upwind first order, hybrid second (central from 32²),
    van Albada second (measured 2.60, 2.84: its limiter error falls faster than h² on these grids; slow, 30 s)."""
    e = _taylor_green_errors(scheme)
    orders = np.log2(e[:-1] / e[1:])
    print(f"Taylor-Green {scheme} errors", e, "orders", orders)
    assert lo <= orders[-1] <= hi
