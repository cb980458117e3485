"""The pump file: one calibrated pump, written by ``ehdflow calibrate`` and read by every ``ehdflow ring`` command.

A pump file (``calibrated_pump.json``, strict JSON) keeps what a plain
``voltage_kV,pressure_Pa,flow_rate_mL_min`` table loses:

* ``scaling``: the pairs and their arrangement, and the calibration factors
  C_p, C_q with their factor mode (as ``pump_curve.json`` has it), plus
  ``Cp_ci95`` / ``Cq_ci95`` (their 95 % intervals, or null with ``Cp_ci95_note`` saying why: too few points,
  or an interval unbounded above as with two measured voltages);
* ``points``: one per simulated voltage, the unfactored per-pair blocked
  pressure rise and free flow (``pressure_per_pair_Pa``,
  ``flow_rate_per_pair_mL_min``), the calibrated pump values
  (``pressure_Pa``, ``flow_rate_mL_min``), the current per pair where the
  curve has it (``current_per_pair_uA``), the rows' intervals scaled to the
  calibrated values (``dp0_grid_band_Pa``, ``Q0_grid_band_mL_min``,
  ``dp0_ci95_Pa``, ``Q0_ci95_mL_min``, null where not estimated) and the
  Δp(Q) characteristic per pair (``characteristic``: samples with
  ``flow_rate_per_pair_mL_min`` and ``pressure_rise_per_pair_Pa``,
  unfactored) where the pump-curve folder has ``pump_characteristic.csv``;
* ``calibration``: both factors with their intervals (``ehdflow.pump.calibrate.FactorFit``), the measured
  voltages used, what the measurement was compared with, and the calibrated curve's a V² + b V fits;
* ``provenance``: the simulated and measured files with their sha256, the pump curve's JSON, characteristic
  and response files, and the measured voltages that overlapped;
* ``response`` (optional): the pump's step response rows (``pump_response.json``'s ``voltages``) where the
  pump-curve folder has one;
* the metadata of every ehdflow JSON (``ehdflow_version``, ``input_hash``, ``config``).

The ring reads it with ``--pump-file`` (``load_params_with_pump_file``): the
file is checked here first (``check_pump_file``: a CaseError naming the
field, its value and what is allowed), then read as a pump curve by
``rom.pump.load_pump_file`` (it has the layout of ``pump_curve.json``).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import replace
from pathlib import Path

from ehdflow.errors import CaseError
from rom.pump import calibration_factor

FORMAT = "ehdflow pump file"
FORMAT_VERSION = 1
PUMP_FILE = "calibrated_pump.json"
KEY = "--pump-file"
#: the interval columns of a pump_curve.csv row carried into the pump file (half-width, value it belongs to)
INTERVALS = (("dp0_grid_band_Pa", "pressure_Pa"), ("Q0_grid_band_mL_min", "flow_rate_mL_min"),
             ("dp0_ci95_Pa", "pressure_Pa"), ("Q0_ci95_mL_min", "flow_rate_mL_min"))
ARRANGEMENTS = ("series", "parallel")
FACTOR_MODES = ("divide", "multiply", "none")


# ---------------------------------------------------------------- writing (ehdflow calibrate)


def _cell(text):
    """A CSV cell as a finite float, else None (an empty band cell is 'not estimated')."""
    try:
        x = float(text)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _rows(path: Path) -> list[dict]:
    """The rows of a CSV file as {column: text}; a CaseError when it cannot be read."""
    from ehdflow.config.files import read_text

    text = read_text(path, "pump file input", "a readable CSV file")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    try:
        return [{(k or "").strip(): (v.strip() if isinstance(v, str) else v) for k, v in r.items()}
                for r in csv.DictReader(io.StringIO("\n".join(lines)))]
    except csv.Error as exc:
        raise CaseError("pump file input", str(path), "a readable CSV file", str(exc)) from None


def _json_or_none(path: Path):
    try:
        d = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None


def _pairs_of(curve_json, rows) -> tuple:
    """(pairs, arrangement, where from) of a simulated curve: its pump_curve.json's scaling, else the CSV's
    unfactored over per-pair pressure (series); (None, None, why not) when neither is there."""
    sc = (curve_json or {}).get("scaling")
    sc = sc if isinstance(sc, dict) else {}
    if _finite(sc.get("pairs")) and sc["pairs"] > 0:
        return float(sc["pairs"]), sc.get("arrangement", "series"), "pump_curve.json scaling"
    ratios = [_cell(r.get("pressure_unfactored_Pa")) / _cell(r.get("pressure_per_pair_Pa")) for r in rows
              if _cell(r.get("pressure_per_pair_Pa")) and _cell(r.get("pressure_unfactored_Pa")) is not None]
    if ratios and max(ratios) - min(ratios) <= 1e-6 * abs(ratios[0]) and ratios[0] > 0:
        return float(round(ratios[0], 6)), "series", "pressure_unfactored_Pa / pressure_per_pair_Pa of the CSV"
    return None, None, ("the simulated CSV has no pump_curve.json beside it and no pressure_per_pair_Pa column: "
                        "its pair count is unknown")


def _characteristic_tables(folder: Path, curve_json) -> tuple:
    """({voltage_kV: [samples]}, source) of the per-pair Δp(Q) characteristic: ``pump_characteristic.csv`` of
    the folder, else the ``characteristic`` of the pump_curve.json points; ({}, None) without either."""
    path = folder / "pump_characteristic.csv"
    out: dict = {}
    if path.is_file():
        for r in _rows(path):
            v, q, p = (_cell(r.get(c)) for c in ("voltage_kV", "flow_rate_per_pair_mL_min",
                                                 "pressure_rise_per_pair_Pa"))
            if None not in (v, q, p):
                out.setdefault(v, []).append({"flow_rate_per_pair_mL_min": q, "pressure_rise_per_pair_Pa": p})
        if out:
            return out, str(path)
    for pt in (curve_json or {}).get("points") or []:
        ch = pt.get("characteristic") if isinstance(pt, dict) else None
        if ch and _cell(pt.get("voltage_kV")) is not None:
            out[float(pt["voltage_kV"])] = [{"flow_rate_per_pair_mL_min": c.get("flow_rate_per_pair_mL_min"),
                                             "pressure_rise_per_pair_Pa": c.get("pressure_rise_per_pair_Pa")}
                                            for c in ch]
    return out, (f"{folder / 'pump_curve.json'} points" if out else None)


def pump_file_document(simulated, measured, cal, fitted_against: str, fits: dict, sha256) -> tuple:
    """(pump-file dict or None, note) of a calibration: ``simulated`` the ehdflow pump_curve.csv, ``measured`` the
    measured CSV, ``cal`` the ``CalibrationResult``, ``fits`` the calibrated curve's fits, ``sha256(path)`` a
    file digest. None (with the reason) when the simulated curve's pair count is unknown."""
    try:
        return _document(Path(simulated), Path(measured), cal, fitted_against, fits, sha256)
    except (CaseError, TypeError, ValueError, KeyError, AttributeError, ZeroDivisionError) as exc:
        return None, f"no pump file written: {exc}"


