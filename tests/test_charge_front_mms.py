"""A sharp charge front carried by a prescribed vortical through-flow (``verification.charge_front``).

The exact steady solution of pure advection is q = f(ψ) (a tanh front in the stream function ψ); the
L1 errors against the exact cell averages on n × n uniform grids give the observed orders of the
production charge fluxes (the Scharfetter–Gummel flux at D = 0, which is upwind, and the limited TVD flux).

Measured (n = 32, 64, 128, 256; docs/charge_transport.md "A sharp front in a vortex"):

| front | scheme | L1 / (q₀L²) | orders |
|---|---|---|---|
| sharp (δ = 1e-6 UL) | upwind | 6.48e-2, 4.67e-2, 3.40e-2, 2.44e-2 | 0.47, 0.46, 0.48 |
| sharp | TVD | 3.14e-2, 1.98e-2, 1.30e-2, 8.17e-3 | 0.66, 0.61, 0.67 |
| smooth (δ = 0.1 UL) | upwind | 3.60e-2, 2.05e-2, 1.12e-2, 5.92e-3 | 0.81, 0.87, 0.92 |
| smooth | TVD | 3.73e-3, 6.82e-4, 1.18e-4, 2.28e-5 | 2.45, 2.54, 2.37 |

Theory: a first-order monotone scheme smears a contact discontinuity over O(√(hx)) and has the L1 order
½; a limited second-order scheme over O(h^(2/3)) cells-widths (order ⅔); on smooth data, 1 and 2. The
tolerances: ±0.1 about ½ and ⅔ (the measured orders scatter by ±0.03), the smooth upwind order in
[0.75, 1.1] and rising towards 1, the smooth TVD order ≥ 1.7 (the issue's "≥ 1.5" with a margin).
A scheme that is first order at the front (e.g. the limiter always off) gives 0.47 and fails the TVD band.
"""

from __future__ import annotations

import numpy as np
import pytest

from ehdflow.verification.charge_front import (
    DELTA_SHARP,
    DELTA_SMOOTH,
    SCHEMES,
    front_order_study,
    front_problem,
    solve_front,
    tvd_flux,
    upwind_flux,
)

SHARP_GRIDS = (32, 64, 128)


@pytest.fixture(scope="module")
def sharp():
    return {s: front_order_study(s, SHARP_GRIDS, DELTA_SHARP) for s in ("upwind", "tvd")}


@pytest.fixture(scope="module")
def smooth():
    return {s: front_order_study(s, (32, 64, 128), DELTA_SMOOTH) for s in ("upwind", "tvd")}


def test_velocity_is_discretely_divergence_free_and_carries_a_constant_exactly():
    """A uniform density entering everywhere stays uniform: the face velocities telescope (Σ ±w A = 0
    per cell to round-off), so any consistent flux keeps q ≡ q_in."""
    p = front_problem(24)
    f = p.faces
    div = np.zeros(p.n)
    np.add.at(div, f.left[f.left >= 0], (p.w * f.area)[f.left >= 0])
    np.add.at(div, f.right[f.right >= 0], -(p.w * f.area)[f.right >= 0])
    assert np.max(np.abs(div)) < 1e-13 * p.flow.U * p.flow.L
    import dataclasses

    flat = dataclasses.replace(p, q_b=np.where(f.left < 0, 0.7, 0.0))
    for scheme in ("upwind", "tvd"):
        q = solve_front(flat, scheme).q
        assert np.max(np.abs(q - 0.7)) < 1e-10


def test_exact_cell_averages_are_converged_in_their_quadrature():
    """The reference is not the error: raising the quadrature's counts moves the averages by < 1e-4 of the
    smallest measured L1 error (the sharp front on the finest test grid)."""
    p = front_problem(SHARP_GRIDS[-1], DELTA_SHARP)
    a, b = p.exact_cell_averages(4, 4), p.exact_cell_averages(8, 6)
    change = float(np.sum(np.abs(a - b) * p.grid.cell_area) / p.grid.cell_area.sum())
    assert change < 1e-4 * 1.3e-2


