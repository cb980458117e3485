"""Time-accurate BDF2 on the monolithic system, and time averages of an unsteady pump state.

Each step solves  M (3xⁿ⁺¹ − 4xⁿ + xⁿ⁻¹)/(2Δt) + R(xⁿ⁺¹) = 0  (the first step
is backward Euler) by Newton's method on the exact Jacobian J + (3/2Δt) M,
each linear system solved by GMRES preconditioned with LU factors kept
across iterations and steps (``linear.ReusedFactorisation``), refactorised
only when GMRES stalls. A step whose Newton iteration does not converge is
halved (up to six times). The
algebraic rows (Poisson, continuity, the closure) hold at every instant, so a
blocked cell (closure Q = 0) carries no net flow at any time.

``time_average`` integrates in windows of fixed length, discards the first
``burn_in`` windows (the transient), and stops when the half-width of the 95 %
confidence interval of the mean, from the window means (batch means, Student
t), is below ``rel_ci`` of |mean| — or when ``t_max`` is reached, which is
reported, not hidden.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy import stats

from ehdflow.coupled.linear import ReusedFactorisation
from ehdflow.coupled.newton import scaled_norm
from ehdflow.errors import ConvergenceError


@dataclass(eq=False)
class TimeHistory:
    """Samples of a run: times [s], the observed quantity per step, Newton iterations, factorisations."""

    times: list = field(default_factory=list)
    values: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    factorisations: int = 0
    wall_time: float = 0.0


def bdf2(system, voltage, x0, dt, n_steps, observe, x_prev=None, tol=1e-8, max_iter=12, solver="superlu",
         history=None, depth=0, linear=None):
    """``n_steps`` BDF2 steps of size ``dt`` [s] from ``x0`` (and ``x_prev`` one step earlier, else BDF1 first).

    ``observe(x) -> float`` is recorded after every step. ``linear``: a ``ReusedFactorisation`` kept
    across steps (and calls). Returns (x, x_prev, TimeHistory).
    """
    t0 = time.perf_counter()
    hist = TimeHistory() if history is None else history
    lin = ReusedFactorisation(solver) if linear is None else linear
    f0 = lin.factorisations
    mass = system.mass()
    scales = system.scales(voltage)
    ch = system.charge
    n, ne = ch.n, system.ne
    x_old, x = (None if x_prev is None else np.array(x_prev, float)), np.array(x0, float)
    t_start = hist.times[-1] if hist.times else 0.0
    for step in range(1, n_steps + 1):
        if x_old is None:
            coef, rhs_mass = 1.0 / dt, mass * x / dt
            xn = x.copy()
        else:
            coef, rhs_mass = 1.5 / dt, mass * (2.0 * x - 0.5 * x_old) / dt
            xn = 2.0 * x - x_old                      # linear extrapolation as the predictor
        xn[n:ne] = np.maximum(xn[n:ne], 0.0)
        for it in range(1, max_iter + 1):
            R, _ = system.evaluate(xn, voltage, jacobian=False)
            R = R + coef * mass * xn - rhs_mass
            r = scaled_norm(R, scales)
            if r <= tol:
                break
            _, J = system.evaluate(xn, voltage)          # the Jacobian only when another iteration follows
            xn = xn + lin.solve((J + sp.diags(coef * mass)).tocsc(), -R, 1.0 / scales,
                                system.unknown_scales(voltage, xn), rtol=max(min(1e-1, r), 0.3 * tol / r))
        else:
            if depth < 6:                       # halve the step: two half steps from x, then continue
                xn, _, _ = bdf2(system, voltage, x, dt / 2, 2, lambda y: 0.0, tol=tol, max_iter=max_iter,
                                solver=solver, depth=depth + 1, linear=lin)
            else:
                raise ConvergenceError(f"BDF2 step {step} (t = {t_start + step * dt:.4g} s) at "
                                       f"{voltage / 1e3:.4g} kV, after halving the time step six times",
                                       [r], tol, state=x,
                                       hint="a finer grid ([grid] h_min_mm, h_max_mm), or a lower voltage")
        x_old, x = x, xn
        hist.times.append(t_start + step * dt)
        hist.values.append(float(observe(x)))
        hist.iterations.append(it)
    if depth == 0:
        hist.factorisations += lin.factorisations - f0
    hist.wall_time += time.perf_counter() - t0
    return x, x_old, hist


@dataclass(frozen=True)
class TimeAverage:
    """Mean, RMS fluctuation and 95 % confidence half-width of a quantity over [t_start, t_end] [s]."""

    mean: float
    rms: float
    ci95: float
    t_start: float
    t_end: float
    windows: int
    converged: bool
    steps: int
    factorisations: int
    #: means over the same windows of each entry of ``time_average``'s ``extras(x)`` (e.g. the power terms)
    extras: dict = field(default_factory=dict)

    def as_dict(self, name: str) -> dict:
        return {f"{name}_mean": self.mean, f"{name}_rms": self.rms, f"{name}_ci95": self.ci95,
                "average_window_s": [self.t_start, self.t_end], "average_windows": self.windows,
                "average_converged": self.converged}


def batch_interval(window_means) -> float:
    """95 % half-width of the mean of independent window means (Student t)."""
    w = np.asarray(window_means, float)
    if w.size < 2:
        return float("inf")
    return float(stats.t.ppf(0.975, w.size - 1) * np.std(w, ddof=1) / np.sqrt(w.size))


def time_average(system, voltage, x0, observe, dt, window, burn_in=2, min_windows=4, rel_ci=0.02, t_max=None,
                 solver="superlu", log=None, extras=None):
    """Integrate from ``x0`` and average ``observe`` over whole windows of length ``window`` [s].

    ``extras(x) -> dict`` of floats, if given, is evaluated after every step of the averaged windows
    (not the burn-in) and averaged over them (``TimeAverage.extras``)."""
    steps = max(2, int(round(window / dt)))
    samples = []
    if extras is not None:
        inner = observe

        def observe(y):
            if k >= burn_in:                  # the windows that are averaged (burn-in samples would be dropped)
                samples.append(extras(y))
            return inner(y)

    t_max = (burn_in + 40) * window if t_max is None else t_max
    x, x_prev, hist = np.array(x0, float), None, TimeHistory()
    lin = ReusedFactorisation(solver)
    means, rms_acc = [], []
    k = 0
    while True:
        x, x_prev, hist = bdf2(system, voltage, x, dt, steps, observe, x_prev=x_prev, solver=solver, history=hist,
                                linear=lin)
        k += 1
        if k <= burn_in:
            continue
        seg = np.asarray(hist.values[-steps:])
        means.append(float(seg.mean()))
        rms_acc.append(seg)
        mean = float(np.mean(means))
        ci = batch_interval(means)
        if log:
            log(f"      t = {hist.times[-1]:.3g} s: mean {mean:.5g} ± {ci:.2g}")
        done = len(means) >= min_windows and ci <= rel_ci * abs(mean)
        if done or hist.times[-1] >= t_max:
            allv = np.concatenate(rms_acc)
            kept = samples[-len(means) * steps:] if samples else []
            ext = {k: float(np.mean([d[k] for d in kept])) for k in kept[0]} if kept else {}
            return TimeAverage(mean, float(np.std(allv)), ci, hist.times[-1] - len(means) * window, hist.times[-1],
                               len(means), bool(done), len(hist.times), hist.factorisations, ext), x, hist
