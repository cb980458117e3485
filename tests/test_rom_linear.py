"""Small oscillations about the bottom against the linearised 2-DOF eigenfrequency."""

import math

import numpy as np
from scipy.linalg import eigh

from rom import RingModel, load_params, simulate


def free_model(**kw):
    base = dict(rolling_torque=0.0, breakaway_torque=0.0, ring_viscous=0.0,
                channel_damping=0.0, curve=None)
    base.update(kw)
    return RingModel.from_params(load_params(), **base)


def analytic_omega_free(m):
    """In (theta, psi): M' = [[I, a], [a, b]], K' = diag(0, m2 g r) -> one zero mode and
    omega^2 = m2 g r I / (I b - a^2), I = J1 + m1 R1^2 + m2 R1^2, a = m2 R1 r, b = m2 R2^2."""
    i_ring = m.ring_inertia_contact + m.slug_mass * m.outer_radius**2
    a = m.slug_mass * m.outer_radius * m.com_radius
    b = m.slug_mass * m.channel_radius**2
    k = m.slug_mass * m.gravity * m.com_radius
    return math.sqrt(k * i_ring / (i_ring * b - a * a))


def measured_period(t, x):
    s = np.sign(x)
    idx = np.nonzero(np.diff(s) > 0)[0]            # upward zero crossings
    tc = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    return np.mean(np.diff(tc)), len(tc)


def test_linear_eigenfrequency_matches_M_K_generalised_eigenproblem():
    m = free_model()
    w2 = eigh(m.stiffness_matrix(), m.mass_matrix(0.0), eigvals_only=True)
    assert abs(w2[0]) < 1e-9 * w2[1]
    assert math.isclose(math.sqrt(w2[1]), analytic_omega_free(m), rel_tol=1e-12)


def test_small_oscillation_period_free_ring():
    m = free_model()
    omega = analytic_omega_free(m)
    res = simulate(m, 0.0, 1.0, 0.0, 30 * 2 * math.pi / omega, y0=[0, 0.005, 0, 0, 0],
                   rtol=1e-11, atol=1e-14, output_rate=5000)
    period, n = measured_period(res.t, res.psi)
    assert n >= 25
    # amplitude correction ~ psi0^2/16 ~ 2e-6; interpolation error far below 1e-4
    assert abs(period * omega / (2 * math.pi) - 1.0) < 1e-4


def test_small_oscillation_period_stuck_ring():
    """Ring held by rolling resistance: a slug pendulum, omega^2 = g r / R2^2."""
    m = free_model(rolling_torque=1.0, breakaway_torque=1.0)
    omega = math.sqrt(m.gravity * m.com_radius / m.channel_radius**2)
    res = simulate(m, 0.0, 1.0, 0.0, 20 * 2 * math.pi / omega, y0=[0, 0.005, 0, 0, 0],
                   rtol=1e-11, atol=1e-14, output_rate=5000)
    period, _ = measured_period(res.t, res.psi)
    assert np.all(res.theta == 0.0)
    assert abs(period * omega / (2 * math.pi) - 1.0) < 1e-4
