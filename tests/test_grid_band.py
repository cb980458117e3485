"""The grid band of every pump_curve.csv row (``ehdflow.pump.grid_band``): from the run's own grid study, from a
stored grid study (``[pump] grid_band_file``) interpolated in V, or "not estimated"; the stored file's checks and
writer; the band in pump_curve.json and pump_curve.png.

No solver runs: the records of ``pump_rows`` are built by hand (what ``point_record`` stores that the rows read).
The case's default scaling is 10 pairs in series, divided by C_p = 15 and C_q = 11, so a pair's Δp₀ of 7.5 V² Pa
is a pump pressure of 5 V² Pa and a pair's Q₀ of 11 V mL/min a pump flow of V mL/min (V in kV).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import pytest

from ehdflow.cli.main import main
from ehdflow.config.case import load_case
from ehdflow.config.schema import section_dict
from ehdflow.config.sections import GridSection
from ehdflow.config.units import ML_PER_MIN, MM
from ehdflow.errors import CaseError
from ehdflow.pump import grid_band, report
from ehdflow.pump.curve import pump_rows
from ehdflow.pump.table import pump_curve_csv_text

DEPTH_MM = 8.0  # the default geometry.depth_mm
VOLTAGES = (0.5, 1.0, 2.0, 4.0, 5.0, 6.0)
#: the stored study of the tests: relative bands at 1, 3 and 5 kV
STUDY = {"voltages_kV": [1.0, 3.0, 5.0], "dp0_rel": [0.10, 0.04, 0.02], "Q0_rel": [0.2, 0.1, 0.0]}
#: by hand from STUDY: V -> (dp0_rel, Q0_rel, beyond the study's voltages)
EXPECTED_REL = {0.5: (0.10, 0.2, True), 1.0: (0.10, 0.2, False), 2.0: (0.07, 0.15, False),
                4.0: (0.03, 0.05, False), 5.0: (0.02, 0.0, False), 6.0: (0.02, 0.0, True)}


def record(V: float, dp_pair: float | None = None, q_pair_mL_min: float | None = None, characteristic=()) -> dict:
    """What ``pump_rows`` reads of a ``point_record``: Δp₀ = 7.5 V² Pa and Q₀ = 11 V mL/min per pair by default."""
    dp = 7.5 * V ** 2 if dp_pair is None else dp_pair
    q = 11.0 * V if q_pair_mL_min is None else q_pair_mL_min
    return {"voltage_kV": V, "pressure_per_pair_Pa": dp, "flow_rate_per_pair_mL_min": q,
            "flow_rate_per_pair_m2_s": q * ML_PER_MIN / (DEPTH_MM * MM), "flow_state": "steady_stable",
            "characteristic": list(characteristic)}


def write_case(folder: Path, pump: str = "", grid: str = "") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "case.toml"
    path.write_text(f'[case]\nname = "band test"\n[pump]\n{pump}\n[grid]\n{grid}\n', encoding="utf-8")
    return path


def write_study(path: Path, grid=None, **changes) -> Path:
    data = {"case_family": "band family", "grid": section_dict(GridSection()) if grid is None else grid,
            "created": "2025-01-01T00:00:00+00:00", "method": "by hand", **STUDY, **changes}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def csv_rows(rows) -> list[dict]:
    return list(csv.DictReader(io.StringIO(pump_curve_csv_text(rows))))


@pytest.fixture
def stored(tmp_path):
    """A case naming a stored study of its own grid (relative to the case file), and the study's path."""
    study = write_study(tmp_path / "cases" / "band.json")
    return load_case(write_case(tmp_path / "cases", 'grid_band_file = "band.json"')), study


# ---------------------------------------------------------------- the stored band


