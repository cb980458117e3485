"""Energy conservation with drive and dissipation off, and energy balance with them on."""

import math

import numpy as np

from rom import RingModel, load_params, simulate


def conservative_model():
    return RingModel.from_params(load_params(), rolling_torque=0.0, breakaway_torque=0.0,
                                 ring_viscous=0.0, channel_damping=0.0, curve=None)


def test_energy_conserved_over_many_periods():
    m = conservative_model()
    psi0 = 0.8
    y0 = [0.0, psi0, 0.0, 0.0, 0.0]          # slug released at 0.8 rad, ring at rest
    # linear period ~0.26 s: 15 s is over 50 oscillation periods
    res = simulate(m, 0.0, 1.0, 0.0, 15.0, y0=y0, rtol=1e-11, atol=1e-13, output_rate=50)
    e = np.array([m.energy([a, b, c, d, 0.0]) for a, b, c, d in
                  zip(res.theta, res.phi, res.omega, res.phi_rate)])
    scale = m.slug_mass * m.gravity * m.com_radius * (1 - math.cos(psi0))
    drift = np.max(np.abs(e - e[0])) / scale
    assert np.ptp(res.psi) > 1.5 * psi0          # it really oscillates
    assert drift < 1e-7, drift


def test_held_ring_energy_loss_equals_channel_dissipation():
    """With the ring stuck, d/dt (T + U) = -c_ch phi'^2 (the Rayleigh function)."""
    m = RingModel.from_params(load_params(), rolling_torque=1.0, breakaway_torque=1.0,
                              curve=None)
    res = simulate(m, 0.0, 1.0, 0.0, 3.0, y0=[0.0, 0.5, 0.0, 0.0, 0.0], rtol=1e-11,
                   atol=1e-13, output_rate=2000)
    assert np.all(res.mode[:-1] == 0)
    e = np.array([m.energy([a, b, c, d, 0.0]) for a, b, c, d in
                  zip(res.theta, res.phi, res.omega, res.phi_rate)])
    loss = np.concatenate([[0.0], np.cumsum(0.5 * (res.phi_rate[1:] ** 2 + res.phi_rate[:-1] ** 2)
                                            * np.diff(res.t))]) * m.channel_damping
    assert abs((e[0] - e[-1]) - loss[-1]) < 1e-4 * (e[0] - e[-1])
