"""The breakdown-margin study: every case × voltage, maximum safe voltages, the recommended gap.

Arguments are SI (voltages in V, gaps in m). The study's ``rows``,
``per_case``, ``recommendation`` and ``config`` are the records written to
breakdown.csv and breakdown.json, so they keep their unit-labelled keys and
hold values in those units (``gap_mm`` in mm, ``voltage_kV`` in kV, ...).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass

from ehdflow._version import __version__
from ehdflow.breakdown.criterion import DEFAULT_MARGIN, BreakdownModel, breakdown_separation, check_margin, verdict
from ehdflow.breakdown.peak import DEFAULT_LEVELS, peak_field_study
from ehdflow.config.ranges import value_list
from ehdflow.config.units import KV, MM
from ehdflow.errors import CaseError
from ehdflow.pump.table import eq8_curve

COLUMNS = {
    "case": "case name",
    "gap_mm": "electrode gap G [mm]",
    "voltage_kV": "emitter voltage V [kV]",
    "peak_field_V_m": "converged peak field (finest of 3 grids, scaled from 1 V) [V/m]",
    "peak_field_grid_error_V_m": "grid error of the peak field: GCI (Fs = 1.25) [V/m]",
    "midgap_field_V_m": "|E| on the wall at mid-gap (finest grid) [V/m]",
    "mean_field_V_m": "average field V/G [V/m]",
    "breakdown_voltage_kV": "V_bd(G) from the fitted law [kV]",
    "breakdown_voltage_lo_kV": "lower end of the V_bd(G) confidence band [kV]",
    "breakdown_field_V_m": "E_bd(G) from the field calibration [V/m] (empty without one)",
    "margin_voltage": "V_bd/V",
    "margin_field": "E_bd/E_peak (empty without a field calibration)",
    "margin": "the margin of the selected criterion",
    "separation": "which electrode separation the law is evaluated at: gap, or spacing where that is smaller",
    "separation_mm": "that smallest electrode separation [mm]",
    "verdict": "safe / marginal / fails (thresholds in breakdown.json)",
}


def parse_voltages(spec) -> tuple[float, ...]:
    """``--voltages-kV`` [kV] → voltages in V: the one list grammar (``ehdflow.config.ranges.VALUES_FORM``),
    e.g. '1:11:1' (first:last:step, last included), '6,8,10', '1 2' or a list of such words."""
    return tuple(v * KV for v in value_list("--voltages-kV", spec, "kV"))


@dataclass(frozen=True)
class BreakdownStudy:
    """The study's records (file units, see the module docstring), model, grid studies and input hash."""

    rows: list
    per_case: list
    recommendation: dict
    model: BreakdownModel
    config: dict
    studies: list
    input_hash: str
    wall_time_s: float


def _max_voltage(model: BreakdownModel, gap: float, e_per_volt: float, margin: float) -> dict:
    """Largest voltage [V] keeping each margin ≥ ``margin`` at ``gap`` [m]."""
    v_volt = model.breakdown_voltage(gap) / margin
    v_field = model.breakdown_field(gap) / (margin * e_per_volt) if model.field_law else math.nan
    gov = {"voltage": v_volt, "field": v_field, "both": min(v_volt, v_field)}[model.criterion]
    return {"voltage": v_volt, "field": v_field, "governing": gov}


def _in_kV(volts: dict) -> dict:
    """A dict of voltages [V] in kV, for the records."""
    return {k: v / KV for k, v in volts.items()}


