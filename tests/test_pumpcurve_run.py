"""Pump curves from the solver: V² scaling, injection onset, caching/resume, outputs."""

import csv
import json

import numpy as np
import pytest

import ehdflow.pump.curve as curve
from ehdflow.cli.main import main
from ehdflow.config.case import load_case

CASE = "cases/paper_pump_curve.toml"
#: the approximation in which the similarity laws below are exact, and which the workflow tests use for speed
ONE_WAY_STOKES = ["flow.coupling='one_way'", "flow.inertia=false"]
COARSE = ["grid.h_min_mm=0.05", "grid.h_max_mm=0.2"]


def test_pressure_scales_as_V_squared_without_diffusion():
    """Constant injection strength, no diffusion: q0 ∝ V, φ ∝ V, q ∝ V, so f = qE ∝ V² exactly."""
    c = load_case(CASE, ["pump.voltage_max_kV=3", "charge.diffusion=false", *ONE_WAY_STOKES])
    rows = curve.compute_levels(c, [0])[0]
    P = np.array([r["pressure_per_pair_Pa"] for r in rows])
    Q = np.array([r["flow_rate_per_pair_m2_s"] for r in rows])
    np.testing.assert_allclose(P / P[0], [1, 4, 9], rtol=1e-6)
    np.testing.assert_allclose(Q / Q[0], [1, 4, 9], rtol=1e-6)
    assert np.all(P > 0) and np.all(Q > 0)  # pumping from emitter towards collector


def test_field_dependent_injection_shows_its_onset():
    c = load_case(CASE, ["pump.voltage_max_kV=4", *ONE_WAY_STOKES, "charge.injection_law='linear_onset'",
                         "charge.injection_onset_V_m=8e6", "charge.injection_E_ref_V_m=1e7",
                         "charge.injection_q_ref_C_m3=0.4"])
    P = np.array([r["pressure_per_pair_Pa"] for r in curve.compute_levels(c, [0])[0]])
    assert abs(P[0]) < 1e-9 and abs(P[1]) < 1e-9  # no injection below the onset field
    assert P[2] > 0 and P[3] / P[2] > (4 / 3) ** 2  # then faster than V²


def test_resumed_curve_recomputes_nothing(tmp_path, monkeypatch):
    c = load_case(CASE, ["pump.voltage_max_kV=3", *ONE_WAY_STOKES])
    first = curve.compute_levels(c, [0], tmp_path)[0]
    calls = []
    real = curve.pair_pump_point
    monkeypatch.setattr(curve, "pair_pump_point", lambda *a, **k: calls.append(a) or real(*a, **k))
    again = curve.compute_levels(c, [0], tmp_path)[0]
    assert calls == [] and again == first
    # a finer sweep computes only its new voltages (1.5 and 2.5 kV); relabelled or rescaled cases reuse points
    finer = load_case(CASE, ["pump.voltage_max_kV=3", "pump.voltage_step_kV=0.5", "pump.pressure_factor_Cp=3",
                             "case.name='other'", *ONE_WAY_STOKES])
    curve.compute_levels(finer, [0], tmp_path)
    assert [a[2] for a in calls] == [1500.0, 2500.0]
    # a physical change recomputes
    curve.compute_levels(load_case(CASE, ["pump.voltage_max_kV=2", "liquid.viscosity_Pa_s=2e-3", *ONE_WAY_STOKES]),
                         [0], tmp_path)
    assert len(calls) == 4


