"""The frozen-flow instrument (``verification.frozen_flow``): the velocity carried between grids through its
stream function is discretely divergence-free, exact for bilinear ψ, and on the state's own grid the charge
re-solved in the frozen velocity reproduces the coupled state's Δp₀."""

from __future__ import annotations

import numpy as np
import pytest

from ehdflow.coupled.grid_transfer import face_velocities, interpolate_nodes, stream_function
from ehdflow.numerics.grid import StructuredGrid


def graded(nx, ny, seed):
    rng = np.random.default_rng(seed)
    xf = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, nx))])
    yf = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, ny))])
    return StructuredGrid(xf / xf[-1] * 4e-3, yf / yf[-1] * 1e-3, True)


def test_face_velocities_of_any_node_stream_function_are_divergence_free_and_invert():
    g = graded(23, 17, 1)
    psi = np.random.default_rng(2).standard_normal((g.nx + 1, g.ny + 1)) * 1e-6
    psi[:, 0] = 0.0
    u, v = face_velocities(g, psi)
    dx, dy = np.diff(g.xf), np.diff(g.yf)
    div = (u[1:] - u[:-1]) * dy[None, :] + (v[:, 1:] - v[:, :-1]) * dx[:, None]
    assert np.max(np.abs(div)) <= 1e-12 * np.max(np.abs(psi))
    assert np.allclose(stream_function(g, u), psi, rtol=0, atol=1e-15)


def test_bilinear_stream_function_is_carried_exactly_between_unrelated_grids():
    a, b = graded(19, 11, 3), graded(31, 27, 4)
    f = lambda x, y: 1e-6 + 2e-3 * x - 5e-3 * y + 3.0 * x * y      # noqa: E731  bilinear
    psi_a = f(a.xf[:, None], a.yf[None, :])
    psi_b = interpolate_nodes(a.xf, a.yf, psi_a, b.xf, b.yf)
    assert np.allclose(psi_b, f(b.xf[:, None], b.yf[None, :]), rtol=1e-13, atol=0)


@pytest.mark.slow
def test_frozen_velocity_on_its_own_grid_reproduces_the_coupled_state():
    """Coarse 1.2 mm pump (h_min 30 µm, 101 × 19), two-way blocked 1 kV: re-solving the charge in its own
    frozen velocity and the one-way flow of its force gives the coupled Δp₀ to 1e-6 (measured 1.4e-12)."""
    from ehdflow.config.case import load_case
    from ehdflow.config.files import shipped
    from ehdflow.verification.frozen_flow import coupled_velocity, frozen_flow_point

    case = load_case(shipped("cases/paper_pump_curve.toml"), ["grid.h_min_mm=0.03", "grid.h_max_mm=0.2",
                                                             "flow.load_points=2", "pump.characteristic_points=3"])
    fz = coupled_velocity(case, 1000.0, "blocked")
    r = frozen_flow_point(case, fz)
    assert r["pressure_rise_Pa"] == pytest.approx(fz.pressure_rise, rel=1e-6)


def test_the_flow_grid_variant_is_the_same_measurement_when_the_grids_coincide():
    """Coarse 1.2 mm pump (78 × 13), two-way blocked 1 kV frozen: with no charge-grid keys the flow-grid
    variant (force restricted to the base grid: the identity here) gives the one-grid Δp₀ and Q₀ to 1e-9;
    with the charge grid refined once the charge sees the finer grid and Δp₀ moves."""
    from ehdflow.config.case import load_case
    from ehdflow.verification.frozen_flow import coupled_velocity, frozen_flow_point
    from tests.test_coupled import CASE, COARSE

    case = load_case(CASE, COARSE)
    fz = coupled_velocity(case, 1000.0, "blocked")
    one = frozen_flow_point(case, fz)
    two = frozen_flow_point(case, fz, flow_grid=True)
    assert two["pressure_rise_Pa"] == pytest.approx(one["pressure_rise_Pa"], rel=1e-9)
    assert two["flow_rate_m2_s"] == pytest.approx(one["flow_rate_m2_s"], rel=1e-9)
    assert one["pressure_rise_Pa"] == pytest.approx(fz.pressure_rise, rel=1e-6)
    fine = frozen_flow_point(load_case(CASE, COARSE + ["flow.coupling=two_grid", "grid.charge_refine=1"]), fz,
                             flow_grid=True)
    assert fine["cells"] == 4 * one["cells"]
    assert abs(fine["pressure_rise_Pa"] / one["pressure_rise_Pa"] - 1) > 1e-3
