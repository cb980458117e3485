"""One pump end to end: ``calibrate`` writes a pump file that keeps pairs, Δp(Q), factors with intervals and their
provenance; ``ring ... --pump-file`` reads it and says which pump model drives the ring and why.

Synthetic curves: the simulation is exactly C_p × and C_q × a measured curve (factor mode divide), on 7 pairs (not
the robot's 10), so the pump file's per-pair values are known."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from ehdflow.cli.main import main
from ehdflow.config.units import KV, ML_PER_MIN
from ehdflow.errors import CaseError
from rom.pump_file import FORMAT, check_pump_file, load_params_with_pump_file

CP, CQ, PAIRS = 15.0, 0.02, 7
VOLTS = (1.0, 2.0, 3.0, 4.0, 5.0)


def measured(V):
    """The measured pump [Pa, mL/min] (eq. 8 with a larger flow so that the ring rolls)."""
    V = np.asarray(V, dtype=float)
    return 2.152 * V ** 2 - 2.031 * V + 1.0, 40.0 * V


def pressure_rise(dp0, q0, q):
    """A curved Δp(Q) per pair: dp0 (1 - (q/q0)^1.5)."""
    return dp0 * (1.0 - (q / q0) ** 1.5)


def write_curve_folder(folder, volts=VOLTS, json_beside=True, characteristic=True, response=False):
    """pump_curve.csv (+ pump_curve.json, pump_characteristic.csv, pump_response.json) as ehdflow writes them."""
    folder.mkdir(parents=True, exist_ok=True)
    P, Q = measured(volts)
    cols = ["voltage_kV", "pressure_Pa", "flow_rate_mL_min", "current_per_pair_uA", "pressure_unfactored_Pa",
            "flow_rate_unfactored_mL_min", "dp0_grid_band_Pa", "Q0_grid_band_mL_min", "grid_band_source"]
    rows = []
    for v, p, q in zip(volts, P, Q):
        raw_p, raw_q = CP * p, CQ * q
        rows.append({"voltage_kV": v, "pressure_Pa": raw_p, "flow_rate_mL_min": raw_q, "current_per_pair_uA": 0.5 * v,
                     "pressure_unfactored_Pa": raw_p, "flow_rate_unfactored_mL_min": raw_q,
                     "dp0_grid_band_Pa": 0.2 * raw_p if v <= 3 else "", "Q0_grid_band_mL_min": 0.1 * raw_q,
                     "grid_band_source": "stored grid study"})
    (folder / "pump_curve.csv").write_text(",".join(cols) + "\n" + "".join(
        ",".join(str(r[c]) for c in cols) + "\n" for r in rows))
    if json_beside:
        pts = [{**r, "pressure_per_pair_Pa": r["pressure_unfactored_Pa"] / PAIRS,
                "flow_rate_per_pair_mL_min": r["flow_rate_unfactored_mL_min"]} for r in rows]
        (folder / "pump_curve.json").write_text(json.dumps({
            "input_hash": "abc123", "case_file": "case.toml", "points": pts,
            "scaling": {"pairs": PAIRS, "arrangement": "series", "Cp": 1.0, "Cq": 1.0, "factor_mode": "divide"}}))
    if characteristic:
        lines = ["voltage_kV,flow_rate_per_pair_mL_min,pressure_rise_per_pair_Pa"]
        for r in rows:
            dp0, q0 = r["pressure_unfactored_Pa"] / PAIRS, r["flow_rate_unfactored_mL_min"]
            lines += [f"{r['voltage_kV']},{q:.12g},{pressure_rise(dp0, q0, q):.12g}" for q in np.linspace(0, q0, 6)]
        (folder / "pump_characteristic.csv").write_text("\n".join(lines) + "\n")
    if response:
        (folder / "pump_response.json").write_text(json.dumps({"voltages": [
            {"voltage_kV": 2.0, "tau_on_s": 0.01, "delay_on_s": 0.002, "tau_off_s": 0.02, "delay_off_s": 0.001}]}))
    return folder / "pump_curve.csv"


def write_measured(path, volts=np.arange(1.0, 12.0)):
    P, Q = measured(volts)
    path.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\n" + "".join(
        f"{v:g},{p:.12g},{q:.12g}\n" for v, p, q in zip(volts, P, Q)))
    return path


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """calibrate run once: (output folder, simulated CSV, measured CSV, printed text)."""
    root = tmp_path_factory.mktemp("pumpfile")
    sim = write_curve_folder(root / "curve", response=True)
    meas = write_measured(root / "measured.csv")
    out = root / "cal"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["calibrate", str(sim), "--measured", str(meas), "--out", str(out)]) == 0
    return out, sim, meas, buf.getvalue()


def test_calibrate_writes_a_pump_file_with_pairs_characteristic_factors_and_provenance(calibrated):
    out, sim, meas, printed = calibrated
    d = json.loads((out / "calibrated_pump.json").read_text())
    assert d["format"] == FORMAT and d["ehdflow_version"] and d["input_hash"]
    sc = d["scaling"]
    assert sc["pairs"] == PAIRS and sc["arrangement"] == "series" and sc["factor_mode"] == "divide"
    assert sc["Cp"] == pytest.approx(CP, rel=1e-9) and sc["Cq"] == pytest.approx(CQ, rel=1e-9)
    assert sc["Cp_ci95"][0] <= sc["Cp"] <= sc["Cp_ci95"][1]
    assert d["calibration"]["Cp"]["value"] == pytest.approx(CP, rel=1e-9) and d["calibration"]["Cp"]["n_points"] == 5
    pv = d["provenance"]
    assert pv["simulated_sha256"] == hashlib.sha256(sim.read_bytes()).hexdigest()
    assert pv["measured_sha256"] == hashlib.sha256(meas.read_bytes()).hexdigest()
    assert pv["voltages_overlapped_kV"] == list(VOLTS) and pv["voltages_left_out_kV"] == [6.0, 7, 8, 9, 10, 11]
    assert pv["pump_curve_input_hash"] == "abc123" and pv["characteristic"].endswith("pump_characteristic.csv")
    P, Q = measured(VOLTS)
    for pt, p, q, v in zip(d["points"], P, Q, VOLTS):
        assert pt["pressure_Pa"] == pytest.approx(p, rel=1e-9) and pt["flow_rate_mL_min"] == pytest.approx(q, rel=1e-9)
        assert pt["pressure_per_pair_Pa"] == pytest.approx(CP * p / PAIRS, rel=1e-9)
        assert len(pt["characteristic"]) == 6 and pt["current_per_pair_uA"] == pytest.approx(0.5 * v)
        assert pt["Q0_grid_band_mL_min"] == pytest.approx(0.1 * q, rel=1e-9)   # relative band kept
        assert (pt["dp0_grid_band_Pa"] is None) == (v > 3)
    assert d["response"]["voltages"][0]["tau_on_s"] == 0.01
    assert "pump file: 5 voltages, 7 pairs" in printed and "--pump-file" in printed
    cal = json.loads((out / "calibration.json").read_text())
    assert cal["pump_file"] == "calibrated_pump.json" and "calibrated_pump.json" in cal["files"]


def test_the_ring_reads_the_pump_file_as_calibrated(calibrated):
    out = calibrated[0]
    p = load_params_with_pump_file(None, out / "calibrated_pump.json")
    c = p.pump.curve
    P, Q = measured([3.0])
    assert c.pairs == PAIRS and p.pump.table_from == "--pump-file"
    assert c.pressure_per_pair(3.0 * KV) == pytest.approx(P[0] / PAIRS, rel=1e-9)
    assert c.flow_rate(3.0 * KV) == pytest.approx(Q[0] * ML_PER_MIN, rel=1e-9)
    # the curved Δp(Q) table, calibrated: the loss at a sample, 0.4 Q0, is dp0 0.4^1.5 per pair
    q0 = c.flow_rate(3.0 * KV)
    assert c.pair_loss(3.0 * KV)(0.4 * q0) == pytest.approx(P[0] / PAIRS * 0.4 ** 1.5, rel=1e-9)
    assert c.current_per_pair(3.0 * KV) == pytest.approx(1.5e-6)
    assert c.response is not None and c.response.at(2.0 * KV)[0] == pytest.approx(0.01)


def test_ring_simulate_with_the_pump_file_names_model_and_calibration(calibrated, tmp_path, capsys):
    out = calibrated[0]
    args = ["ring", "simulate", "--pump-file", str(out / "calibrated_pump.json"), "--voltage-kV", "3",
            "--duration-s", "1", "--out", str(tmp_path / "o")]
    assert main(args) == 0
    cap = capsys.readouterr()
    summary = json.loads((tmp_path / "o" / "time_response.json").read_text())["summary"]
    pump = summary["pump"]
    assert pump["model"] == "flow-limited pump table" and "--pump-file" in pump["reason"]
    assert "C_p = 15 (95 %" in pump["calibration"] and "measured.csv" in pump["calibration"]
    assert "the file's Δp(Q) table" in pump["characteristic"]
    assert "[flow-limited pump table]" in cap.err
    assert "calibrated_pump.json (response of" in pump["pump_response"]   # the response the file carries
    # with the same response file, the pump file as --pump-file and as --pump-table is the same motion
    resp = str(calibrated[1].with_name("pump_response.json"))
    speeds = []
    for flag in ("--pump-file", "--pump-table"):
        assert main(["ring", "simulate", flag, str(out / "calibrated_pump.json"), "--pump-response", resp,
                     "--voltage-kV", "3", "--duration-s", "1", "--quiet", "--out", str(tmp_path / flag)]) == 0
        speeds.append(json.loads((tmp_path / flag / "time_response.json").read_text())["summary"][
            "steady_angular_velocity_rad_s"])
    assert speeds[0] == pytest.approx(speeds[1], rel=1e-12) and speeds[0] == pytest.approx(
        summary["steady_angular_velocity_rad_s"], rel=1e-12)


def test_no_pump_file_without_a_pair_count(tmp_path, capsys):
    sim = write_curve_folder(tmp_path / "curve", json_beside=False)
    meas = write_measured(tmp_path / "measured.csv")
    assert main(["calibrate", str(sim), "--measured", str(meas), "--out", str(tmp_path / "cal")]) == 0
    assert "no pump file written" in capsys.readouterr().out
    assert not (tmp_path / "cal" / "calibrated_pump.json").exists()
    cal = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert cal["pump_file"] is None and "pair count is unknown" in cal["pump_file_note"]


@pytest.mark.parametrize("edit, field, allowed", [
    (lambda d: d.update(format="something"), "format", "'ehdflow pump file'"),
    (lambda d: d["scaling"].update(pairs=-1), "scaling.pairs", "a number > 0"),
    (lambda d: d["scaling"].update(arrangement="ring"), "scaling.arrangement", "'series' or 'parallel'"),
    (lambda d: d["scaling"].update(Cp_ci95=[20.0, 30.0]), "scaling.Cp_ci95", "low <= Cp"),
    (lambda d: d["points"][2].update(voltage_kV=1.5), "points[2].voltage_kV", "increasing"),
    (lambda d: d["points"][0].update(pressure_Pa="high"), "points[0].pressure_Pa", "a finite number >= 0"),
    (lambda d: d["points"][1].update(characteristic=[{"flow_rate_per_pair_mL_min": 1}]),
     "points[1].characteristic", "at least two samples"),
    (lambda d: d["response"]["voltages"][0].update(tau_on_s=-1), "response.voltages", "finite and >= 0"),
])
def test_a_malformed_pump_file_names_field_value_and_allowed(calibrated, tmp_path, capsys, edit, field, allowed):
    d = json.loads((calibrated[0] / "calibrated_pump.json").read_text())
    edit(d)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    with pytest.raises(CaseError) as exc:
        check_pump_file(bad)
    assert exc.value.key == f"--pump-file {field}" and allowed in exc.value.allowed
    assert main(["ring", "simulate", "--pump-file", str(bad), "--duration-s", "1", "--out", str(tmp_path / "o")]) == 2
    assert f"--pump-file {field}" in capsys.readouterr().err


def test_pump_file_and_pump_table_together_are_refused(calibrated, tmp_path, capsys):
    f = str(calibrated[0] / "calibrated_pump.json")
    assert main(["ring", "simulate", "--pump-file", f, "--pump-table", f, "--out", str(tmp_path / "o")]) == 2
    assert "--pump-table" in capsys.readouterr().err


def test_an_unbounded_factor_interval_is_null_with_its_reason(tmp_path):
    """Two measured voltages that disagree in shape leave one degree of freedom: the interval of k = 1/C_p holds 0,
    so C_p's is unbounded above; the pump file writes null and why, never an infinity."""
    sim = write_curve_folder(tmp_path / "curve", volts=(1.0, 2.0))
    P, Q = measured([1.0, 2.0])
    (tmp_path / "m.csv").write_text(f"voltage_kV,pressure_Pa,flow_rate_mL_min\n1,{3 * P[0]},{Q[0]}\n2,{P[1]},{Q[1]}\n")
    assert main(["calibrate", str(sim), "--measured", str(tmp_path / "m.csv"), "--out", str(tmp_path / "cal"),
                 "--quiet"]) == 0
    text = (tmp_path / "cal" / "calibrated_pump.json").read_text()
    sc = json.loads(text)["scaling"]
    assert sc["Cp_ci95"] is None and sc["Cp_ci95_note"].startswith("not estimated: unbounded")
    assert sc["Cq_ci95"] == [pytest.approx(CQ), pytest.approx(CQ)]   # the flow is exact: a zero-width interval
    assert "Infinity" not in text and check_pump_file(tmp_path / "cal" / "calibrated_pump.json")["scaling"] == sc


def test_a_sweep_with_the_pump_file_tags_its_progress_with_the_model(calibrated, tmp_path, capsys):
    f = str(calibrated[0] / "calibrated_pump.json")
    assert main(["ring", "duty-sweep", "--pump-file", f, "--voltage-kV", "3", "--points", "2", "--duration-s", "1",
                 "--out", str(tmp_path / "d")]) == 0
    err = capsys.readouterr().err
    assert "ring duty-sweep: 2/2 duties" in err and "[flow-limited pump table]" in err
    s = json.loads((tmp_path / "d" / "duty_sweep.json").read_text())["summary"]
    assert s["pump"]["curve"] == f"pump file {f}" and "C_q = 0.02" in s["pump"]["calibration"]
