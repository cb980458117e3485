"""The pump curve's intervals carried to ω (rom.uncertainty) and the cost of transport from the pump's current
(rom.motion), on the pump file of a synthetic calibration (tests.test_ring_pump_file)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from ehdflow.cli.main import main
from ehdflow.config.units import KV
from rom import studies
from rom.metrics import classify
from rom.params import load_params
from rom.pump_file import load_params_with_pump_file
from rom.slug import slug_geometry
from rom.uncertainty import angular_velocity_interval, interval_sources, perturbed, sample_factors
from tests.test_ring_pump_file import write_curve_folder, write_measured


@pytest.fixture(scope="module")
def pump_file(tmp_path_factory):
    root = tmp_path_factory.mktemp("unc")
    sim = write_curve_folder(root / "curve")
    meas = write_measured(root / "measured.csv", np.arange(1.0, 12.0))
    assert main(["calibrate", str(sim), "--measured", str(meas), "--out", str(root / "cal"), "--quiet"]) == 0
    return root / "cal" / "calibrated_pump.json"


def test_sources_are_the_rows_bands_at_the_drive_voltage(pump_file):
    p = load_params_with_pump_file(None, pump_file)
    sources, _ = interval_sources(p, 2.0 * KV)
    by = {s["name"]: s for s in sources}
    assert by["dp0_grid_band"]["relative_half_width_95"] == pytest.approx(0.2, rel=1e-9)
    assert by["Q0_grid_band"]["relative_half_width_95"] == pytest.approx(0.1, rel=1e-9)
    assert by["dp0_grid_band"]["quantity"] == "pressure" and by["Q0_grid_band"]["quantity"] == "flow"
    assert "Cp_ci95" in by and by["Cp_ci95"]["relative_half_width_95"] == pytest.approx(0.0, abs=1e-6)  # exact fit
    held = {s["name"]: s for s in interval_sources(p, 4.5 * KV)[0]}["dp0_grid_band"]
    assert held["relative_half_width_95"] == pytest.approx(0.2) and "held" in held["from"]   # rows <= 3 kV only
    # the polynomial robot carries none
    assert interval_sources(load_params(), 4.5 * KV)[0] == []


def test_a_band_becomes_a_log_normal_factor_of_that_95_percent_range():
    fp, fq = sample_factors([{"quantity": "pressure", "relative_half_width_95": 0.2}], 20000, seed=3)
    lo, hi = np.percentile(fp, [2.5, 97.5])
    assert lo == pytest.approx(1 / 1.2, rel=0.01) and hi == pytest.approx(1.2, rel=0.01)
    assert np.all(fq == 1.0)
    again, _ = sample_factors([{"quantity": "pressure", "relative_half_width_95": 0.2}], 20000, seed=3)
    assert np.array_equal(fp, again)


def test_perturbed_scales_pressure_flow_and_the_characteristic(pump_file):
    p = load_params_with_pump_file(None, pump_file)
    v = 3.0 * KV
    c, d = p.pump.curve, perturbed(p, 1.3, 0.7).pump.curve
    assert d.pressure_per_pair(v) == pytest.approx(1.3 * c.pressure_per_pair(v), rel=1e-12)
    assert d.flow_rate(v) == pytest.approx(0.7 * c.flow_rate(v), rel=1e-12)
    q = 0.4 * c.flow_rate(v)
    assert d.pair_loss(v)(0.7 * q) == pytest.approx(1.3 * c.pair_loss(v)(q), rel=1e-12)


def _runner(voltage, duration=2.0):
    def run(params):
        return classify(studies._run(params, voltage, 5.0, 0.7, duration), params.classifier).net_speed
    return run


def test_interval_is_seeded_brackets_the_nominal_and_flow_bands_leave_an_ideal_source_alone(pump_file):
    v = 3.0 * KV
    p = load_params_with_pump_file(None, pump_file)
    ideal = replace(p, pump=replace(p.pump, curve=replace(p.pump.curve, flow_limited=False)))
    run = _runner(v)
    nominal = run(ideal)
    a = angular_velocity_interval(ideal, v, 8, 1, run, nominal)
    b = angular_velocity_interval(ideal, v, 8, 1, run, nominal)
    lo, hi = a["angular_velocity_interval_95_rad_s"]
    assert a == b and a["estimated"] and a["samples"] == 8
    assert lo < hi and a["sample_range_rad_s"][0] <= nominal <= a["sample_range_rad_s"][1]
    assert a["linear_speed_interval_95_mm_s"] == pytest.approx([20.0 * lo, 20.0 * hi])
    # only the flow bands: an ideal pressure source does not see them
    flow_only = replace(ideal, pump=replace(ideal.pump, curve=replace(
        ideal.pump.curve, bands=tuple(x for x in ideal.pump.curve.bands if x[0].startswith("Q0")),
        scaling={k: x for k, x in ideal.pump.curve.scaling.items() if k != "Cp_ci95"})))
    f = angular_velocity_interval(flow_only, v, 4, 1, run, nominal)
    assert f["estimated"] and f["flow_factor_range"][0] < 1 < f["flow_factor_range"][1]
    assert f["pressure_factor_range"] == [1.0, 1.0]
    assert f["angular_velocity_interval_95_rad_s"] == pytest.approx([nominal, nominal], rel=1e-12)
    none = angular_velocity_interval(load_params(), v, 8, 1, run, nominal)
    assert none["estimated"] is False and "carries no intervals" in none["note"]
    assert angular_velocity_interval(p, v, 0, 1, run, nominal)["note"].startswith("not estimated")


def test_simulate_reports_the_interval_and_the_cost_of_transport(pump_file, tmp_path):
    out = tmp_path / "o"
    assert main(["ring", "simulate", "--pump-file", str(pump_file), "--voltage-kV", "3", "--duty", "0.7",
                 "--frequency-Hz", "5", "--duration-s", "2", "--uncertainty-samples", "4", "--seed", "2",
                 "--quiet", "--out", str(out)]) == 0
    s = json.loads((out / "time_response.json").read_text())["summary"]
    u = s["uncertainty"]
    assert u["estimated"] and u["samples"] == 4 and u["seed"] == 2
    assert {x["name"] for x in u["sources"]} >= {"dp0_grid_band", "Q0_grid_band", "Cp_ci95", "Cq_ci95"}
    # electrical power: 3 kV × 1.5 µA per pair × the wetted pairs (uniform layout: all pairs × β/π) × 70 % on
    p = load_params()
    wet = sum(p.electrodes.pairs) * slug_geometry(p).half_angle / math.pi
    assert s["electrical_power_W"] == pytest.approx(0.7 * 3e3 * 1.5e-6 * wet, rel=0.02)
    v = s["steady_linear_speed_mm_s"] * 1e-3
    assert s["cost_of_transport"] == pytest.approx(s["electrical_power_W"] / (6.05e-3 * 9.81 * abs(v)), rel=1e-3)


def test_beyond_the_curve_the_current_is_held_and_the_power_says_so(pump_file):
    from rom.motion import electrical_power

    p = load_params_with_pump_file(None, pump_file, {"extrapolate": "constant"})
    res = studies._run(p, 6.0 * KV, 5.0, 0.7, 1.0)
    power, note = electrical_power(p, res)
    wet = sum(p.electrodes.pairs) * slug_geometry(p).half_angle / math.pi
    assert power == pytest.approx(0.7 * 6e3 * 2.5e-6 * wet, rel=0.02)   # 0.5 µA/kV × 5 kV, the last row's
    assert "above the curve's last row (5 kV) the current is held" in note


def test_the_duty_sweep_carries_a_band_and_an_interval_of_its_best_duty(pump_file, tmp_path):
    """``ring duty-sweep --uncertainty-samples``: every duty gets a 95 % band that brackets the nominal speed
    (the factors are log-normal about 1, one per sample for the whole sweep), the best duty and its speed an
    interval; without samples the summary says "not estimated"."""
    out = tmp_path / "d"
    assert main(["ring", "duty-sweep", "--pump-file", str(pump_file), "--voltage-kV", "3", "--points", "5",
                 "--duration-s", "2", "--uncertainty-samples", "6", "--seed", "3", "--quiet", "--out",
                 str(out)]) == 0
    s = json.loads((out / "duty_sweep.json").read_text())["summary"]
    u = s["uncertainty"]
    assert u["estimated"] and u["samples"] == 6 and u["seed"] == 3
    lo, hi, nominal = map(np.asarray, (u["lo95"], u["hi95"], u["nominal"]))
    assert lo.shape == (5,) and np.all(lo <= hi) and np.any(lo < hi)
    fp = u["pressure_factor_range"]
    assert fp[0] < 1.0 < fp[1]                 # these seeds' factors straddle 1: the speeds straddle the nominal
    tol = 0.02 * np.max(np.abs(nominal))
    assert np.all(lo <= nominal + tol) and np.all(hi >= nominal - tol)
    bd = u["best_duty_interval_95"]
    assert 0.05 <= bd[0] <= bd[1] <= 0.95
    bs = u["best_angular_velocity_interval_95_rad_s"]
    assert bs[0] <= bs[1]
    header = (out / "duty_sweep.csv").read_text().splitlines()[0]
    assert "angular_velocity_lo95_rad_s" in header and "angular_velocity_hi95_rad_s" in header
    plain = tmp_path / "p"
    assert main(["ring", "duty-sweep", "--pump-file", str(pump_file), "--voltage-kV", "3", "--points", "3",
                 "--duration-s", "2", "--quiet", "--out", str(plain)]) == 0
    s0 = json.loads((plain / "duty_sweep.json").read_text())["summary"]
    assert s0["uncertainty"]["estimated"] is False
    assert "lo95" not in (plain / "duty_sweep.csv").read_text().splitlines()[0]
    assert main(["ring", "duty-sweep", "--uncertainty-samples", "-1", "--quiet", "--out", str(plain)]) == 2
