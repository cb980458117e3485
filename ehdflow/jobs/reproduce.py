"""`ehdflow reproduce`: redo the seed paper end to end and compare number by number.

1. pump curves of the gap family 0.3–1.2 mm (the 1.2 mm one is the paper's pump);
2. C_p, C_q calibrated against eqs. 8–9; the calibrated curve refitted as aV² + bV;
3. breakdown law, margins and the recommended gap at 10 kV (Fig. 6);
4. the ring model driven by ehdflow's calibrated pump curve: fill optimum
   (Fig. 7), duty sweep (Fig. 9a), time response (Fig. 9c), sway (Fig. 9b);
5. ``report.md`` and ``report.html`` with every figure and the table
   "paper value | ehdflow value | difference | comment".
``--quick`` uses fewer voltages, duties and shorter simulations (< 2 min).
"""

from __future__ import annotations

import dataclasses
import glob
import math
import time
from pathlib import Path

import numpy as np

from ehdflow._version import __version__
from ehdflow.config.case import load_case
from ehdflow.config.files import shipped
from ehdflow.config.paper import PAPER_EQ8, PAPER_EQ9
from ehdflow.config.units import KV, MM
from ehdflow.io.atomic import write_json_atomic
from ehdflow.io.metadata import with_metadata
from ehdflow.io.report import write_report
from ehdflow.pump.table import read_measured_curve, read_simulated_curve


def _row(quantity, paper, value, unit, comment, rel=True):
    diff = (value - paper) / paper if (rel and paper not in (0, None) and value is not None) else \
        (None if value is None or paper is None else value - paper)
    return {"quantity": quantity, "paper": paper, "ehdflow": value, "unit": unit,
            "difference": diff, "difference_kind": "relative" if rel else "absolute", "comment": comment}


def _warn(message: str) -> None:
    import sys

    print(f"WARNING: {message}", file=sys.stderr)


#: ``--quick``: four voltages on a coarse grid (a smoke run of the whole chain, not converged numbers)
QUICK = ["pump.voltage_min_kV=1", "pump.voltage_max_kV=10", "pump.voltage_step_kV=3",
         "grid.h_min_mm=0.03", "grid.h_max_mm=0.2"]


def _overrides(quick: bool) -> list:
    return list(QUICK) if quick else []


def _pump_curves(out: Path, quick: bool, workers, log, progress: bool):
    from ehdflow.errors import EhdflowError
    from ehdflow.jobs.pump_curve import pump_curves
    from ehdflow.sweep import failure_text

    ov = _overrides(quick)
    paths = sorted(glob.glob(str(shipped("cases/gap_family") / "*.toml")))
    log(f"[1/4] pump curves of {len(paths)} gaps ({'quick' if quick else 'full'} sweep)")
    tasks, res, _ = pump_curves(paths, out / "pump_curves", ov, workers=workers, progress=progress)
    if not res.ok:
        raise EhdflowError("pump curves failed: " + "; ".join(failure_text(f) for f in res.failures.values()))
    return {t.label: Path(res.results[t.key]["out"]) for t in tasks}


def _read_curve(d: Path) -> dict:
    return read_simulated_curve(d / "pump_curve.csv", str(d / "pump_curve.csv"))


def _calibrate(out: Path, curve_dir: Path, log):
    from ehdflow.jobs.calibrate import calibrated_outputs
    from ehdflow.pump.calibrate import calibrate_factors

    log("[2/4] calibrating C_p, C_q against eqs. 8-9")
    c = _read_curve(curve_dir)
    Vm, Pm, Qm = read_measured_curve(shipped("data/paper_eq8_eq9.csv"), "measured")
    inside = (Vm >= c["voltage_kV"].min() - 1e-9) & (Vm <= c["voltage_kV"].max() + 1e-9)
    cal = calibrate_factors(c["voltage_kV"], c["pressure_unfactored_Pa"], c["flow_rate_unfactored_mL_min"],
                            Vm[inside], Pm[inside], Qm[inside], "divide")
    fp, fq, table = calibrated_outputs(out, c["voltage_kV"], c["pressure_unfactored_Pa"],
                                       c["flow_rate_unfactored_mL_min"], cal, (Vm, Pm, Qm),
                                       "paper eqs. 8-9 (sampled)")
    return cal, fp, fq, table


def _breakdown(out: Path, curves: dict, quick: bool, log, progress=None):
    from ehdflow.breakdown import paper_model
    from ehdflow.breakdown.report import write_report
    from ehdflow.breakdown.study import run_study
    from ehdflow.config.case import load_case
    from ehdflow.pump.table import load_pump_table

    log("[3/4] breakdown margins and the gap recommendation at 10 kV")
    cases, pcs = [], {}
    for label, d in curves.items():
        case = load_case(shipped("cases/gap_family") / f"{label}.toml")
        cases.append(case)
        gap = case.geometry.gap_mm * MM
        curve = load_pump_table(d / "pump_curve.csv", case.geometry.pairs)
        pcs[gap] = dataclasses.replace(curve, gap=gap)
    model = paper_model("voltage", levels=(0,))
    study = run_study(cases, tuple(float(v) * KV for v in range(1, 12)), model, margin=1.2, target_voltage=10.0 * KV,
                      pump_curves=pcs, levels=(0, 1, 2) if quick else (1, 2, 3), progress=progress)
    write_report(study, out / "breakdown")
    return study, model


