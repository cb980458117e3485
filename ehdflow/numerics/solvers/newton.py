"""Globalised Newton methods: the one home of Newton iterations in ehdflow.

Each works on a system of the ``system`` protocol (or on plain residual and
Jacobian callables), solves its linear systems through ``sparse``, and raises
``ConvergenceError`` with its residual history when it fails. Four strategies,
each kept where it is measured to work (their numbers are the regression
references of the physics above):

- ``newton_steady``: Newton globalised by pseudo-transient continuation
  with switched evolution relaxation; linear systems by GMRES on reused LU
  factors (``sparse.ReusedFactorisation``); converged on the scaled residual
  or its round-off floor. The monolithic coupled pair (``ehdflow.coupled``).
- ``newton_pseudo_transient``: pseudo-transient continuation with a fresh LU
  each step, converged on the Newton step. The space-charge system without
  flow (``ehdflow.electric.charge``).
- ``newton_damped``: damped Newton with a backtracking line search and chord
  steps on kept LU factors. Steady incompressible flow (``ehdflow.flow``).
- ``newton_plain``: full Newton steps on a fresh LU each iteration, converged
  on the step. Backward-Euler steps.

``newton_steady``: each step solves (J + M/Δτ) δx = −R with M the system's
pseudo-time mass diagonal (``system.pseudo_mass``: a pseudo-density on the
velocity rows when the flow is Stokes). Δτ starts at ``dtau0`` times the
system's time scale (``system.time_scale``, the ion transit time d²/(KV)) and
follows the residual (switched evolution relaxation: Δτ ← Δτ · r_old/r_new,
bounded); once the scaled residual is below ``newton_switch`` the mass term is
dropped and the iteration is plain Newton, which converges quadratically. The
linear systems are solved by GMRES preconditioned with an earlier step's LU
factors (``sparse.ReusedFactorisation``), so most steps cost no
factorisation. A step whose residual is not finite or grows more than
``growth_limit`` times is refused and retried with Δτ/10. The unknowns of
``system.nonnegative`` (densities) are clipped at zero. The scaled residual
(``system.scales``) is the convergence measure: every block in units of its
own forcing.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ehdflow.errors import ConvergenceError
from ehdflow.numerics.solvers.sparse import ReusedFactorisation, lu


@dataclass(eq=False)
class NewtonInfo:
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

def parameter_label(system, p) -> str:
    """How an error names the parameter value ``p`` of ``system`` (its ``parameter_label``, else p = …)."""
    label = getattr(system, "parameter_label", None)
    return label(p) if label is not None else f"p = {p:.6g}"


def newton_steady(system, voltage, x0, tol=1e-9, max_iter=60, dtau0=1.0, newton_switch=1e-4,
                  growth_limit=10.0, solver="auto", what="coupled Newton", info=None, debug=False,
                  start="pseudo", linear=None, fail_fast=False, hint=None):
    """Steady state of ``system`` (a ``system.SteadySystem``) at the parameter ``voltage`` from ``x0``;
    returns (x, NewtonInfo). ``hint`` (what to try) goes into the ``ConvergenceError`` of a failure.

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
    info = NewtonInfo() if info is None else info
    lin = ReusedFactorisation(solver) if linear is None else linear
    f0, tf0, k0 = lin.factorisations, lin.factor_time, lin.krylov_iterations
    tt = system.time_scale(voltage)
    mass = system.pseudo_mass(voltage)
    scales = system.scales(voltage)
    x = system.project(x0)
    nonneg = system.nonnegative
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
            raise ConvergenceError(f"{what} at {parameter_label(system, voltage)} (singular Jacobian: {exc})",
                                   info.residuals, tol, state=x) from None
        info.iterations = it
        lam = 1.0
        for _ in range(1 if pseudo else 4):
            xn = x + lam * dx
            xn[nonneg] = np.maximum(xn[nonneg], 0.0)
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
                  {k: f"{v:.1e}" for k, v in system.block_norms(Rn, scales).items()}
                  if hasattr(system, "block_norms") else "")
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
    raise ConvergenceError(f"{what} at {parameter_label(system, voltage)}", info.residuals, tol, state=x, hint=hint)