def _document(simulated: Path, measured: Path, cal, fitted_against: str, fits: dict, sha256) -> tuple:
    folder = simulated.parent
    curve_json = _json_or_none(folder / "pump_curve.json")
    rows = _rows(simulated)
    pairs, arrangement, pairs_from = _pairs_of(curve_json, rows)
    if pairs is None:
        return None, f"no pump file written: {pairs_from}"
    mode = cal.factor_mode
    fp, fq = calibration_factor(mode, cal.Cp.value), calibration_factor(mode, cal.Cq.value)
    n_p, n_q = (pairs, 1.0) if arrangement == "series" else (1.0, pairs)
    tables, char_from = _characteristic_tables(folder, curve_json)
    points = []
    for r in sorted(rows, key=lambda r: _cell(r.get("voltage_kV")) or 0.0):
        v = _cell(r.get("voltage_kV"))
        p_raw, q_raw = _cell(r.get("pressure_unfactored_Pa")), _cell(r.get("flow_rate_unfactored_mL_min"))
        pt = {"voltage_kV": v, "pressure_per_pair_Pa": p_raw / n_p, "flow_rate_per_pair_mL_min": q_raw / n_q,
              "pressure_Pa": p_raw * fp, "flow_rate_mL_min": q_raw * fq,
              "current_per_pair_uA": _cell(r.get("current_per_pair_uA"))}
        for band, value in INTERVALS:   # relative half-widths carried onto the calibrated values
            b, x = _cell(r.get(band)), _cell(r.get(value))
            pt[band] = abs(b / x) * pt[value] if b is not None and x else None
        pt["grid_band_source"] = r.get("grid_band_source") or None
        match = [k for k in tables if abs(k - v) <= 1e-9 * max(1.0, abs(v))]
        if match:
            pt["characteristic"] = tables[match[0]]
        points.append(pt)
    response_path = folder / "pump_response.json"
    response = _json_or_none(response_path)
    ci, ci_notes = {}, {}
    for k, f in (("Cp", cal.Cp), ("Cq", cal.Cq)):
        bounded = f.ci95 is not None and all(math.isfinite(c) for c in f.ci95)
        ci[k] = [float(c) for c in f.ci95] if bounded else None
        if not bounded:
            ci_notes[f"{k}_ci95_note"] = ("not estimated: " + (f"{f.n} point(s) for 1 parameter" if f.ci95 is None
                                                               else f"unbounded ({f.ci95[0]:.4g} to {f.ci95[1]})"))
    doc = {
        "format": FORMAT, "format_version": FORMAT_VERSION,
        "scaling": {"pairs": pairs, "arrangement": arrangement, "Cp": cal.Cp.value, "Cq": cal.Cq.value,
                    "factor_mode": mode, "Cp_ci95": ci["Cp"], "Cq_ci95": ci["Cq"], **ci_notes, "pairs_from": pairs_from,
                    "calibrated_against": str(measured)},
        "calibration": {**cal.as_dict(), "fitted_against": fitted_against,
                        "voltages_used_kV": list(cal.voltages.used_kV) if cal.voltages else None,
                        "fits_after_calibration": fits},
        "provenance": {"simulated": str(simulated), "simulated_sha256": sha256(simulated),
                       "measured": str(measured), "measured_sha256": sha256(measured),
                       "pump_curve_json": str(folder / "pump_curve.json") if curve_json else None,
                       "pump_curve_input_hash": (curve_json or {}).get("input_hash"),
                       "pump_curve_case": (curve_json or {}).get("case_file"),
                       "characteristic": char_from,
                       "response": str(response_path) if response else None,
                       "voltages_overlapped_kV": list(cal.voltages.used_kV) if cal.voltages else None,
                       "voltages_left_out_kV": list(cal.voltages.left_out_kV) if cal.voltages else None},
        "points": points,
    }
    if response and isinstance(response.get("voltages"), list):
        doc["response"] = {"source": str(response_path), "voltages": response["voltages"]}
    return doc, (f"pump file: {len(points)} voltages, {pairs:g} pairs in {arrangement}, "
                 f"characteristic {'per voltage from ' + char_from if char_from else 'not available (linear)'}")