def test_stored_band_is_linear_in_V_and_held_beyond_the_study(stored):
    case, _ = stored
    rows = pump_rows(case, {0: [record(V) for V in VOLTAGES]})
    table = csv_rows(rows)
    for V, row, cells in zip(VOLTAGES, rows, table):
        rel_p, rel_q, beyond = EXPECTED_REL[V]
        assert row["pressure_Pa"] == pytest.approx(5.0 * V ** 2) and row["flow_rate_mL_min"] == pytest.approx(V)
        # the CSV itself: absolute half-widths in the row's own units (Pa, mL/min of the pump after scaling)
        assert float(cells["dp0_grid_band_Pa"]) == pytest.approx(rel_p * 5.0 * V ** 2, rel=1e-9)
        assert float(cells["Q0_grid_band_mL_min"]) == pytest.approx(rel_q * V, rel=1e-9, abs=1e-12)
        assert cells["grid_band_source"].startswith("stored grid study band.json (band family)")
        assert ("extrapolated beyond the stored study's range" in cells["grid_band_source"]) is beyond
    # two numbers by hand: 2 kV is 1/2 of the way from 1 to 3 kV, 4 kV half-way from 3 to 5 kV
    assert float(table[2]["dp0_grid_band_Pa"]) == pytest.approx(0.07 * 20.0) == pytest.approx(1.4)
    assert float(table[3]["Q0_grid_band_mL_min"]) == pytest.approx(0.05 * 4.0) == pytest.approx(0.2)


def test_the_band_sits_beside_the_statistical_interval_in_the_csv(stored):
    case, _ = stored
    header = pump_curve_csv_text(pump_rows(case, {0: [record(2.0)]})).splitlines()[0].split(",")
    i = header.index("dp0_ci95_Pa")
    assert header[i:i + 5] == ["dp0_ci95_Pa", "dp0_grid_band_Pa", "Q0_ci95_mL_min", "Q0_grid_band_mL_min",
                               "grid_band_source"]


def test_a_time_averaged_row_carries_its_statistical_interval_in_pump_units(stored):
    """The blocked state's 95 % half-width 0.3 Pa per pair is 10 × 0.3 / 15 = 0.2 Pa of the pump; the free
    state's 1.1 mL/min per pair is 1.1 / 11 = 0.1 mL/min. A steady row leaves both cells empty."""
    case, _ = stored
    samples = [{"branch": "free", "flow_state": "time_averaged", "flow_rate_per_pair_mL_min_ci95": 1.1},
               {"branch": "blocked", "flow_state": "time_averaged", "pressure_rise_per_pair_Pa_ci95": 0.3}]
    rows = pump_rows(case, {0: [record(2.0, characteristic=samples), record(4.0)]})
    cells = csv_rows(rows)
    assert float(cells[0]["dp0_ci95_Pa"]) == pytest.approx(0.2) and float(cells[0]["Q0_ci95_mL_min"]) == \
        pytest.approx(0.1)
    assert cells[1]["dp0_ci95_Pa"] == "" and cells[1]["Q0_ci95_mL_min"] == ""


def test_a_grid_differing_from_the_study_is_not_estimated_in_the_csv(tmp_path):
    write_study(tmp_path / "band.json")
    case = load_case(write_case(tmp_path, 'grid_band_file = "band.json"', "h_min_mm = 0.02"))
    cells = csv_rows(pump_rows(case, {0: [record(V) for V in (1.0, 2.0)]}))
    for c in cells:
        assert c["grid_band_source"] == "not estimated (grid differs from the stored study's)"
        assert c["dp0_grid_band_Pa"] == "" and c["Q0_grid_band_mL_min"] == ""
    unc = report.curve_summary(case, pump_rows(case, {0: [record(1.0), record(2.0)]}), 0.0)["numerical_uncertainty"]
    assert unc["grid_band_source"] == grid_band.GRID_DIFFERS
    assert unc["stored_study"]["applies"] is False
    assert unc["stored_study"]["grid_differences"] == {"h_min_mm": {"study": 0.01, "run": 0.02}}


def test_a_study_with_a_partial_grid_applies_to_the_defaults_it_leaves_out(tmp_path):
    write_study(tmp_path / "band.json", grid={"h_min_mm": 0.01})
    case = load_case(write_case(tmp_path, 'grid_band_file = "band.json"'))
    assert csv_rows(pump_rows(case, {0: [record(2.0)]}))[0]["dp0_grid_band_Pa"] != ""
    case = load_case(write_case(tmp_path, 'grid_band_file = "band.json"', "refine = 1"))
    assert csv_rows(pump_rows(case, {0: [record(2.0)]}))[0]["grid_band_source"] == grid_band.GRID_DIFFERS