def run_study(cases, voltages, model: BreakdownModel, margin: float = DEFAULT_MARGIN,
              target_voltage: float = 10.0 * KV, pump_curves: dict | None = None, levels=DEFAULT_LEVELS,
              extra_config: dict | None = None, progress=None) -> BreakdownStudy:
    """Margins of every case at every voltage, and the gap recommended for ``target_voltage``.

    ``voltages`` and ``target_voltage`` in V; ``pump_curves`` is {gap [m]: PumpCurve}
    (as ``ehdflow.pump.table.read_pump_curves`` returns them). ``progress(done, total, text)`` is called
    after each case (its peak-field study is the slow part).
    """
    t0 = time.perf_counter()
    margin = check_margin(margin)
    target = target_voltage
    if not (isinstance(target, (int, float)) and math.isfinite(target) and target > 0):
        raise CaseError("target_voltage", target, "a voltage > 0 V (SI volts, not kV)")
    cases = list(cases)
    if not cases:
        raise CaseError("CASES", "(none)", "at least one case file")
    gaps = sorted({c.geometry.gap_mm * MM for c in cases})
    curves = dict(pump_curves or {})
    for g in curves:
        if not any(math.isclose(g, x, rel_tol=1e-9) for x in gaps):
            raise CaseError("--pump-curves gap_mm", g / MM,
                            "one of the cases' gaps: " + ", ".join(f"{x / MM:g}" for x in gaps), "unknown gap")
    rows, per_case, studies = [], [], []
    for k, case in enumerate(cases, 1):
        gap_mm = case.geometry.gap_mm  # the case key, as the records state it
        gap = gap_mm * MM
        which, sep = breakdown_separation(case)  # the law is evaluated at the smallest separation
        st = peak_field_study(case, levels, model.field_distance_m)
        studies.append(st)
        e1, err1, mid1 = st.fine_per_volt, st.grid_error_per_volt, st.midgap_fine_per_volt
        vbd = model.breakdown_voltage(sep)
        vbd_lo = float(model.voltage_law.band(sep)[0])
        ebd = model.breakdown_field(sep)
        for V in voltages:
            m = model.margins(sep, V, e1 * V)
            rows.append({"case": case.case.name, "gap_mm": gap_mm, "voltage_kV": V / KV, "peak_field_V_m": e1 * V,
                         "peak_field_grid_error_V_m": err1 * V, "midgap_field_V_m": mid1 * V,
                         "mean_field_V_m": V / gap, "breakdown_voltage_kV": vbd / KV,
                         "breakdown_voltage_lo_kV": vbd_lo / KV, "breakdown_field_V_m": ebd,
                         "margin_voltage": m["margin_voltage"], "margin_field": m["margin_field"],
                         "margin": m["margin"], "verdict": verdict(m["margin"], margin),
                         "separation": which, "separation_mm": sep / MM})
        if progress:
            progress(k, len(cases), f"cases, gap {gap_mm:g} mm")
        curve = next((c for g, c in curves.items() if math.isclose(g, gap, rel_tol=1e-9)), None) or eq8_curve(gap)
        vsafe = _max_voltage(model, sep, e1, margin)
        vfail = _max_voltage(model, sep, e1, 1.0)
        v_use = min(vsafe["governing"], curve.voltage_max)
        mt = model.margins(sep, target, e1 * target)
        per_case.append({
            "case": case.case.name, "source": case.source, "gap_mm": gap_mm, "input_hash": case.input_hash(),
            "separation": which, "separation_mm": sep / MM,
            "peak_field_per_volt": e1, "peak_field_study": st.summary(),
            "breakdown_voltage_kV": vbd / KV, "max_safe_voltage_kV": _in_kV(vsafe),
            "breakdown_onset_kV": _in_kV(vfail),
            "margin_at_target": mt["margin"], "margins_at_target": mt,
            "verdict_at_target": verdict(mt["margin"], margin),
            "pump_curve": curve.source, "pump_curve_fallback": curve.is_fallback,
            "pressure_at_target_Pa": curve.pressure_within(target),
            "pressure_at_max_safe_Pa": curve.pressure_within(v_use) if v_use > 0 else math.nan,
            "pressure_voltage_kV": v_use / KV, "pressure_clipped_to_curve": v_use < vsafe["governing"],
            "extrapolated": not model.voltage_law.in_range(sep)})
    rec = recommend(per_case, model, margin, target)
    law = model.voltage_law
    config = {"cases": [{"source": c.source, "name": c.case.name, "input_hash": c.input_hash(),
                         "config": c.to_dict()} for c in cases],
              "voltages_kV": [V / KV for V in voltages], "required_margin": margin, "target_kV": target / KV,
              "criterion": model.criterion, "fit_method": law.method,
              "confidence": law.confidence, "data_source": model.data_source,
              "data_points": [{"gap_mm": g / MM, "value_kV": y / KV, "censored": c}
                              for g, y, c in zip(law.x, law.y, law.censored)],
              "grid_levels": list(levels),
              "peak_field_distance_mm": [st.distance_m / MM for st in studies],
              "pump_curves": sorted({p["pump_curve"] for p in per_case})}
    config.update(extra_config or {})
    blob = json.dumps({"config": _resolved(config, cases, curves), "version": __version__}, sort_keys=True,
                      default=str)
    return BreakdownStudy(rows, per_case, rec, model, config, studies,
                          hashlib.sha256(blob.encode()).hexdigest(), time.perf_counter() - t0)


