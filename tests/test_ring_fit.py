"""``ehdflow ring fit`` (rom.fit, rom.measured): recovery of known parameters, intervals, misfit, bad input.

The synthetic robot is the shipped one; its ω(t) at two duties (60 % and 85 %, 4.5 kV, 5 Hz, 6 s at 10 Hz)
gets seeded Gaussian noise of 0.02 rad/s, and the fit starts 30-100 % away from the truth. Two duties are
needed to tell k1 from the pump scale: the steady speed is linear in the duty, with slope ∝ pump scale / ξ_m1
and intercept ∝ −k1 / ξ_m1.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ehdflow.cli.main import main
from ehdflow.errors import CaseError
from rom.fit import Conditions, fit, fit_summary, predict
from rom.measured import PAPER_RESULTS, MeasuredData, Measurement, load_measured, parse_measured
from rom.params import load_params

NOISE = 0.02   # rad/s
COND = Conditions(4.5e3, 5.0, 0.7, rtol=1e-7, atol=1e-10, output_rate=200.0)


@pytest.fixture(scope="module")
def robot():
    return load_params()


@pytest.fixture(scope="module")
def synthetic(robot):
    """Noisy ω(t) of the shipped robot and the fit from a distant start."""
    times = np.round(np.arange(0.1, 6.0001, 0.1), 10)
    rows = [Measurement("omega", 0.0, k, time=float(t), duty=d)
            for k, (d, t) in enumerate((d, t) for d in (0.6, 0.85) for t in times)]
    clean = predict(robot, rows, COND)
    y = clean + np.random.default_rng(7).normal(0.0, NOISE, clean.size)
    rows = [Measurement("omega", float(v), m.line, time=m.time, duty=m.duty) for m, v in zip(rows, y)]
    data = MeasuredData(tuple(rows), "synthetic", "synthetic", "0")
    truth = {"k1": robot.ring.rolling_resistance, "xi_m1": robot.ring.viscous_coefficient,
             "tau_p": robot.pump.response_time, "pump_scale": 1.0}
    start = {"k1": truth["k1"] * 1.5, "xi_m1": truth["xi_m1"] * 0.7, "tau_p": truth["tau_p"] * 2.0,
             "pump_scale": 0.8}
    return data, truth, fit(robot, data, cond=COND, start=start), clean


def test_fit_recovers_the_synthetic_robot_within_its_intervals(synthetic):
    data, truth, res, _ = synthetic
    assert res.status.startswith("converged")
    for k, v in truth.items():
        lo, hi = res.interval[k]
        assert lo <= v <= hi, (k, v, res.interval[k])
        assert lo < res.estimate[k] < hi
    # the well-determined ones close to the truth, with tight intervals
    for k, rel in (("k1", 0.05), ("xi_m1", 0.1), ("pump_scale", 0.05)):
        assert abs(res.estimate[k] / truth[k] - 1) < rel, (k, res.estimate[k], truth[k])
        assert res.interval[k][1] / res.interval[k][0] < 1.3, (k, res.interval[k])
    assert res.note == ""
    assert res.dof == len(data.rows) - 4


def test_misfit_is_the_noise(synthetic):
    """The RMS residual of ω equals the added noise (a least-squares fit with 4 of 120 degrees of freedom)."""
    _, _, res, _ = synthetic
    assert res.rms_by_kind["omega"] == pytest.approx(NOISE, rel=0.2)
    assert math.sqrt(res.residual_variance) == pytest.approx(NOISE, rel=0.2)


def test_a_wrong_fixed_parameter_shows_in_the_misfit(robot, synthetic):
    """Fitting without the pump scale on a robot whose pump is 30 % weaker than the data's: the misfit is far
    above the noise (the test can fail)."""
    from rom.fit import with_parameters

    data, _, _, _ = synthetic
    weak = with_parameters(robot, {"pump_scale": 0.7})
    res = fit(weak, data, names=("k1", "xi_m1"), cond=COND, max_evaluations=12)
    assert res.rms_by_kind["omega"] > 2 * NOISE


def test_summary_carries_file_units_and_rows(synthetic):
    data, truth, res, _ = synthetic
    s = fit_summary(res, data)
    assert s["estimates"]["xi_m1"]["unit"] == "uN m s"
    assert s["estimates"]["xi_m1"]["value"] == pytest.approx(res.estimate["xi_m1"] * 1e6)
    assert s["estimates"]["tau_p"]["interval"][0] * 1e-3 == pytest.approx(res.interval["tau_p"][0])
    assert s["confidence"] == 0.95
    assert len(s["rows"]) == len(data.rows)
    assert s["misfit"]["rms_residual_by_kind"]["omega"]["unit"] == "rad/s"


def test_too_few_rows_give_no_intervals(robot):
    data = MeasuredData((Measurement("mean_omega", 0.8, 2, duty=0.7),), "", "one row", "0")
    res = fit(robot, data, names=("xi_m1", "k1"), cond=Conditions(4.5e3, 5.0, 0.7, steady_duration=3.0),
              max_evaluations=8)
    assert all(v is None for v in res.interval.values())
    assert "degrees of freedom" in res.note


def test_paper_results_file_reads():
    d = load_measured(PAPER_RESULTS)
    kinds = {m.kind for m in d.rows}
    assert kinds == {"mean_omega", "mean_omega_t", "distance", "lift"}
    steady = next(m for m in d.rows if m.kind == "mean_omega" and m.relation == "=")
    assert (steady.value, steady.uncertainty, steady.duty) == (0.8, 0.1, pytest.approx(0.7))
    travel = next(m for m in d.rows if m.kind == "distance")
    assert travel.value == pytest.approx(0.034) and travel.time == 3.0 and travel.relation == ">="
    assert [m.volume for m in d.rows if m.relation == "max"] == [pytest.approx(v * 1e-6) for v in (0.9, 1.2, 1.5)]
    assert "Provenance" in d.header and "uncertainty" in d.header
    assert all(m.source for m in d.rows)


@pytest.mark.parametrize("text,where,allowed", [
    ("", "measured data", "at least one data row"),
    ("# only a comment\n", "measured data", "at least one data row"),
    ("time_s,angular_velocity_rad_s\n", "measured data", "at least one data row"),
    ("time_s,duty_pct\n1,50\n", "measured data", "at least one value column"),
    ("time_s,omega_rad_s\n1,0.5\n", "measured data column", "one of"),
    ("time_s,angular_velocity_rad_s\n1,abc\n", "measured data line 2", "a number"),
    ("angular_velocity_rad_s\n0.5\n", "measured data line 2 column time_s", "the time"),
    ("time_s,angular_velocity_rad_s,duty_pct\n1,0.5,150\n", "measured data line 2 column duty_pct", "(0, 100]"),
    ("time_s,angular_velocity_rad_s,relation\n1,0.5,~\n", "measured data line 2 column relation", "one of"),
    ("lift_mm\n1\n", "measured data line 2 column voltage_kV", "the voltage"),
    ("time_s,angular_velocity_rad_s,lift_mm,voltage_kV\n1,0.5,1,3\n", "measured data line 2", "exactly one"),
    ("time_s,angular_velocity_rad_s,uncertainty_mm\n1,0.5,1\n", "measured data line 2 column uncertainty_mm",
     "blank"),
])
def test_bad_measured_files_name_the_problem(text, where, allowed):
    with pytest.raises(CaseError) as e:
        parse_measured(text, "measured data", "x.csv")
    assert e.value.key == where and allowed in e.value.allowed


def test_unknown_parameter_and_bad_start(robot):
    data = MeasuredData((Measurement("mean_omega", 0.8, 2),), "", "x", "0")
    with pytest.raises(CaseError, match="one of k1, xi_m1, tau_p, pump_scale"):
        fit(robot, data, names=("friction",))
    with pytest.raises(CaseError) as e:
        fit(robot, data, names=("k1",), start={"k1": 2.0})
    assert e.value.key == "--start k1" and "search range" in e.value.allowed


def test_cli_fit_writes_outputs_and_errors(robot, tmp_path, capsys):
    """Steady speeds at 70 % and 90 % of a robot with ξ_m1 = 0.7 µN m s (exact, 6 s runs): the CLI's fit of
    ξ_m1 from the shipped 0.55 finds 0.7 and writes every output."""
    from rom.fit import with_parameters

    rows = [Measurement("mean_omega", 0.0, k, duty=d) for k, d in enumerate((0.7, 0.9))]
    cond = Conditions(4.5e3, 5.0, 0.7, steady_duration=6.0)
    w = predict(with_parameters(robot, {"xi_m1": 0.7e-6}), rows, cond)
    csv = tmp_path / "w.csv"
    csv.write_text("# steady speed at two duties\nduty_pct,mean_angular_velocity_rad_s,uncertainty_rad_s\n"
                   f"70,{float(w[0])!r},0.05\n90,{float(w[1])!r},0.05\n")
    out = tmp_path / "fit"
    rc = main(["ring", "fit", str(csv), "--fit", "xi_m1", "--steady-duration-s", "6", "--max-evaluations", "20",
               "--out", str(out), "--quiet"])
    assert rc == 0
    d = json.loads((out / "fit.json").read_text())
    assert {"ehdflow_version", "input_hash", "config"} <= set(d)
    assert d["options"]["data_sha256"] == load_measured(csv).sha256
    est = d["summary"]["estimates"]["xi_m1"]
    assert est["value"] == pytest.approx(0.7, rel=1e-3)
    assert est["interval"][0] <= est["value"] <= est["interval"][1]
    assert (out / "fit.csv").read_text().splitlines()[0].startswith("line,kind,time_s")
    refit = load_params(out / "fitted_robot.toml")   # the robot with the estimate put in loads as a case
    assert refit.ring.viscous_coefficient == pytest.approx(est["value"] * 1e-6, rel=1e-12)
    assert refit.ring.rolling_resistance == robot.ring.rolling_resistance
    assert (out / "fit.png").is_file()
    assert main(["ring", "fit", str(csv), "--fit", "mu", "--out", str(tmp_path / "bad")]) == 2
    assert "--fit" in capsys.readouterr().err
    assert main(["ring", "fit", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "bad2")]) == 2


def test_duty_sweep_overlays_the_paper_rows():
    """The duty sweep's figure carries the paper's steady speeds at its drive (4 rows at 4.5 kV, 5 Hz: 0.8 at
    70 % and the bounds at 50, 60 and 90 %; 1 at 5.5 kV; none at 3 kV)."""
    from ehdflow.io.figures import new_figure
    from rom.measured import overlay_steady_speeds

    counts = []
    for v in (4.5e3, 5.5e3, 3e3):
        _, ax = new_figure()
        counts.append(overlay_steady_speeds(ax, v, 5.0))
    assert counts == [4, 1, 0]


@pytest.mark.slow
def test_paper_results_fit_within_two_minutes(robot, tmp_path):
    """All four parameters against the paper's stated results, as `ehdflow ring fit` runs it: done within 2 min
    of CPU, and the statements do not determine the parameters (the summary says so)."""
    import time

    t0 = time.process_time()
    res = fit(robot, load_measured(PAPER_RESULTS), cond=Conditions(4.5e3, 5.0, 0.7))
    assert time.process_time() - t0 < 120
    assert res.status.startswith("converged")
    assert "poorly determined" in res.note


def test_a_pump_response_file_keeps_tau_p_out(robot):
    """With a pump response file (its τ_on, τ_off replace pump.response_time_ms) the default fit leaves τ_p out,
    and asking for it is an input error."""
    from dataclasses import replace

    from rom.pump import PumpResponse, RingPumpCurve

    c = robot.pump.curve
    rc = RingPumpCurve(c.voltage_V, c.pressure_Pa, c.flow_rate_m3_s, c.pairs, c.source,
                       voltage_range=(c.voltage_V[1], c.voltage_V[-1]), extrapolation="none",
                       response=PumpResponse(((4.5e3, 0.02, 0.0, 0.02, 0.0),), "test response"), flow_limited=False)
    p = replace(robot, pump=replace(robot.pump, curve=rc))
    data = MeasuredData((Measurement("mean_omega", 0.5, 2), Measurement("mean_omega", 0.9, 3, duty=0.9)), "", "x",
                        "0")
    res = fit(p, data, cond=Conditions(4.5e3, 5.0, 0.7, steady_duration=2.0), max_evaluations=1)
    assert res.names == ("k1", "xi_m1", "pump_scale")
    with pytest.raises(CaseError) as e:
        fit(p, data, names=("tau_p",))
    assert e.value.key == "--fit" and "response file" in e.value.allowed