def _ring(out: Path, table: Path, quick: bool, log, step=None):
    from rom.params import load_params
    from rom.studies import duty_sweep, fill_sweep, sway, time_response

    log("[4/4] ring model driven by the calibrated ehdflow pump curve")
    params = load_params(None, pump_table=table)
    d = out / "ring"
    duties = np.linspace(0.1, 0.9, 9) if quick else None
    step = step or (lambda label: None)
    ds = duty_sweep(params, d, duties=duties, duration=8.0 if quick else 15.0, progress=step("  duty sweep"))
    tr = time_response(params, d, duration=8.0 if quick else 20.0)
    sw = sway(params, d, duration=4.0 if quick else 10.0)
    fs = fill_sweep(params, d, progress=step("  fill sweep"))
    return ds, tr, sw, fs


def _table(cal, fp, fq, study, model, ring) -> list:
    from ehdflow.breakdown.data import PAPER_FIG6

    ds, tr, sw, fs = ring
    rows = [
        _row("eq. 8 pressure coefficient a (P = aV² + bV)", PAPER_EQ8[0], fp.a, "Pa/kV²",
             f"after calibrating C_p = {cal.Cp.value:.4g} (paper 15; factors divide). ehdflow's curve has no "
             "linear term (injection strength C fixed, so P ∝ V²)"),
        _row("eq. 8 pressure coefficient b", PAPER_EQ8[1], fp.b, "Pa/kV",
             "the paper's negative b is an onset; a field-dependent injection law gives one "
             "(charge.injection_law = 'linear_onset')", rel=False),
        _row("eq. 9 flow coefficient a (Q = aV² + bV)", PAPER_EQ9[0], fq.a, "mL/(min·kV²)",
             f"after calibrating C_q = {cal.Cq.value:.4g} (paper 11): the periodic pair cell's free flow has no "
             "external load, the paper's flow was measured through its test loop; and with one-way coupling the "
             "free flow outruns the ion drift (electric Reynolds number >= 0.05), so Q0 is an upper estimate"),
        _row("eq. 9 flow coefficient b", PAPER_EQ9[1], fq.b, "mL/(min·kV)", "as for a", rel=False),
        _row("C_p", 15.0, cal.Cp.value, "", "fitted to eqs. 8-9 sampled at the ehdflow voltages; C = 10 "
             "injection strength is an assumption (no supplement data)"),
        _row("C_q", 11.0, cal.Cq.value, "", "see eq. 9"),
    ]
    for pt in PAPER_FIG6:
        vbd = model.breakdown_voltage(pt.gap)
        word = "withstands" if pt.censored else "breaks down at"
        rows.append(_row(f"Fig. 6: {pt.gap / MM:g} mm gap {word}", pt.voltage / KV, vbd / KV, "kV",
                         "fitted V_bd = A G^n (" + ("lower bound: the law must exceed it" if pt.censored else
                                                     "fitted to these points, a consistency check, not a "
                                                     "prediction") + ")"))
    rec = study.recommendation
    rows.append(_row("gap chosen for 10 kV", 1.2, rec.get("gap_mm"), "mm", rec.get("reason", ""), rel=False))
    best = fs.get("uniform", next(iter(fs.values()))) if isinstance(fs, dict) else {}
    rows.append(_row("Fig. 7: fill volume that lifts the centre of mass highest", 1.2,
                     best.get("best_volume_mL"), "mL",
                     "ring model, electrodes spread round the ring: more liquid always lifts higher there; "
                     "see docs/ring_model.md for the packed-electrode variants"))
    rows.append(_row("Fig. 9a: duty of the fastest rolling at 4.5 kV, 5 Hz", 0.7, ds["best_duty"], "",
                     "ring model: speed rises with duty (no peak) - the paper's fall after 70 % needs a "
                     "mechanism the model lacks (docs/ring_model.md)", rel=False))
    rows.append(_row("Fig. 9c: steady angular velocity at 4.5 kV, 5 Hz, 70 %", 0.8,
                     tr["steady_angular_velocity_rad_s"], "rad/s",
                     "ring model with two calibrated parameters (k1, xi) and ehdflow's calibrated pump curve"))
    rows.append(_row("Fig. 9c: response time (to 90 % of steady speed)", 1.0, tr["time_to_90pct_s"], "s",
                     "paper: < 1 s; the model's pump torque is small against the ring's inertia"))
    rows.append(_row("Fig. 9b: sway at 50 % duty, peak-to-peak ring angle", None,
                     sw["sway_peak_to_peak_rad"], "rad", f"paper: the ring sways; model regime: {sw['regime']}"))
    return rows