def _file_digest(path) -> str | None:
    """sha256 of a file's bytes (None for no file; the path itself when it cannot be read)."""
    if not path:
        return None
    try:
        with open(path, "rb") as fh:
            return hashlib.sha256(fh.read()).hexdigest()
    except OSError:
        return str(path)


def _resolved(config: dict, cases, curves: dict) -> dict:
    """``config`` with every path replaced by what it resolves to, for the input hash.

    Cases by their own input hash, the data and calibration files by their
    contents, the pump curves by their tables: how a path is spelled, or where
    the outputs go, does not change the hash.
    """
    out = dict(config)
    out["cases"] = [c.input_hash() for c in cases]
    out["pump_curves"] = sorted([g, list(c.voltage_V), list(c.pressure_Pa)] for g, c in curves.items())
    for key in ("data_file", "calibration_case"):
        if key in out:
            out[key] = _file_digest(out[key])
    return out


def recommend(per_case: list, model: BreakdownModel, margin: float, target_voltage: float) -> dict:
    """The gap to use at ``target_voltage`` [V] with the required ``margin``, and why.

    Among the cases whose margin at the target meets the requirement, the one
    with the highest pressure at the target when every candidate has a measured
    pump curve, else the narrowest (narrower gaps pump more at the same voltage,
    the paper's trade-off). If none meets it, the case with the largest margin
    provided it does not fail (flagged 'marginal'); if all fail, none.

    ``per_case`` are the study's per-case records (``gap_mm`` in mm); the
    returned record is in file units too (``target_kV``, ``gap_mm``, ...).
    """
    law = model.voltage_law
    target_kV = target_voltage / KV  # for the text and the record
    needed = float(law.inverse(margin * target_voltage))  # [m]
    out = {"target_kV": target_kV, "required_margin": margin, "criterion": model.criterion,
           "gap_needed_by_voltage_law_mm": needed / MM,
           "gap_needed_extrapolated": not law.in_range(needed)}
    safe = [p for p in per_case if p["margin_at_target"] >= margin]
    ok = [p for p in per_case if p["margin_at_target"] >= 1.0]
    table = ", ".join(f"{p['gap_mm']:g} mm: {p['margin_at_target']:.2f}" for p in per_case)
    if safe:
        measured = all(not p["pump_curve_fallback"] for p in safe)
        if measured:
            pick = max(safe, key=lambda p: (p["pressure_at_target_Pa"], -p["gap_mm"]))
            how = "the highest pressure at the target among them (measured pump curves)"
        else:
            pick = min(safe, key=lambda p: p["gap_mm"])
            how = "the narrowest of them, since narrower gaps pump more at the same voltage"
        status = "safe"
        why = (f"{len(safe)} of {len(per_case)} gaps meet margin {margin:g} at {target_kV:g} kV "
               f"({table}); chose {how}")
    elif ok:
        pick = max(ok, key=lambda p: p["margin_at_target"])
        status = "marginal"
        why = (f"no gap meets margin {margin:g} at {target_kV:g} kV ({table}); {pick['gap_mm']:g} mm has the "
               f"largest margin and does not break down. A gap of about {needed / MM:.2g} mm would meet the margin "
               "by the fitted law" + (" (extrapolated beyond the data)" if out["gap_needed_extrapolated"] else ""))
    else:
        pick, status = None, "none"
        why = (f"every gap breaks down at {target_kV:g} kV ({table}); a gap of about {needed / MM:.2g} mm would be "
               f"needed for margin {margin:g} by the fitted law, or lower the voltage")
    if pick is not None:
        pick_gap = pick["gap_mm"] * MM
        data = list(zip(law.x, law.y, law.censored))  # gaps [m], voltages [V]
        for g, y, c in data:
            if not math.isclose(g, pick_gap, rel_tol=1e-9):
                continue
            if c and y >= target_voltage:
                why += f"; the data show {g / MM:g} mm withstanding {y / KV:g} kV"
            elif not c:
                why += f"; the data show {g / MM:g} mm breaking down at {y / KV:g} kV"
        narrower = [(g, y) for g, y, c in data if not c and g < pick_gap and y <= target_voltage * 1.0001]
        if narrower:
            why += " while " + ", ".join(f"{g / MM:g} mm broke down at {y / KV:g} kV" for g, y in narrower)
    out.update({"status": status, "reason": why,
                "gap_mm": None if pick is None else pick["gap_mm"],
                "case": None if pick is None else pick["case"],
                "margin": None if pick is None else pick["margin_at_target"]})
    return out