@dataclass(eq=False)
class StepInfo:
    """Iterations, scaled residual per step, step size per step (inf: a refused step) and wall time [s]."""

    iterations: int = 0
    residuals: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    wall_time: float = 0.0


def newton_pseudo_transient(evaluate, residual_norm, step_size, x0, mass, time_scale: float, nonnegative,
                            tol=1e-8, max_iter=60, dtau0=0.1, line_search=None, what="Newton"):
    """Newton with pseudo-transient continuation and a fresh LU each step; returns (x, StepInfo).

    ``evaluate(x) -> (R, J)``; ``residual_norm(R)`` the scaled ∞-norm; ``step_size(x, xn, dx)`` the
    relative size of the step x → xn. Each step solves (J + M/Δτ) δx = −R with ``mass`` M (diagonal),
    Δτ starting at ``dtau0 · time_scale``; ``nonnegative`` unknowns are clipped at zero and
    ``line_search(x, dx, R, xn) -> xn`` (optional) may shorten the step. A residual that is not finite
    or grows over 1e3 times (and above 1e-6) is refused and Δτ divided by 10; otherwise Δτ grows by
    r_old/r_new (within 0.5–100×) and jumps to plain Newton once the residual is below 1e-3.
    Converged when a plain Newton step is at most ``tol``."""
    t0 = time.perf_counter()
    x = np.array(x0, dtype=float)
    tt = time_scale
    dtau = dtau0 * tt
    info = StepInfo()
    R, J = evaluate(x)
    r = residual_norm(R)
    info.residuals.append(r)
    for it in range(1, max_iter + 1):
        pseudo = dtau < 1e12 * tt
        M = J + sp.diags(mass / dtau) if pseudo else J
        try:
            dx = lu(M).solve(-R)
        except RuntimeError:
            raise ConvergenceError(what + " (singular Jacobian)", info.residuals, tol, state=x) from None
        xn = x + dx
        xn[nonnegative] = np.maximum(xn[nonnegative], 0.0)
        if line_search is not None:
            xn = line_search(x, dx, R, xn)
        Rn, Jn = evaluate(xn)
        rn = residual_norm(Rn)
        if not np.isfinite(rn) or (rn > 1e3 * r and rn > 1e-6):
            dtau *= 0.1                       # too bold: retreat in pseudo-time
            info.residuals.append(rn)
            info.steps.append(np.inf)
            if dtau < 1e-8 * tt:
                break
            continue
        step = step_size(x, xn, dx)
        x, R, J = xn, Rn, Jn
        info.residuals.append(rn)
        info.steps.append(step)
        info.iterations = it
        if step <= tol and not pseudo:
            info.wall_time = time.perf_counter() - t0
            return x, info
        dtau = dtau * min(100.0, max(0.5, r / max(rn, 1e-300)))
        if rn < 1e-3:
            dtau = max(dtau, 1e13 * tt)        # close: pure Newton
        r = rn
    info.wall_time = time.perf_counter() - t0
    raise ConvergenceError(what, info.residuals, tol, state=x)


def newton_plain(evaluate, step_size, x0, tol=1e-10, max_iter=30, what="Newton", residual_norm=None, factor=lu):
    """Full Newton steps x ← x − J⁻¹R on a fresh factorisation each iteration; returns (x, StepInfo).

    ``evaluate(x) -> (R, J)``; converged when ``step_size(x, dx) <= tol`` (x after the step);
    ``residual_norm(R)``, if given, is recorded per iteration; ``factor(J)`` factorises (``sparse.lu``)."""
    x = np.array(x0, dtype=float)
    info = StepInfo()
    for it in range(1, max_iter + 1):
        R, J = evaluate(x)
        if residual_norm is not None:
            info.residuals.append(residual_norm(R))
        dx = factor(J).solve(-R)
        x = x + dx
        step = step_size(x, dx)
        info.steps.append(step)
        info.iterations = it
        if step <= tol:
            return x, info
    raise ConvergenceError(what, info.steps, tol, state=x)


