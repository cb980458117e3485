"""The intervals of the calibration factors (ehdflow.pump.calibrate): the per-voltage factors and their range, the
least-squares factor inside that range, and both written by ``ehdflow calibrate`` at the operating point."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ehdflow.pump.calibrate import calibrate_factors, per_voltage_factors

V = np.arange(1.0, 11.0)
P_MEAS = 2.152 * V ** 2 - 2.031 * V + 5.0
Q_MEAS = 0.0076 * V ** 2 + 0.0167 * V


def test_per_voltage_factors_are_the_ratios_at_each_voltage():
    c_p = np.linspace(10.0, 20.0, V.size)       # a factor that depends on the voltage, known at every point
    c_q = np.linspace(3.0, 1.0, V.size)
    order = np.random.default_rng(0).permutation(V.size)   # rows in any order: the factors follow the voltages
    cal = calibrate_factors(V[order], (c_p * P_MEAS)[order], (c_q * Q_MEAS)[order], V, P_MEAS, Q_MEAS, "divide")
    np.testing.assert_allclose(cal.Cp.per_voltage, c_p, rtol=1e-12)
    np.testing.assert_allclose(cal.Cq.per_voltage, c_q, rtol=1e-12)
    assert cal.Cp.per_voltage_range == pytest.approx((10.0, 20.0), rel=1e-12)
    assert cal.Cq.per_voltage_range == pytest.approx((1.0, 3.0), rel=1e-12)
    mult = calibrate_factors(V, P_MEAS / c_p, Q_MEAS / c_q, V, P_MEAS, Q_MEAS, "multiply")
    np.testing.assert_allclose(mult.Cp.per_voltage, c_p, rtol=1e-12)
    assert per_voltage_factors([2.0, 0.0], [0.0, 1.0], "divide") == (0.0,)   # a zero divisor is left out


def test_exact_factors_give_degenerate_intervals():
    cal = calibrate_factors(V, 15.0 * P_MEAS, 11.0 * Q_MEAS, V, P_MEAS, Q_MEAS, "divide")
    for fit, c in ((cal.Cp, 15.0), (cal.Cq, 11.0)):
        assert fit.value == pytest.approx(c, rel=1e-12)
        assert fit.ci95[0] == pytest.approx(c, rel=1e-9) and fit.ci95[1] == pytest.approx(c, rel=1e-9)
        assert fit.per_voltage_range == pytest.approx((c, c), rel=1e-12)
        assert "per voltage 15-15" in cal.Cp.interval_text


@pytest.mark.parametrize("mode", ["divide", "multiply"])
def test_least_squares_factor_lies_in_the_per_voltage_range(mode):
    """1/C (divide) or C (multiply) is the mean of the per-point values weighted by P_sim²: inside their range,
    and strictly inside when they differ."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(2, 12))
        sim = rng.uniform(0.1, 50.0, n)
        meas = sim * rng.uniform(0.02, 0.2, n)
        fit = calibrate_factors(np.arange(1.0, n + 1), sim, sim, np.arange(1.0, n + 1), meas, meas, mode).Cp
        lo, hi = fit.per_voltage_range
        assert lo < fit.value < hi
        w = sim ** 2
        expected = np.sum(w * meas / sim) / np.sum(w)
        assert fit.value == pytest.approx(1 / expected if mode == "divide" else expected, rel=1e-12)


def test_one_point_has_a_factor_and_its_ratio_but_no_interval():
    cal = calibrate_factors(V, 3 * P_MEAS, 3 * Q_MEAS, V[4:5], P_MEAS[4:5], Q_MEAS[4:5])
    assert cal.Cp.ci95 is None and cal.Cp.per_voltage == pytest.approx((3.0,), rel=1e-12)
    d = cal.Cp.as_dict()
    assert d["per_voltage_range"] == pytest.approx([3.0, 3.0]) and "interval_note" in d


