"""Newton's method on the monolithic system, globalised by pseudo-transient continuation.

Each step solves (J + M/Δτ) δx = −R with M the system's mass diagonal (a
pseudo-density on the velocity rows when the flow is Stokes). Δτ starts at
``dtau0`` times the ion transit time d²/(KV) and follows the residual
(switched evolution relaxation: Δτ ← Δτ · r_old/r_new, bounded); once the
scaled residual is below ``newton_switch`` the mass term is dropped and the
iteration is plain Newton, which converges quadratically. The linear systems
are solved by GMRES preconditioned with an earlier step's LU factors
(``linear.ReusedFactorisation``), so most steps cost no factorisation. A step whose
residual is not finite or grows more than ``growth_limit`` times is refused
and retried with Δτ/10. Densities are clipped at zero. The scaled residual
(``CoupledSystem.scales``) is the convergence measure: every block in units
of its own forcing.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ehdflow.numerics.solvers.sparse import ReusedFactorisation
from ehdflow.errors import ConvergenceError


@dataclass(eq=False)
class CoupledInfo:
    """Residual history (scaled ∞-norm per accepted or refused step), Δτ used, factorisations and
    GMRES iterations, wall time and factorisation time [s]."""

    residuals: list = field(default_factory=list)
    pseudo_steps: list = field(default_factory=list)
    iterations: int = 0
    factorisations: int = 0
    krylov_iterations: int = 0
    wall_time: float = 0.0
    linear_time: float = 0.0
    #: True when the last solve stopped at its round-off floor above ``tol`` (``attained``)
    round_off_limited: bool = False


def scaled_norm(R, scales) -> float:
    return float(np.max(np.abs(R / scales)))


#: the round-off test (``attained``) applies only within this factor of the tolerance
ROUND_OFF_WINDOW = 100.0
#: the round-off floor in units of ε(|J||x|): one-ulp changes of x move R by up to about 2 of them
ROUND_OFF_FACTOR = 4.0


def attained(R, J, x, scales, tol) -> bool:
    """True when every residual component is at ``tol`` (scaled) or at its round-off floor
    4ε (|J| |x|)_i, the accuracy to which a sum of terms of that size can be evaluated (one-ulp
    changes of x move R by up to about 2ε(|J||x|)_i; constant terms, which |J||x| omits, only
    make the floor smaller, the safe side).

    On fine graded grids (first cells below about 1 µm beside 0.1 mm ones) that floor of the
    species rows reaches a few 1e-8 in scaled units, above the default tolerance 1e-8, and Newton
    then stalls there although the state is as converged as the arithmetic allows."""
    floor = ROUND_OFF_FACTOR * np.finfo(float).eps * (abs(J) @ np.abs(x))
    return bool(np.all(np.abs(R) <= np.maximum(tol * scales, floor)))


#: with ``fail_fast``, plain Newton gives up when two steps reduce the residual by less than this factor
STALL_RATIO = 0.25
#: largest forcing tolerance η of a Newton step's linear solve (η = min(FORCING_MAX, r))
FORCING_MAX = 1e-1

NEWTON_HINT = ("a smaller [pump] voltage_step_kV (shorter continuation steps), a larger [solver] max_nonlinear, "
               "or a finer grid ([grid] h_min_mm, h_max_mm) if the cell Péclet number is large")


def newton_steady(system, voltage, x0, tol=1e-9, max_iter=60, dtau0=1.0, newton_switch=1e-4,
                  growth_limit=10.0, solver="auto", what="coupled Newton", info=None, debug=False,
                  start="pseudo", linear=None, fail_fast=False):
    """Steady state of ``system`` at ``voltage`` [V] from ``x0``; returns (x, CoupledInfo).

    ``start="newton"`` (a continuation predictor close to the solution) begins with plain Newton and a
    backtracking line search, and falls back to pseudo-time stepping if that stalls (with
    ``fail_fast`` it gives up instead, also when two steps cut the residual by less than
    ``STALL_RATIO``: the caller, a continuation, shortens its step). Each linear
    system is solved by ``linear`` (a ``ReusedFactorisation``, a new one if None; a continuation
    passes its branch's, so it reuses the last voltage's factors): GMRES
    preconditioned by an earlier step's LU factors, to the forcing tolerance η = min(0.1, r) of
    the current scaled residual r (so Newton stays quadratic), but no tighter than ``tol`` needs,
    and a new factorisation only when that fails.
    """
    t0 = time.perf_counter()
    info = CoupledInfo() if info is None else info
    lin = ReusedFactorisation(solver) if linear is None else linear
    f0, tf0, k0 = lin.factorisations, lin.factor_time, lin.krylov_iterations
    ch = system.charge
    tt = ch.transit_time(voltage)
    h = system.grid.height
    pseudo_rho = system.rho if system.rho > 0 else system.mu * tt / h ** 2
    mass = system.mass(pseudo_rho)
    scales = system.scales(voltage)
    x = system.project_closure(x0)
    ne, n = system.ne, ch.n
    R, J = system.evaluate(x, voltage)
    r = scaled_norm(R, scales)
    info.residuals.append(r)
    dtau = dtau0 * tt
    if start == "newton":
        newton_switch = np.inf
    factored_at = None                   # Δτ of the last factorisation (inf: plain Newton)
    info.round_off_limited = False

    def done():                          # R, J are those of x here
        if r <= tol:
            return True
        if r <= ROUND_OFF_WINDOW * tol and attained(R, J, x, scales, tol):
            info.round_off_limited = True
            return True
        return False

    converged = False
    for it in range(1, max_iter + 1):
        if done():
            converged = True
            break
        pseudo = r > newton_switch
        A = J + sp.diags(mass / dtau) if pseudo else J
        key = dtau if pseudo else np.inf
        # old factors precondition well only for about the same Δτ: a pseudo step that changed Δτ
        # by more than 2x since the last factorisation factorises directly
        reuse = factored_at is not None and (key == factored_at or 0.5 < key / factored_at < 2.0)
        try:
            f_before = lin.factorisations
            dx = lin.solve(A, -R, 1.0 / scales, system.unknown_scales(voltage, x),
                           rtol=1e-1 if pseudo else max(min(FORCING_MAX, r), 0.3 * tol / r),
                           reuse=reuse or (factored_at is None and not pseudo))
            if lin.factorisations > f_before:
                factored_at = key
        except (RuntimeError, ValueError) as exc:
            raise ConvergenceError(f"{what} at {voltage:.6g} V (singular Jacobian: {exc})", info.residuals,
                                   tol, state=x) from None
        info.iterations = it
        lam = 1.0
        for _ in range(1 if pseudo else 4):
            xn = x + lam * dx
            xn[n:ne] = np.maximum(xn[n:ne], 0.0)
            Rn, _ = system.evaluate(xn, voltage, jacobian=False)
            rn = scaled_norm(Rn, scales)
            if pseudo or (np.isfinite(rn) and rn < (1.0 - 1e-4 * lam) * r):
                break
            lam *= 0.5
        ok = np.isfinite(rn) and (rn < (growth_limit * r if pseudo else r))
        info.residuals.append(rn if np.isfinite(rn) else float("inf"))
        info.pseudo_steps.append(dtau if pseudo else np.inf)
        if debug:
            print(it, f"{dtau / tt:.2e}", "pseudo" if pseudo else "newton", f"{rn:.2e}",
                  f"fact {lin.factorisations} krylov {lin.krylov_iterations}",
                  {k: f"{v:.1e}" for k, v in block_norms(system, Rn, scales).items()})
        stalled = fail_fast and not pseudo and it >= 4 and rn > STALL_RATIO * info.residuals[-3]
        if stalled:
            break                                # converging too slowly: the caller takes a shorter step
        if not ok:
            if not pseudo:
                if fail_fast:
                    break                        # outside Newton's basin: the caller takes a shorter step
                newton_switch = r / 10.0         # Newton was too bold here: back to pseudo-time
            else:
                dtau *= 0.1
                if dtau < 1e-10 * tt:
                    break
            continue
        ratio = rn / max(r, 1e-300)
        if pseudo:
            dtau *= min(20.0, max(1.0 / ratio, 1.5)) if ratio < 2.0 else 0.7
        x, R, r = xn, Rn, rn
        if r > tol:
            _, J = system.evaluate(x, voltage)
    info.factorisations += lin.factorisations - f0
    info.linear_time += lin.factor_time - tf0
    info.krylov_iterations += lin.krylov_iterations - k0
    info.wall_time += time.perf_counter() - t0
    if converged or done():                  # done(): the last step of the loop may have converged
        return x, info
    raise ConvergenceError(f"{what} at {voltage / 1e3:.4g} kV", info.residuals, tol, state=x, hint=NEWTON_HINT)


def voltage_tangent(system, x, voltage, linear, rtol=1e-6):
    """dx/dV [unknown per V] of the steady branch through ``x`` at ``voltage``: J t = −∂R/∂V.

    ∂R/∂V by a forward difference (R is linear in V through the electrode potentials and the
    injection law); the solve reuses ``linear``'s factors (a ``ReusedFactorisation``)."""
    R0, J = system.evaluate(x, voltage)
    dV = 1e-6 * abs(voltage) if voltage else 1e-3
    R1, _ = system.evaluate(x, voltage + dV, jacobian=False)
    scales = system.scales(voltage)
    return linear.solve(J, -(R1 - R0) / dV, 1.0 / scales, system.unknown_scales(voltage, x), rtol=rtol)


def block_norms(system, R, scales) -> dict:
    """Scaled ∞-norm of each block of a residual (diagnostics)."""
    r = np.abs(R / scales)
    ch, fl = system.charge, system.flow
    n, ne = ch.n, system.ne
    out = {"poisson": float(r[:n].max()), "charge": float(r[n:ne].max()) if ne > n else 0.0,
           "momentum": float(r[ne:ne + fl.n_u + fl.n_v].max()),
           "continuity": float(r[ne + fl.n_u + fl.n_v:ne + system.nf].max()), "closure": float(r[-1])}
    return out
