"""What every command writes: metadata in every JSON, one CSV number format, progress on a non-terminal,
``--quiet`` with one meaning, figures in the asked format at 200 dpi, ``--vary`` products and their resume.

The commands run once per module, as subprocesses whose stderr is a pipe (not a terminal), on small inputs:
``run``, ``pump-curve`` (three voltages), ``calibrate``, ``sweep --vary`` (2 × 2 points), ``breakdown``
(one gap, two voltages) and ``ring duty-sweep | regime-map | fill-sweep | simulate``.
"""

from __future__ import annotations

import csv
import json
import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from ehdflow import __version__
from ehdflow.io.metadata import METADATA_KEYS, hash_inputs, metadata, with_metadata
from ehdflow.io.progress import StepProgress
from ehdflow.io.tables import number_text

ROOT = Path(__file__).resolve().parents[1]
OHMIC = str(ROOT / "cases" / "paper_pump_ohmic.toml")
CURVE = str(ROOT / "cases" / "paper_pump_curve.toml")
#: the shipped grids (a coarser one needs a matching output.peak_field_distance_mm); the one-way coupled
#: creeping-flow pump point (seconds per voltage; the coupled inertial solve takes much longer)
FAST: list = ["--set", "flow.coupling=one_way", "--set", "flow.inertia=false"]