# ---------------------------------------------------------------- reading (ehdflow ring --pump-file)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _need(cond: bool, field: str, value, allowed: str, path) -> None:
    if not cond:
        raise CaseError(f"{KEY} {field}", value, allowed, hint=str(path))


def _check_interval(d: dict, name: str, path) -> None:
    ci = d.get(f"{name}_ci95")
    if ci is None:
        return
    _need(isinstance(ci, list) and len(ci) == 2 and all(_finite(c) and c > 0 for c in ci)
          and ci[0] <= d[name] * (1 + 1e-9) and d[name] * (1 - 1e-9) <= ci[1], f"scaling.{name}_ci95", ci,
          f"null or [low, high] with 0 < low <= {name} = {d[name]!r} <= high", path)


def check_pump_file(path) -> dict:
    """The parsed pump file at ``path``, checked (module docstring); a CaseError names the first bad field."""
    from ehdflow.io.atomic import read_json_strict

    path = Path(path)
    _need(path.is_file(), "path", str(path), f"an existing pump file ({PUMP_FILE} of `ehdflow calibrate`)", path)
    try:
        d = read_json_strict(path)
    except (OSError, ValueError) as exc:
        raise CaseError(KEY, str(path), "a readable, strict JSON pump file", str(exc)) from None
    _need(isinstance(d, dict), "(document)", type(d).__name__, "a JSON object", path)
    _need(d.get("format") == FORMAT, "format", d.get("format"), repr(FORMAT), path)
    _need(d.get("format_version") == FORMAT_VERSION, "format_version", d.get("format_version"),
          str(FORMAT_VERSION), path)
    sc = d.get("scaling")
    _need(isinstance(sc, dict), "scaling", sc, "an object with pairs, arrangement, Cp, Cq, factor_mode", path)
    _need(_finite(sc.get("pairs")) and sc["pairs"] > 0, "scaling.pairs", sc.get("pairs"), "a number > 0", path)
    _need(sc.get("arrangement") in ARRANGEMENTS, "scaling.arrangement", sc.get("arrangement"),
          " or ".join(map(repr, ARRANGEMENTS)), path)
    _need(sc.get("factor_mode") in FACTOR_MODES, "scaling.factor_mode", sc.get("factor_mode"),
          ", ".join(map(repr, FACTOR_MODES)), path)
    for name in ("Cp", "Cq"):
        _need(_finite(sc.get(name)) and sc[name] > 0, f"scaling.{name}", sc.get(name), "a finite number > 0", path)
        _check_interval(sc, name, path)
    pts = d.get("points")
    _need(isinstance(pts, list) and len(pts) >= 1, "points", pts if not isinstance(pts, list) else len(pts),
          "a list of at least one voltage", path)
    last = 0.0
    for i, pt in enumerate(pts):
        _need(isinstance(pt, dict), f"points[{i}]", pt, "an object", path)
        v = pt.get("voltage_kV")
        _need(_finite(v) and v > last, f"points[{i}].voltage_kV", v,
              f"a finite voltage > {last:g} kV (increasing)", path)
        last = v
        for col in ("pressure_per_pair_Pa", "flow_rate_per_pair_mL_min", "pressure_Pa", "flow_rate_mL_min"):
            _need(_finite(pt.get(col)) and pt[col] >= 0, f"points[{i}].{col}", pt.get(col), "a finite number >= 0",
                  path)
        for col in ("current_per_pair_uA", *(b for b, _ in INTERVALS)):
            x = pt.get(col)
            _need(x is None or (_finite(x) and x >= 0), f"points[{i}].{col}", x, "null or a finite number >= 0",
                  path)
        ch = pt.get("characteristic")
        if ch is not None:
            ok = isinstance(ch, list) and len(ch) >= 2 and all(
                isinstance(c, dict) and _finite(c.get("flow_rate_per_pair_mL_min"))
                and _finite(c.get("pressure_rise_per_pair_Pa")) for c in ch)
            _need(ok, f"points[{i}].characteristic", ch if not isinstance(ch, list) else f"{len(ch)} samples",
                  "null or at least two samples with finite flow_rate_per_pair_mL_min and pressure_rise_per_pair_Pa",
                  path)
    resp = d.get("response")
    if resp is not None:
        rows = resp.get("voltages") if isinstance(resp, dict) else None
        _need(isinstance(rows, list) and rows and all(
            isinstance(r, dict) and all(_finite(r.get(k)) and r[k] >= 0 for k in RESPONSE_KEYS) and r["voltage_kV"] > 0
            for r in rows), "response.voltages", rows,
            "a list of {" + ", ".join(RESPONSE_KEYS) + "}, finite and >= 0, voltage > 0", path)
    return d