def test_without_a_file_or_study_the_band_is_not_estimated_in_the_csv(tmp_path):
    case = load_case(write_case(tmp_path))
    rows = pump_rows(case, {0: [record(1.0), record(2.0)]})
    text = pump_curve_csv_text(rows)
    for c in csv.DictReader(io.StringIO(text)):
        assert c["grid_band_source"] == "not estimated"
        assert c["dp0_grid_band_Pa"] == "" and c["Q0_grid_band_mL_min"] == ""
    assert "nan" not in text
    unc = report.curve_summary(case, rows, 0.0)["numerical_uncertainty"]
    assert unc["grid_band_source"] == "not estimated" and unc["stored_study"] is None
    assert [p["dp0_grid_band_Pa"] for p in unc["points"]] == [None, None]


def test_the_file_is_found_relative_to_the_case_file_from_any_directory(stored, tmp_path, monkeypatch):
    case, study = stored
    monkeypatch.chdir(tmp_path)  # the study is in tmp_path/cases, beside the case file
    (tmp_path / "band.json").write_text("not json", encoding="utf-8")  # a decoy in the working directory
    assert grid_band.stored_grid_study(case).path == str(study)
    assert case.path_of("/abs/band.json") == Path("/abs/band.json")


# ---------------------------------------------------------------- the run's own grid study


def test_a_grid_study_row_uses_its_own_gci(stored):
    """Three levels with per-pair Δp₀ 120, 104, 100 Pa (coarse to fine): differences 16 and 4, observed order 2,
    capped at the formal order 1, so the band of the finest is 1.25 · 4 / (2 − 1) = 5 Pa per pair, 10 · 5 / 15 =
    10/3 Pa of the pump. Q₀ 13, 12, 11 mL/min per pair: order 0, not in the asymptotic range, band
    3 · max(1, 1) = 3 mL/min per pair, 3/11 mL/min of the pump. The stored study of the case is not used."""
    case, _ = stored
    levels = {0: [record(2.0, 120.0, 13.0)], 1: [record(2.0, 104.0, 12.0)], 2: [record(2.0, 100.0, 11.0)]}
    row = pump_rows(case, levels)[0]
    cells = csv_rows([row])[0]
    assert float(cells["dp0_grid_band_Pa"]) == pytest.approx(10.0 / 3.0, rel=1e-9)
    assert float(cells["Q0_grid_band_mL_min"]) == pytest.approx(3.0 / 11.0, rel=1e-9)
    assert row["dp0_grid_band_Pa"] == row["pressure_band_Pa"] and row["pressure_gci"] == pytest.approx(0.05)
    assert cells["grid_band_source"] == grid_band.OWN_STUDY
    unc = report.curve_summary(case, [row], 0.0)["numerical_uncertainty"]
    assert unc["grid_band_source"] == grid_band.OWN_STUDY and unc["stored_study"]["applies"] is False
    assert unc["points"][0]["pressure_gci"] == pytest.approx(0.05)


def test_the_json_names_the_stored_study_and_its_digest(stored):
    case, study = stored
    unc = report.curve_summary(case, pump_rows(case, {0: [record(2.0), record(6.0)]}), 0.0)["numerical_uncertainty"]
    assert unc["grid_band_source"] == "stored grid study"
    s = unc["stored_study"]
    assert s["applies"] is True and s["grid_differences"] == {} and s["file"] == str(study)
    assert s["sha256"] == __import__("hashlib").sha256(study.read_bytes()).hexdigest()
    assert [p["grid_band_source"].endswith("(end value held)") for p in unc["points"]] == [False, True]
    assert unc["points"][0]["dp0_grid_band_Pa"] == pytest.approx(1.4)


# ---------------------------------------------------------------- the plot


@pytest.mark.parametrize("source", ["stored", "none"])
def test_the_plot_draws_and_names_both_intervals(stored, tmp_path, monkeypatch, source):
    case, _ = stored
    if source == "none":
        case = case.replace("pump", grid_band_file="")
    samples = [{"branch": "blocked", "flow_state": "time_averaged", "pressure_rise_per_pair_Pa_ci95": 0.3}]
    rows = pump_rows(case, {0: [record(1.0), record(2.0, characteristic=samples), record(3.0)]})
    seen = {}
    monkeypatch.setattr(report, "save_figure", lambda fig, path, **kw: seen.update(fig=fig))
    report.plot_curve(tmp_path / "pump_curve.png", case, rows)
    top, bottom = seen["fig"].axes[:2]
    labels = [t.get_text() for t in top.get_legend().get_texts()]
    assert report.INTERVAL_LABEL in labels  # the time-averaged Δp₀ has error bars
    assert report.INTERVAL_LABEL not in [t.get_text() for t in bottom.get_legend().get_texts()]  # its Q₀ is steady
    if source == "stored":
        assert "grid band (stored grid study)" in labels
        assert len(top.collections) >= 1  # the shaded band
    else:
        assert "grid band: not estimated" in labels


