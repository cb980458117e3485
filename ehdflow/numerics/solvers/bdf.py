"""BDF time integration and time averages: the one home of implicit time stepping in ehdflow.

On a system of the ``system`` protocol (M ẋ + R(x) = 0 with ``system.mass()``
the diagonal of M; rows with M = 0 are algebraic and hold at every instant),
each step solves  M (3xⁿ⁺¹ − 4xⁿ + xⁿ⁻¹)/(2Δt) + R(xⁿ⁺¹) = 0  (the first step
is backward Euler) by Newton's method on the exact Jacobian J + (3/2Δt) M,
each linear system solved by GMRES preconditioned with LU factors kept
across iterations and steps (``linear.ReusedFactorisation``), refactorised
only when GMRES stalls. A step whose Newton iteration does not converge is
halved (up to six times). For the
coupled pair the algebraic rows (Poisson, continuity, the closure) hold at
every instant, so a blocked cell (closure Q = 0) carries no net flow at any
time. ``bdf2_coefficients`` gives the variable-step BDF2 weights that every
BDF2 in ehdflow uses (also the flow-only integrator of ``ehdflow.flow``).

``AdaptiveBDF2`` takes variable steps chosen from a local error estimate
(Milne's device on a quadratic predictor), so Δt follows the accuracy of the
solution, not a CFL limit. ``time_average`` runs it in windows of fixed length; after each window
``numerics.output_analysis`` finds the burn-in (MSER, at least ``burn_in`` windows) and the interval of
the mean at the stated confidence from batch means of whole windows; it stops when the half-width is at most
``rel_ci`` of |mean| (status ``converged``) — or when ``t_max`` is reached, with the status it has then
(``imprecise``, ``drifting``, ``too_short``), which is reported, not hidden.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
from scipy import stats

from ehdflow.errors import ConvergenceError
from ehdflow.numerics.output_analysis import estimate_mean
from ehdflow.numerics.solvers.newton import parameter_label, scaled_norm
from ehdflow.numerics.solvers.sparse import ReusedFactorisation

BINS_PER_WINDOW = 5   # bins a window of a time average is cut into for its burn-in and batches (MSER-5: a window)


@dataclass(eq=False)
class TimeHistory:
    """Samples of a run: times [s], the observed quantity per step, Newton iterations, factorisations
    and (adaptive runs) rejected step attempts."""

    times: list = field(default_factory=list)
    values: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    factorisations: int = 0
    wall_time: float = 0.0
    rejected: int = 0


def bdf2_coefficients(h: float, h_prev: float | None):
    """(c, a₁, a₂) of the variable-step BDF2 step of length ``h`` after one of ``h_prev`` [s]:
    ẋₙ₊₁ ≈ c xₙ₊₁ − (a₁ xₙ − a₂ xₙ₋₁)/h, with ω = h/hₙ₋₁, c = (1+2ω)/((1+ω)h), a₁ = 1+ω,
    a₂ = ω²/(1+ω) (ω = 1: 3/(2h), 2, ½). ``h_prev`` None: backward Euler (1/h, 1, 0)."""
    if h_prev is None:
        return 1.0 / h, 1.0, 0.0
    w = h / h_prev
    return (1 + 2 * w) / ((1 + w) * h), 1 + w, w * w / (1 + w)


def _implicit_solve(system, voltage, xn, coef, rhs_mass, mass, scales, lin, tol, max_iter):
    """Newton on  coef·M x − rhs_mass + R(x) = 0  from ``xn``: (x, scaled residual, iterations, converged)."""
    for it in range(1, max_iter + 1):
        R, _ = system.evaluate(xn, voltage, jacobian=False)
        R = R + coef * mass * xn - rhs_mass
        r = scaled_norm(R, scales)
        if r <= tol:
            return xn, r, it, True
        _, J = system.evaluate(xn, voltage)          # the Jacobian only when another iteration follows
        xn = xn + lin.solve((J + sp.diags(coef * mass)).tocsc(), -R, 1.0 / scales,
                            system.unknown_scales(voltage, xn), rtol=max(min(1e-1, r), 0.3 * tol / r))
    return xn, r, max_iter, False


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
    nonneg = system.nonnegative
    x_old, x = (None if x_prev is None else np.array(x_prev, float)), np.array(x0, float)
    t_start = hist.times[-1] if hist.times else 0.0
    for step in range(1, n_steps + 1):
        if x_old is None:
            coef, rhs_mass = 1.0 / dt, mass * x / dt
            xn = x.copy()
        else:
            coef, rhs_mass = 1.5 / dt, mass * (2.0 * x - 0.5 * x_old) / dt
            xn = 2.0 * x - x_old                      # linear extrapolation as the predictor
        xn[nonneg] = np.maximum(xn[nonneg], 0.0)
        xn, r, it, ok = _implicit_solve(system, voltage, xn, coef, rhs_mass, mass, scales, lin, tol, max_iter)
        if not ok:
            if depth < 6:                       # halve the step: two half steps from x, then continue
                xn, _, _ = bdf2(system, voltage, x, dt / 2, 2, lambda y: 0.0, tol=tol, max_iter=max_iter,
                                solver=solver, depth=depth + 1, linear=lin)
            else:
                raise ConvergenceError(f"BDF2 step {step} (t = {t_start + step * dt:.4g} s) at "
                                       f"{parameter_label(system, voltage)}, after halving the time step six times",
                                       [r], tol, state=x,
                                       hint=getattr(system, "time_step_hint", None))
        x_old, x = x, xn
        hist.times.append(t_start + step * dt)
        hist.values.append(float(observe(x)))
        hist.iterations.append(it)
    if depth == 0:
        hist.factorisations += lin.factorisations - f0
    hist.wall_time += time.perf_counter() - t0
    return x, x_old, hist


def _extrapolate(ts, xs, t):
    """The polynomial through the points (ts[i], xs[i]) (one to three of them) evaluated at ``t``."""
    out = np.zeros_like(xs[-1])
    for i, (ti, xi) in enumerate(zip(ts, xs)):
        w = 1.0
        for j, tj in enumerate(ts):
            if j != i:
                w *= (t - tj) / (ti - tj)
        out += w * xi
    return out


class AdaptiveBDF2:
    """Variable-step BDF2 on  M ẋ + R(x) = 0, the step chosen from its local error.

    With h = tₙ₊₁ − tₙ and ω = h/hₙ₋₁ a step solves
    M [(1+2ω)/(1+ω) xₙ₊₁ − (1+ω) xₙ + ω²/(1+ω) xₙ₋₁]/h + R(xₙ₊₁) = 0 by Newton from the
    quadratic extrapolation x_p of the last three states. Milne's device gives the local error
    e ≈ E_c/(E_c + E_p)·(xₙ₊₁ − x_p), with E_c = h(h + hₙ₋₁)²/(2h + hₙ₋₁) and
    E_p = (h + hₙ₋₁)(h + hₙ₋₁ + hₙ₋₂) (the error constants of the corrector and the predictor,
    2/11 at a constant step). Its weighted RMS over the unknowns with a time derivative,
    ‖e / (rtol·s)‖ with s the unknown scales of ``system.unknown_scales``, must be ≤ 1: a step
    above is repeated with a smaller h, and the next h is 0.9·‖·‖^(−1/3) times this one (within
    0.2–2×) and at most ``dt_max``. The first step is backward Euler, the second BDF2 with a linear
    predictor; both are accepted without an error estimate (there is no third point yet).
    """

    def __init__(self, system, voltage, x0, dt, dt_max, rtol=1e-3, tol=1e-8, max_iter=12, solver="superlu",
                 linear=None):
        self.system, self.voltage = system, voltage
        self.dt, self.dt_max, self.rtol, self.tol, self.max_iter = float(dt), float(dt_max), rtol, tol, max_iter
        self.lin = ReusedFactorisation(solver) if linear is None else linear
        self.mass = system.mass()
        self.dynamic = self.mass > 0
        self.scales = system.scales(voltage)
        self.t = 0.0
        self.ts, self.xs = [0.0], [np.array(x0, float)]     # the last three accepted (t, x)
        self.rejected = 0

    @property
    def x(self):
        return self.xs[-1]

    def _error(self, x, xp, h):
        ts = self.ts
        h1 = ts[-1] - ts[-2]
        h2 = ts[-2] - ts[-3]
        ec = h * (h + h1) ** 2 / (2 * h + h1)
        ep = (h + h1) * (h + h1 + h2)
        w = self.rtol * self.system.unknown_scales(self.voltage, x)
        d = (ec / (ec + ep)) * (x - xp)
        return float(np.sqrt(np.mean((d[self.dynamic] / w[self.dynamic]) ** 2)))

    def step(self, t_end):
        """One accepted step towards ``t_end`` [s], never past it (the last two before it equal rather than
        one sliver): (t, x, Newton iterations)."""
        sysm, m, nonneg = self.system, self.mass, self.system.nonnegative
        for attempt in range(40):
            h, rest = min(self.dt, self.dt_max), t_end - self.t
            if h >= rest:
                h = rest
            elif h > 0.5 * rest:                 # two equal steps to t_end rather than a sliver at the end
                h = 0.5 * rest
            tn, xn_1 = self.ts[-1], self.xs[-1]
            if len(self.ts) == 1:
                coef, rhs = 1.0 / h, m * xn_1 / h
                xp = xn_1.copy()
            else:
                coef, a1, a2 = bdf2_coefficients(h, tn - self.ts[-2])
                rhs = m * (a1 * xn_1 - a2 * self.xs[-2]) / h
                xp = _extrapolate(self.ts, self.xs, tn + h)
            start = xp.copy()                     # Newton starts from non-negative densities; the error
            start[nonneg] = np.maximum(start[nonneg], 0.0)   # estimate uses the predictor itself
            x, r, it, ok = _implicit_solve(sysm, self.voltage, start, coef, rhs, m, self.scales, self.lin,
                                           self.tol, self.max_iter)
            if not ok:
                self.dt = 0.5 * h
                self.rejected += 1
                continue
            err = self._error(x, xp, h) if len(self.ts) == 3 else 0.0
            if not err <= 1.0:                    # (a NaN estimate is a rejection too)
                self.dt = h * (max(0.2, 0.9 * err ** (-1.0 / 3.0)) if np.isfinite(err) else 0.2)
                self.rejected += 1
                continue
            checked = len(self.ts) == 3
            self.t = tn + h
            self.ts, self.xs = (self.ts + [self.t])[-3:], (self.xs + [x])[-3:]
            proposal = self.dt
            if checked:
                self.dt = h * (2.0 if err == 0.0 else min(2.0, max(0.5, 0.9 * err ** (-1.0 / 3.0))))
                if h < proposal:               # a step cut short to land on t_end: keep the step it was cut from
                    self.dt = max(self.dt, proposal)
            return self.t, x, it
        at = parameter_label(self.system, self.voltage)
        raise ConvergenceError(f"BDF2 at t = {self.t:.4g} s, {at}: 40 step attempts rejected (last step {h:.3g} s)",
                               [r], self.tol, state=self.x,
                               hint=getattr(self.system, "time_step_hint", None))

    def advance(self, t_end, observe, history):
        """Steps until ``t_end`` [s], each recorded in ``history`` (times, ``observe(x)``, iterations)."""
        t0 = time.perf_counter()
        f0 = self.lin.factorisations
        while self.t < t_end * (1 - 1e-12):
            t, x, it = self.step(t_end)
            history.times.append(t)
            history.values.append(float(observe(x)))
            history.iterations.append(it)
        history.factorisations += self.lin.factorisations - f0
        history.wall_time += time.perf_counter() - t0
        return self.x


@dataclass(frozen=True)
class TimeAverage:
    """Mean and RMS fluctuation of a quantity over [t_start, t_end] [s] (after its burn-in), the half-width of
    the mean's interval at ``confidence`` (``ci``) and at 95 % (``ci95``, from the same batch means) and the
    status of the estimate (``numerics.output_analysis``: converged, imprecise, drifting, too_short)."""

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
    ci: float = float("nan")
    confidence: float = 0.95
    status: str = ""
    burn_in_s: float = 0.0
    effective_samples: float = float("nan")
    batches: int = 0
    rel_target: float = float("nan")
    #: "batch_means" (a confidence interval) or "range" (a deterministic bound; ``output_analysis``); an
    #: ensemble's "pooled_batch_means" or "between_trajectories" (``output_analysis.pool_estimates``)
    interval_method: str = "batch_means"
    #: independent trajectories pooled (``numerics.solvers.ensemble``), their means, and the p-value that
    #: they share one mean (Welch's test; nan for one trajectory)
    trajectories: int = 1
    trajectory_means: tuple = ()
    consistency_p: float = float("nan")

    def as_dict(self, name: str) -> dict:
        return {f"{name}_mean": self.mean, f"{name}_rms": self.rms, f"{name}_ci95": self.ci95,
                f"{name}_ci": self.ci, "average_confidence": self.confidence,
                "average_window_s": [self.t_start, self.t_end], "average_windows": self.windows,
                "average_converged": self.converged, "average_status": self.status,
                "average_burn_in_s": self.burn_in_s, "average_effective_samples": self.effective_samples,
                "average_batches": self.batches, "average_rel_target": self.rel_target,
                "average_interval_method": self.interval_method, "average_trajectories": self.trajectories,
                "average_trajectory_means": list(self.trajectory_means),
                "average_consistency_p": self.consistency_p}


def batch_interval(window_means, confidence: float = 0.95) -> float:
    """Half-width at ``confidence`` of the mean of independent window means (Student t)."""
    w = np.asarray(window_means, float)
    if w.size < 2:
        return float("inf")
    return float(stats.t.ppf(0.5 + confidence / 2.0, w.size - 1) * np.std(w, ddof=1) / np.sqrt(w.size))


def window_bins(times, values, bins: int) -> np.ndarray:
    """Means over ``bins`` equal parts of [times[0], times[-1]] [s] of the signal that holds ``values[i]`` over
    the step (times[i], times[i+1]] that ends at it (``values`` one shorter than ``times``): their mean is the
    step-weighted window mean Σ hᵢ fᵢ / Σ hᵢ."""
    t = np.asarray(times, float)
    F = np.concatenate([[0.0], np.cumsum(np.diff(t) * np.asarray(values, float))])   # ∫ f, piecewise linear
    edges = np.linspace(t[0], t[-1], bins + 1)
    return np.diff(np.interp(edges, t, F)) / np.diff(edges)


def time_average(system, voltage, x0, observe, dt, window, burn_in=2, min_windows=4, rel_ci=0.05, t_max=None,
                 solver="superlu", log=None, extras=None, dt_max=None, rtol_time=1e-3, confidence=0.95,
                 bins=BINS_PER_WINDOW):
    """Integrate from ``x0`` and average ``observe`` over whole windows of length ``window`` [s].

    The integrator is ``AdaptiveBDF2`` from the step ``dt`` [s], its local error held to
    ``rtol_time`` of the unknown scales, its step at most ``dt_max`` (default window/16; the pump
    curve passes period/24 of its fastest growing mode, so that BDF2 neither damps an oscillation
    out nor steps over it). Each sample weighs by
    the step that ends at it (Σ hᵢ fᵢ / Σ hᵢ over a window): at a constant step the plain mean.

    After every window the means of ``bins`` equal parts of every window so far go to
    ``output_analysis.estimate_mean`` (burn-in by MSER over whole windows, at least ``burn_in`` windows;
    batches of whole windows; the interval at ``confidence``); the run stops when the estimate is
    ``converged`` (half-width ≤ ``rel_ci``·|mean|) after at least ``min_windows`` averaged windows at two
    checks in a row (one alone is too often a window whose batch means happen to scatter little), or at
    ``t_max`` (default ``burn_in`` + 40 windows) with the status it has then (imprecise, drifting,
    too_short: reported, never called converged). ``extras(x) -> dict`` of floats, if given, is evaluated
    after every step and averaged over the windows the mean is taken over (``TimeAverage.extras``)."""
    dt_max = window / 16.0 if dt_max is None else dt_max
    samples = []                                     # extras per window
    if extras is not None:
        inner = observe

        def observe(y):
            samples[-1].append(extras(y))
            return inner(y)

    t_max = (burn_in + 40) * window if t_max is None else t_max
    run = AdaptiveBDF2(system, voltage, x0, min(dt, dt_max), dt_max, rtol=rtol_time, solver=solver)
    hist = TimeHistory()
    wins, parts = [], []                              # per window: (values, steps); its bin means
    k, was_ok = 0, False
    while True:
        first = len(hist.times)
        samples.append([])
        run.advance((k + 1) * window, observe, hist)
        k += 1
        t = np.asarray([hist.times[first - 1] if first else 0.0] + hist.times[first:])
        v = np.asarray(hist.values[first:])
        wins.append((v, np.diff(t)))
        parts.append(window_bins(t, v, bins))
        if k <= burn_in:
            continue
        est = estimate_mean(np.concatenate(parts), confidence=confidence, rel_target=rel_ci, unit=bins,
                            mser_batch=bins, min_truncation=burn_in * bins)
        used = max(est.used // bins, 1)
        if log:
            log(f"      t = {hist.times[-1]:.3g} s: mean {est.mean:.5g} ± {est.half_width:.2g} "
                f"({100 * confidence:g} %, {est.status}, burn-in {k - used} windows, {len(hist.times)} steps)")
        ok = est.converged and used >= min_windows
        done, was_ok = ok and was_ok, ok                  # two checks in a row: not a lucky low variance
        if est.converged and used < min_windows:
            est = replace(est, status="too_short")
        if done or hist.times[-1] >= t_max:
            kept = wins[-used:]
            allv, allh = np.concatenate([w[0] for w in kept]), np.concatenate([w[1] for w in kept])
            mean = est.mean if np.isfinite(est.mean) else float(np.average(allv, weights=allh))
            rms = float(np.sqrt(np.average((allv - np.average(allv, weights=allh)) ** 2, weights=allh)))
            ext = {}
            kept_s = [d for win in samples[-used:] for d in win]
            if kept_s:
                ext = {key: float(np.average([d[key] for d in kept_s], weights=allh)) for key in kept_s[0]}
            hist.rejected = run.rejected
            status = est.status                       # at t_max: the last check's, a look at a fixed time
            return TimeAverage(mean, rms, est.half_width_95, hist.times[-1] - used * window, hist.times[-1],
                               used, bool(est.converged), len(hist.times), hist.factorisations, ext, est.half_width,
                               confidence, status, (k - used) * window, est.effective_samples, est.batches,
                               rel_ci, est.method), run.x, hist
