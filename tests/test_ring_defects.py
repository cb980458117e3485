"""Defects of the ring commands found by using them as a designer would.

Each test drives the command (or the function behind it) on a pump table
written here (``tests.test_rom_pump_coupling.write_pump_curve``), never a
coupled EHD solve, and checks the numbers the command reports.
"""

from __future__ import annotations

import csv
import json

import pytest

from ehdflow.cli.main import main
from ehdflow.config.units import KV, MM
from rom.params import PAPER_ROBOT, load_params
from rom.statics import static_lift
from tests.test_rom_pump_coupling import DP, write_pump_curve


def short_curve(tmp_path, volts=(1.0, 2.0, 3.0)):
    """A 10-pair pump curve (eq. 8's size per pair) whose rows stop at 3 kV."""
    return write_pump_curve(tmp_path / "pc", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e3, volts=volts)


def _csv_columns(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


# ---------------------------------------------------------------- 1. fill-sweep's lift panel


def test_fill_sweep_lift_panel_follows_the_curves_range(tmp_path):
    """A curve that stops at 3 kV: the sweep at 3 kV runs (it failed at the panel's fixed 3.2 kV), the panel spans
    0-3 kV and says so, and its last row is the static lift at 3 kV."""
    curve = short_curve(tmp_path)
    out = tmp_path / "fs"
    assert main(["ring", "fill-sweep", "--pump-table", str(curve), "--voltage-kV", "3", "--volumes-mL", "0.4", "1.4",
                 "2", "--out", str(out), "--quiet"]) == 0
    panel = json.loads((out / "fill_sweep.json").read_text())["summary"]["lift_vs_voltage"]
    assert panel["voltage_range_kV"] == [0.0, 3.0]
    assert "0-3 kV" in panel["range_from"] and "pump curve" in panel["range_from"]
    cols = _csv_columns(out / "fill_lift_vs_voltage.csv")
    assert cols["voltage_kV"][0] == 0.0 and cols["voltage_kV"][-1] == pytest.approx(3.0, rel=1e-12)
    params = load_params(PAPER_ROBOT, pump_table=curve)
    arc = params.with_volume(1.2e-6)
    from rom.studies import fill_configurations

    expected = static_lift(fill_configurations(arc)["arc"], 3.0 * KV).lift_height / MM
    assert cols["lift_arc_1.2mL_mm"][-1] == pytest.approx(expected, rel=1e-9)


def test_fill_sweep_lift_panel_keeps_fig7s_range_where_it_can(tmp_path):
    """eq. 8 (no range) keeps 0-5 kV; an extrapolated curve too; a sweep voltage above 5 kV widens the panel."""
    from rom.studies import lift_panel_range

    assert lift_panel_range(load_params(), 3.0 * KV)["voltage_range_kV"] == [0.0, 5.0]
    assert lift_panel_range(load_params(), 6.0 * KV)["voltage_range_kV"] == [0.0, 6.0]
    lin = load_params(PAPER_ROBOT, pump_table=short_curve(tmp_path), pump_options={"extrapolate": "linear"})
    r = lift_panel_range(lin, 3.0 * KV)
    assert r["voltage_range_kV"] == [0.0, 5.0] and r["voltages_V"][-1] == 5.0 * KV


# ---------------------------------------------------------------- 2. identify on an out-of-range curve


def table_robot(tmp_path, curve, **pump):
    """The shipped robot driven by the pump-curve file ``curve`` (extra [pump] keys in ``pump``)."""
    import re

    s = PAPER_ROBOT.read_text()
    extra = "".join(f'\n{k} = "{v}"' for k, v in pump.items())
    s = s.replace('source = "polynomial"', f'source = "table"\ntable = "{curve.as_posix()}"{extra}')
    s = re.sub(r"\npressure_coefficients_Pa.*\nflow_coefficients_mL_min.*\n", "\n", s)
    s = s.replace("\ncurve_pairs = 10\n", "\n")
    path = tmp_path / "robot.toml"
    path.write_text(s)
    return path


def fill_only_spec(tmp_path, robot):
    """An identify file checking only the static fill claim (no simulation: milliseconds a sample)."""
    path = tmp_path / "spec.toml"
    path.write_text(f'[identify]\nrobot = "{robot.as_posix()}"\nduration_s = 1.0\n[claims]\ncheck_peak = false\n'
                    "check_sway = false\ncheck_steady = false\ncheck_response = false\ncheck_continuous = false\n"
                    '[unknowns]\n"ring.rolling_resistance_coefficient" = {range = [1e-3, 3e-3]}\n')
    return path


def test_identify_on_a_curve_below_the_claims_fails_naming_the_ranges(tmp_path, capsys):
    """Claims at 4.5 kV (screens) and 5 kV (fill) on a curve to 3 kV: exit 2 (it was 0 with 0 valid samples), the
    message gives the reason, the curve's range and each claim voltage; samples.csv holds each sample's error."""
    robot = table_robot(tmp_path, short_curve(tmp_path))
    out = tmp_path / "id"
    code = main(["ring", "identify", "--spec", str(fill_only_spec(tmp_path, robot)), "--samples", "3",
                 "--workers", "0", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "0 of 3 samples valid" in err and "3 of 3" in err
    assert "0-3 kV" in err and "claims.voltage_kV = 4.5 kV" in err and "claims.fill_voltage_kV = 5 kV" in err
    assert "continuous_voltage_kV" not in err          # a claim left out needs no voltage
    with open(out / "samples.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 and all("0-3 kV" in r["error"] and r["valid"] == "False" for r in rows)
    summary = json.loads((out / "identify.json").read_text())["summary"]
    assert summary["valid_samples"] == 0 and summary["invalid_reasons"][0]["samples"] == 3


def test_identify_checks_the_claim_voltages_against_the_curve(tmp_path):
    """A curve to 4.6 kV passes the screens at 4.5 kV but not the fill claim's 5 kV, which used to count as an
    unmet claim (every lift -inf) in a valid sample; with linear extrapolation the samples are valid."""
    from rom.identify import evaluate, load_spec

    curve = short_curve(tmp_path, volts=(1.0, 2.0, 3.0, 4.6))
    spec = load_spec(fill_only_spec(tmp_path, table_robot(tmp_path, curve)))
    r = evaluate(spec.robot_raw, spec.robot_dir, spec.claims, 1.0, 1e-5)
    assert r["valid"] is False and "claims.fill_voltage_kV = 5 kV (fill)" in r["error"] and "0-4.6 kV" in r["error"]
    assert "claims.voltage_kV" not in r["error"]
    lin = load_spec(fill_only_spec(tmp_path, table_robot(tmp_path, curve, extrapolate="linear")))
    ok = evaluate(lin.robot_raw, lin.robot_dir, lin.claims, 1.0, 1e-5)
    assert ok["valid"] is True and ok["claims"]["fill"]["value"] in (0.9, 1.2, 1.5)


# ---------------------------------------------------------------- 3. identify's peak claim needs rolling


def _fake_sweep(monkeypatch, speeds: dict, regime: str):
    """``rom.dynamics.simulate`` and ``rom.metrics.classify`` replaced: the run at duty d is a motion of net speed
    ``speeds[d]`` [rad/s] in ``regime`` (no integration)."""
    import types

    import rom.dynamics
    import rom.metrics

    def simulate(model, voltage, frequency, duty, duration, **kw):
        return duty

    def classify(duty, classifier):
        s = {"regime": regime, "steady_angular_velocity_rad_s": speeds[round(duty, 6)], "sway_peak_to_peak_deg": 0.0,
             "time_to_90pct_s": None, "settled": True}
        return types.SimpleNamespace(summary=lambda: s)

    monkeypatch.setattr(rom.dynamics, "simulate", simulate)
    monkeypatch.setattr(rom.metrics, "classify", classify)


PEAK_ONLY = {"check_sway": False, "check_steady": False, "check_response": False, "check_continuous": False,
             "check_fill": False}


@pytest.mark.parametrize("scale, regime, ok", [(1.0, "creep", False), (15.0, "roll", True), (5.0, "roll", False)])
def test_the_peak_claim_needs_rolling_at_the_peak(monkeypatch, scale, regime, ok):
    """Speeds peaking at 70 % and falling 50 % by 90 %: a creep at 0.06 rad/s (the motion the old claim accepted)
    fails, as does a roll at 0.3 rad/s (below 0.5 × 0.8 rad/s); a roll at 0.9 rad/s meets it."""
    from ehdflow.config.ring import ClaimsSection
    from ehdflow.config.schema import build_section
    from rom.identify import evaluate

    speeds = {0.5: 0.02, 0.6: 0.04, 0.7: 0.06, 0.8: 0.05, 0.9: 0.03}
    _fake_sweep(monkeypatch, {d: scale * w for d, w in speeds.items()}, regime)
    claims = build_section(ClaimsSection, "claims", PEAK_ONLY)
    from ehdflow.config.files import read_toml

    r = evaluate(read_toml(PAPER_ROBOT, "robot"), str(PAPER_ROBOT.parent), claims, 1.0, 1e-5)
    peak = r["claims"]["peak"]
    assert peak["ok"] is ok
    assert peak["value"]["best_duty"] == 0.7 and peak["value"]["fall_after_peak_fraction"] == pytest.approx(0.5)
    assert peak["value"]["speed_min_rad_s"] == pytest.approx(0.4, rel=1e-12)
    assert peak["value"]["speed_rad_s"] == pytest.approx(0.06 * scale, rel=1e-12)
    if not ok:
        need = 0.4
        assert peak["violation"] == pytest.approx((need - 0.06 * scale) / need + (regime != "roll"), rel=1e-9)


# ---------------------------------------------------------------- 4. a response file replaces the fallback


def write_response(folder, tau_on=0.040, tau_off=0.002):
    """A pump_response.json beside a pump curve: one row at 2 kV (τ·V held at other voltages)."""
    path = folder / "pump_response.json"
    path.write_text(json.dumps({"voltages": [{"voltage_kV": 2.0, "tau_on_s": tau_on, "delay_on_s": 0.0,
                                              "tau_off_s": tau_off, "delay_off_s": 0.0}]}))
    return path


def test_a_response_file_beside_the_curve_says_it_replaces_the_fallback(tmp_path, capsys):
    """The shipped robot sets pump.response_time_ms = 25.7 ms; driven by a curve with pump_response.json beside
    it, the file's times are used (τ_on·V held: 80 ms·kV / 3 kV) and the summary and stderr say the 25.7 ms is
    not."""
    curve = short_curve(tmp_path)
    resp = write_response(curve.parent)
    out = tmp_path / "sim"
    assert main(["ring", "simulate", "--pump-table", str(curve.parent), "--voltage-kV", "3", "--duration-s", "0.2",
                 "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "pump.response_time_ms = 25.7 ms is not used" in err and str(resp) in err
    pump = json.loads((out / "time_response.json").read_text())["summary"]["pump"]
    assert pump["pump_response"] == f"file {resp}"
    assert "25.7 ms is not used" in pump["pump_response_note"]
    tau_on, _, tau_off, _ = load_params(PAPER_ROBOT, pump_table=curve.parent).pump.curve.response_at(3.0 * KV)
    assert (tau_on, tau_off) == (pytest.approx(0.040 * 2 / 3, rel=1e-12), pytest.approx(0.002 * 2 / 3, rel=1e-12))
    # without the file: the fallback, and no note
    resp.unlink()
    assert main(["ring", "simulate", "--pump-table", str(curve.parent), "--voltage-kV", "3", "--duration-s", "0.2",
                 "--out", str(out), "--quiet"]) == 0
    assert "NOTE" not in capsys.readouterr().err
    pump = json.loads((out / "time_response.json").read_text())["summary"]["pump"]
    assert pump["pump_response"].startswith("fallback pump.response_time_ms = 25.7 ms")
    assert pump["pump_response_note"] is None


def test_identify_refuses_sampling_the_response_time_of_a_named_response_file(tmp_path):
    from ehdflow.errors import CaseError
    from rom.identify import load_spec

    curve = short_curve(tmp_path, volts=(1.0, 2.0, 4.0, 6.0))
    robot = table_robot(tmp_path, curve, response=write_response(curve.parent).as_posix())
    spec = fill_only_spec(tmp_path, robot)
    spec.write_text(spec.read_text() + '"pump.response_time_ms" = {range = [5.0, 300.0], log = true}\n')
    with pytest.raises(CaseError) as exc:
        load_spec(spec)
    assert exc.value.key == "unknowns.pump.response_time_ms" and "pump_response.json" in str(exc.value)


def test_identify_reports_a_sampled_response_time_that_a_file_replaces(tmp_path):
    """The response file found beside the curve (not named by the robot): the samples run, and the summary counts
    the samples whose sampled response time was not used (all 3), with a warning."""
    from rom.identify import load_spec, run_identify

    curve = short_curve(tmp_path, volts=(1.0, 2.0, 4.0, 6.0))
    write_response(curve.parent)
    spec = fill_only_spec(tmp_path, table_robot(tmp_path, curve))
    spec.write_text(spec.read_text() + '"pump.response_time_ms" = {range = [5.0, 300.0], log = true}\n')
    with pytest.warns(UserWarning, match="3 of 3 valid samples read a pump response file"):
        summary = run_identify(load_spec(spec), tmp_path / "id", samples=3, workers=0, progress=False)
    assert summary["valid_samples"] == 3
    assert summary["sampled_response_time_unused"]["samples"] == 3
    curve.parent.joinpath("pump_response.json").unlink()
    summary = run_identify(load_spec(spec), tmp_path / "id2", samples=3, workers=0, progress=False)
    assert summary["sampled_response_time_unused"] == {"samples": 0, "note": None}


# ---------------------------------------------------------------- 5. --extrapolate fit


#: per-pair blocked pressure [Pa] and free flow [mL/min] of a curve to 3 kV that bends up more than a parabola's
#: chord: its last segment's slope undershoots the a V² + b V fit beyond the rows
ROWS = {1.0: (11.0, 30.0), 2.0: (52.0, 95.0), 3.0: (118.0, 190.0)}


def bent_curve(tmp_path, pairs=10, cp=15.0, cq=11.0):
    folder = tmp_path / "bent"
    folder.mkdir()
    points = [{"voltage_kV": v, "pressure_per_pair_Pa": dp, "flow_rate_per_pair_mL_min": q,
               "pressure_Pa": dp * pairs / cp, "flow_rate_mL_min": q / cq} for v, (dp, q) in ROWS.items()]
    (folder / "pump_curve.json").write_text(json.dumps({
        "scaling": {"pairs": pairs, "arrangement": "series", "Cp": cp, "Cq": cq, "factor_mode": "divide"},
        "points": points}))
    return folder


def _lstsq(values):
    import numpy as np

    v = np.array(list(ROWS))
    coef, *_ = np.linalg.lstsq(np.column_stack([v ** 2, v]), np.array(values), rcond=None)
    return coef


def test_fit_extrapolation_is_the_least_squares_av2_bv_of_the_rows(tmp_path):
    """Beyond the last row 'fit' gives a V² + b V through the origin, least squares on the rows (pressure and free
    flow separately, with the file's factors); within the rows the table as before; 'linear' gives less at 4.5 kV."""
    folder = bent_curve(tmp_path)
    fit = load_params(PAPER_ROBOT, pump_table=folder, pump_options={"extrapolate": "fit"}).pump.curve
    lin = load_params(PAPER_ROBOT, pump_table=folder, pump_options={"extrapolate": "linear"}).pump.curve
    a, b = _lstsq([dp * 10 / 15.0 for dp, _ in ROWS.values()])
    qa, qb = _lstsq([q / 11.0 for _, q in ROWS.values()])
    for v in (4.5, 5.5):
        assert fit.pressure(v * KV) == pytest.approx(a * v * v + b * v, rel=1e-12)
        assert fit.flow_rate(v * KV) == pytest.approx((qa * v * v + qb * v) * 1e-6 / 60, rel=1e-12)
        assert lin.pressure(v * KV) < 0.95 * fit.pressure(v * KV)
    assert fit.pressure(2.5 * KV) == pytest.approx(lin.pressure(2.5 * KV), rel=1e-15)   # the rows: the table
    assert fit.pressure(2.5 * KV) == pytest.approx((52.0 + 118.0) / 2 * 10 / 15.0, rel=1e-12)


def test_cli_extrapolate_fit_reports_the_fit(tmp_path, capsys):
    folder = bent_curve(tmp_path)
    out = tmp_path / "sim"
    assert main(["ring", "simulate", "--pump-table", str(folder), "--voltage-kV", "4.5", "--extrapolate", "fit",
                 "--duration-s", "0.2", "--out", str(out), "--quiet"]) == 0
    assert "extrapolated (fit)" in capsys.readouterr().err
    ex = json.loads((out / "time_response.json").read_text())["summary"]["pump"]["extrapolation"]
    assert ex["mode"] == "fit" and ex["voltage_range_kV"] == [1.0, 3.0]
    a, b = _lstsq([dp * 10 / 15.0 for dp, _ in ROWS.values()])
    assert ex["pressure_fit"]["a_Pa_per_kV2"] == pytest.approx(a, rel=1e-12)
    assert ex["pressure_fit"]["b_Pa_per_kV"] == pytest.approx(b, rel=1e-12)
    qa, qb = _lstsq([q / 11.0 for _, q in ROWS.values()])
    assert ex["flow_fit"]["a_mL_min_per_kV2"] == pytest.approx(qa, rel=1e-12)
    assert ex["flow_fit"]["b_mL_min_per_kV"] == pytest.approx(qb, rel=1e-12)
    assert ex["pressure_fit"]["fit_over_table_at_last_row"] == pytest.approx((9 * a + 3 * b) / (118 * 10 / 15.0))


def test_fit_extrapolation_needs_two_rows(tmp_path):
    from ehdflow.errors import CaseError
    from rom.pump import load_pump_file

    with pytest.raises(CaseError) as exc:
        load_pump_file(short_curve(tmp_path, volts=(2.0,)), extrapolation="fit")
    assert exc.value.key == "pump.extrapolate" and "two rows" in str(exc.value)


# ---------------------------------------------------------------- 6. which pump model drives the ring, and why


@pytest.mark.filterwarnings("ignore::rom.dynamics.PumpFlowWarning")
def test_summaries_and_progress_name_the_pump_model_and_why(tmp_path, capsys):
    """The shipped robot (eq. 8, 'auto') is an ideal source; the same command on a pump-curve file is flow-limited:
    the summary's pump.model, its reason and the progress lines say so, and agree with the model the run used."""
    from rom.dynamics import RingModel

    out = tmp_path / "ds"
    args = ["ring", "duty-sweep", "--points", "2", "--duration-s", "0.3", "--voltage-kV", "3", "--out", str(out)]
    assert main(args) == 0
    err = capsys.readouterr().err
    pump = json.loads((out / "duty_sweep.json").read_text())["summary"]["pump"]
    assert pump["model"] == "ideal source" and "pump.characteristic = 'auto'" in pump["reason"]
    assert "polynomial" in pump["reason"] and "calibrated" in pump["reason"]
    assert "ring duty-sweep: 2/2 duties, 95 % [ideal source]" in err
    assert not RingModel.from_params(load_params()).flow_limited
    curve = short_curve(tmp_path)
    assert main(args + ["--pump-table", str(curve)]) == 0
    err = capsys.readouterr().err
    pump = json.loads((out / "duty_sweep.json").read_text())["summary"]["pump"]
    assert pump["model"] == "flow-limited pump table" and "--pump-table" in pump["reason"]
    assert pump["characteristic"].startswith("the line through Δp₀ and Q₀") and str(curve) in pump["curve"]
    assert "ring duty-sweep: 2/2 duties, 95 % [flow-limited pump table]" in err
    assert RingModel.from_params(load_params(PAPER_ROBOT, pump_table=curve)).flow_limited


@pytest.mark.parametrize("source, characteristic, model, said", [
    ("table", "ideal", "ideal source", "'ideal': the curve's pressure without its flow limit"),
    ("table", "characteristic", "flow-limited pump table", "'characteristic': flow-limited"),
    ("polynomial", "characteristic", "flow-limited polynomial", "eq. 9 read as the free flow Q₀"),
])
def test_the_pump_model_follows_the_characteristic_setting(tmp_path, source, characteristic, model, said):
    from rom.dynamics import RingModel
    from rom.pump_report import pump_model_summary

    if source == "table":
        robot = table_robot(tmp_path, short_curve(tmp_path), characteristic=characteristic)
    else:
        robot = tmp_path / "robot.toml"
        robot.write_text(PAPER_ROBOT.read_text().replace('source = "polynomial"', 'source = "polynomial"\n'
                                                         f'characteristic = "{characteristic}"'))
    params = load_params(robot)
    m = pump_model_summary(params)
    assert m["model"] == model and said in m["reason"]
    assert RingModel.from_params(params).flow_limited is (model != "ideal source")


def test_identify_summary_names_the_robots_pump_model(tmp_path):
    robot = table_robot(tmp_path, short_curve(tmp_path, volts=(1.0, 2.0, 4.0, 6.0)))
    out = tmp_path / "id"
    assert main(["ring", "identify", "--spec", str(fill_only_spec(tmp_path, robot)), "--samples", "2",
                 "--workers", "0", "--out", str(out)]) == 0
    pump = json.loads((out / "identify.json").read_text())["summary"]["pump"]
    assert pump["model"] == "flow-limited pump table" and pump["of"] == "the robot before sampling"