def test_calibrate_command_writes_both_intervals_at_the_operating_point(tmp_path):
    """``ehdflow calibrate`` on a curve with operating_* columns: C_q against the operating flow by default, against
    Q0 with --against free; calibration.json holds the interval method and the per-voltage factors."""
    from ehdflow.cli.main import main

    q_op = 7.0 * Q_MEAS * (1 + 0.01 * np.sin(V))    # a 1 % voltage-dependent mismatch: a known per-voltage spread
    q0 = 1.5 * q_op
    p = 3.0 * P_MEAS
    sim = tmp_path / "pump_curve.csv"
    sim.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min,pressure_unfactored_Pa,flow_rate_unfactored_mL_min,"
                   "operating_flow_rate_unfactored_mL_min,operating_pressure_unfactored_Pa\n" + "".join(
                       f"{v:.17g},{a:.17g},{b:.17g},{a:.17g},{b:.17g},{c:.17g},{a / 2:.17g}\n"
                       for v, a, b, c in zip(V, p, q0, q_op)))
    meas = tmp_path / "measured.csv"
    meas.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\n" + "".join(
        f"{v:.17g},{a:.17g},{b:.17g}\n" for v, a, b in zip(V, P_MEAS, Q_MEAS)))
    assert main(["calibrate", str(sim), "--measured", str(meas), "--out", str(tmp_path / "op"), "--quiet"]) == 0
    assert main(["calibrate", str(sim), "--measured", str(meas), "--out", str(tmp_path / "free"), "--quiet",
                 "--against", "free"]) == 0
    op = json.loads((tmp_path / "op" / "calibration.json").read_text())
    free = json.loads((tmp_path / "free" / "calibration.json").read_text())
    assert op["fitted_against"].startswith("operating") and free["fitted_against"] == "free"
    ratios = 7.0 * (1 + 0.01 * np.sin(V))
    np.testing.assert_allclose(op["Cq"]["per_voltage"], ratios, rtol=1e-12)
    np.testing.assert_allclose(free["Cq"]["per_voltage"], 1.5 * ratios, rtol=1e-12)
    assert op["Cq"]["per_voltage_range"] == pytest.approx([ratios.min(), ratios.max()], rel=1e-12)
    assert op["Cq"]["ci95"][0] < op["Cq"]["value"] < op["Cq"]["ci95"][1]
    assert "Student t" in op["Cq"]["ci95_method"]
    assert op["Cp"]["value"] == pytest.approx(3.0, rel=1e-12)


# ---------------------------------------------------------------- one physical parameter (fit_parameter)

FAMILY = np.array([1.0, 2.5, 6.0, 15.0, 40.0])     # e.g. the injection strength C of [charge]


def _shape_family(c, V):
    """A family whose shape depends on the parameter and whose log is linear in log c at every V (so the
    interpolation of fit_parameter is exact): P = c^0.3 V^(2 + 0.1 log c), Q = c^0.5 V^(1 + 0.05 log c)."""
    lc = np.log(c)
    return np.exp(0.3 * lc) * V ** (2 + 0.1 * lc), np.exp(0.5 * lc) * V ** (1 + 0.05 * lc)


def _curves(family):
    Vs = np.linspace(0.5, 11.0, 22)
    return [(Vs, *family(c, Vs)) for c in FAMILY]


@pytest.mark.parametrize("mode", ["divide", "multiply"])
def test_parameter_and_factors_are_recovered_from_the_shape(mode):
    from ehdflow.pump.calibrate import fit_parameter

    c_true, cp, cq = 7.3, 4.0, 0.25
    P, Q = _shape_family(c_true, V)
    f = (lambda x, k: x / k) if mode == "divide" else (lambda x, k: x * k)
    fit = fit_parameter("charge.injection_strength_C", FAMILY, _curves(_shape_family), V, f(P, cp), f(Q, cq),
                        mode=mode)
    assert fit.identifiable
    assert fit.value == pytest.approx(c_true, rel=1e-8)
    assert fit.Cp == pytest.approx(cp, rel=1e-8) and fit.Cq == pytest.approx(cq, rel=1e-8)
    assert fit.misfit < 1e-14


def test_parameter_with_fixed_factors_and_per_voltage_values():
    from ehdflow.pump.calibrate import fit_parameter

    c_true = 3.1
    P, Q = _shape_family(c_true, V)
    fit = fit_parameter("charge.injection_strength_C", FAMILY, _curves(_shape_family), V, P / 2.0, Q / 5.0,
                        factors="fixed", Cp=2.0, Cq=5.0)
    assert fit.value == pytest.approx(c_true, rel=1e-8) and (fit.Cp, fit.Cq) == (2.0, 5.0)
    np.testing.assert_allclose(fit.per_voltage, c_true, rtol=1e-6)
    # the wrong fixed factor moves the parameter: the fit is not insensitive to it
    off = fit_parameter("charge.injection_strength_C", FAMILY, _curves(_shape_family), V, P / 2.0, Q / 5.0,
                        factors="fixed", Cp=3.0, Cq=5.0)
    assert abs(off.value - c_true) > 0.1 * c_true


