"""Manufactured solution of the whole coupled EHD system: potential, charge, velocity, pressure and G.

The project's plate cell (emitter = bottom wall at V, collector = top wall at 0 V, periodic in x with
period L = 2d), graded smoothly in both directions (cell-size ratio 1.9 in x, 3 in y; nx = 2 ny),
1 kV across d = 1 mm, HFE-7300 except for a viscosity of 0.03 Pa·s. Exact fields (s = y/d, k = 2π/L):

    φ = V (1 − s) + a sin(kx) sin(πs)                                   a = 0.05 V
    q = q0 (1 − βs) (1 + b cos(kx) sin(πs))                             q0 = εV/d² (C = 1), b = 1/4
    ψ = Q (3s² − 2s³) + c sin²(πs) (1 + ½ cos(kx)),  u = ∂ψ/∂y, v = −∂ψ/∂x      Q = U0 d, c = U0 d/π
    p = p0 cos(kx) cos(πs),  G = G0                                     p0 = 0.2 εV²/d², G0 = 0.1 εV²/d³

q(0) = q0 is the constant-injection density of the emitter; β = 1 (q(d) = 0, the collector's
boundary density) when D > 0, β = ½ when D = 0 (the collector is then an outflow boundary and its
density is not used). ψ = const and ∂ψ/∂y = 0 on both walls (no slip); the Poiseuille part carries
the flow rate Q, so the prescribed-flow closure Q(u) = Q is exercised, with G as its unknown. The
discrete face velocities are exact flux averages of ψ, so their discrete divergence is zero to
round-off. sympy derives the continuous sources

    S_φ = −ε∇²φ − q,  S_q = ∇·(q(KE + u) − D∇q),  S_u = ρ(u·∇)u − μ∇²u + ∇p − G e_x − qE,

put in ``CoupledSystem.source`` as |Ω| S(cell centre) on the Poisson and charge rows and S(face point)
on the momentum rows (0 on continuity and on the closure). Newton starts from the exact discrete state;
the converged error of each field (max and L2 norms; φ in units of V, q of q0, velocity of U0, p of
εV²/d², G of εV²/d³) gives the observed order by a least-squares fit over the grids.

Dimensionless groups: T = εV/(μK) ≈ 106, Re = ρU0d/μ ≈ 0.28, U0/(KV/d) ≈ 0.3 (max |u| ≈ 2.7 U0).
The viscosity keeps T moderate: with HFE-7300's own (T ≈ 2700) the O(h) charge error of the D = 0
variant drives a velocity error of 1.1 U0 on the coarsest grid (0.17 U0 here), and with twice these
perturbation amplitudes Newton from the exact state diverged. Two regimes of
the Scharfetter–Gummel flux: D = KV/10 (cell Péclet 1.4 → 0.7 on the default grids): second order in
every field; D = 0 (upwind): first order in q, and the smooth O(h) charge error feeds the potential,
the Coulomb force and hence the flow, so every field is first order there.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
import sympy as sym
from scipy.constants import epsilon_0

from ehdflow.config.case import case_from_dict
from ehdflow.coupled.system import CoupledSystem
from ehdflow.domain.geometry import COLLECTOR, EMITTER, GridTags
from ehdflow.domain.problem import PairProblem
from ehdflow.electric.registry import get_model
from ehdflow.numerics.grid import StructuredGrid
from ehdflow.numerics.solvers.newton import newton_steady
from ehdflow.verification.plates import PlateGeometry

D_GAP = 1e-3          # gap d [m]
WIDTH = 2e-3          # period L [m]
VOLT = 1e3            # applied voltage [V]
GRADE_X, GRADE_Y = 0.3, 0.5   # stretching amplitudes (cell-size ratio (1+a)/(1-a): 1.9 in x, 3 in y)
NX_PER_NY = 2         # nx = 2 ny: cells about square (L = 2d)
MU_LIQ = 0.03         # viscosity [Pa s]: HFE-7300 otherwise; T = εV/(μK) ≈ 106 (see the module docstring)

CASE = case_from_dict({"liquid": {"viscosity_Pa_s": MU_LIQ},
                       "charge": {"diffusion": False, "injection_law": "constant", "injection_strength_C": 1.0}})
LIQ = CASE.liquid
EPS = LIQ.permittivity_rel * epsilon_0
K_ION = LIQ.mobility_m2_Vs
RHO, MU = LIQ.density_kg_m3, LIQ.viscosity_Pa_s
Q0 = CASE.charge.injection_strength_C * EPS * VOLT / D_GAP ** 2   # injected density [C/m³]
F_SCALE = Q0 * VOLT / D_GAP   # Coulomb force scale εV²/d³ [N/m³]
U0 = 5e-3             # velocity amplitude [m/s]
D_DIFFUSIVE = K_ION * VOLT / 10.0  # diffusion-dominated variant: gap Péclet number K V/D = 10

AMP = dict(a=0.05 * VOLT, b=0.25, c=U0 * D_GAP / np.pi, Q=U0 * D_GAP, p0=0.2 * F_SCALE * D_GAP,
           G0=0.1 * F_SCALE)


def _exact(D, beta):
    """Lambdified exact fields and sources [SI] for diffusivity D (q(d) = (1 − β) q0)."""
    x, y = sym.symbols("x y", real=True)
    s, k = y / D_GAP, 2 * sym.pi / WIDTH
    a, b, c, Q, p0, G0 = (sym.Float(AMP[n]) for n in ("a", "b", "c", "Q", "p0", "G0"))
    phi = VOLT * (1 - s) + a * sym.sin(k * x) * sym.sin(sym.pi * s)
    q = Q0 * (1 - beta * s) * (1 + b * sym.cos(k * x) * sym.sin(sym.pi * s))
    psi = Q * (3 * s ** 2 - 2 * s ** 3) + c * sym.sin(sym.pi * s) ** 2 * (1 + sym.cos(k * x) / 2)
    p = p0 * sym.cos(k * x) * sym.cos(sym.pi * s)
    u, v = sym.diff(psi, y), -sym.diff(psi, x)
    Ex, Ey = -sym.diff(phi, x), -sym.diff(phi, y)

    def lap(f):
        return sym.diff(f, x, 2) + sym.diff(f, y, 2)

    s_phi = -EPS * lap(phi) - q
    fx, fy = q * (K_ION * Ex + u) - D * sym.diff(q, x), q * (K_ION * Ey + v) - D * sym.diff(q, y)
    s_q = sym.diff(fx, x) + sym.diff(fy, y)
    s_u = RHO * (u * sym.diff(u, x) + v * sym.diff(u, y)) - MU * lap(u) + sym.diff(p, x) - G0 - q * Ex
    s_v = RHO * (u * sym.diff(v, x) + v * sym.diff(v, y)) - MU * lap(v) + sym.diff(p, y) - q * Ey

    def f(e):
        return sym.lambdify((x, y), e, "numpy")

    # the pieces of the sources that couple the blocks (negative controls leave one out)
    parts = dict(coulomb_x=q * Ex, coulomb_y=q * Ey, flow_drift=sym.diff(q * u, x) + sym.diff(q * v, y))
    return {name: f(e) for name, e in dict(phi=phi, q=q, psi=psi, p=p, s_phi=s_phi, s_q=s_q, s_u=s_u,
                                           s_v=s_v, **parts).items()}


_EXACT = {}


def exact(D):
    beta = 1.0 if D > 0 else 0.5   # D = 0: the collector density is not a boundary condition (outflow)
    key = (D, beta, MU, U0, VOLT)
    if key not in _EXACT:
        _EXACT[key] = _exact(D, beta)
    return _EXACT[key]


def stretched(n, a, span):
    """Faces of a smooth stretching s − a sin(2πs)/(2π): periodic-smooth, small cells at s = 0, 1."""
    s = np.linspace(0.0, 1.0, n + 1)
    return span * (s - a * np.sin(2 * np.pi * s) / (2 * np.pi))


def build(n, D, omit=()):
    """The coupled system on the graded (2n × n) grid with its manufactured source, and the exact state."""
    grid = StructuredGrid(stretched(NX_PER_NY * n, GRADE_X, WIDTH), stretched(n, GRADE_Y, D_GAP), True)
    tags = GridTags(np.full(grid.nx, EMITTER), np.full(grid.nx, COLLECTOR), np.zeros(grid.shape, int))
    problem = PairProblem(PlateGeometry(D_GAP, WIDTH), grid, tags)
    model = get_model("unipolar_injection")
    charge = model.build(problem, CASE)
    model.configure(charge, problem, CASE, VOLT)
    charge.species = (dataclasses.replace(charge.species[0], diffusivity=float(D)),)
    system = CoupledSystem(charge, np.zeros(grid.shape, bool), RHO, MU)
    system.set_closure("flow", AMP["Q"])
    ex, fl = exact(D), system.flow
    X, Y = np.meshgrid(grid.xc, grid.yc, indexing="ij")
    xe = np.concatenate([ex["phi"](X, Y).ravel(), ex["q"](X, Y).ravel()])
    # face velocities: exact flux averages of ψ over each face
    xf = np.asarray(grid.xf)
    Xu, Yu = np.meshgrid(xf, grid.yf, indexing="ij")
    psi_u = ex["psi"](Xu, Yu)
    u_faces = np.diff(psi_u, axis=1) / np.asarray(grid.dy)[None, :]                     # (nx+1, ny)
    v_faces = -np.diff(psi_u, axis=0) / np.asarray(grid.dx)[:, None]                    # (nx, ny+1)
    p_exact = ex["p"](X, Y)
    xfl = fl.pack(u_faces, v_faces, p_exact)
    x_exact = system.pack(xe, xfl, AMP["G0"])
    # source: |Ω| S(centre) on cell rows, S(face) on momentum rows, 0 on continuity and closure
    area = np.asarray(grid.cell_area).ravel()
    src = np.zeros(system.n)
    n_c = charge.n
    src[:n_c] = area * ex["s_phi"](X, Y).ravel()
    src[n_c:2 * n_c] = area * ex["s_q"](X, Y).ravel()
    Xu, Yu = np.meshgrid(xf[:fl.nfx], grid.yc, indexing="ij")
    Xv, Yv = np.meshgrid(grid.xc, grid.yf, indexing="ij")
    o = system.ne
    src[o:o + fl.n_u] = ex["s_u"](Xu, Yu)[fl.u_free]
    src[o + fl.n_u:o + fl.n_u + fl.n_v] = ex["s_v"](Xv, Yv)[fl.v_free]
    if "coulomb" in omit:      # a source that forgets the Coulomb force −qE of the momentum equation
        src[o:o + fl.n_u] += ex["coulomb_x"](Xu, Yu)[fl.u_free]
        src[o + fl.n_u:o + fl.n_u + fl.n_v] += ex["coulomb_y"](Xv, Yv)[fl.v_free]
    if "flow_drift" in omit:   # a source that forgets the convection of charge by the flow, ∇·(q u)
        src[n_c:2 * n_c] -= area * ex["flow_drift"](X, Y).ravel()
    system.source = src
    return system, x_exact, p_exact


def _norms(e, w, scale):
    """(max, volume-weighted L2) of the error ``e`` with weights ``w``, in units of ``scale``."""
    e = np.abs(np.asarray(e, float).ravel()) / scale
    w = np.asarray(w, float).ravel()
    return float(e.max()), float(np.sqrt(np.sum(w * e * e) / np.sum(w)))


def errors(n, D, omit=(), **newton):
    """Error of each field after the coupled Newton solve on the graded (2n × n) grid (max and L2 norms).

    φ in units of V, q of q0, (u, v) of U0, p of εV²/d² (p0 = 0.2 of it) and G of εV²/d³."""
    system, x_ex, p_exact = build(n, D, omit)
    t0 = time.perf_counter()
    newton = {"tol": 1e-8, "newton_switch": 10.0, **newton}   # plain Newton from the exact state
    x, info = newton_steady(system, VOLT, x_ex, solver="superlu", **newton)
    wall = time.perf_counter() - t0
    fl, nc = system.flow, system.charge.n
    area = np.asarray(system.grid.cell_area).ravel()
    d = x - x_ex
    o = system.ne
    out = dict(n=n, h=float(max(np.max(system.grid.dx), np.max(system.grid.dy))), iterations=info.iterations,
               wall=wall, cells=nc, unknowns=system.n)
    p = fl.full_fields(x[system.sl_f])[2].ravel()
    pe = p_exact.ravel() - np.sum(p_exact.ravel() * area) / np.sum(area)      # zero-mean gauge, as p
    vol = np.concatenate([fl.u_volume, fl.v_volume])
    for name, e, w, scale in (("phi", d[:nc], area, VOLT), ("q", d[nc:2 * nc], area, Q0),
                              ("u", d[o:o + fl.n_u + fl.n_v], vol, U0), ("p", p - pe, area, F_SCALE * D_GAP),
                              ("G", d[system.ig:], [1.0], F_SCALE)):
        out[name], out[name + "_l2"] = _norms(e, w, scale)
    return out


FIELDS = ("phi", "q", "u", "p", "G")


def orders(rows, norm=""):
    """Least-squares observed order of each field over ``rows`` (norm "" = max, "_l2" = L2)."""
    h = np.log([r["h"] for r in rows])
    return {f: float(np.polyfit(h, np.log([r[f + norm] for r in rows]), 1)[0]) for f in FIELDS}


def report(label, rows):
    for r in rows:
        print(f"{label} n={r['n']:4d} max " + " ".join(f"{f}={r[f]:.3e}" for f in FIELDS)
              + " | L2 " + " ".join(f"{f}={r[f + '_l2']:.3e}" for f in FIELDS)
              + f" | newton={r['iterations']} {r['wall']:.2f}s")
    for norm in ("", "_l2") if len(rows) > 1 else ():
        o = orders(rows, norm)
        print(f"{label} orders {norm or 'max'} " + " ".join(f"{f}={o[f]:.2f}" for f in FIELDS))
    return rows


GRIDS = (12, 18, 24)        # ny; nx = 2 ny
SLOW_GRIDS = (32, 48, 64)
VARIANTS = {"diffusive": D_DIFFUSIVE, "upwind": 0.0}


@pytest.fixture(scope="module")
def default_rows():
    return {label: report(label, [errors(n, D) for n in GRIDS]) for label, D in VARIANTS.items()}


def _residual_blocks(n, D, omit=()):
    """Scaled ∞-norm of each residual block at the exact discrete state (the local truncation error)."""
    system, x, _ = build(n, D, omit)
    R, _ = system.evaluate(x, VOLT, jacobian=False)
    r = np.abs(R / system.scales(VOLT))
    nc, ne, fl = system.charge.n, system.ne, system.flow
    shape = system.grid.shape
    ru = np.zeros(fl.u_free.shape)
    ru[fl.u_free] = r[ne:ne + fl.n_u]
    rv = np.zeros(fl.v_free.shape)
    rv[fl.v_free] = r[ne + fl.n_u:ne + fl.n_u + fl.n_v]
    return dict(poisson=r[:nc].max(),
                charge=r[nc:ne].reshape(shape)[:, 1:-1].max(),       # off the wall rows (see below)
                momentum=max(ru[:, 1:-1].max(), rv.max()),           # off the wall-adjacent u rows
                momentum_all=r[ne:ne + fl.n_u + fl.n_v].max(),
                continuity=r[ne + fl.n_u + fl.n_v:ne + system.nf].max(), closure=r[-1])


@pytest.mark.parametrize("label", list(VARIANTS))
def test_exact_state_residual_is_the_truncation_error(label):
    """The exact discrete state leaves a residual that shrinks at the scheme's local order.

    Continuity is exact (flux-averaged velocities). The wall-row charge residual is O(1) (the half-cell
    electrode flux is one-sided) and so is the viscous residual of the u rows next to a wall (the
    quadratic no-slip closure is O(h) for point values; read as point values, the flux averages add an
    O(1) part); both are boundary-layer
    truncation errors that leave the solution second order (see the solve tests). Leaving the Coulomb
    force out of S_u, or the flow's charge convection out of S_q, makes the residual O(1): the
    manufactured source exercises both coupling blocks."""
    D = VARIANTS[label]
    a, b = _residual_blocks(12, D), _residual_blocks(24, D)
    order = {k: float(np.log2(a[k] / b[k])) for k in ("poisson", "charge", "momentum", "closure")}
    print(label, "truncation 12 -> 24:", {k: f"{a[k]:.2e} -> {b[k]:.2e}" for k in a}, order)
    assert a["continuity"] < 1e-12 and b["continuity"] < 1e-12
    assert order["poisson"] > 1.8 and order["momentum"] > 1.8 and order["closure"] > 1.8, order
    assert order["charge"] > (1.8 if D > 0 else 0.9), order
    assert b["momentum_all"] < 0.02
    for omit, block in (("coulomb", "momentum_all"), ("flow_drift", "charge")):
        bad12, bad24 = (_residual_blocks(n, D, (omit,))[block] for n in (12, 24))
        assert bad24 > 0.3 and np.log2(bad12 / bad24) < 0.3, (omit, bad12, bad24)   # O(1): no convergence


def _assert_orders(rows, low, high, norms=("", "_l2"), fields=FIELDS):
    for norm in norms:
        o = orders(rows, norm)
        for f in fields:
            assert low < o[f] < high, (norm or "max", f, o)


def test_diffusive_variant_is_second_order_in_every_field(default_rows):
    """D = KV/10 (cell Péclet 1.4 → 0.7): SG is second order, and so is everything it couples to."""
    rows = default_rows["diffusive"]
    _assert_orders(rows, 1.8, 2.3)
    fine = rows[-1]
    bounds = dict(phi=1e-3, q=8e-3, u=4e-2, p=3e-3, G=3e-4)   # ≈ 2 × the measured error on 48 × 24 cells
    for f, bound in bounds.items():
        assert fine[f] < bound, (f, fine[f])


def test_upwind_variant_is_first_order(default_rows):
    """D = 0 (SG → upwind): first order in q, and the smooth O(h) charge error makes φ, u, p, G first order.

    The max-norm pressure error sits in the collector-wall cells and is still pre-asymptotic on these grids
    (0.86 on ny = 12–24, 0.95 on 32–64): it is asserted on the slow grids; the L2 norm is asserted here."""
    rows = default_rows["upwind"]
    _assert_orders(rows, 0.9, 1.4, norms=("_l2",))
    _assert_orders(rows, 0.9, 1.4, norms=("",), fields=("phi", "q", "u", "G"))
    fine = rows[-1]
    bounds = dict(phi=4e-3, q=6e-2, u=0.16, p=2e-2, G=2e-3)
    for f, bound in bounds.items():
        assert fine[f] < bound, (f, fine[f])


def test_a_source_without_the_coulomb_force_is_caught(default_rows):
    """Negative control: forgetting −qE in S_u leaves an O(1) velocity error (the solve test would fail)."""
    good = default_rows["diffusive"][0]
    bad = errors(GRIDS[0], D_DIFFUSIVE, omit=("coulomb",))
    assert bad["u"] > 0.5 and bad["u"] > 5 * good["u"], (bad["u"], good["u"])
    assert bad["p"] > 20 * good["p"]


@pytest.mark.slow
@pytest.mark.parametrize("label", list(VARIANTS))
def test_orders_on_finer_grids(label):
    rows = report(label, [errors(n, VARIANTS[label]) for n in SLOW_GRIDS])
    if VARIANTS[label] > 0:
        _assert_orders(rows, 1.9, 2.1)
    else:
        _assert_orders(rows, 0.9, 1.2)


if __name__ == "__main__":
    import sys
    which = sys.argv[1] if len(sys.argv) > 1 else "both"
    grids = [int(a) for a in sys.argv[2:]] or list(GRIDS)
    for label, D in VARIANTS.items():
        if which in (label, "both"):
            report(label, [errors(n, D) for n in grids])