def _fmt(x):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.4g}" if isinstance(x, (int, float)) else str(x)


def _validity(curves: dict) -> list[str]:
    """Validity warnings of the pump curves (from each pump_curve.json), one line per curve and kind."""
    import json

    lines = []
    for label, d in sorted(curves.items()):
        try:
            data = json.loads((Path(d) / "pump_curve.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        lines += [f"{label}: {w['message']}" for w in data.get("validity_warnings", [])]
    return lines


def _markdown(rows, figures, meta, warnings=()) -> str:
    lines = ["# ehdflow reproduction of the seed paper", "",
             f"ehdflow {meta['version']}, {meta['mode']} run, {meta['wall_time_s']:.0f} s. "
             "Corrections to the paper: docs/theory.md and docs/reference.md §2.", "",
             "| quantity | paper | ehdflow | difference | unit | comment |", "|---|---|---|---|---|---|"]
    for r in rows:
        d = r["difference"]
        ds = "—" if d is None else (f"{100 * d:+.1f} %" if r["difference_kind"] == "relative" else f"{d:+.4g}")
        lines.append(f"| {r['quantity']} | {_fmt(r['paper'])} | {_fmt(r['ehdflow'])} | {ds} | {r['unit']} | "
                     f"{r['comment'].replace('|', '/')} |")
    if warnings:
        lines += ["", "## Outside the model's validity", "",
                  "These rows are computed but lie outside what the model is valid for; each line names the "
                  "key to change.", ""]
        lines += [f"- {w}" for w in warnings]
    lines += ["", "## Figures", ""]
    for title, rel in figures:
        lines += [f"### {title}", "", f"![{title}]({rel})", ""]
    return "\n".join(lines) + "\n"


def reproduce(out_dir, quick: bool = False, workers=None, log=print, progress: bool = True) -> dict:
    """Run the whole reproduction into ``out_dir``; returns the summary (also report.json).

    ``log``: the step lines (``[1/4] ...``); ``progress``: per-item progress lines on stderr inside each step
    (voltages of every pump curve, cases of the breakdown study, duties and fills of the ring studies).
    """
    from ehdflow.io.progress import step_progress

    def step(label):
        return step_progress(label, progress)

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    curves = _pump_curves(out, quick, workers, log, progress)
    cal, fp, fq, table = _calibrate(out, curves["gap1.2"], log)
    study, model = _breakdown(out, curves, quick, log, step("  breakdown peak fields"))
    from rom.pump import recalibrated  # the ring reads pairs, range and Δp–Q from the calibrated pump curve

    ring = _ring(out, recalibrated(curves["gap1.2"], cal.Cp.value, cal.Cq.value, out / "ring_pump"), quick, log,
                 step)
    rows = _table(cal, fp, fq, study, model, ring)
    figures = [("Pump curves of the gap family", "pump_curves/pump_curves_combined.png"),
               ("Pump curve of the paper's pump (1.2 mm)", "pump_curves/gap1.2/pump_curve.png"),
               ("Calibrated against eqs. 8-9", "calibration.png")]
    figures += [(f"Breakdown: {p.stem.replace('_', ' ')}", f"breakdown/{p.name}")
                for p in sorted((out / "breakdown").glob("*.png"))]
    figures += [(f"Ring model: {p.stem.replace('_', ' ')}", f"ring/{p.name}")
                for p in sorted((out / "ring").glob("*.png"))]
    meta = {"version": __version__, "mode": "quick" if quick else "full", "wall_time_s": time.perf_counter() - t0}
    warnings = _validity(curves)
    kinds = set()
    for w in warnings:  # the console gets each kind once; the report lists every curve
        kind = w.split(": ", 1)[1].split(" at ")[0]
        if kind not in kinds:
            kinds.add(kind)
            _warn(w)
    md = _markdown(rows, figures, meta, warnings)
    write_report(out, md, "ehdflow reproduction of the seed paper")
    summary = {**meta, "rows": rows,
               "calibration": cal.as_dict(), "fits_after_calibration": {"pressure_Pa": fp.as_dict(),
                                                                         "flow_rate_mL_min": fq.as_dict()},
               "recommendation": study.recommendation, "validity_warnings": warnings}
    config = {"quick": quick, "overrides": _overrides(quick),
              "cases": {label: load_case(shipped("cases/gap_family") / f"{label}.toml", _overrides(quick)).to_dict()
                        for label in curves},
              "measured": str(shipped("data/paper_eq8_eq9.csv")), "breakdown": study.input_hash}
    summary = with_metadata(summary, config, tool="ehdflow reproduce")
    write_json_atomic(out / "report.json", summary)
    log(f"wrote {out / 'report.md'} and {out / 'report.html'} ({meta['wall_time_s']:.0f} s)")
    return summary