def test_pump_curve_command_writes_labelled_outputs(tmp_path):
    out = tmp_path / "pc"
    assert main(["pump-curve", CASE, "--out", str(out), "--workers", "0", "--quiet",
                 "--set", "pump.voltage_max_kV=3", "--set", "pump.arrangement='parallel'",
                 *[a for c in COARSE for a in ("--set", c)]]) == 0
    rows = list(csv.DictReader(open(out / "pump_curve.csv")))
    assert [float(r["voltage_kV"]) for r in rows] == [1.0, 2.0, 3.0]
    for col in ("pressure_Pa", "flow_rate_mL_min", "current_uA", "pressure_per_pair_Pa",
                "flow_rate_per_pair_mL_min", "breakdown_verdict"):
        assert col in rows[0]
    r = rows[1]
    # parallel: pump pressure = pair pressure / C_p, pump flow = 10 pairs x pair flow / C_q
    # (the CSV holds 10 significant digits: two roundings, each up to 5e-10 relative)
    assert float(r["pressure_Pa"]) == pytest.approx(float(r["pressure_per_pair_Pa"]) / 15, rel=1e-9)
    assert float(r["flow_rate_mL_min"]) == pytest.approx(10 * float(r["flow_rate_per_pair_mL_min"]) / 11, rel=1e-9)
    s = json.loads((out / "pump_curve.json").read_text())
    assert s["scaling"]["arrangement"] == "parallel" and s["scaling"]["factor_mode"] == "divide"
    # two-way, the curve is close to but not exactly aV² + bV (the charge is swept by its own flow)
    assert s["fits"]["pressure_Pa"]["r_squared"] > 0.99 and len(s["input_hash"]) == 64
    assert (out / "pump_curve.png").stat().st_size > 10_000


def test_calibrate_command_on_the_shipped_example(tmp_path):
    out = tmp_path / "pc"
    # calibrate's input handling does not depend on the coupling: the fast one-way Stokes curve
    assert main(["pump-curve", CASE, "--out", str(out), "--workers", "0", "--quiet",
                 *[a for c in ONE_WAY_STOKES for a in ("--set", c)]]) == 0
    assert main(["calibrate", str(out / "pump_curve.csv"), "--measured", "data/paper_eq8_eq9.csv",
                 "--out", str(tmp_path / "cal")]) == 0
    cal = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert cal["Cp"]["ci95"][0] <= cal["Cp"]["value"] <= cal["Cp"]["ci95"][1]
    assert cal["Cp"]["value"] > 1 and cal["Cq"]["value"] > 1


def test_breakdown_reads_what_pump_curve_writes(tmp_path):
    """pump_curve.csv carries the case's electrode gap (gap_mm): ``breakdown --pump-curves`` takes what
    ``pump-curve`` writes as it is (a --vary family's folder, one curve's folder or its CSV) and keys each
    curve by its gap, with its voltages and pressures."""
    from ehdflow.config.units import KV, MM
    from ehdflow.pump.table import read_pump_curves

    fast = [a for c in (*ONE_WAY_STOKES, *COARSE) for a in ("--set", c)]
    pc = tmp_path / "pc"
    assert main(["pump-curve", CASE, "--out", str(pc), "--workers", "0", "--quiet", "--set", "pump.voltage_max_kV=3",
                 "--vary", "geometry.gap_mm=0.9,1.2", *fast]) == 0
    written = {}
    for gap in (0.9, 1.2):
        rows = list(csv.DictReader(open(pc / f"gap_mm={gap:g}" / "pump_curve.csv")))
        assert [float(r["gap_mm"]) for r in rows] == [gap] * 3
        written[gap] = ([float(r["voltage_kV"]) for r in rows], [float(r["pressure_Pa"]) for r in rows])
        assert written[gap][0] == [1.0, 2.0, 3.0]
    assert written[0.9][1] != written[1.2][1]  # two different curves
    bd = tmp_path / "bd"
    assert main(["breakdown", CASE, "--out", str(bd), "--quiet", "--gaps-mm", "0.9,1.2", "--voltages-kV", "1:3:1",
                 "--target-kV", "2.5", "--pump-curves", str(pc), *fast]) == 0
    per_case = json.loads((bd / "breakdown.json").read_text())["per_case"]
    assert sorted(p["gap_mm"] for p in per_case) == [0.9, 1.2]
    for p in per_case:
        v, P = written[p["gap_mm"]]
        assert not p["pump_curve_fallback"]
        assert p["pump_curve"] == str(pc / f"gap_mm={p['gap_mm']:g}" / "pump_curve.csv")
        assert p["pressure_at_target_Pa"] == pytest.approx(np.interp(2.5, v, P), rel=1e-9)
    # one curve: its output folder and its CSV read back the same gap, voltages and pressures
    for path in (pc / "gap_mm=1.2", pc / "gap_mm=1.2" / "pump_curve.csv"):
        (gap, c), = read_pump_curves([path]).items()
        assert gap == pytest.approx(1.2 * MM, rel=1e-12) and c.gap == gap
        assert [x / KV for x in c.voltage_V] == written[1.2][0] and list(c.pressure_Pa) == written[1.2][1]