def test_a_parameter_that_only_scales_the_curve_is_not_identifiable_with_free_factors():
    """P = c^0.8 V², Q = c^0.5 V² (constant injection, one-way Stokes): the factors absorb c entirely."""
    from ehdflow.pump.calibrate import fit_parameter

    def scale_family(c, V):
        return c ** 0.8 * V ** 2, c ** 0.5 * V ** 2

    P, Q = scale_family(5.0, V)
    free = fit_parameter("charge.injection_strength_C", FAMILY, _curves(scale_family), V, P / 3, Q / 3)
    assert not free.identifiable
    fixed = fit_parameter("charge.injection_strength_C", FAMILY, _curves(scale_family), V, P / 3, Q / 3,
                          factors="fixed", Cp=3.0, Cq=3.0)
    assert fixed.identifiable and fixed.value == pytest.approx(5.0, rel=1e-8)


def test_parameter_fit_rejects_bad_families():
    from ehdflow.errors import CaseError
    from ehdflow.pump.calibrate import fit_parameter

    P, Q = _shape_family(2.0, V)
    with pytest.raises(CaseError, match="distinct positive"):
        fit_parameter("k", [1.0, 1.0], _curves(_shape_family)[:2], V, P, Q)
    # the measured voltages beyond the family's range are left out (the overlap is used) ...
    fit = fit_parameter("k", FAMILY, _curves(_shape_family), V + 1.5, P, Q)
    assert fit.voltages.left_out_kV == (11.5,) and fit.voltages.used_kV[0] == 2.5
    # ... and no overlap at all is an error naming both ranges
    with pytest.raises(CaseError, match="inside every curve of the family"):
        fit_parameter("k", FAMILY, _curves(_shape_family), V + 20.0, P, Q)


def test_calibrate_command_fits_the_injection_strength_from_a_family(tmp_path):
    """``ehdflow calibrate --fit-parameter charge.injection_strength_C --family ...``: the values come from each
    curve's pump_curve.json; the measured curve made at C = 7.3 with C_p = 4, C_q = 0.25 gives them back."""
    from ehdflow.cli.main import main

    Vs = np.linspace(0.5, 11.0, 22)
    paths = []
    for c in FAMILY:
        P, Q = _shape_family(c, Vs)
        d = tmp_path / f"C{c:g}"
        d.mkdir()
        (d / "pump_curve.csv").write_text(
            "voltage_kV,pressure_Pa,flow_rate_mL_min,pressure_unfactored_Pa,flow_rate_unfactored_mL_min\n" + "".join(
                f"{v:.17g},{a:.17g},{b:.17g},{a:.17g},{b:.17g}\n" for v, a, b in zip(Vs, P, Q)))
        (d / "pump_curve.json").write_text(json.dumps({"config": {"charge": {"injection_strength_C": c}}}))
        paths.append(str(d / "pump_curve.csv"))
    P, Q = _shape_family(7.3, V)
    meas = tmp_path / "measured.csv"
    meas.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\n" + "".join(
        f"{v:.17g},{a:.17g},{b:.17g}\n" for v, a, b in zip(V, P / 4.0, Q / 0.25)))
    base = ["calibrate", paths[2], "--measured", str(meas), "--out", str(tmp_path / "cal"), "--quiet"]
    assert main([*base, "--fit-parameter", "charge.injection_strength_C", "--family", *paths[:2], *paths[3:]]) == 0
    fit = json.loads((tmp_path / "cal" / "calibration.json").read_text())["parameter_fit"]
    assert fit["identifiable"] and fit["value"] == pytest.approx(7.3, rel=1e-8)
    assert fit["Cp"] == pytest.approx(4.0, rel=1e-8) and fit["Cq"] == pytest.approx(0.25, rel=1e-8)
    assert fit["family_range"] == [1.0, 40.0]
    # a key the curves do not have, and --fit-parameter without --family, are refused (exit 2)
    assert main([*base, "--fit-parameter", "charge.nonexistent", "--family", paths[0]]) == 2
    assert main([*base, "--fit-parameter", "charge.injection_strength_C"]) == 2