def newton_damped(residual, jacobian, norm, x0, tol, max_iter, history=None, chord_ratio: float = 0.05,
                  stall_after: int = 4):
    """Damped Newton from ``x0`` with chord steps; returns (x, history, converged).

    ``residual(x)`` and ``jacobian(x)`` give R and J, ``norm(R)`` the normalised residual norm. Once a
    Newton step has contracted the residual by ``chord_ratio`` or better, the LU factors are reused
    (chord steps) while each such step still gains a factor of 5; otherwise the Jacobian is refreshed.
    A Newton step is backtracked (up to 8 halvings) until the residual falls. ``max_iter`` counts LU
    factorisations; the attempt is abandoned early when after ``stall_after`` factorisations the
    residual is still above 0.3 of its starting value (the caller may then continue in a parameter)."""
    history = [] if history is None else history
    x = x0.copy()
    r = residual(x)
    rn = norm(r)
    start = len(history)
    history.append(rn)
    if rn <= tol:
        return x, history, True
    factors, chord = None, False
    n_fact = 0
    while True:
        if not chord:
            if n_fact >= max_iter or (n_fact >= stall_after and rn > 0.3 * history[start]):
                return x, history, False  # out of iterations, or stalling far from the solution
            factors = lu(jacobian(x))
            n_fact += 1
        dx = factors.solve(-r)
        step = 1.0
        for _ls in range(1 if chord else 8):
            xt = x + step * dx
            rt = residual(xt)
            rnt = norm(rt)
            if np.isfinite(rnt) and (rnt < (1.0 - 1e-4 * step) * rn if not chord else rnt < 0.2 * rn) \
                    or rnt <= tol:
                break
            step *= 0.5
        else:
            if chord:  # chord step not good enough: refresh the Jacobian at x
                chord = False
                continue
            return x, history, False
        ratio = rnt / rn
        x, r, rn = xt, rt, rnt
        history.append(rn)
        if rn <= tol:
            return x, history, True
        chord = ratio <= chord_ratio and step == 1.0 or (chord and ratio < 0.2)


@dataclass(eq=False)
class KeptFactors:
    """LU factors kept across Newton solves (the steps of a time integration): the factors, the key they
    were computed for (e.g. the BDF coefficient) and the number of factorisations."""

    factors: object = None
    key: float | None = None
    count: int = 0


def newton_chord(residual, jacobian, norm, x0, tol, max_iter, kept: KeptFactors, key: float, reference=None):
    """Newton x ← x − J⁻¹R on factors kept across calls; returns (x, history, converged).

    ``kept`` (a ``KeptFactors``) holds the factors of an earlier Jacobian: they are reused (chord
    steps) until ``key`` differs from theirs by more than 1e-12 relative, or a step reduces the
    residual by less than 10×, when ``jacobian(x)`` is factorised afresh. ``norm(R)`` is divided by
    ``reference(norm(R₀))`` (default: norm(R₀)) of the first residual; converged at ``tol``;
    ``max_iter`` steps at most."""
    x = x0
    history, ref = [], None
    for _ in range(max_iter + 1):
        r = residual(x)
        rn = norm(r)
        if ref is None:
            ref = rn if reference is None else reference(rn)
        history.append(rn / ref)
        if history[-1] <= tol:
            return x, history, True
        slow = len(history) >= 2 and history[-1] > 0.1 * history[-2]
        if kept.factors is None or abs(kept.key - key) > 1e-12 * key or slow:
            kept.factors, kept.key = lu(jacobian(x)), key
            kept.count += 1
        x = x - kept.factors.solve(r)
    return x, history, False
