"""The variable-step BDF2 of ``numerics.solvers.bdf`` on systems with known solutions.

Small stand-ins for ``CoupledSystem`` (the same interface: ``evaluate``, ``mass``, ``scales``,
``unknown_scales``, ``nonnegative``: the solver protocol), a differential-algebraic one among them, so that the
integrator's formula, its error estimate, its step control and the time-weighted averages are
checked against exact solutions.
"""


import numpy as np
import pytest
import scipy.sparse as sp

from ehdflow.numerics.solvers.bdf import AdaptiveBDF2, TimeHistory, time_average


class Linear:
    """M ẋ + A x + c = 0 with a diagonal 0/1 mass (rows of zero mass are algebraic)."""

    def __init__(self, A, mass, c=None):
        self.A = sp.csc_matrix(np.asarray(A, float))
        self.m = np.asarray(mass, float)
        self.c = np.zeros(self.m.size) if c is None else np.asarray(c, float)
        self.nonnegative = slice(0, 0)            # no unknown clipped (the solver protocol, numerics/solvers/system.py)

    def evaluate(self, x, voltage, jacobian=True):
        return self.A @ x + self.c, (self.A if jacobian else None)

    def mass(self):
        return self.m

    def scales(self, voltage):
        return np.ones(self.m.size)

    def unknown_scales(self, voltage, x):
        return np.ones(self.m.size)


def polynomial_system():
    """ẋ₁ = 1, ẋ₂ = 2x₁, ẋ₃ = 3x₂ and the algebraic z = x₃: from 0, x = (t, t², t³) and z = t³."""
    A = [[0, 0, 0, 0], [-2, 0, 0, 0], [0, -3, 0, 0], [0, 0, -1, 1]]
    return Linear(A, [1, 1, 1, 0], c=[-1, 0, 0, 0])


def exact_polynomial(t):
    return np.array([t, t * t, t ** 3, t ** 3])


def test_variable_step_bdf2_is_exact_for_quadratics_and_its_error_estimate_is_exact_for_cubics():
    """From an exact history at unequal steps, one step at yet another step: x₁ = t and x₂ = t² come out
    exact (BDF2 is second order at any step ratio), and the local error of x₃ = t³ is exactly the
    Milne estimate E_c/(E_c + E_p)·(x − x_p) (y'''' = 0, so the error constants are the whole error)."""
    sysm = polynomial_system()
    rng = np.random.default_rng(1)
    for _ in range(5):
        t = np.cumsum(rng.uniform(0.05, 0.3, size=3))
        h = rng.uniform(0.05, 0.5)
        run = AdaptiveBDF2(sysm, 0.0, exact_polynomial(t[0]), dt=h, dt_max=1.0, rtol=1e9, tol=1e-13)
        run.ts, run.xs = list(t), [exact_polynomial(s) for s in t]
        xp = np.array([np.polyval(np.polyfit(t, [exact_polynomial(s)[i] for s in t], 2), t[-1] + h)
                       for i in range(4)])
        _, x, _ = run.step(t_end=10.0)
        exact = exact_polynomial(t[-1] + h)
        assert x[:2] == pytest.approx(exact[:2], rel=1e-10, abs=1e-12)
        assert x[3] == pytest.approx(x[2], rel=1e-12)               # the algebraic row holds at the step
        h1, h2 = t[-1] - t[-2], t[-2] - t[-3]
        ec = h * (h + h1) ** 2 / (2 * h + h1)
        ep = (h + h1) * (h + h1 + h2)
        assert exact[2] - x[2] == pytest.approx(-ec / (ec + ep) * (x[2] - xp[2]), rel=1e-8)
        # the integrator's own estimate (weighted RMS over the three differential unknowns, of which only
        # x₃ errs), from the history before the step, is that local error
        est = AdaptiveBDF2(sysm, 0.0, exact_polynomial(t[0]), dt=h, dt_max=1.0, rtol=1.0)
        est.ts, est.xs = list(t), [exact_polynomial(s) for s in t]
        assert est._error(x, xp, h) * np.sqrt(3) == pytest.approx(abs(exact[2] - x[2]), rel=1e-8)


