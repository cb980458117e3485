"""Pump characteristic of a periodic electrode-pair cell."""

import numpy as np
import pytest

from ehdflow.errors import CaseError
from ehdflow.flow import pair_characteristic
from ehdflow.numerics.grid import StructuredGrid

H, L = 200e-6, 500e-6          # channel height, pair length [m]
RHO, MU = 1510.0, 5.8e-4       # HFE-7100-like liquid


def test_uniform_force_plain_channel_is_poiseuille():
    fx = 5.0e3
    grid = StructuredGrid.uniform(20, 24, L, H, periodic_x=True)
    c = pair_characteristic(grid, RHO, MU, body_force=(np.full(grid.shape, fx), 0.0), depth=8e-3)
    q0 = fx * H ** 3 / (12 * MU)
    assert c.free_flow_rate == pytest.approx(q0, rel=1e-12)
    assert c.blocked_pressure_rise == pytest.approx(fx * L, rel=1e-12)
    assert c.free_flow_rate_per_pump == pytest.approx(q0 * 8e-3, rel=1e-12)
    assert c.hydraulic_resistance == pytest.approx(12 * MU * L / H ** 3, rel=1e-12)
    assert c.linearity_deviation <= 1e-10
    assert c.mean_velocity == pytest.approx(q0 / H, rel=1e-12)
    assert c.reynolds == pytest.approx(RHO * q0 / MU, rel=1e-12)
    assert abs(c.flow_rates[-1]) <= 1e-9 * q0
    assert np.max(np.abs(c.blocked_flow.u_faces)) <= 1e-12 * q0 / H


def electrode_cell(nx=50, ny=20):
    grid = StructuredGrid.uniform(nx, ny, L, H, periodic_x=True)
    X, Y = grid.centres()
    t = 35e-6
    solid = (Y < t) & (((X > 40e-6) & (X < 140e-6)) | ((X > 300e-6) & (X < 340e-6)))
    f = 4e4 * np.exp(-((X - 140e-6) ** 2 + (Y - 45e-6) ** 2) / (25e-6) ** 2)
    return grid, (f, -0.3 * f), solid


def test_stokes_characteristic_with_electrodes_is_linear():
    grid, force, solid = electrode_cell()
    c = pair_characteristic(grid, 0.0, MU, body_force=force, solid=solid, n_points=4)
    assert c.free_flow_rate > 0 and c.blocked_pressure_rise > 0
    assert c.linearity_deviation <= 1e-9
    assert np.all(np.diff(c.flow_rates) < 0)


def test_inertial_characteristic_reports_curvature():
    grid, force, solid = electrode_cell()
    strong = (50 * force[0], 50 * force[1])
    c = pair_characteristic(grid, RHO, MU, body_force=strong, solid=solid, n_points=5)
    print(f"Re = {c.reynolds:.1f}: linearity deviation {c.linearity_deviation:.2e}, "
          f"Q0 = {c.free_flow_rate:.3e} m^2/s, dp0 = {c.blocked_pressure_rise:.3f} Pa")
    assert c.reynolds > 10
    assert abs(c.flow_rates[-1]) <= 1e-9 * c.free_flow_rate
    assert c.linearity_deviation > 1e-6  # inertia bends the curve
    assert np.all(np.diff(c.flow_rates) < 0)


def test_requires_periodic_cell():
    grid = StructuredGrid.uniform(8, 4, L, H)
    with pytest.raises(CaseError):
        pair_characteristic(grid, RHO, MU, body_force=(1.0, 0.0))


def test_electrode_across_the_periodic_seam_is_translation_invariant():
    """Shifting the pair cell by whole cells (electrode now straddling x = 0) changes nothing."""
    grid, force, solid = electrode_cell(nx=50, ny=16)
    shift = 45  # cells: moves the first electrode (cells 4..13) across the seam
    c1 = pair_characteristic(grid, RHO, MU, body_force=force, solid=solid, n_points=2)
    def roll(a):
        return np.roll(a, shift, axis=0)
    assert roll(solid)[:3].any() and roll(solid)[-3:].any()
    c2 = pair_characteristic(grid, RHO, MU, body_force=(roll(force[0]), roll(force[1])), solid=roll(solid),
                             n_points=2)
    assert c2.free_flow_rate == pytest.approx(c1.free_flow_rate, rel=1e-10)
    assert c2.blocked_pressure_rise == pytest.approx(c1.blocked_pressure_rise, rel=1e-9)
    u1 = c1.free_flow.u_faces[:-1]
    u2 = c2.free_flow.u_faces[:-1]
    assert np.max(np.abs(np.roll(u1, shift, axis=0) - u2)) <= 1e-10 * np.max(np.abs(u1))


def test_blocked_secant_accepts_a_stagnated_solve_at_the_flow_solvers_precision(monkeypatch):
    """A flow solve that cannot resolve Q below 3e-8 |Q₀| (its tolerance is relative to the forcing; seen on the
    shipped 1.2 mm pump with its two-way 1 kV charge) used to exhaust the secant with the same Q every step and
    raise; it is now accepted (Δp₀ then off by ≈ that fraction), and a stagnation far from Q = 0 still raises."""
    import dataclasses

    import ehdflow.flow.characteristic as ch

    grid, force, solid = electrode_cell(30, 12)
    exact = pair_characteristic(grid, 0.0, MU, body_force=force, solid=solid, n_points=3)
    real = ch.solve_steady_flow

    def floored(offset):
        def solve(*a, **kw):
            sol = real(*a, **kw)
            q = sol.flow_rate
            # the solver's precision: Q never below offset |Q₀| (the same value again when warm-started)
            return dataclasses.replace(sol, flow_rate=q if abs(q) > offset * exact.free_flow_rate
                                       else offset * exact.free_flow_rate)
        return solve

    monkeypatch.setattr(ch, "solve_steady_flow", floored(3e-8))
    c = ch.pair_characteristic(grid, 0.0, MU, body_force=force, solid=solid, n_points=3)
    assert c.blocked_pressure_rise == pytest.approx(exact.blocked_pressure_rise, rel=1e-6)
    monkeypatch.setattr(ch, "solve_steady_flow", floored(1e-3))
    from ehdflow.errors import ConvergenceError

    with pytest.raises(ConvergenceError, match="blocked-flow secant"):
        ch.pair_characteristic(grid, 0.0, MU, body_force=force, solid=solid, n_points=3)