def ehdflow(*argv, cwd=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop(ehdflow_format_env(), None)
    return subprocess.run([sys.executable, "-m", "ehdflow", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=600)


def ehdflow_format_env() -> str:
    from ehdflow.io.figures import FORMAT_ENV

    return FORMAT_ENV


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{command: (CompletedProcess, output dir)} of every command, run once."""
    base = tmp_path_factory.mktemp("outputs")
    todo = {
        "run": ["run", OHMIC, "--out", base / "run", "--figure-format", "svg"],
        "pump-curve": ["pump-curve", CURVE, "--out", base / "pump", "--workers", "0", "--set",
                       "pump.voltage_max_kV=2", *FAST],
        "sweep": ["sweep", OHMIC, "--out", base / "sweep", "--workers", "0", "--vary", "geometry.gap_mm=0.9,1.2",
                  "--vary", "electric.voltage_kV=1:2:1", "--set", "output.write_fields=false", *FAST],
        "breakdown": ["breakdown", OHMIC, "--out", base / "breakdown", "--voltages-kV", "2,4"],
        "duty-sweep": ["ring", "duty-sweep", "--points", "3", "--duration-s", "1", "--out", base / "duty"],
        "regime-map": ["ring", "regime-map", "--voltages-kV", "2", "6", "2", "--duties", "0.3", "0.7", "2",
                       "--duration-s", "1", "--out", base / "regime"],
        "fill-sweep": ["ring", "fill-sweep", "--volumes-mL", "0.4", "1.4", "3", "--out", base / "fill"],
        "simulate": ["ring", "simulate", "--duration-s", "1", "--out", base / "ring"],
    }
    out = {}
    for name, argv in todo.items():
        out[name] = (ehdflow(*argv), Path(argv[argv.index("--out") + 1]))
    # calibrate needs the pump curve, and measurements within its voltages (the paper's eqs. 8-9 at 1-2 kV)
    measured = base / "measured.csv"
    measured.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\n1,0.121,0.0243\n2,4.546,0.0638\n")
    out["calibrate"] = (ehdflow("calibrate", base / "pump" / "pump_curve.csv", "--measured", measured,
                                "--out", base / "cal"), base / "cal")
    for name, (proc, _) in out.items():
        assert proc.returncode == 0, f"{name}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
    return out


def _files(d: Path, pattern: str):
    """The user's output files: hidden bookkeeping (the sweep cache ``.cache/``, manifests ``.*``) aside."""
    return [p for p in d.rglob(pattern) if not any(part.startswith(".") for part in p.relative_to(d).parts)]


def test_metadata_helpers():
    cfg = {"a": 1.0, "b": [1, 2]}
    m = metadata(cfg, tool="t")
    assert list(m) == ["tool", *METADATA_KEYS] and m["ehdflow_version"] == __version__
    assert m["input_hash"] == hash_inputs({"b": [1, 2], "a": 1.0}) != hash_inputs({"a": 1.5, "b": [1, 2]})
    assert with_metadata({"x": 1, "config": "ignored"}, cfg, "h")["config"] == cfg
    assert with_metadata({"x": 1}, cfg, "h")["input_hash"] == "h"


def test_every_json_carries_version_hash_and_config(runs):
    """Every JSON file every command wrote (hidden bookkeeping files aside) has the three keys."""
    seen = set()
    for name, (_, d) in runs.items():
        files = _files(d, "*.json")
        assert files, f"{name} wrote no JSON in {d}"
        for f in files:
            data = json.loads(f.read_text())
            missing = [k for k in METADATA_KEYS if k not in data]
            assert not missing, f"{name}: {f.relative_to(d)} lacks {missing}"
            assert data["ehdflow_version"] == __version__
            assert re.fullmatch(r"[0-9a-f]{64}", data["input_hash"]), f"{f}: {data['input_hash']!r}"
            assert isinstance(data["config"], dict) and data["config"], f"{f}: empty config"
            seen.add(f.name)
    assert {"summary.json", "pump_curve.json", "pump_curves.json", "calibration.json", "sweep.json",
            "breakdown.json", "duty_sweep.json", "regime_map.json", "fill_sweep.json",
            "time_response.json"} <= seen


def test_every_csv_number_has_ten_significant_digits(runs):
    """Every numeric cell of every CSV is written as number_text (``.10g``) writes it."""
    checked = 0
    for name, (_, d) in runs.items():
        for f in _files(d, "*.csv"):
            for row in csv.reader(open(f, encoding="utf-8")):
                for cell in row:
                    try:
                        value = float(cell)
                    except ValueError:
                        continue
                    if re.fullmatch(r"-?\d+", cell):
                        continue  # integers (counts) are written as integers
                    assert cell == number_text(value), f"{name}: {f.name}: {cell!r} is not {number_text(value)!r}"
                    checked += 1
    assert checked > 100
    assert number_text(1 / 3) == "0.3333333333" and number_text(2.0) == "2" and number_text(7) == "7"


def test_progress_lines_on_a_non_terminal(runs):
    """Long steps print plain progress lines to stderr when it is a pipe."""
    assert re.search(r"paper_pump_curve: 2/2 voltages, 2 kV \| \d\d:\d\d elapsed", runs["pump-curve"][0].stderr)
    assert re.search(r"breakdown peak fields: 1/1 cases", runs["breakdown"][0].stderr)
    assert re.search(r"ring duty-sweep: 3/3 duties", runs["duty-sweep"][0].stderr)
    assert re.search(r"ring regime-map: 4/4 simulations", runs["regime-map"][0].stderr)
    assert "\r" not in runs["pump-curve"][0].stderr


def test_step_progress_plain_and_terminal():
    import io

    plain = io.StringIO()
    p = StepProgress("job", plain, plain_interval=3600)
    for k in range(1, 6):
        p(k, 5, f"item {k}")
    lines = plain.getvalue().splitlines()
    assert [ln.split(" |")[0] for ln in lines] == ["job: 1/5 item 1", "job: 5/5 item 5"]  # throttled, first, last
    tty = io.StringIO()
    q = StepProgress("job", tty, tty=True)
    q(1, 2, "a")
    q(2, 2, "b")
    assert tty.getvalue().startswith("\rjob: 1/2 a") and tty.getvalue().endswith("\n")


def test_quiet_means_no_output_but_warnings(tmp_path):
    """``--quiet`` prints nothing on stdout and no progress on stderr, on every command that has it."""
    out = tmp_path / "q"
    for argv in (["run", OHMIC, "--out", out / "run", "--quiet"],
                 ["pump-curve", CURVE, "--out", out / "pump", "--workers", "0", "--quiet", "--set",
                  "pump.voltage_max_kV=2", *FAST],
                 ["ring", "duty-sweep", "--points", "2", "--duration-s", "0.5", "--out", out / "ring", "--quiet"]):
        proc = ehdflow(*argv)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout == "", f"{argv[0]}: {proc.stdout!r}"
        assert not re.search(r"\d+/\d+", proc.stderr), f"{argv[0]} printed progress: {proc.stderr!r}"
    # the pump curve warns (one-way coupling out of range) even when quiet, once, naming the key to change
    assert proc is not None
    warn = ehdflow("pump-curve", CURVE, "--out", out / "pump", "--workers", "0", "--quiet", "--set",
                   "pump.voltage_max_kV=2", *FAST).stderr
    assert warn.count("one-way coupling beyond its range") == 1 and "flow.coupling" in warn


def test_fit_line_has_one_sign(runs):
    line = next(ln for ln in runs["pump-curve"][0].stdout.splitlines() if " P = " in ln)
    assert "+ -" not in line and re.search(r"P = \S+ V\^2 [+-] \S+ V", line)


def _png_size_dpi(path: Path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    i = data.find(b"pHYs")
    ppm = struct.unpack(">I", data[i + 4:i + 8])[0]
    return w, h, ppm * 0.0254


def test_figures_at_200_dpi_and_in_the_asked_format(runs):
    d = runs["run"][1]
    w, h, dpi = _png_size_dpi(d / "fields.png")
    assert dpi == pytest.approx(200, abs=1) and w > 1000
    svg = (d / "fields.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    assert not (runs["pump-curve"][1] / "pump_curve.svg").exists()  # png only unless asked
    for name in ("pump_curve.png",):
        assert _png_size_dpi(runs["pump-curve"][1] / name)[2] == pytest.approx(200, abs=1)
    assert _png_size_dpi(runs["breakdown"][1] / "margin_vs_voltage.png")[0] > 1000


def test_calibrate_writes_plot_and_calibrated_curve(runs):
    d = runs["calibrate"][1]
    rows = list(csv.DictReader(open(d / "calibrated_pump_curve.csv")))
    cal = json.loads((d / "calibration.json").read_text())
    pump = list(csv.DictReader(open(runs["pump-curve"][1] / "pump_curve.csv")))
    assert [r["voltage_kV"] for r in rows] == [r["voltage_kV"] for r in pump]
    for r, p in zip(rows, pump):  # pump value = unfactored / C (mode divide)
        assert float(r["pressure_Pa"]) == pytest.approx(float(p["pressure_unfactored_Pa"]) / cal["Cp"]["value"],
                                                        rel=1e-9)
    assert _png_size_dpi(d / "calibration.png")[2] == pytest.approx(200, abs=1)
    assert cal["config"]["measured_sha256"] and cal["fits_after_calibration"]["pressure_Pa"]["a"] > 0


def test_vary_product_table_and_resume(runs):
    proc, d = runs["sweep"]
    report = json.loads((d / "sweep.json").read_text())
    assert report["total"] == 4 and report["ok"] == 4
    rows = list(csv.DictReader(open(d / "sweep_table.csv")))
    assert list(rows[0])[:4] == ["case", "geometry.gap_mm", "electric.voltage_kV", "status"]
    assert [(r["geometry.gap_mm"], r["electric.voltage_kV"]) for r in rows] == [
        ("0.9", "1"), ("0.9", "2"), ("1.2", "1"), ("1.2", "2")]
    for r in rows:  # each point ran with its own values
        summary = next(c for c in report["cases"] if c["point"] == {"geometry.gap_mm": float(r["geometry.gap_mm"]),
                                                                    "electric.voltage_kV": float(
                                                                        r["electric.voltage_kV"])})
        s = json.loads((Path(summary["output_dir"]) / "summary.json").read_text())
        assert s["config"]["geometry"]["gap_mm"] == float(r["geometry.gap_mm"])
        assert float(r["voltage_kV"]) == s["voltage_kV"] == float(r["electric.voltage_kV"])
    # the field grows with the voltage at a fixed gap
    assert float(rows[1]["peak_field_V_m"]) > float(rows[0]["peak_field_V_m"])
    assert (d / "sweep_summary.png").exists()
    # rerun with one more gap: the four old points come from the cache, two are new
    again = ehdflow("sweep", OHMIC, "--out", d, "--workers", "0", "--vary", "geometry.gap_mm=0.9,1.2,0.6",
                    "--vary", "electric.voltage_kV=1:2:1", "--set", "output.write_fields=false", *FAST)
    assert again.returncode == 0, again.stderr
    assert "6/6 cases ok (4 from cache)" in again.stdout


@pytest.mark.parametrize("vary, key", [("geometry.gap_mm=0.3,-1", "geometry.gap_mm"),
                                       ("geometry.gap_mm", "--vary"),
                                       ("electric.voltage_kV=5:1:1", "--vary electric.voltage_kV"),
                                       ("nosuch.key=1,2", "nosuch")])
def test_bad_vary_is_one_line_naming_the_key(vary, key, tmp_path):
    proc = ehdflow("sweep", OHMIC, "--out", tmp_path / "s", "--vary", vary)
    assert proc.returncode == 2
    assert key in proc.stderr and "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "s" / "sweep.json").exists()


def test_vary_parsing():
    from ehdflow.jobs.sweep_cases import parse_vary, point_label, point_overrides, vary_points

    assert parse_vary("electric.voltage_kV=1:11:3") == ("electric.voltage_kV", [1.0, 4.0, 7.0, 10.0, 11.0])
    assert parse_vary("electric.model=ohmic,unipolar_injection") == ("electric.model",
                                                                      ["ohmic", "unipolar_injection"])
    pts = vary_points(["geometry.gap_mm=0.3,0.6", "electric.voltage_kV=1,2,3"])
    assert len(pts) == 6 and pts[0] == {"geometry.gap_mm": 0.3, "electric.voltage_kV": 1}
    assert point_overrides({"electric.model": "ohmic", "geometry.gap_mm": 0.3}) == [
        'electric.model="ohmic"', "geometry.gap_mm=0.3"]
    assert point_label(pts[-1]) == "gap_mm=0.6,voltage_kV=3"
    assert vary_points([]) == []


def test_pump_curve_vary_gap_family(tmp_path):
    """``pump-curve --vary geometry.gap_mm`` computes one curve per gap, labelled by the gap, and combines them;
    the paper's curves are drawn only for the paper's own pump."""
    out = tmp_path / "fam"
    proc = ehdflow("pump-curve", CURVE, "--out", out, "--workers", "0", "--vary", "geometry.gap_mm=0.6,1.2",
                   "--set", "pump.voltage_max_kV=2", *FAST)
    assert proc.returncode == 0, proc.stderr
    rec = json.loads((out / "pump_curves.json").read_text())
    assert set(rec["curves"]) == {"gap_mm=0.6", "gap_mm=1.2"}
    gaps = {k: json.loads((out / k / "pump_curve.json").read_text())["config"]["geometry"]["gap_mm"]
            for k in rec["curves"]}
    assert gaps == {"gap_mm=0.6": 0.6, "gap_mm=1.2": 1.2}
    assert (out / "pump_curves_combined.png").exists()
    from ehdflow.config.case import load_case
    from ehdflow.pump.report import is_paper_pump

    assert is_paper_pump(load_case(CURVE)) and not is_paper_pump(load_case(CURVE, ["geometry.gap_mm=0.6"]))


def test_validity_warnings_once_per_kind_with_the_key():
    from ehdflow.pump.report import validity_warnings

    rows = [{"voltage_kV": 1.0, "one_way_adequate": False, "efficiency": 1.4, "validity_warnings": "no steady state"},
            {"voltage_kV": 2.0, "one_way_adequate": False, "efficiency": 0.3, "validity_warnings": "no steady state"},
            {"voltage_kV": 3.0, "one_way_adequate": True, "efficiency": 0.2, "extrapolated": True}]
    w = {x["kind"]: x for x in validity_warnings(rows)}
    assert set(w) == {"one_way_coupling", "efficiency_above_1", "pump_point: no steady state", "extrapolated"}
    assert w["one_way_coupling"]["voltages_kV"] == [1.0, 2.0] and "flow.coupling" in w["one_way_coupling"]["message"]
    assert w["efficiency_above_1"]["voltages_kV"] == [1.0] and " at 1 kV" in w["efficiency_above_1"]["message"]
    assert w["extrapolated"]["key"] == "pump.voltage_max_kV"
    assert validity_warnings([{"voltage_kV": 1.0, "one_way_adequate": True, "efficiency": 0.5}]) == []


def test_reproduce_report_lists_the_validity_warnings(tmp_path):
    from ehdflow.jobs.reproduce import _markdown, _validity

    for gap, warnings in (("gap0.6", [{"message": "one-way coupling beyond its range at 1 kV"}]), ("gap1.2", [])):
        (tmp_path / gap).mkdir()
        (tmp_path / gap / "pump_curve.json").write_text(json.dumps({"validity_warnings": warnings}))
    lines = _validity({"gap0.6": tmp_path / "gap0.6", "gap1.2": tmp_path / "gap1.2"})
    assert lines == ["gap0.6: one-way coupling beyond its range at 1 kV"]
    md = _markdown([], [], {"version": "x", "mode": "quick", "wall_time_s": 1.0}, lines)
    assert "## Outside the model's validity" in md and "- gap0.6: one-way coupling" in md
    assert "## Outside" not in _markdown([], [], {"version": "x", "mode": "quick", "wall_time_s": 1.0})


def test_readable_series_and_axis_names():
    from ehdflow.io.figures import quantity_label, series_label

    assert series_label("gap1.2") == "gap 1.2 mm" and series_label("arc_R2_25mm") == "arc, R2 = 25 mm"
    assert quantity_label("geometry.gap_mm") == "gap [mm]"
    assert quantity_label("flow_rate_mL_min") == "flow rate [mL/min]" and quantity_label("duty") == "duty"
