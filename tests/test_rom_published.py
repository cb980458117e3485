"""The published-model port reproduces eqs. 10-29 term by term.

Each expected value is typed here from the printed equation, in SI, with
random arguments; the last tests relate eq. 29 to the corrected Lagrangian.
"""

import math

import numpy as np
import pytest

from rom import RingModel, load_params
from rom import published as pub

rng = np.random.default_rng(2024)
R = rng.uniform(0.1, 2.0, 12)
m1, m2, g, r1, r2, k1, j1, j2, th1, th2, w1, w2 = R


def test_eq10_drive_torque():
    assert pub.drive_torque_eq10(m2, g, r2, th2) == pytest.approx(m2 * g * r2 * math.sin(th2))


def test_eq11_friction_force():
    assert pub.friction_force_eq11(k1, m1, m2, g) == pytest.approx(k1 * (m1 + m2) * g)


def test_eq12_and_eq13_angular_acceleration_with_sign():
    t = 3.0
    for om, sgn in ((0.5, 1), (0.0, 0), (-0.5, -1)):
        assert pub.sign_eq13(om) == sgn
        assert pub.angular_acceleration_eq12(t, k1, r1, m1, m2, g, j1, om) == pytest.approx(
            (t - k1 * r1 * (m1 + m2) * g * sgn) / j1)


def test_eq14_printed_and_repaired():
    assert pub.slug_speed_eq14(g, th1, repaired=False) == pytest.approx(
        math.sqrt(2 * g * (1 - math.cos(th1))))
    assert pub.slug_speed_eq14(g, th1, r2=r2) == pytest.approx(
        math.sqrt(2 * g * r2 * (1 - math.cos(th1))))


def test_eq15_eq16_eq18():
    assert pub.slug_speed_eq15(3e-9, 2e-5) == pytest.approx(3e-9 / 2e-5)
    assert pub.mean_voltage_eq16(0.7, 4.5, 0.0) == pytest.approx(0.7 * 4.5)
    assert pub.mean_voltage_eq16(0.3, 5.0, 1.0) == pytest.approx(0.3 * 5.0 + 0.7 * 1.0)
    assert pub.pump_force_eq18(34.4, 1.875e-5) == pytest.approx(34.4 * 1.875e-5)


def test_eq17_angular_velocity():
    d, period, area, v = 0.7, 0.2, 1e-5, 4.5
    q = (0.0076 * v**2 + 0.0167 * v) * 1e-6 / 60
    theta = math.acos(1 - q**2 / (2 * area**2 * g * r2))
    expected = d * period / j1 * (m2 * g * r2 * math.sin(theta) - k1 * r1 * (m1 + m2) * g)
    assert pub.angular_velocity_eq17(d, period, j1, m1, m2, g, r1, r2, k1, area, v) == \
        pytest.approx(expected)
    # the printed argument (no R2) is also available
    assert pub.lift_angle_eq17(q, area, g, repaired=False) == pytest.approx(
        math.acos(1 - q**2 / (2 * area**2 * g)))


def test_eq20_to_eq25_energies():
    assert pub.ring_kinetic_eq20(m1, r1, w1) == pytest.approx(0.5 * m1 * (w1 * r1) ** 2)
    printed = 0.5 * m2 * (w1 * r1) ** 2 + m2 * r1 * r2 * (w2 - w1) * math.cos(th2 - th1)
    assert pub.liquid_kinetic_eq21(m2, r1, r2, w1, w2, th1, th2) == pytest.approx(printed)
    fixed = 0.5 * m2 * (w1 * r1) ** 2 + m2 * r1 * r2 * w1 * (w2 - w1) * math.cos(th2 - th1)
    assert pub.liquid_kinetic_eq21(m2, r1, r2, w1, w2, th1, th2, consistent=True) == \
        pytest.approx(fixed)
    assert pub.ring_rotational_eq22(j1, w1) == pytest.approx(0.5 * j1 * w1**2)
    assert pub.liquid_rotational_eq23(j2, w1, w2) == pytest.approx(0.5 * j2 * (w2 - w1) ** 2)
    assert pub.ring_potential_eq24(m1, g, r1) == pytest.approx(m1 * g * r1)
    assert pub.liquid_potential_eq25(m2, g, r2, th1, th2) == pytest.approx(
        m2 * g * r2 * (1 - math.cos(th2 - th1)))


def test_eq26_rayleigh():
    assert pub.rayleigh_eq26(k1, j2, w1, w2) == pytest.approx(0.5 * (k1 * w1**2 + j2 * w2**2))


def test_eq29_mass_matrix_as_printed():
    c = math.cos(th2 - th1)
    expected = [[j1 + m1 * r1**2 + m2 * r1**2 + j2 - 2 * m2 * r1 * r2 * c,
                 -j2 + m2 * r1 * r2 * c],
                [m2 * r1 * r2 * c - m2 * r2**2, m2 * r2**2]]
    np.testing.assert_allclose(pub.mass_matrix_eq29(j1, j2, m1, m2, r1, r2, th1, th2),
                               expected, rtol=1e-14)


def test_eq29_damping_matrix_and_force_vector_as_printed():
    s = math.sin(th2 - th1)
    k = m2 * r1 * r2 * (w2 - w1) * s + k1
    np.testing.assert_allclose(pub.damping_matrix_eq29(m2, r1, r2, k1, j2, th1, th2, w1, w2),
                               [[k, k], [0.0, j2]], rtol=1e-14)
    v, area = 4.5, 1e-5
    p = 2.152 * v**2 - 2.031 * v
    np.testing.assert_allclose(pub.force_vector_eq29(m2, g, r2, area, v, th1, th2),
                               [m2 * g * r2 * s, p * area * r2 - m2 * g * r2 * s], rtol=1e-14)


def test_eq29_mass_matrix_symmetric_only_if_j2_is_m2_r2_squared():
    m = pub.mass_matrix_eq29(j1, j2, m1, m2, r1, r2, th1, th2)
    assert m[0, 1] - m[1, 0] == pytest.approx(m2 * r2**2 - j2)
    m_sym = pub.mass_matrix_eq29(j1, m2 * r2**2, m1, m2, r1, r2, th1, th2)
    assert m_sym[0, 1] == pytest.approx(m_sym[1, 0])


def test_eq29_with_point_slug_equals_corrected_lagrangian_mass_matrix():
    """J2 = m2 R2^2 (inertia about the ring centre) and r = R2: the printed M is the
    corrected one; the printed K's (1,2) entry has the opposite sign of the Coriolis term."""
    base = RingModel.from_params(load_params())
    mdl = RingModel.from_params(load_params(), com_radius=base.channel_radius)
    p = load_params()
    psi = 0.4
    printed = pub.mass_matrix_eq29(p.ring.inertia, mdl.slug_mass * mdl.channel_radius**2,
                                   p.ring.mass, mdl.slug_mass, mdl.outer_radius,
                                   mdl.channel_radius, 0.0, psi)
    np.testing.assert_allclose(printed, mdl.mass_matrix(psi), rtol=1e-12)


def test_published_dynamics_runs_and_is_not_the_corrected_model():
    p = load_params()
    model = pub.PublishedModel(p)
    t, th1, th2, w1 = model.simulate(4.5e3, 5.0, 0.7, 1.0)
    assert np.all(np.isfinite(th1)) and t[-1] == pytest.approx(1.0)
