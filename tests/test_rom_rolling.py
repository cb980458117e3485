"""Steady rolling with the slug held at a fixed angle: the rolling-resistance balance.

Derivation (independent of the code): take moments about the contact point.
External torques are the slug's weight, m2 g r sin(alpha), the rolling
resistance k1 R1 (m1 + m2) g and the ring's viscous torque xi_m1 omega; the
pump is internal. In steady rolling (alpha, omega constant) they balance:
omega = (m2 g r sin(alpha) - k1 R1 (m1 + m2) g) / xi_m1, and the pump must
supply m2 g r sin(alpha) + c_ch omega (weight plus channel flow).
"""

import math

import numpy as np

from rom import RingModel, load_params
from rom.dynamics import simulate_held_slug


def slug_numbers(p):
    area = p.channel.width * p.channel.height
    beta = p.liquid.volume / area / (2 * p.ring.inner_radius)
    r = p.ring.inner_radius * math.sin(beta) / beta
    m2 = p.liquid.density * p.liquid.volume
    return m2, r


def test_steady_speed_from_rolling_resistance_balance():
    p = load_params()
    m = RingModel.from_params(p, ring_viscous=2e-6)
    m2, r = slug_numbers(p)
    g = p.simulation.gravity
    alpha = 0.2
    tau_rr = p.ring.rolling_resistance * p.ring.outer_radius * (p.ring.mass + m2) * g
    expected = (m2 * g * r * math.sin(alpha) - tau_rr) / 2e-6
    assert expected > 0
    t, omega, torque = simulate_held_slug(m, alpha, 0.1, 40.0)
    assert abs(omega[-1] - expected) < 1e-6 * expected
    expected_torque = m2 * g * r * math.sin(alpha) + m.channel_damping * expected
    assert abs(torque[-1] - expected_torque) < 1e-6 * expected_torque


def test_coulomb_balance_keeps_speed_constant():
    p = load_params()
    m = RingModel.from_params(p, ring_viscous=0.0)
    m2, r = slug_numbers(p)
    g = p.simulation.gravity
    tau_rr = p.ring.rolling_resistance * p.ring.outer_radius * (p.ring.mass + m2) * g
    alpha = math.asin(tau_rr / (m2 * g * r))
    t, omega, _ = simulate_held_slug(m, alpha, 0.5, 5.0)
    assert np.max(np.abs(omega - 0.5)) < 1e-9
    t, omega, _ = simulate_held_slug(m, 1.1 * alpha, 0.5, 5.0)
    assert omega[-1] > 0.5 + 1e-3        # more lever arm: accelerates