# ---------------------------------------------------------------- the file's checks


def _bad(tmp_path, name):
    p = tmp_path / "band.json"
    if name == "missing":
        return p
    if name == "bad JSON":
        p.write_text('{"case_family": "x", ', encoding="utf-8")
    elif name == "NaN":
        p.write_text(json.dumps({**json.loads(write_study(p).read_text()), "dp0_rel": [0.1, float("nan"), 0.1]}))
    elif name == "unequal lengths":
        write_study(p, Q0_rel=[0.1, 0.2])
    elif name == "negative band":
        write_study(p, dp0_rel=[0.1, -0.01, 0.1])
    elif name == "non-increasing voltages":
        write_study(p, voltages_kV=[1.0, 3.0, 3.0])
    elif name == "decreasing voltages":
        write_study(p, voltages_kV=[5.0, 3.0, 1.0])
    elif name == "missing entry":
        data = json.loads(write_study(p).read_text())
        del data["Q0_rel"]
        p.write_text(json.dumps(data))
    elif name == "bad grid":
        write_study(p, grid={"h_min_mm": -1})
    elif name == "not an object":
        p.write_text("[1, 2]")
    return p


@pytest.mark.parametrize("name, allowed", [
    ("missing", "an existing grid-band JSON file"),
    ("bad JSON", "a valid JSON file"),
    ("NaN", "a valid JSON file (strict: no NaN or Infinity)"),
    ("unequal lengths", "voltages_kV, dp0_rel and Q0_rel of equal length"),
    ("negative band", "relative bands >= 0 in 'dp0_rel'"),
    ("non-increasing voltages", "strictly increasing voltages_kV"),
    ("decreasing voltages", "strictly increasing voltages_kV"),
    ("missing entry", "a JSON object with the entries case_family, grid"),
    ("bad grid", "a 'grid' entry that is a valid [grid] table"),
    ("not an object", "a JSON object with the entries"),
])
def test_a_malformed_file_is_a_case_error_naming_the_key(tmp_path, name, allowed):
    path = _bad(tmp_path, name)
    case = load_case(write_case(tmp_path, 'grid_band_file = "band.json"'))
    with pytest.raises(CaseError) as err:
        grid_band.stored_grid_study(case)
    e = err.value
    assert e.key == "pump.grid_band_file" and e.value == str(path) and allowed in e.allowed
    assert str(e).startswith(f"pump.grid_band_file = {str(path)!r} is invalid: allowed ")


def test_the_messages_name_the_bad_entry(tmp_path):
    for name, hint in (("negative band", "dp0_rel[1] = -0.01"), ("non-increasing voltages", "voltages_kV[2] = 3.0"),
                       ("unequal lengths", "Q0_rel 2"), ("missing entry", "missing Q0_rel")):
        with pytest.raises(CaseError, match=hint.replace("[", r"\[").replace("]", r"\]")):
            grid_band.read_grid_band_file(_bad(tmp_path, name))


