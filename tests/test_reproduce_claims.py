"""reproduce's robot-claims table (one row per claim: the model's value and identify's verdict) and its calibration
rows at the operating point, from synthetic inputs (fast; the whole job is tests/test_reproduce.py, slow)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from ehdflow.config.case import load_case
from ehdflow.config.files import shipped
from ehdflow.config.paper import PAPER_EQ8, PAPER_EQ9
from ehdflow.config.ring import ClaimsSection
from ehdflow.config.schema import build_section
from ehdflow.jobs import reproduce as R
from rom.identify import CLAIMS, analyse


def _verdict(ok, value=0.0):
    return {"ok": bool(ok), "value": value, "violation": 0.0 if ok else 1.0}


def _results(met: dict, n: int, invalid: int = 0):
    """``n`` valid synthetic samples, claim c met in the samples ``met[c]``, plus ``invalid`` invalid ones."""
    screens = {"breakaway_possible": True, "momentum_ok": True, "flow_ratio": 2.0, "over_the_top_ratio": 0.5}
    out = [{"valid": True, "values": {}, "screens": screens,
            "claims": {c: _verdict(i in met.get(c, ()), float(i)) for c in CLAIMS}} for i in range(n)]
    out += [{"valid": False, "error": "bad", "values": {}, "claims": {c: _verdict(False) for c in CLAIMS}}
            for _ in range(invalid)]
    return out


#: 12 valid samples: peak in 0-5, fill in 6-11 (never together), steady in all, sway in none, the rest in 0-2
MET = {"peak": range(0, 6), "fill": range(6, 12), "steady": range(12), "sway": (), "response": range(3),
       "continuous": range(3)}


def _nominal():
    return {"valid": True, "claims": {
        "peak": _verdict(False, {"best_duty": 0.9, "fall_after_peak_fraction": 0.0}),
        "sway": _verdict(False, {"regime": "stuck", "sway_deg": 0.0}),
        "steady": _verdict(True, {"angular_velocity_rad_s": 0.75, "settled": True}),
        "response": _verdict(False, {"time_to_90pct_s": 5.5}),
        "continuous": _verdict(True, {"regime": "roll", "angular_velocity_rad_s": 1.1}),
        "fill": _verdict(False, 1.5)}}


def test_one_row_per_claim_with_the_model_value_and_the_search_verdict():
    claims = build_section(ClaimsSection, "claims", {})
    summary = analyse(_results(MET, 12, invalid=2), SimpleNamespace(claims=claims, unknowns=()))
    rows = R.claims_table(claims, _nominal(), summary)
    assert [r["claim"] for r in rows] == list(CLAIMS)
    by = {r["claim"]: r for r in rows}
    for c in CLAIMS:
        r = by[c]
        assert r["feasible_count"] == len(MET[c]) and r["valid_samples"] == 12
        assert r["feasible_fraction"] == pytest.approx(len(MET[c]) / 12, rel=1e-15)
        v = _nominal()["claims"][c]["value"]
        assert r["model_value"] == ({"best_volume_mL": v} if c == "fill" else v)
        assert r["model_meets_claim"] is _nominal()["claims"][c]["ok"]
        assert r["paper"] and r["source"]
    assert by["sway"]["verdict"] == "not met in any of 12 samples"
    assert by["steady"]["verdict"] == "feasible: met in 12 of 12 samples (100 %)"
    assert by["peak"]["verdict"] == "feasible: met in 6 of 12 samples (50 %)"
    # peak and fill are never met together where independence expects 6 * 6 / 12 = 3 samples: a conflict;
    # fill with response or continuous neither, but independence expects only 6 * 3 / 12 = 1.5 there
    assert by["peak"]["conflicts_with"] == ["fill"]
    assert by["fill"]["conflicts_with"] == ["continuous (too few samples to tell)", "peak",
                                            "response (too few samples to tell)"]
    assert "0.7" not in by["peak"]["paper"] and "70 ± 10 % duty" in by["peak"]["paper"]
    assert "0.8 ± 0.2 rad/s" in by["steady"]["paper"]


def test_the_report_has_the_claims_table_and_the_joint_fraction():
    claims = build_section(ClaimsSection, "claims", {"check_sway": False})
    summary = analyse(_results(MET, 12), SimpleNamespace(claims=claims, unknowns=()))
    rows = R.claims_table(claims, _nominal(), summary)
    assert "sway" not in [r["claim"] for r in rows] and len(rows) == len(CLAIMS) - 1
    md = R._claims_markdown(rows, summary, _nominal(), 12)
    table = [line for line in md if line.startswith("| ") and not line.startswith("| claim")]
    assert len(table) == len(rows)
    for r, line in zip(rows, table):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0].startswith(r["claim"]) and cells[5] == r["verdict"]
        assert cells[3] == ("yes" if r["model_meets_claim"] else "no")
    steady = next(line for line in table if line.startswith("| steady"))
    assert "angular_velocity_rad_s 0.75, settled yes" in steady
    # steady and fill are met together in 6 of 12, the rest never all at once: joint 0
    assert any("met in 0 of 12 valid samples (joint fraction 0" in line for line in md)
    assert "- never met together: peak and fill" in md


def test_without_a_search_every_claim_still_has_its_row():
    claims = build_section(ClaimsSection, "claims", {})
    rows = R.claims_table(claims, _nominal(), None)
    assert len(rows) == len(CLAIMS)
    assert all(r["verdict"].startswith("not searched") and r["feasible_fraction"] is None for r in rows)


def test_cli_defaults_match_the_job():
    from ehdflow.cli.main import REPRODUCE_IDENTIFY_SAMPLES, build_parser

    assert REPRODUCE_IDENTIFY_SAMPLES == (R.IDENTIFY_SAMPLES, R.QUICK_IDENTIFY_SAMPLES)
    ns = build_parser().parse_args(["reproduce", "--out", "x", "--identify-samples", "3"])
    assert ns.identify_samples == 3
    with pytest.raises(SystemExit):
        build_parser().parse_args(["reproduce", "--out", "x", "--identify-samples", "-1"])


def test_the_gap_cases_get_the_stated_load():
    case = load_case(shipped("cases/gap_family") / "gap1.2.toml", R.load_overrides())
    assert case.load == load_case(shipped(R.LOAD_CASE)).load and case.load.model == "channel"


def test_identify_robot_reads_the_pump_file(tmp_path):
    from rom.identify import load_spec
    from rom.params import params_from_dict
    from rom.pump import RingPumpCurve
    from tests.test_rom_pump_coupling import write_pump_curve

    path = write_pump_curve(tmp_path / "pc", pairs=10, volts=(1.0, 2.0, 4.0, 6.0))
    spec = R.identify_robot(load_spec(shipped(R.IDENTIFY_SPEC)), path)
    p = params_from_dict(spec.robot_raw, base_dir=spec.robot_dir)
    assert isinstance(p.pump.curve, RingPumpCurve) and p.pump.curve.pairs == 10
    assert spec.robot_raw["pump"]["table"] == str(path.resolve())


def _synthetic_curve(folder, q_free_over_op=1.6, Cp=40.0, Cq_op=9.0):
    """A pump_curve.csv on the voltages of eqs. 8-9: blocked pressure = C_p x eq. 8, operating flow =
    C_q x eq. 9, free flow = q_free_over_op x the operating flow."""
    folder.mkdir(parents=True)
    V = np.arange(1.0, 12.0)
    P = Cp * (PAPER_EQ8[0] * V ** 2 + PAPER_EQ8[1] * V)
    Q_op = Cq_op * (PAPER_EQ9[0] * V ** 2 + PAPER_EQ9[1] * V)
    Q0 = q_free_over_op * Q_op
    lines = ["voltage_kV,pressure_Pa,flow_rate_mL_min,pressure_unfactored_Pa,flow_rate_unfactored_mL_min,"
             "operating_flow_rate_unfactored_mL_min,operating_pressure_unfactored_Pa"]
    lines += [f"{v:.17g},{p:.17g},{q:.17g},{p:.17g},{q:.17g},{qo:.17g},{p / 2:.17g}" for v, p, q, qo in
              zip(V, P, Q0, Q_op)]
    (folder / "pump_curve.csv").write_text("\n".join(lines) + "\n")
    (folder / "pump_curve.json").write_text(json.dumps({"characteristic": {"load": {"model": "channel"}}}))
    return folder


def test_reproduce_calibrates_at_the_operating_point_with_intervals(tmp_path):
    """Against the shipped eqs. 8-9 samples (wherever they lie in 1-11 kV) the factors come back exactly, the
    free-flow C_q carries Q0/Q_op on top, and the rows give both intervals."""
    d = _synthetic_curve(tmp_path / "curve")
    calib = R._calibrate(tmp_path / "out", d, lambda *a: None)
    assert calib.fitted_against.startswith("operating")
    assert calib.cal.Cp.value == pytest.approx(40.0, rel=1e-12)
    assert calib.cal.Cq.value == pytest.approx(9.0, rel=1e-12)
    assert calib.free.Cq.value == pytest.approx(9.0 * 1.6, rel=1e-12)
    assert calib.fq.a == pytest.approx(PAPER_EQ9[0], rel=1e-9) and calib.fq.b == pytest.approx(PAPER_EQ9[1], rel=1e-9)
    rows = {r["quantity"]: r for r in R.calibration_rows(calib)}
    assert rows["C_q"]["ehdflow"] == calib.cal.Cq.value and "operating point" in rows["C_q"]["comment"]
    assert rows["C_q against the free flow Q0 (for comparison)"]["ehdflow"] == calib.free.Cq.value
    for q in ("C_p", "C_q"):
        lo, hi = rows[q]["per_voltage_range"]
        assert lo == pytest.approx(rows[q]["ehdflow"], rel=1e-12) and hi == pytest.approx(rows[q]["ehdflow"],
                                                                                          rel=1e-12)
        assert "95 %" in rows[q]["comment"] and "per voltage" in rows[q]["comment"]
    assert calib.as_dict()["against_free_flow"]["Cq"]["value"] == pytest.approx(14.4, rel=1e-12)


def test_reproduce_writes_the_claims_and_the_operating_point_factors(tmp_path, monkeypatch):
    """The job's glue with its heavy steps replaced: a synthetic 1.2 mm curve (calibrated for real), a stand-in
    breakdown study and ring studies, the claims evaluated for real on the robot driven by the recalibrated curve
    (no search: identify_samples = 0)."""
    from tests.test_rom_pump_coupling import write_pump_curve

    d = _synthetic_curve(tmp_path / "curves" / "gap1.2")
    write_pump_curve(d, pairs=10, cp=15.0, cq=11.0, volts=(1.0, 2.0, 4.0, 6.0, 8.0, 11.0))
    study = SimpleNamespace(recommendation={"gap_mm": 1.2, "reason": "stand-in"}, input_hash="x")
    model = SimpleNamespace(breakdown_voltage=lambda gap: 10e3)
    ring = ({"best_duty": 0.9}, {"steady_angular_velocity_rad_s": 0.5, "time_to_90pct_s": 1.0},
            {"sway_peak_to_peak_rad": 0.0, "regime": "roll"}, {"uniform": {"best_volume_mL": 1.5}})
    seen = {}
    for fig in ("pump_curves/pump_curves_combined.png", "pump_curves/gap1.2/pump_curve.png"):   # the report embeds
        (tmp_path / "out" / fig).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "out" / fig).write_bytes(b"\x89PNG\r\n\x1a\n")
    monkeypatch.setattr(R, "_pump_curves", lambda *a, **k: {"gap1.2": d})
    monkeypatch.setattr(R, "_breakdown", lambda *a, **k: (study, model))
    monkeypatch.setattr(R, "_ring", lambda out, table, *a, **k: seen.setdefault("table", table) and ring)
    s = R.reproduce(tmp_path / "out", quick=True, workers=0, log=lambda *a: None, progress=False,
                    identify_samples=0)
    assert json.loads(seen["table"].read_text())["scaling"]["Cq"] == pytest.approx(9.0, rel=1e-12)
    assert [r["claim"] for r in s["claims"]] == list(CLAIMS) and s["identify"] is None
    assert s["nominal_robot"]["valid"] and all(r["verdict"].startswith("not searched") for r in s["claims"])
    assert s["calibration"]["fitted_against"].startswith("operating")
    assert s["calibration"]["Cq"]["value"] == pytest.approx(9.0, rel=1e-12)
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Robot claims: the model's value and their feasibility" in md
    assert md.count("| not searched (identify_samples = 0) |") == len(CLAIMS)
    on_disk = json.loads((tmp_path / "out" / "report.json").read_text())
    assert on_disk["claims"] == json.loads(json.dumps(s["claims"]))
    assert on_disk["config"]["identify"] == {"spec": R.IDENTIFY_SPEC, "samples": 0}
