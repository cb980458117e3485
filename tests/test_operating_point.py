"""Loads and operating points: the rectangular-duct Poiseuille factor, the load curve, the intersection.

References: the duct series of Shah & London (1978), their tabulated Poiseuille
numbers (Fanning f·Re = 14.227 for a square duct, 15.548 at aspect ratio ½,
24 for parallel plates; Darcy values four times these); the closed-form
operating point of a linear pump on a linear resistance.
"""

import numpy as np
import pytest
from scipy.special import zeta

from ehdflow.config.case import load_case
from ehdflow.config.units import ML_PER_MIN
from ehdflow.errors import CaseError
from ehdflow.pump.characteristic import Characteristic, operating_point
from ehdflow.pump.load import (
    HydraulicLoad,
    duct_conductance_factor,
    duct_poiseuille_number,
    duct_resistance,
    load_from_case,
    side_wall_factor,
)

CASE = "cases/paper_pump_curve.toml"


@pytest.mark.parametrize("aspect, f_re_fanning", [(1.0, 14.22708), (0.5, 15.54806), (0.25, 18.23278),
                                                   (0.125, 20.58464)])
def test_duct_poiseuille_number_matches_shah_and_london(aspect, f_re_fanning):
    # Shah & London (1978) Table 40, fully developed f·Re (Fanning) of rectangular ducts, 6 digits
    assert duct_poiseuille_number(1.0, aspect) == pytest.approx(4 * f_re_fanning, rel=2e-6)


def test_duct_conductance_factor_limits():
    assert duct_conductance_factor(1.0, 1.0) == pytest.approx(0.42173, abs=5e-6)   # square: 0.4217 of the 1/12 law
    assert duct_conductance_factor(1.0, 1.0) == duct_conductance_factor(2.0, 2.0)  # depends on the ratio only
    assert duct_conductance_factor(3.0, 1.0) == duct_conductance_factor(1.0, 3.0)  # w and h may be swapped
    # a wide slot: tanh → 1, so F = 1 − (192 ζ(5)(1 − 2⁻⁵)/π⁵) α = 1 − 0.63025 α
    a = 1e-3
    assert duct_conductance_factor(1.0, a) == pytest.approx(1.0 - 192 * zeta(5) * 31 / 32 / np.pi ** 5 * a, abs=1e-14)
    assert duct_poiseuille_number(1.0, 1e-6) == pytest.approx(96.0, rel=1e-5)


def test_duct_resistance_is_the_12_law_with_the_factor():
    L, w, h, mu = 0.1, 8e-3, 1e-3, 1.18e-3
    assert duct_resistance(L, w, h, mu) == pytest.approx(12 * mu * L / (w * h ** 3) / duct_conductance_factor(w, h),
                                                          rel=1e-14)


def test_side_walls_of_the_paper_section_cost_eight_percent():
    """depth/height 8: F(1/8) = 0.9212 (Shah & London f·Re 20.585 → 24/((1 + 1/8)² · 20.585))."""
    sw = side_wall_factor(load_case(CASE))
    assert sw["depth_over_height"] == pytest.approx(8.0)
    assert sw["conductance_factor"] == pytest.approx(24 / ((1 + 1 / 8) ** 2 * 20.58464), rel=2e-6)


def test_linear_pump_on_a_resistance_matches_the_closed_form():
    """Δp = Δp₀(1 − Q/Q₀) on Δp = R Q: Q_op = Q₀ Δp₀ / (Δp₀ + R Q₀)."""
    q0, dp0 = 3e-7, 250.0
    q = np.linspace(0.0, q0, 7)
    ch = Characteristic.from_samples(q[::-1], dp0 * (1 - q[::-1] / q0), np.full(7, 1e-3))
    for R in (1e7, 8.3e8, 5e10):
        op = operating_point(ch, HydraulicLoad(R))
        expected = q0 * dp0 / (dp0 + R * q0)
        assert op.flow_rate == pytest.approx(expected, rel=1e-12)
        assert op.pressure_rise == pytest.approx(R * expected, rel=1e-10)
        assert op.hydraulic_power == pytest.approx(expected * R * expected, rel=1e-10)
        assert op.efficiency == pytest.approx(op.hydraulic_power / 1e-3, rel=1e-12) and op.roots == (op.flow_rate,)


def test_curved_pump_on_a_quadratic_load():
    """Samples of Δp = Δp₀(1 − (Q/Q₀)²) on a load R Q + k Q²: the root on the straight segments lies within their
    interpolation error (the chord of 1 − Q² between 0.5 and 0.625 lies 3e-3 below it at the root, which moves Q by
    3e-3 / 2.9: 1.8e-3 relative)."""
    q0, dp0, R = 1.0, 1.0, 0.5
    q = np.linspace(0.0, q0, 9)
    ch = Characteristic.from_samples(q, dp0 * (1 - q ** 2), np.ones(9))
    load = HydraulicLoad(R, minor_loss_K=2.0, area=1.0, density=1.0)   # k = K ρ / (2 A²) = 1
    op = operating_point(ch, load)
    exact = (-R + np.sqrt(R ** 2 + 8.0)) / 4.0                        # 1 − Q² = 0.5 Q + Q²
    assert op.flow_rate == pytest.approx(exact, rel=2e-3)
    assert ch.monotone


def test_channel_load_from_a_case_adds_its_parts():
    c = load_case(CASE, ["load.model='channel'", "load.channel_length_mm=100", "load.channel_width_mm=8",
                         "load.channel_height_mm=1", "load.minor_loss_K=1.5", "load.resistance_Pa_min_per_mL=0.5"])
    load = load_from_case(c)
    mu, rho = c.liquid.viscosity_Pa_s, c.liquid.density_kg_m3
    Q = 10 * ML_PER_MIN
    r = duct_resistance(0.1, 8e-3, 1e-3, mu) + 0.5 / ML_PER_MIN
    U = Q / 8e-6
    assert load.pressure_drop(Q) == pytest.approx(r * Q + 1.5 * rho * U ** 2 / 2, rel=1e-12)
    assert load_from_case(load_case(CASE)) is None


@pytest.mark.parametrize("overrides, key", [
    (["load.model='resistance'"], "load.resistance_Pa_min_per_mL"),
    (["load.model='resistance'", "load.resistance_Pa_min_per_mL=1", "load.minor_loss_K=1"], "load.minor_loss_K"),
    (["load.model='channel'", "load.channel_length_mm=10", "load.channel_width_mm=1"], "load.channel_height_mm"),
    (["load.model='pipe'"], "load.model"),
])
def test_bad_loads_name_the_key(overrides, key):
    with pytest.raises(CaseError) as e:
        load_case(CASE, overrides)
    assert key in str(e.value)


def test_shipped_load_cases_read():
    for path in ("cases/paper_pump_test_loop_load.toml", "cases/ring_robot_channel_load.toml"):
        c = load_case(path)
        assert c.load.model == "channel" and c.load.description
        assert load_from_case(c).resistance > 0