def test_upwind_flux_has_the_half_order_of_a_contact_discontinuity(sharp):
    orders = sharp["upwind"]["order"]
    assert all(0.4 <= o <= 0.6 for o in orders), orders


def test_tvd_flux_has_the_two_thirds_order_and_a_smaller_error_at_the_sharp_front(sharp):
    orders = sharp["tvd"]["order"]
    assert all(2 / 3 - 0.1 <= o <= 2 / 3 + 0.1 for o in orders), orders
    # below the upwind error on every grid by a factor of at least 2 (measured 2.1, 2.4, 2.6)
    ratio = np.asarray(sharp["upwind"]["l1"]) / np.asarray(sharp["tvd"]["l1"])
    assert np.all(ratio > 2.0), ratio


def test_both_schemes_stay_within_the_inflow_bounds(sharp):
    """No undershoot of 0 beyond round-off for either flux; upwind no overshoot of q₀ beyond round-off,
    TVD at most 1e-6 q₀: its limiter fades out below the slope ε = q₀h/L² (``faces.limiter_epsilon4``), so it
    is TVD only up to O(ε) (measured overshoot 2.3e-7, 1.4e-12, 1.2e-14 on 32², 64², 128²; an unlimited
    second-order flux overshoots a discontinuity by ~10 %)."""
    for s, over in (("upwind", 1e-9), ("tvd", 1e-6)):
        assert min(sharp[s]["q_min"]) > -1e-9, (s, sharp[s]["q_min"])
        assert max(sharp[s]["q_max"]) < 1.0 + over, (s, sharp[s]["q_max"])


def test_smooth_profile_gives_the_formal_orders(smooth):
    up, tvd = smooth["upwind"]["order"], smooth["tvd"]["order"]
    assert all(0.75 <= o <= 1.1 for o in up) and up[-1] > up[0], up
    assert all(o >= 1.7 for o in tvd), tvd


@pytest.mark.parametrize("flux", [upwind_flux, tvd_flux], ids=["upwind", "tvd"])
def test_numba_fluxes_and_jacobians_equal_the_numpy_reference(flux):
    p = front_problem(16, DELTA_SMOOTH)
    q = np.random.default_rng(3).uniform(0.0, 1.0, p.n)
    F1, J1 = flux(p, q, "numba")
    F0, J0 = flux(p, q, "numpy")
    assert np.max(np.abs(F1 - F0)) <= 1e-14 * np.max(np.abs(F0))
    assert abs(J1 - J0).max() <= 1e-13 * abs(J0).max()


def test_tvd_jacobian_matches_central_differences():
    """∂R/∂q of the TVD residual against central differences at a state with smooth, nonzero slopes (the
    limiter is smooth there): agreement to 1e-6 relative."""
    p = front_problem(12, DELTA_SMOOTH)
    rng = np.random.default_rng(5)
    q = solve_front(p, "upwind").q + 0.05 * rng.standard_normal(p.n)
    J = tvd_flux(p, q)[1].toarray()
    eps = 1e-6
    for col in rng.choice(p.n, 12, replace=False):
        dq = np.zeros(p.n)
        dq[col] = eps
        fd = (p.residual(tvd_flux(p, q + dq, jacobian=False)[0]) - p.residual(tvd_flux(p, q - dq, jacobian=False)[0]))
        fd /= 2 * eps
        assert np.max(np.abs(fd - J[:, col])) <= 1e-6 * np.max(np.abs(J)), col


def test_unknown_scheme_is_refused_with_the_allowed_names():
    with pytest.raises(ValueError, match="unknown front scheme 'weno'.*'upwind'"):
        solve_front(front_problem(8), "weno")
    assert set(SCHEMES) >= {"upwind", "tvd"}
