"""Pump-curve arithmetic: scaling, the aV²+bV fit, GCI, calibration of C_p and C_q."""

import numpy as np
import pytest

from ehdflow.errors import CaseError
from ehdflow.numerics.gci import grid_convergence
from ehdflow.pump.calibrate import calibrate_factors
from ehdflow.pump.fit import fit_quadratic
from ehdflow.pump.scaling import PumpScaling, scale_to_pump

V = np.arange(1.0, 12.0)  # kV
P_PAPER = 2.152 * V ** 2 - 2.031 * V  # eq. 8
Q_PAPER = 0.0076 * V ** 2 + 0.0167 * V  # eq. 9


def test_series_multiplies_pressure_parallel_multiplies_flow():
    dp, q = np.array([10.0, 40.0]), np.array([1e-9, 2e-9])
    s = PumpScaling(10, "series", 15.0, 11.0, "none")
    P, Q = scale_to_pump(dp, q, s)
    np.testing.assert_allclose(P, 10 * dp)
    np.testing.assert_allclose(Q, q)
    P, Q = scale_to_pump(dp, q, PumpScaling(9, "parallel", 15.0, 11.0, "none"))
    np.testing.assert_allclose(P, dp)
    np.testing.assert_allclose(Q, 9 * q)


@pytest.mark.parametrize("mode,fp,fq", [("divide", 1 / 15, 1 / 11), ("multiply", 15, 11), ("none", 1, 1)])
def test_factors_applied_as_documented(mode, fp, fq):
    P, Q = scale_to_pump(3.0, 2.0, PumpScaling(10, "series", 15.0, 11.0, mode))
    assert P == pytest.approx(30.0 * fp) and Q == pytest.approx(2.0 * fq)


def test_fit_recovers_paper_coefficients_exactly():
    fp, fq = fit_quadratic(V, P_PAPER), fit_quadratic(V, Q_PAPER)
    assert (fp.a, fp.b) == pytest.approx((2.152, -2.031), rel=1e-12)
    assert (fq.a, fq.b) == pytest.approx((0.0076, 0.0167), rel=1e-10)
    assert fp.r_squared == pytest.approx(1.0) and fp.stderr_a < 1e-10


def test_fit_interval_covers_truth_with_noise():
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(200):
        f = fit_quadratic(V, P_PAPER + rng.normal(0, 5.0, V.size))
        hits += f.ci95_a[0] <= 2.152 <= f.ci95_a[1]
    assert 0.9 <= hits / 200 <= 0.99


def test_gci_on_a_known_order_brackets_the_limit():
    """f(h) = 3 + 2 h^1.5: the extrapolation recovers 3 and lies in the fine-grid band."""
    f = [3 + 2 * h ** 1.5 for h in (0.05, 0.1, 0.2)]
    g = grid_convergence(*f)
    assert g.order == pytest.approx(1.5, rel=1e-12)
    assert g.extrapolated == pytest.approx(3.0, rel=1e-12)
    assert abs(g.fine - 3.0) <= g.band
    assert g.monotone and g.safety_factor == 1.25


def test_gci_flags_oscillation():
    g = grid_convergence(1.0, 1.1, 0.95)
    assert not g.monotone and g.safety_factor == 3.0


def test_calibration_recovers_known_factors():
    P_sim, Q_sim = 15.0 * P_PAPER, 11.0 * Q_PAPER
    c = calibrate_factors(V, P_sim, Q_sim, V, P_PAPER, Q_PAPER, "divide")
    assert c.Cp.value == pytest.approx(15.0, rel=1e-12) and c.Cq.value == pytest.approx(11.0, rel=1e-12)
    # with noise the 95 % interval must cover the truth about 95 % of the time
    rng = np.random.default_rng(3)
    hits_p = hits_q = 0
    for _ in range(300):
        noisy = calibrate_factors(V, P_sim, Q_sim, V, P_PAPER + rng.normal(0, 3.0, V.size),
                                  Q_PAPER + rng.normal(0, 0.02, V.size), "divide")
        hits_p += noisy.Cp.ci95[0] <= 15.0 <= noisy.Cp.ci95[1]
        hits_q += noisy.Cq.ci95[0] <= 11.0 <= noisy.Cq.ci95[1]
    assert 0.9 <= hits_p / 300 <= 0.99 and 0.9 <= hits_q / 300 <= 0.99


def test_calibration_rejects_out_of_range_measurements():
    with pytest.raises(CaseError, match="simulated range"):
        calibrate_factors(V, P_PAPER, Q_PAPER, np.array([0.5, 12.0]), np.ones(2), np.ones(2))


def test_sweep_voltages_include_the_maximum_and_never_exceed_it():
    from ehdflow.config.pump import PumpSection

    np.testing.assert_allclose(PumpSection(voltage_min_kV=1, voltage_max_kV=2, voltage_step_kV=0.6).voltages(),
                               [1000, 1600, 2000])
    np.testing.assert_allclose(PumpSection().voltages(), np.arange(1, 12) * 1e3)
    # one voltage is one operating point (ehdflow pump-point), not an error
    np.testing.assert_allclose(PumpSection(voltage_min_kV=3, voltage_max_kV=3).voltages(), [3000.0])
    with pytest.raises(CaseError, match="voltage_max_kV"):
        PumpSection(voltage_min_kV=3, voltage_max_kV=2).voltages()
