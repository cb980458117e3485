"""One Richardson/GCI for every grid study: pump curves and peak fields get the same band from the same values."""

import math

import pytest

from ehdflow.breakdown.peak import ORDER_CAP
from ehdflow.numerics.gci import grid_convergence
from ehdflow.pump.curve import FORMAL_ORDER


def test_pump_curve_and_peak_field_bands_agree():
    # coarse 1.0, medium 1.5, fine 1.7: observed order log2(2.5) = 1.32, capped at the formal order 1
    pump = grid_convergence(1.7, 1.5, 1.0, order_cap=FORMAL_ORDER)
    peak = grid_convergence(1.7, 1.5, 1.0, order_cap=ORDER_CAP)
    assert pump.order == pytest.approx(math.log2(2.5), rel=1e-12)
    assert pump.band == peak.band == pytest.approx(1.25 * 0.2 / (2 ** 1 - 1), rel=1e-12)
    assert pump.extrapolated == peak.extrapolated == pytest.approx(1.7 + 0.2 / (2.5 - 1), rel=1e-12)


def test_uncapped_band_uses_the_observed_order():
    g = grid_convergence(1.7, 1.5, 1.0)
    assert g.band == pytest.approx(1.25 * 0.2 / (2.5 - 1), rel=1e-12)


def test_diverging_values_are_not_extrapolated():
    g = grid_convergence(2.0, 1.5, 1.4)   # differences grow on refinement: p < 0
    assert not g.monotone and g.extrapolated == 2.0 and g.band == pytest.approx(3 * 0.5)


@pytest.mark.parametrize("p, cap", [(1.0, math.inf), (2.0, math.inf), (1.5, 2.0), (2.0, 1.0), (0.8, 1.0)])
@pytest.mark.parametrize("c", [0.7, -0.3])
def test_exact_sequence_of_known_order(p, cap, c):
    """f(h) = f0 + c h^p on h, h/2, h/4: the observed order is p, the Richardson value is f0 (to round-off),
    and f0 lies within the GCI band of the finest value (F_s = 1.25; capping at a lower order only widens it)."""
    f0 = 2.5
    f = lambda h: f0 + c * h ** p  # noqa: E731
    g = grid_convergence(f(0.1), f(0.2), f(0.4), order_cap=cap)
    assert g.monotone
    assert g.order == pytest.approx(p, rel=1e-10)
    assert g.extrapolated == pytest.approx(f0, rel=1e-12)
    err = abs(g.fine - f0)
    assert err <= g.band
    # uncapped (or capped above p), the band is exactly F_s times the Richardson error estimate
    if cap >= p:
        assert g.band == pytest.approx(1.25 * err, rel=1e-9)
    else:
        assert g.band == pytest.approx(1.25 * abs(g.fine - g.medium) / (2.0 ** cap - 1.0), rel=1e-12)


def test_refinement_ratio_other_than_two():
    f = lambda h: 1.0 + 0.4 * h ** 2  # noqa: E731
    g = grid_convergence(f(1 / 9), f(1 / 3), f(1.0), r=3.0)
    assert g.order == pytest.approx(2.0, rel=1e-10) and g.extrapolated == pytest.approx(1.0, rel=1e-12)


def test_electroconvection_richardson_is_the_same_estimate():
    """``verification.electroconvection.richardson`` (coarse → fine, fine_error relative) is a view of
    grid_convergence."""
    from ehdflow.verification.electroconvection import richardson

    f = lambda h: 160.0 - 9.0 * h ** 0.9  # noqa: E731
    vals = [f(0.4), f(0.2), f(0.1)]
    r = richardson(vals)
    g = grid_convergence(vals[2], vals[1], vals[0])
    assert r["order"] == g.order == pytest.approx(0.9, rel=1e-10)
    assert r["value"] == g.extrapolated == pytest.approx(160.0, rel=1e-12)
    assert r["fine_error"] == pytest.approx(abs(vals[2] - 160.0) / 160.0, rel=1e-9)
    with pytest.raises(ValueError):
        richardson([1.0, 1.1, 1.05])   # oscillating: no extrapolation
    with pytest.raises(ValueError):
        richardson([1.0, 1.0, 1.0])
