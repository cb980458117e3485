"""What a user reads of a pump curve: every pump_curve.csv row with its intervals, the flow state of each of its
states and a coupling column that means what its note says; pump_curve.png with the intervals, the band and the
fit, pump_characteristic.png in the same scaling with straight segments; every intersection of a load with a
characteristic that is not monotone.

No solver runs: the records are built by hand (what ``point_record`` stores that the rows read) and written
through ``write_curve``; the tests read the files back (CSV cells, JSON entries, PNG text chunks).

Per pair, the synthetic characteristic at each voltage V [kV] has five states at Q = 0, 1, 2, 3, 4 V mL/min
(blocked to free). At ``HUMP_KV`` it is not monotone: Δp per pair 10, 2, 9, 3, 0 Pa, which 10 pairs in series
(no factors) make 100, 20, 90, 30, 0 Pa at Q = 0, 1, 2, 3, 4 mL/min; a load of 30 Pa per mL/min cuts the
straight segments three times, by hand: 100 − 80 Q = 30 Q at Q = 10/11; 70 Q − 50 = 30 Q at Q = 5/4 (the
pump's pressure rising: unstable); 210 − 60 Q = 30 Q at Q = 7/3 (Δp 70 Pa, the largest flow, reported).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from ehdflow.config.case import load_case
from ehdflow.config.units import ML_PER_MIN, MM
from ehdflow.io.figures import read_png_text
from ehdflow.pump import report
from ehdflow.pump.characteristic import Characteristic, operating_point
from ehdflow.pump.curve import STEADY_STATUS, pump_rows
from ehdflow.pump.load import HydraulicLoad

DEPTH_MM = 8.0  # the default geometry.depth_mm
BRANCHES = ("free", "flow_0.75", "loaded", "flow_0.25", "blocked")
HUMP_KV = 3.0


def sample(branch, q_mL_min, dp_Pa, state="steady_stable", **extra) -> dict:
    return {"branch": branch, "flow_state": state, "flow_rate_per_pair_mL_min": q_mL_min,
            "flow_rate_per_pair_m2_s": q_mL_min * ML_PER_MIN / (DEPTH_MM * MM), "pressure_rise_per_pair_Pa": dp_Pa,
            "electrical_power_per_pair_W": 1e-3, "current_per_pair_uA": 1.0, **extra}


def record(V: float, coupling="two_way", re_e=0.3, averaged=False) -> dict:
    """A pump point at V [kV]: Δp₀ 7.5 V² Pa and Q₀ 4 V mL/min per pair, a straight characteristic (the hump
    one at ``HUMP_KV``); ``averaged``: its blocked state time-averaged (95 % half-width 0.3 Pa per pair, at the
    stated 90 % 0.25 Pa, status imprecise), its others steady."""
    dp0 = 10.0 if V == HUMP_KV else 7.5 * V ** 2
    q0 = 4.0 * V if V != HUMP_KV else 4.0
    shape = (0.0, 0.3, 0.9, 0.2, 1.0) if V == HUMP_KV else (0.0, 0.25, 0.5, 0.75, 1.0)
    samples = []
    for k, b in enumerate(BRANCHES):
        extra = {}
        state = "steady_unstable" if b == "loaded" else "steady_stable"
        if b == "blocked" and averaged:
            state = "time_averaged"
            extra = {"pressure_rise_per_pair_Pa_ci95": 0.3, "pressure_rise_per_pair_Pa_ci": 0.25,
                     "average_confidence": 0.9, "average_status": "imprecise"}
        samples.append(sample(b, q0 * (1 - k / 4), dp0 * shape[k], state, **extra))
    worst = "time_averaged" if averaged else "steady_unstable"
    return {"voltage_kV": V, "pressure_per_pair_Pa": dp0, "flow_rate_per_pair_mL_min": q0,
            "flow_rate_per_pair_m2_s": q0 * ML_PER_MIN / (DEPTH_MM * MM), "flow_state": worst,
            "coupling": coupling, "electric_reynolds": re_e, "one_way_adequate": True, "efficiency": 0.01,
            "characteristic": samples}


def write_case(folder: Path, *lines: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "case.toml"
    path.write_text('[case]\nname = "outputs test"\n' + "\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """write_curve of 1, 2 (blocked state time-averaged) and 4 kV, default scaling (10 pairs in series, Δp / 15,
    Q / 11), no load: (output folder, CSV rows, pump_curve.json)."""
    out = tmp_path_factory.mktemp("curve")
    case = load_case(write_case(out / "case"))
    rows = pump_rows(case, {0: [record(1.0, re_e=0.01), record(2.0, averaged=True), record(4.0, re_e=0.3)]})
    report.write_curve(out, case, rows, 1.0)
    cells = list(csv.DictReader(open(out / "pump_curve.csv", encoding="utf-8")))
    return out, cells, json.loads((out / "pump_curve.json").read_text(encoding="utf-8"))


def test_every_row_carries_its_statistical_interval_or_says_it_is_not_estimated(written):
    """2 kV: the blocked state's 0.3 Pa per pair is 10 × 0.3 / 15 = 0.2 Pa of the pump (0.25 Pa at 90 %:
    1/6 Pa), status imprecise; its Q₀ (free, steady) and every state of 1 and 4 kV: empty cells and the
    status ``not estimated (steady state)``."""
    _, cells, _ = written
    timed = cells[1]
    assert float(timed["dp0_ci95_Pa"]) == pytest.approx(0.2, rel=1e-9)
    assert float(timed["dp0_ci_Pa"]) == pytest.approx(0.25 * 10 / 15, rel=1e-9)
    assert timed["dp0_average_status"] == "imprecise" and float(timed["average_confidence"]) == 0.9
    assert timed["Q0_ci95_mL_min"] == "" and timed["Q0_average_status"] == STEADY_STATUS
    for c in (cells[0], cells[2]):
        assert c["dp0_ci95_Pa"] == c["Q0_ci95_mL_min"] == c["dp0_ci_Pa"] == c["Q0_ci_mL_min"] == ""
        assert c["dp0_average_status"] == c["Q0_average_status"] == STEADY_STATUS == "not estimated (steady state)"
    for c in cells:  # and the grid band beside it, here not estimated
        assert c["grid_band_source"] == "not estimated" and c["dp0_grid_band_Pa"] == ""


def test_every_row_names_the_flow_state_of_each_of_its_states(written):
    _, cells, data = written
    c = cells[1]
    assert c["flow_state"] == "time_averaged"   # the least steady of them, as before
    assert c["flow_states"] == ("free: steady_stable; flow_0.75: steady_stable; loaded: steady_unstable; "
                                "flow_0.25: steady_stable; blocked: time_averaged")
    assert (c["free_flow_state"], c["loaded_flow_state"], c["blocked_flow_state"]) == \
        ("steady_stable", "steady_unstable", "time_averaged")
    assert cells[0]["blocked_flow_state"] == "steady_stable"
    assert data["points"][1]["blocked_flow_state"] == "time_averaged"


def test_the_coupling_columns_mean_what_the_note_says(written, tmp_path):
    """Two-way at Re_E 0.3: one_way_adequate false (a one-way solve would not hold), coupling_adequate true (the
    two-way solve does), no warning; one-way at Re_E 0.3: both false and the warning; Re_E 0.01: both true."""
    _, cells, data = written
    assert (cells[0]["one_way_adequate"], cells[0]["coupling_adequate"]) == ("True", "True")   # Re_E 0.01
    assert (cells[2]["one_way_adequate"], cells[2]["coupling_adequate"]) == ("False", "True")  # two-way, 0.3
    assert "Re_E = U0/(K V/G) >= 0.05" in data["coupling_note"] and "coupling_adequate" in data["coupling_note"]
    assert data["one_way_coupling_inadequate_at_kV"] == []
    assert "one_way_coupling" not in {w["kind"] for w in data["validity_warnings"]}
    case = load_case(write_case(tmp_path / "c", "[flow]", "coupling = 'one_way'"))
    rows = pump_rows(case, {0: [record(1.0, "one_way", 0.01), record(2.0, "one_way", 0.3)]})
    report.write_curve(tmp_path / "ow", case, rows, 1.0)
    ow = list(csv.DictReader(open(tmp_path / "ow" / "pump_curve.csv", encoding="utf-8")))
    assert [(r["one_way_adequate"], r["coupling_adequate"]) for r in ow] == [("True", "True"), ("False", "False")]
    js = json.loads((tmp_path / "ow" / "pump_curve.json").read_text(encoding="utf-8"))
    assert js["one_way_coupling_inadequate_at_kV"] == [2.0]
    assert [w["voltages_kV"] for w in js["validity_warnings"] if w["kind"] == "one_way_coupling"] == [[2.0]]


def test_pump_curve_png_draws_intervals_band_and_fit_in_one_stated_scaling(written):
    out, cells, data = written
    meta = read_png_text(out / "pump_curve.png")
    assert meta["Title"] == "pump curve, per pump: 10 pairs in series, Δp / C_p, Q / C_q (C_p = 15, C_q = 11)"
    drawn = json.loads(meta["ehdflow"])
    p = drawn["pressure_Pa"]
    assert p["values"] == pytest.approx([float(c["pressure_Pa"]) for c in cells], rel=1e-9)
    assert p["interval_95"][0] is None and p["interval_95"][1] == pytest.approx(0.2) and p["interval_95"][2] is None
    # the drawn fit is pump_curve.json's: P = 10 · 7.5 V² / 15 = 5 V² exactly
    assert p["fit"]["a"] == pytest.approx(data["fits"]["pressure_Pa"]["a"], rel=1e-12) == pytest.approx(5.0)
    assert p["fit"]["b"] == pytest.approx(0.0, abs=1e-9)
    assert drawn["flow_rate_mL_min"]["fit"]["a"] == pytest.approx(data["fits"]["flow_rate_mL_min"]["a"], rel=1e-12)
    assert drawn["band_source"] == "grid band: not estimated"


def test_the_band_is_drawn_where_a_stored_study_gives_one(tmp_path):
    from ehdflow.config.schema import section_dict
    from ehdflow.config.sections import GridSection

    study = {"case_family": "f", "grid": section_dict(GridSection()), "created": "2025-01-01T00:00:00+00:00",
             "method": "by hand", "voltages_kV": [1.0, 4.0], "dp0_rel": [0.1, 0.1], "Q0_rel": [0.2, 0.2]}
    (tmp_path / "case").mkdir()
    (tmp_path / "case" / "band.json").write_text(json.dumps(study), encoding="utf-8")
    case = load_case(write_case(tmp_path / "case", "[pump]", 'grid_band_file = "band.json"'))
    rows = pump_rows(case, {0: [record(1.0), record(2.0), record(4.0)]})
    report.write_curve(tmp_path / "o", case, rows, 1.0)
    drawn = json.loads(read_png_text(tmp_path / "o" / "pump_curve.png")["ehdflow"])
    assert drawn["pressure_Pa"]["grid_band"] == pytest.approx([0.5, 2.0, 8.0])   # 10 % of 5 V²
    assert drawn["band_source"] == "grid band (stored grid study)"


def test_characteristic_png_is_in_the_scaling_of_pump_curve_png_with_straight_segments(written):
    out, _, _ = written
    meta = read_png_text(out / "pump_characteristic.png")
    curve = read_png_text(out / "pump_curve.png")
    scaling = json.loads(curve["ehdflow"])["scaling"]
    drawn = json.loads(meta["ehdflow"])
    assert drawn["scaling"] == scaling and scaling in meta["Title"] and "straight" in meta["Title"]
    assert drawn["segments"] == "straight"
    v2 = next(v for v in drawn["voltages"] if v["voltage_kV"] == 2.0)
    # factored as pump_curve.csv: blocked Δp 10 · 30 / 15 = 20 Pa (pump_curve.png's P at 2 kV), free Q 8 / 11
    assert max(v2["pressure_rise_Pa"]) == pytest.approx(20.0) and max(v2["flow_rate_mL_min"]) == pytest.approx(8 / 11)
    table = list(csv.DictReader(open(out / "pump_characteristic.csv", encoding="utf-8")))
    ours = sorted((float(t["flow_rate_factored_mL_min"]), float(t["pressure_rise_factored_Pa"])) for t in table
                  if float(t["voltage_kV"]) == 2.0)
    drawn_pts = list(zip(v2["flow_rate_mL_min"], v2["pressure_rise_Pa"]))
    assert len(ours) == len(drawn_pts) == 5
    for (qa, pa), (qb, pb) in zip(ours, drawn_pts):   # the CSV's 10 digits
        assert qa == pytest.approx(qb, rel=1e-9, abs=1e-12) and pa == pytest.approx(pb, rel=1e-9, abs=1e-12)


def test_a_straight_segment_is_what_the_operating_point_is_found_on():
    """Between two samples the characteristic is the chord, not a cubic: Δp(0.5) of samples (0, 1), (1, 0) plus a
    third at (2, 0) is exactly 0.5 (a spline through them would not be)."""
    ch = Characteristic.from_samples([0.0, 1.0, 2.0], [1.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    assert float(ch.pressure(0.5)) == 0.5 and float(ch.pressure(1.5)) == 0.0


def test_every_intersection_with_a_load_is_found_with_its_stability():
    q = [0.0, 1.0, 2.0, 3.0, 4.0]
    ch = Characteristic.from_samples(q, [100.0, 20.0, 90.0, 30.0, 0.0], [1.0] * 5)
    op = operating_point(ch, HydraulicLoad(30.0))
    assert [i.flow_rate for i in op.intersections] == pytest.approx([10 / 11, 5 / 4, 7 / 3], rel=1e-12)
    assert [i.pressure_rise for i in op.intersections] == pytest.approx([300 / 11, 37.5, 70.0], rel=1e-12)
    assert [i.stable for i in op.intersections] == [True, False, True]
    assert op.flow_rate == pytest.approx(7 / 3, rel=1e-12) and "3 times" in op.notes[0]


def test_multiple_operating_points_reach_the_csv_the_json_the_warnings_and_the_plot(tmp_path):
    case = load_case(write_case(tmp_path / "c", "[pump]", "factor_mode = 'none'", "[load]", "model = 'resistance'",
                                "resistance_Pa_min_per_mL = 30"))
    rows = pump_rows(case, {0: [record(1.0), record(HUMP_KV)]})
    out = tmp_path / "o"
    report.write_curve(out, case, rows, 1.0)
    cells = list(csv.DictReader(open(out / "pump_curve.csv", encoding="utf-8")))
    hump = cells[1]
    assert hump["operating_points_count"] == "3" and cells[0]["operating_points_count"] == "1"
    assert [float(x) for x in hump["operating_flow_rates_mL_min"].split(";")] == pytest.approx([10 / 11, 1.25, 7 / 3])
    assert [float(x) for x in hump["operating_pressures_Pa"].split(";")] == pytest.approx([300 / 11, 37.5, 70.0])
    assert hump["operating_points_stable"] == "true; false; true"
    assert float(hump["operating_flow_rate_mL_min"]) == pytest.approx(7 / 3)
    assert hump["operating_points_unfactored_count"] == "3"          # no factors: the same pump
    data = json.loads((out / "pump_curve.json").read_text(encoding="utf-8"))
    ops = {p["voltage_kV"]: p for p in data["characteristic"]["operating_points"]}
    listed = ops[HUMP_KV]["operating_intersections"]
    assert [p["flow_rate_mL_min"] for p in listed] == pytest.approx([10 / 11, 1.25, 7 / 3])
    assert [p["reported"] for p in listed] == [False, False, True]
    assert data["characteristic"]["not_monotone_at_kV"] == [HUMP_KV]
    warn = [w for w in data["validity_warnings"] if w["kind"] == "multiple_operating_points"]
    assert len(warn) == 1 and warn[0]["voltages_kV"] == [HUMP_KV] and "0.9090909091" in warn[0]["message"]
    drawn = json.loads(read_png_text(out / "pump_characteristic.png")["ehdflow"])
    plotted = next(v for v in drawn["voltages"] if v["voltage_kV"] == HUMP_KV)["operating_points"]
    assert [p["flow_rate_mL_min"] for p in plotted] == pytest.approx([10 / 11, 1.25, 7 / 3])
    assert "per pump: 10 pairs in series, unfactored" in read_png_text(out / "pump_curve.png")["Title"]


def test_a_point_warning_holding_a_semicolon_is_one_warning():
    """The pump point's own messages are kept whole (``validity_warning_list``): "…; set flow.inertia = true" is
    one warning, not a second one reading "set flow.inertia = true at 1, 2 kV"."""
    msg = "Stokes flow beyond its range: Re = 117 >= 1; set flow.inertia = true"
    rows = [{"voltage_kV": v, "validity_warnings": msg, "validity_warning_list": [msg]} for v in (1.0, 2.0)]
    kinds = [w["message"] for w in report.validity_warnings(rows)]
    assert kinds == [f"{msg} at 1, 2 kV"]


def test_the_combined_figure_states_its_one_scaling_or_that_they_differ(tmp_path):
    case = load_case(write_case(tmp_path / "c"))
    other = load_case(write_case(tmp_path / "d", "[pump]", "factor_mode = 'none'"))
    for name, c in (("a", case), ("b", case), ("u", other)):
        report.write_curve(tmp_path / name, c, pump_rows(c, {0: [record(1.0), record(2.0)]}), 1.0)
    report.plot_combined(tmp_path, [("a", {"out": str(tmp_path / "a")}), ("b", {"out": str(tmp_path / "b")})])
    title = read_png_text(tmp_path / "pump_curves_combined.png")["Title"]
    assert title == "pump curves, per pump: 10 pairs in series, Δp / C_p, Q / C_q (C_p = 15, C_q = 11)"
    report.plot_combined(tmp_path, [("a", {"out": str(tmp_path / "a")}), ("u", {"out": str(tmp_path / "u")})])
    title = read_png_text(tmp_path / "pump_curves_combined.png")["Title"]
    assert title.startswith("pump curves of different scalings (") and "unfactored" in title


def test_one_operating_point_is_printed_with_how_sure_it_is():
    from ehdflow.jobs.pump_curve import point_text

    timed = {"voltage_kV": 2.0, "pressure_Pa": 20.0, "flow_rate_mL_min": 0.5, "dp0_ci95_Pa": 0.2,
             "Q0_ci95_mL_min": None, "dp0_grid_band_Pa": 7.8, "Q0_grid_band_mL_min": 0.12,
             "dp0_average_status": "converged", "Q0_average_status": STEADY_STATUS}
    assert point_text(timed) == ("one operating point at 2 kV: P = 20 Pa (± 0.2 Pa statistical, 95 %; grid band "
                                 "± 7.8 Pa), Q = 0.5 mL/min (statistical interval not estimated (steady state); "
                                 "grid band ± 0.12 mL/min)")
    short = {**timed, "dp0_ci95_Pa": None, "dp0_average_status": "too_short"}
    assert "P = 20 Pa (statistical interval too_short; grid band ± 7.8 Pa)" in point_text(short)
    bare = {"voltage_kV": 1.0, "pressure_Pa": 5.0, "flow_rate_mL_min": 0.25}
    assert point_text(bare).count("not estimated") == 4