def test_pump_curve_refuses_a_bad_file_before_any_solve(tmp_path, capsys):
    """Exit 2, one line naming the key, and nothing written (no pump_curves.json: an input error)."""
    _bad(tmp_path, "negative band")
    path = write_case(tmp_path, 'grid_band_file = "band.json"')
    out = tmp_path / "out"
    assert main(["pump-curve", str(path), "--out", str(out), "--workers", "0", "--quiet"]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "pump.grid_band_file" in last and "relative bands >= 0" in last
    assert not (out / "pump_curves.json").exists()


def test_a_changed_study_recomputes_the_curve_task(tmp_path):
    from ehdflow.jobs.pump_curve import pump_curve_tasks

    path = write_case(tmp_path, 'grid_band_file = "band.json"')
    write_study(tmp_path / "band.json")
    first = pump_curve_tasks([path], tmp_path / "out")[0].key
    assert pump_curve_tasks([path], tmp_path / "out")[0].key == first
    write_study(tmp_path / "band.json", dp0_rel=[0.1, 0.05, 0.02])
    assert pump_curve_tasks([path], tmp_path / "out")[0].key != first


# ---------------------------------------------------------------- the writer


def test_the_writer_round_trips_and_fills_in_the_grid(tmp_path):
    import numpy as np

    p = grid_band.write_grid_band_file(tmp_path / "s" / "band.json", "gap family", {"refine": 2},
                                       np.array([1.0, 2.0]), [0.1, 0.05], (np.float32(0.2), 0.1), "GCI of 3 grids")
    data = json.loads(p.read_text())
    assert list(data) == list(grid_band.FILE_KEYS)
    assert data["grid"] == {**section_dict(GridSection()), "refine": 2}
    assert data["created"].endswith("+00:00") and data["method"] == "GCI of 3 grids"
    s = grid_band.read_grid_band_file(p)
    assert s.voltages_kV == (1.0, 2.0) and s.dp0_rel == (0.1, 0.05) and s.Q0_rel[1] == 0.1
    assert math.isclose(s.Q0_rel[0], 0.2, rel_tol=1e-7)
    assert s.relative_band(1.5)[:2] == pytest.approx((0.075, 0.15), rel=1e-7)
    assert grid_band.write_grid_band_file(tmp_path / "g.json", "f", GridSection(refine=1), [1.0], [0.1], [0.1],
                                          "m", created="then").exists()


def test_the_writer_refuses_what_the_reader_refuses_and_writes_nothing(tmp_path):
    target = tmp_path / "band.json"
    for bad in ({"dp0_rel": [0.1, -0.1]}, {"voltages_kV": [2.0, 1.0]}, {"Q0_rel": [0.1]},
                {"dp0_rel": [0.1, float("nan")]}):
        args = {"voltages_kV": [1.0, 2.0], "dp0_rel": [0.1, 0.1], "Q0_rel": [0.1, 0.1], **bad}
        with pytest.raises(CaseError, match="pump.grid_band_file"):
            grid_band.write_grid_band_file(target, "f", {}, args["voltages_kV"], args["dp0_rel"], args["Q0_rel"], "m")
    with pytest.raises(CaseError, match="grid"):
        grid_band.write_grid_band_file(target, "f", {"unknown_key": 1}, [1.0], [0.1], [0.1], "m")
    assert list(tmp_path.iterdir()) == []


def test_the_shipped_pump_case_carries_its_measured_grid_band():
    """cases/paper_pump_curve.toml names the stored band of its shipped grid (measured at 1 kV,
    docs/grid_convergence.md): a 1 kV row gets 48 % of Δp₀ and 24 % of Q₀ from the stored study, a 3 kV row the
    same fractions labelled extrapolated, and a refined grid is not covered."""
    from ehdflow.config.case import load_case
    from ehdflow.config.files import shipped
    from ehdflow.config.schema import section_dict
    from ehdflow.pump.grid_band import BEYOND, GRID_DIFFERS, grid_band_columns, stored_grid_study

    case = load_case(shipped("cases/paper_pump_curve.toml"))
    study = stored_grid_study(case)
    assert study is not None
    row = {"voltage_kV": 1.0, "pressure_Pa": 10.0, "flow_rate_mL_min": 2.0}
    cols = grid_band_columns(row, study, section_dict(case.grid))
    assert cols["dp0_grid_band_Pa"] == pytest.approx(4.8) and cols["Q0_grid_band_mL_min"] == pytest.approx(0.48)
    assert BEYOND not in cols["grid_band_source"]
    far = grid_band_columns({**row, "voltage_kV": 3.0}, study, section_dict(case.grid))
    assert far["dp0_grid_band_Pa"] == pytest.approx(4.8) and BEYOND in far["grid_band_source"]
    finer = load_case(shipped("cases/paper_pump_curve.toml"), ["grid.refine=1"])
    assert grid_band_columns(row, study, section_dict(finer.grid))["grid_band_source"] == GRID_DIFFERS
