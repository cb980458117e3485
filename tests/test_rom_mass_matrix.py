"""The mass matrix: symmetric, positive definite, and equal to the kinetic energy of
a discretised slug riding on the rolling ring."""

import math
from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rom import RingModel, load_params

BASE = RingModel.from_params(load_params())


@settings(max_examples=300, deadline=None)
@given(psi=st.floats(-math.pi, math.pi), m2_scale=st.floats(0.05, 20.0),
       r1_scale=st.floats(1.0, 3.0), beta=st.floats(1e-3, math.pi - 1e-3))
def test_mass_matrix_symmetric_positive_definite(psi, m2_scale, r1_scale, beta):
    r2 = BASE.channel_radius
    m = replace(BASE, slug_mass=BASE.slug_mass * m2_scale,
                outer_radius=r2 * r1_scale * 1.0001, com_radius=r2 * math.sin(beta) / beta)
    mm = m.mass_matrix(psi)
    assert mm[0, 1] == mm[1, 0]
    ev = np.linalg.eigvalsh(mm)
    assert ev[0] > 1e-9 * ev[1] > 0


def discretised_kinetic_energy(m, beta, theta_d, phi_d, psi, n=4001):
    """Ring (J1 + m1 R1^2 about the contact) plus n slug elements on radius R2."""
    s = -beta + (np.arange(n) + 0.5) * (2 * beta / n)   # midpoint rule
    dm = m.slug_mass / n
    ang = psi + s
    psi_d = phi_d - theta_d
    vx = m.outer_radius * theta_d + m.channel_radius * np.cos(ang) * psi_d
    vy = m.channel_radius * np.sin(ang) * psi_d
    return 0.5 * m.ring_inertia_contact * theta_d**2 + 0.5 * dm * np.sum(vx**2 + vy**2)


def test_mass_matrix_is_the_kinetic_energy_of_the_slug_elements():
    rng = np.random.default_rng(7)
    beta = BASE.half_angle
    for _ in range(20):
        psi, td, pd = rng.uniform(-3, 3), rng.normal(), rng.normal()
        qd = np.array([td, pd])
        t_matrix = 0.5 * qd @ BASE.mass_matrix(psi) @ qd
        t_elements = discretised_kinetic_energy(BASE, beta, td, pd, psi)
        assert abs(t_matrix - t_elements) < 1e-6 * t_elements