def test_next_step_follows_the_error_estimate():
    """After an accepted step with estimate ‖e‖ the next step is 0.9·‖e‖^(−1/3) times it: the tolerance
    chosen so that ‖e‖ = 0.5 gives 1.134 h; ‖e‖ = 1e-6 gives the cap 2 h; ‖e‖ = 1.5 rejects the step and
    retries at 0.9·1.5^(−1/3) = 0.786 h."""
    sysm = polynomial_system()
    t = np.array([0.1, 0.25, 0.35])
    h = 0.2

    def run(rtol):
        r = AdaptiveBDF2(sysm, 0.0, exact_polynomial(t[0]), dt=h, dt_max=10.0, rtol=rtol, tol=1e-12)
        r.ts, r.xs = list(t), [exact_polynomial(s) for s in t]
        return r

    probe = run(1.0)
    _, x, _ = probe.step(t_end=10.0)
    xp = np.array([np.polyval(np.polyfit(t, [exact_polynomial(s)[i] for s in t], 2), t[-1] + h) for i in range(4)])
    e1 = AdaptiveBDF2(sysm, 0.0, x, dt=h, dt_max=10.0, rtol=1.0)
    e1.ts, e1.xs = list(t), [exact_polynomial(s) for s in t]
    raw = e1._error(x, xp, h)                            # ‖e‖ at rtol = 1
    for target, factor in [(0.5, 0.9 * 0.5 ** (-1 / 3)), (1e-6, 2.0)]:
        r = run(raw / target)
        r.step(t_end=10.0)
        assert r.t == pytest.approx(t[-1] + h) and r.rejected == 0
        assert r.dt == pytest.approx(factor * h, rel=1e-9)
    r = run(raw / 1.5)
    r.step(t_end=10.0)
    assert r.rejected == 1
    assert r.t - t[-1] == pytest.approx(0.9 * 1.5 ** (-1 / 3) * h, rel=1e-9)


def oscillator(omega=2 * np.pi, zeta=0.05):
    """ẍ + 2ζωẋ + ω²x = 0 as (x, v), with the algebraic copy z = x."""
    A = [[0, -1, 0], [omega ** 2, 2 * zeta * omega, 0], [-1, 0, 1]]
    return Linear(A, [1, 1, 0])


def oscillator_exact(t, omega=2 * np.pi, zeta=0.05):
    wd = omega * np.sqrt(1 - zeta ** 2)
    e = np.exp(-zeta * omega * t)
    x = e * (np.cos(wd * t) + zeta * omega / wd * np.sin(wd * t))
    return x


def _global_error(rtol):
    sysm = oscillator()
    run = AdaptiveBDF2(sysm, 0.0, np.array([1.0, 0.0, 1.0]), dt=1e-4, dt_max=1.0, rtol=rtol, tol=1e-10)
    hist = TimeHistory()
    run.advance(3.0, lambda y: y[0], hist)
    err = np.max(np.abs(np.asarray(hist.values) - oscillator_exact(np.asarray(hist.times))))
    return err, len(hist.times)


def test_step_control_meets_its_tolerance_with_the_order_of_bdf2():
    """Three periods of a damped oscillator: the largest error over the run stays below the sum of the
    local tolerances (N steps × rtol; measured 0.3–0.34 of it), and tightening the tolerance 10× costs
    10^(1/3) ≈ 2.15× the steps (local error ∝ h³) and cuts the global error by 10^(2/3) ≈ 4.6 (global
    error ∝ h²): observed 2.13 and 4.6, asserted within 15 %."""
    (e1, n1), (e2, n2) = _global_error(1e-4), _global_error(1e-5)
    assert e1 < n1 * 1e-4 and e2 < n2 * 1e-5
    assert n2 / n1 == pytest.approx(10 ** (1 / 3), rel=0.15)
    assert e1 / e2 == pytest.approx(10 ** (2 / 3), rel=0.15)


def test_advance_lands_on_the_window_end_and_a_rejected_step_is_repeated():
    sysm = oscillator()
    run = AdaptiveBDF2(sysm, 0.0, np.array([1.0, 0.0, 1.0]), dt=0.3, dt_max=0.3, rtol=1e-6, tol=1e-10)
    hist = TimeHistory()
    run.advance(0.75, lambda y: y[0], hist)
    assert hist.times[-1] == pytest.approx(0.75, abs=1e-14)
    assert run.rejected > 0                              # 0.3 is far too long for 1e-6
    assert np.all(np.diff(hist.times) > 0)


def test_time_average_weighs_each_sample_by_its_step():
    """The mean of 1 + x over whole periods of a slowly damped oscillator is 1 up to the decay over the
    windows (1e-3 here); its RMS is that of the decaying cosine. A wrong weighting of the unequal steps
    (the first steps are 100× shorter) would show in the first window. The window means approach 1
    smoothly (no noise): MSER keeps the last half of the run, and their range bounds the mean (10 windows,
    the fewest the statistics take)."""
    omega = 2 * np.pi
    zeta = 1e-3
    sysm = oscillator(omega, zeta)
    avg, x, hist = time_average(sysm, 0.0, np.array([1.0, 0.0, 1.0]), lambda y: 1.0 + y[0], dt=1e-3, window=1.0,
                                burn_in=1, min_windows=4, rel_ci=1e-2, dt_max=1.0 / 64, rtol_time=1e-7)
    t = np.linspace(avg.t_start, avg.t_end, 200001)
    exact = 1.0 + oscillator_exact(t, omega, zeta)
    assert avg.converged and avg.windows == 10 and avg.status == "converged" and avg.interval_method == "range"
    assert avg.mean == pytest.approx(np.mean(exact), abs=2e-4)
    assert avg.rms == pytest.approx(np.std(exact), rel=2e-3)
    assert abs(avg.mean - 1.0) <= avg.ci95 + 2e-4
