"""Electroconvection between parallel plates with unipolar injection: the linear threshold.

The standard verification benchmark of two-way EHD codes. Plates d apart,
emitter (bottom, y = 0) at V, collector (top, y = d) grounded, constant
injection q₀ = C εV/d², no diffusion, Stokes flow, a cell one wavelength
2π/k long, periodic in x. The hydrostatic state (u = 0, the exact 1-D
charge solution of ``verification.exact``) loses stability when the
electric Rayleigh number T = εV/(Kμ) exceeds T_c(C) (Atten & Lacroix; for
C → ∞, T_c = 160.75 at k d ≈ 5.14, a wavelength of 1.22 d: one pair of
counter-rotating rolls; a single roll is 1.22 d wide, π/1.22 = 2.57).

Two views of the same linearisation, both from ``CoupledSystem.evaluate``:

- marginal stability: at u = 0 the Jacobian depends on μ only through the
  viscous block, J(μ) = A + μ B (B read off two Jacobians, exactly). The
  marginal viscosity solves A y = −μ B y (stationary onset: the exchange of
  stabilities holds for this problem); T_c = εV/(K μ_c);
- growth rates: σ M y = −J y with ``CoupledSystem.mass`` (|Ω| on the charge
  rows, 0 on the algebraic Poisson, Stokes and continuity rows).

Both are solved by shift-invert Arnoldi (``numerics.solvers.eigen.shift_invert``
around one equilibrated SuperLU factorisation, ``numerics.solvers.sparse.factorize``).

The upwind face flux F = a_L q_L − a_R q_R with a_L = max(w, 0) is not
differentiable at w = 0, and on the x-faces of the hydrostatic state w is
exactly 0 (no horizontal field, no flow). Both one-sided derivatives are
there q_L = q_R = q₀(y), but the kernels' Jacobian takes ∂F/∂w = 0 at
w = 0, which drops q₀ ∂(KE_x + u)/∂x from the linearised charge balance.
``base_jacobian`` therefore averages the Jacobians at u = ±δ on every
free x-face (δ = 10⁻⁹ of the drift speed KV/d), which gives the two-sided
derivative (q_L + q_R)/2 and changes nothing else beyond O(δ).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.constants import epsilon_0

from ehdflow.coupled.system import CoupledSystem
from ehdflow.numerics.gci import grid_convergence
from ehdflow.numerics.solvers import sparse
from ehdflow.numerics.solvers.eigen import shift_invert
from ehdflow.numerics.solvers.newton import newton_plain

__all__ = ["PlateCell", "unknown_scales", "plate_cell", "base_state", "base_jacobian", "viscous_split",
           "marginal_viscosity", "leading_eigenvalues", "dominant_growth_rate", "growth_threshold", "plate_threshold",
           "critical_point", "richardson", "backward_euler_growth", "collector_current", "finite_amplitude_threshold",
           "spectral_threshold", "spectral_critical_point", "T_C_INFINITE", "T_C_10"]

#: published linear criterion for C → ∞ (Atten & Lacroix 1979; Lacroix, Atten & Hopfinger 1975)
T_C_INFINITE = 160.75
#: published linear criterion for C = 10 (as quoted by Traoré & Pérez 2012, Luo et al. 2016)
T_C_10 = 164.1


@dataclass(eq=False)
class PlateCell:
    """One periodic plate cell: its CoupledSystem, voltage [V], gap [m], ε [F/m], K [m²/(V·s)], C, k d."""

    system: CoupledSystem
    voltage: float
    gap: float
    eps: float
    mobility: float
    C: float
    k: float
    problem: object = None
    case: object = None
    timings: dict = field(default_factory=dict)

    def viscosity(self, T: float) -> float:
        """μ [Pa·s] of electric Rayleigh number T = εV/(Kμ)."""
        return self.eps * self.voltage / (self.mobility * T)

    def rayleigh(self, mu: float) -> float:
        return self.eps * self.voltage / (self.mobility * mu)

    @property
    def transit_time(self) -> float:
        """d²/(KV) [s]."""
        return self.gap ** 2 / (self.mobility * self.voltage)

    def set_rayleigh(self, T: float):
        self.system.mu = self.viscosity(T)


def plate_case(C: float):
    from ehdflow.config.case import case_from_dict  # late: the config layer is light
    return case_from_dict({"charge": {"diffusion": False, "injection_strength_C": float(C)},
                           "solver": {"max_nonlinear": 200}})


def plate_cell(ny: int, k: float, C: float, nx: int = 16, gap: float = 1e-3, voltage: float = 1e3,
               T: float = T_C_INFINITE, yf=None) -> PlateCell:
    """A cell 2π d/k wide on nx × ny uniform cells (or the y faces ``yf``), Stokes flow at Rayleigh number T."""
    from ehdflow.electric.registry import get_model
    from ehdflow.verification.plates import plate_problem

    case = plate_case(C)
    width = 2.0 * np.pi * gap / k
    problem = plate_problem(ny, gap, nx=nx, yf=yf, width=width)
    model = get_model("unipolar_injection")
    charge = model.build(problem, case)
    model.configure(charge, problem, case, voltage)
    eps = case.liquid.permittivity_rel * epsilon_0
    K = case.liquid.mobility_m2_Vs
    mu = eps * voltage / (K * T)
    system = CoupledSystem(charge, np.zeros(problem.grid.shape, bool), 0.0, mu)
    return PlateCell(system, float(voltage), float(gap), eps, K, float(C), float(k), problem, case)


def base_state(cell: PlateCell) -> np.ndarray:
    """The hydrostatic state: steady charge solve at u = 0, made exactly uniform in x (column mean), and
    the pressure that balances its Coulomb force (one Stokes solve; the velocity is then set to exactly 0)."""
    s, V = cell.system, cell.voltage
    xe, _ = s.charge.solve_steady(V, tol=1e-10, max_iter=200)
    nx, ny = s.grid.shape
    parts = xe.reshape(-1, nx, ny)
    xe = np.broadcast_to(parts.mean(axis=1, keepdims=True), parts.shape).ravel().copy()
    x = s.pack(xe)
    R, _ = s.evaluate(x, V, jacobian=False)
    fl = s.flow
    Jf = fl.jacobian(x[s.sl_f], s.rho, s.mu).tocsc()
    x[s.sl_f] = sparse.lu(Jf).solve(-R[s.sl_f])
    x[s.ne:s.ne + fl.n_u + fl.n_v] = 0.0
    return x


def _u_slice(system):
    o = system.ne
    return slice(o, o + system.flow.n_u)


def base_jacobian(cell: PlateCell, x, voltage=None):
    """Jacobian at a state with u = 0 on the x-faces, with the two-sided upwind derivative (module docstring)."""
    s = cell.system
    V = cell.voltage if voltage is None else voltage
    delta = 1e-9 * cell.mobility * V / cell.gap
    Js = []
    for sign in (1.0, -1.0):
        xp = np.array(x, dtype=float)
        xp[_u_slice(s)] += sign * delta
        Js.append(s.evaluate(xp, V)[1])
    return (0.5 * (Js[0] + Js[1])).tocsc()


def viscous_split(cell: PlateCell, x):
    """(A, B) with J(μ) = A + μ B at the state ``x`` (u = 0: the inertia terms vanish)."""
    s = cell.system
    mu0 = s.mu
    J0 = base_jacobian(cell, x)
    s.mu = 2.0 * mu0
    J1 = base_jacobian(cell, x)
    s.mu = mu0
    B = ((J1 - J0) / mu0).tocsc()
    B.eliminate_zeros()
    A = (J0 - mu0 * B).tocsc()
    return A, B


def unknown_scales(cell: PlateCell) -> np.ndarray:
    """Magnitude of each unknown: V (φ), εV/d² (q), KV/d (u, v), εV²/d² (p), εV²/d³ (G)."""
    s, V = cell.system, cell.voltage
    fl = s.flow
    n, ne = s.charge.n, s.ne
    qs = s.charge.charge_scale(V)
    c = np.empty(s.n)
    c[:n] = V
    c[n:ne] = qs
    c[ne:ne + fl.n_u + fl.n_v] = cell.mobility * V / cell.gap
    c[ne + fl.n_u + fl.n_v:ne + s.nf] = qs * V
    c[-1] = qs * V / cell.gap
    return c


def _factorize(A, cell: PlateCell):
    """SuperLU of D_r A D_c with D_r = 1/``CoupledSystem.scales`` and D_c = ``unknown_scales``
    (a ``numerics.solvers.sparse.EquilibratedLU``).

    Without the equilibration the rows (Poisson ~ ε, momentum ~ μ/h², continuity ~ 1) and columns
    differ by some twenty orders of magnitude and threshold partial pivoting loses the solve: on
    16 × 128 cells the scaled residual of an unscaled SuperLU (or PARDISO) solve of J + M/Δt is
    6·10⁻³, on 16 × 256 it is O(10), against 10⁻¹⁴ with the equilibration.
    """
    return sparse.factorize(A, "superlu", row_scale=1.0 / cell.system.scales(cell.voltage),
                            col_scale=unknown_scales(cell))


def marginal_viscosity(A, B, mu_guess: float, cell: PlateCell, nev: int = 6):
    """Real μ > 0 with (A + μ B) y = 0 nearest ``mu_guess``, largest first; (μ values, eigenvectors)."""
    n = A.shape[0]
    rng = np.random.default_rng(0)
    nu, Y = shift_invert(_factorize(A + mu_guess * B, cell), B, n, nev,
                         v0=rng.standard_normal(n) * unknown_scales(cell), tol=1e-12, maxiter=5000)
    ok = np.abs(nu) > 0
    mu = mu_guess - 1.0 / nu[ok]
    Y = Y[:, ok]
    real = (np.abs(mu.imag) <= 1e-4 * np.abs(mu)) & (mu.real > 0)
    order = np.argsort(-mu.real[real])
    return mu.real[real][order], Y[:, real][:, order].real


def leading_eigenvalues(J, mass, cell: PlateCell, shift: float = 0.0, k: int = 6, rtol: float = 1e-8):
    """Eigenvalues σ of σ M y = −J y among the k nearest ``shift`` [1/s], largest real part first; (σ, Y).

    Pairs whose scaled residual |(J + σM) y| (rows over ``scales``, y over ``unknown_scales``) exceeds
    ``rtol`` are dropped: Ritz values that did not converge (e.g. with the shift on an eigenvalue).
    """
    n = J.shape[0]
    mass = np.asarray(mass, dtype=float)
    M = sp.diags(mass)
    rng = np.random.default_rng(1)
    us, rs = unknown_scales(cell), cell.system.scales(cell.voltage)
    nu, Y = shift_invert(_factorize(-(J + shift * M), cell), M, n, k, v0=rng.standard_normal(n) * us, tol=1e-12,
                         maxiter=5000)
    ok = np.abs(nu) > 0
    sigma = shift + 1.0 / nu[ok]
    Y = Y[:, ok]
    res = np.array([np.max(np.abs((J @ Y[:, i] + sigma[i] * mass * Y[:, i]) / rs)) / np.max(np.abs(Y[:, i] / us))
                    for i in range(sigma.size)])
    good = res <= rtol
    sigma, Y = sigma[good], Y[:, good]
    order = np.argsort(-sigma.real)
    return sigma[order], Y[:, order]


def plate_threshold(ny: int, k: float, C: float, nx: int = 16, T_guess: float = T_C_INFINITE, yf=None) -> dict:
    """Marginal T at wavenumber k d on one grid: {"T", "mu", "mode", "cell", "x", "time_s"}."""
    t0 = time.perf_counter()
    cell = plate_cell(ny, k, C, nx=nx, T=T_guess, yf=yf)
    x = base_state(cell)
    t1 = time.perf_counter()
    A, B = viscous_split(cell, x)
    t2 = time.perf_counter()
    mus, Y = marginal_viscosity(A, B, cell.viscosity(T_guess), cell)
    t3 = time.perf_counter()
    if mus.size == 0:
        raise RuntimeError(f"no real marginal viscosity near T = {T_guess} (ny = {ny}, k d = {k})")
    cell.timings = {"base_s": t1 - t0, "jacobian_s": t2 - t1, "eigs_s": t3 - t2}
    return {"T": cell.rayleigh(mus[0]), "mu": float(mus[0]), "mode": Y[:, 0], "cell": cell, "x": x,
            "time_s": t3 - t0}


def critical_point(ny: int, C: float, ks=(4.6, 5.14, 5.7), nx: int = 16, yf=None) -> dict:
    """Minimum over k of the marginal T: a parabola through T(k) at three (or more) wavenumbers."""
    ks = np.asarray(ks, dtype=float)
    Ts = np.array([plate_threshold(ny, k, C, nx=nx, yf=yf)["T"] for k in ks])
    a, b, c = np.polyfit(ks, Ts, 2)
    if a <= 0:
        raise RuntimeError(f"T(k) is not convex over k d = {ks}: {Ts}")
    kc = -b / (2 * a)
    return {"T": float(c - b * b / (4 * a)), "k": float(kc), "ks": ks, "Ts": Ts}


def richardson(values, ratio: float = 2.0) -> dict:
    """Three values on grids refined by ``ratio`` (coarse, medium, fine): observed order p, extrapolated
    value and its distance from the finest value relative to it, from ``ehdflow.numerics.gci``.

    Raises ValueError unless the three values converge monotonically (no extrapolation is defined then).
    """
    coarse, medium, fine = (float(v) for v in values)
    g = grid_convergence(fine, medium, coarse, r=ratio, p_min=-math.inf)
    if fine == medium or medium == coarse or not g.monotone:
        raise ValueError(f"no monotone convergence: {values}")
    return {"order": g.order, "value": g.extrapolated, "fine_error": abs(g.extrapolated - fine) / abs(g.extrapolated)}


def backward_euler_growth(cell: PlateCell, x_base, perturbation, dt: float, steps: int, rtol: float = 1e-6,
                          max_newton: int = 12):
    """Backward Euler on M ẋ = −R(x) from x_base + perturbation; the perturbation amplitude after each step.

    Each step solves M (x − x_old)/Δt + R(x) = 0 by Newton with the system's own Jacobian (at the
    current, perturbed state: no symmetrisation), until the charge update is below ``rtol`` times the
    perturbation amplitude (plus 10⁻¹² εV/d², the round-off floor). Returns (amplitudes, final
    state); amplitude = max |q − q_base|.
    """
    s, V = cell.system, cell.voltage
    M = s.mass()
    Md = sp.diags(M / dt)
    n, ne = s.charge.n, s.ne
    x = np.array(x_base, dtype=float) + perturbation
    amps = [float(np.max(np.abs((x - x_base)[n:ne])))]
    qs = s.charge.charge_scale(V)
    for _ in range(steps):
        x_old = x.copy()

        def evaluate(y, x_old=x_old):
            R, J = s.evaluate(y, V)
            return R + M * (y - x_old) / dt, J + Md

        x, _ = newton_plain(evaluate, lambda y, dx: np.max(np.abs(dx[n:ne])), x, tol=rtol * amps[-1] + 1e-12 * qs,
                            max_iter=max_newton, what="backward-Euler Newton",
                            factor=lambda A: _factorize(A, cell))
        amps.append(float(np.max(np.abs((x - x_base)[n:ne]))))
    return np.array(amps), x


def dominant_growth_rate(cell: PlateCell, x, dt: float | None = None, tol: float = 1e-10, max_iter: int = 400,
                         seed: int = 0):
    """Rightmost real σ of σ M y = −J y by power iteration on the backward-Euler step (M/Δt + J)⁻¹ M/Δt.

    The iteration is what a time-accurate run does to a small perturbation, so it is insensitive to
    the non-normality of the diffusion-free upwind transport that makes shift-invert Arnoldi
    unreliable on fine grids (its Ritz values then fall anywhere in the round-off pseudospectrum).
    The amplification g per step converges to 1/(1 − σΔt) for the mode with the largest |g|; returns
    (σ [1/s], mode, iterations). ``dt`` defaults to half the transit time d²/(KV).
    """
    s = cell.system
    dt = 0.5 * cell.transit_time if dt is None else dt
    J = base_jacobian(cell, x)
    M = s.mass()
    lu = _factorize(J + sp.diags(M / dt), cell)
    n, ne = s.charge.n, s.ne
    y = np.zeros(s.n)
    y[n:ne] = np.random.default_rng(seed).standard_normal(ne - n) * M[n:ne]
    g_old = np.inf
    for it in range(1, max_iter + 1):
        y = lu.solve(M / dt * y)
        g = float(np.linalg.norm(y[n:ne]))
        y /= g
        if abs(g - g_old) <= tol * abs(g):
            break
        g_old = g
    return (1.0 - 1.0 / g) / dt, y, it


def growth_threshold(ny: int, k: float, C: float, nx: int = 16, T_pair=(150.0, 175.0), tol: float = 1e-7,
                     yf=None) -> dict:
    """T where the dominant growth rate crosses zero (secant in T on ``dominant_growth_rate``)."""
    t0 = time.perf_counter()
    cell = plate_cell(ny, k, C, nx=nx, T=T_pair[0], yf=yf)
    x = base_state(cell)
    tt = cell.transit_time

    def rate(T):
        cell.set_rayleigh(T)
        return dominant_growth_rate(cell, x)[0] * tt

    T0, T1 = T_pair
    r0, r1 = rate(T0), rate(T1)
    for _ in range(30):
        T2 = T1 - r1 * (T1 - T0) / (r1 - r0)
        T0, r0, T1 = T1, r1, T2
        r1 = rate(T1)
        if abs(T1 - T0) <= tol * abs(T1):
            break
    cell.set_rayleigh(T1)
    return {"T": float(T1), "rate": float(r1), "cell": cell, "x": x, "time_s": time.perf_counter() - t0}


def collector_current(cell: PlateCell, x) -> float:
    """Current into the collector [A/m] of the state ``x`` (drift + convection)."""
    from ehdflow.domain.geometry import COLLECTOR
    s = cell.system
    return float(s.charge.electrode_currents(x[s.sl_e], cell.voltage, s.normal_velocity(x[s.sl_f]))[COLLECTOR])


def finite_amplitude_threshold(ny: int, C: float, k: float = 5.14, nx: int = 16, start: float = 1.3,
                               step: float = 0.95, rtol: float = 3e-3, v_min: float = 0.05) -> dict:
    """The subcritical branch: rolls from T = ``start`` T_c followed down in T to where they vanish.

    The convective state at ``start`` × (this grid's) T_c is reached by ``newton_steady`` from the
    hydrostatic state plus the marginal mode (peak velocity 0.3 KV/d); T is then lowered by the factor
    ``step`` from the previous solution until Newton ends on the hydrostatic state (peak velocity below
    ``v_min`` KV/d) or fails, and the lowest convective T is bracketed by bisection to ``rtol``.
    Returns {"T_c", "T_f", "branch": [(T, peak velocity / (KV/d), I / I_hydrostatic)], "time_s"}.
    """
    from ehdflow.errors import ConvergenceError
    from ehdflow.numerics.solvers.newton import newton_steady

    t0 = time.perf_counter()
    r = plate_threshold(ny, k, C, nx=nx, T_guess=160.0)
    cell, xb, Tc = r["cell"], r["x"], r["T"]
    s, V = cell.system, cell.voltage
    vs = slice(s.ne, s.ne + s.flow.n_u + s.flow.n_v)
    us = cell.mobility * V / cell.gap
    I0 = collector_current(cell, xb)

    def solve(T, x0):
        cell.set_rayleigh(T)
        try:
            x, _ = newton_steady(s, V, x0, tol=1e-8, max_iter=300)
        except ConvergenceError:
            return None, 0.0
        return x, float(np.max(np.abs(x[vs])) / us)

    mode = r["mode"]
    T = start * Tc
    x, v = solve(T, xb + 0.3 * us / np.max(np.abs(mode[vs])) * mode)
    if x is None or v < v_min:
        raise RuntimeError(f"no convective state at T = {T:.4g} (peak velocity {v:.3g} KV/d)")
    branch = [(T, v, collector_current(cell, x) / I0)]
    while True:
        xn, vn = solve(T * step, x)
        if xn is None or vn < v_min:
            lo = T * step
            break
        x, T = xn, T * step
        branch.append((T, vn, collector_current(cell, x) / I0))
        if T < 0.2 * Tc:
            raise RuntimeError("rolls persist below 0.2 T_c")
    hi = T
    while hi / lo - 1 > rtol:
        mid = 0.5 * (hi + lo)
        xm, vm = solve(mid, x)
        if xm is not None and vm > v_min:
            hi, x = mid, xm
            branch.append((mid, vm, collector_current(cell, xm) / I0))
        else:
            lo = mid
    cell.set_rayleigh(Tc)
    return {"T_c": Tc, "T_f": hi, "T_f_lower": lo, "branch": sorted(branch), "time_s": time.perf_counter() - t0}


# ---- continuum reference: Chebyshev collocation of the linearised 1-D problem ----------------

def _cheb(N):
    s = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.hstack([2.0, np.ones(N - 1), 2.0]) * (-1.0) ** np.arange(N + 1)
    X = np.tile(s, (N + 1, 1)).T
    D = np.outer(c, 1.0 / c) / (X - X.T + np.eye(N + 1))
    return D - np.diag(D.sum(axis=1)), s


def spectral_threshold(k: float, C: float, N: int = 60) -> float:
    """Marginal T of the continuum problem at wavenumber k d, injection strength C (Chebyshev, N + 1 points).

    Units d, V, εV/d², KV/d; base state E₀ = √(e₀² + 2jz), q₀ = j/E₀ (``verification.exact``).
    Perturbations ∝ e^{ikx} of w (vertical velocity), φ and q at marginal stability:

        (D² − k²)² w = T k² (q₀' φ + E₀ q)          curl-curl of Stokes with the force qE
        (D² − k²) φ = −q                             Gauss
        E₀ q' + 2 q₀ q − q₀' φ' + q₀' w = 0          charge: ∇·(q₀E' + qE₀ + q₀u) = 0

    with w = w' = φ = 0 on both plates and q = 0 at the injector (constant injection).
    A generalised eigenproblem L y = T M y (dense); the smallest real positive T is returned.
    """
    import scipy.linalg as sla

    from ehdflow.verification.exact import current_factor

    Dc, s = _cheb(N)
    z = 0.5 * (1.0 - s)                 # z = 0 (injector) at the first point
    D = -2.0 * Dc
    j = current_factor(C)
    e0 = 0.0 if np.isinf(C) else j / C
    E0 = np.sqrt(e0 * e0 + 2.0 * j * z)
    q0 = j / E0
    dq0 = -j * q0 / E0 ** 2
    n = N + 1
    eye, zero = np.eye(n), np.zeros((n, n))
    L2 = D @ D - k * k * eye
    A = np.block([[L2 @ L2, zero, zero], [zero, L2, eye],
                  [np.diag(dq0), -np.diag(dq0) @ D, np.diag(E0) @ D + 2.0 * np.diag(q0)]])
    B = np.block([[zero, k * k * np.diag(dq0), k * k * np.diag(E0)], [zero, zero, zero], [zero, zero, zero]])
    unit = np.eye(3 * n)
    bcs = {0: unit[0], N: unit[N], 1: np.hstack([D[0], np.zeros(2 * n)]), N - 1: np.hstack([D[N], np.zeros(2 * n)]),
           n: unit[n], n + N: unit[n + N], 2 * n: unit[2 * n]}
    for row, vec in bcs.items():
        A[row], B[row] = vec, 0.0
    ev = sla.eig(A, B, right=False)
    ev = ev[np.isfinite(ev)]
    ev = ev[(np.abs(ev.imag) <= 1e-6 * np.abs(ev)) & (ev.real > 0)].real
    return float(ev.min())


def spectral_critical_point(C: float, N: int = 60, bracket=(4.5, 5.1, 5.8)) -> dict:
    """min over k of ``spectral_threshold``: {"T", "k"}."""
    from scipy.optimize import minimize_scalar
    r = minimize_scalar(lambda k: spectral_threshold(k, C, N), bracket=bracket, tol=1e-5)
    return {"T": float(r.fun), "k": float(r.x)}