RESPONSE_KEYS = ("voltage_kV", "tau_on_s", "delay_on_s", "tau_off_s", "delay_off_s")


def embedded_response(doc: dict, path):
    """The pump file's ``response`` as a ``rom.pump.PumpResponse`` (None without one)."""
    from ehdflow.config.units import KV
    from rom.pump import PumpResponse

    resp = doc.get("response")
    if not resp:
        return None
    rows = sorted((r["voltage_kV"] * KV, r["tau_on_s"], r["delay_on_s"], r["tau_off_s"], r["delay_off_s"])
                  for r in resp["voltages"])
    return PumpResponse(tuple(rows), f"{path} (response of {resp.get('source', 'the pump curve')})")


def load_params_with_pump_file(params_path, pump_file, pump_options: dict | None = None):
    """RobotParams of the robot case ``params_path`` driven by the pump file ``pump_file`` (module docstring).

    ``pump_options``: ``{"extrapolate", "response"}`` as for ``--pump-table``; without a response file the
    pump file's own ``response`` is used, then one beside the pump file, else the robot's fallback time."""
    from rom.params import load_params

    doc = check_pump_file(pump_file)
    params = load_params(params_path, pump_table=pump_file, pump_options=pump_options)
    curve = params.pump.curve
    source = f"pump file {pump_file}"
    kw = {"source": source}
    if not (pump_options or {}).get("response") and curve.response is None:
        kw["response"] = embedded_response(doc, pump_file)
    return replace(params, pump=replace(params.pump, curve=replace(curve, **kw), table_from=KEY))


def calibration_text(scaling: dict | None) -> str | None:
    """``C_p = 15 (95 %: 14-16), C_q = 11 (no interval), factor mode divide, calibrated against X`` of a pump
    file's scaling; None for a curve that was not calibrated by ``ehdflow calibrate``."""
    if not scaling or "calibrated_against" not in scaling:
        return None

    def one(name):
        ci = scaling.get(f"{name}_ci95")
        return (f"{name[0]}_{name[1]} = {scaling[name]:.4g} "
                + (f"(95 %: {ci[0]:.4g}-{ci[1]:.4g})" if ci else "(no interval)"))

    return (f"{one('Cp')}, {one('Cq')}, factor mode {scaling.get('factor_mode')}, calibrated against "
            f"{scaling['calibrated_against']}")
