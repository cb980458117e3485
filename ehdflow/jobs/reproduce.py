"""`ehdflow reproduce`: redo the seed paper end to end and compare number by number.

1. pump curves of the gap family 0.3–1.2 mm (the 1.2 mm one is the paper's pump),
   each on the stated load: the paper's test loop of ``LOAD_CASE``;
2. C_p, C_q calibrated against eqs. 8–9 at the operating point on that load
   (C_q against the operating flow, C_p against the blocked pressure), with
   their 95 % intervals (least-squares standard error) and per-voltage
   ranges (ehdflow.pump.calibrate); the calibrated curve refitted as aV² + bV;
3. breakdown law, margins and the recommended gap at 10 kV (Fig. 6);
4. the ring model driven by ehdflow's calibrated pump curve: fill optimum
   (Fig. 7), duty sweep (Fig. 9a), time response (Fig. 9c), sway (Fig. 9b);
5. the robot claims (``IDENTIFY_SPEC``): each claim evaluated on that robot
   (the model's value, met or not) and its feasibility over the sampled
   unknowns from ``ring identify`` with ``identify_samples`` samples
   (default ``IDENTIFY_SAMPLES``, ``QUICK_IDENTIFY_SAMPLES`` with ``--quick``;
   0 skips the search);
6. ``report.md`` and ``report.html`` with every figure, the table
   "paper value | ehdflow value | difference | comment" and the claims table
   "claim | paper | model value | model meets it | feasible fraction | verdict".
``--quick`` uses fewer voltages, duties and shorter simulations.
"""

from __future__ import annotations

import copy
import dataclasses
import glob
import json
import math
import time
from pathlib import Path

import numpy as np

from ehdflow._version import __version__
from ehdflow.config.case import load_case
from ehdflow.config.files import read_toml, shipped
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


#: ``--quick``: a smoke run of the whole chain in minutes, not results. The gap family's curves are one-way
#: coupled Stokes flow (the labelled approximation: seconds a curve, every row flagged outside its validity) on a
#: coarse grid at 1, 3, ..., 11 kV with three states a voltage; the two-way coupled model of the shipped cases is
#: checked at one operating point instead (``QUICK_COUPLED``)
QUICK = ["pump.voltage_min_kV=1", "pump.voltage_max_kV=11", "pump.voltage_step_kV=2",
         "grid.h_min_mm=0.03", "grid.h_max_mm=0.2", "pump.characteristic_points=3",
         'flow.coupling="one_way"', "flow.inertia=false"]
#: ``--quick``: the two-way coupled, Navier-Stokes model of the shipped cases at one operating point of the paper's
#: pump (1.2 mm, 1 kV) on the coarse grid (h_min 0.05 / h_max 0.4 mm), three states
QUICK_COUPLED_CASE = "cases/gap_family/gap1.2.toml"
QUICK_COUPLED = ["pump.voltage_min_kV=1", "pump.voltage_max_kV=1", "grid.h_min_mm=0.05", "grid.h_max_mm=0.4",
                 "pump.characteristic_points=3"]
#: the stored values that point must give, per pair (docs/coupled.md, "Branch selection: switching on": the
#: coarse-grid 1 kV rows, also pinned by tests/test_switch_on.py), and the relative tolerance of the check
QUICK_COUPLED_REFERENCE = {"pressure_per_pair_Pa": 6.7669, "flow_rate_per_pair_mL_min": 5.1913}
QUICK_COUPLED_RTOL = 1e-3


#: the stated load the pump curves are computed on and calibrated at (the paper's test loop, ASSUMED there)
LOAD_CASE = "cases/paper_pump_test_loop_load.toml"
#: the robot claims and unknowns of step 5 (``ehdflow ring identify``'s default file)
IDENTIFY_SPEC = "cases/ring/identify_paper.toml"
#: samples of the feasibility search inside reproduce (``--identify-samples``), full and ``--quick`` runs; each
#: sample is 7 ring simulations of 6 s (about 1 s with a strong pump, about 35 s on one loaded core with a weak
#: flow-limited one: a ring that barely moves makes the ODE stiff)
IDENTIFY_SAMPLES = 16
QUICK_IDENTIFY_SAMPLES = 2
#: where each claim is stated in the paper
CLAIM_SOURCES = {"peak": "Fig. 9a", "sway": "Fig. 9b", "steady": "Fig. 9c", "response": "Fig. 9c",
                 "continuous": "video S3", "fill": "Fig. 7"}


def _toml_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return json.dumps(v) if isinstance(v, str) else repr(v)


def load_overrides() -> list:
    """``load.KEY=VALUE`` overrides that put the ``[load]`` of ``LOAD_CASE`` into every gap's case."""
    raw = read_toml(shipped(LOAD_CASE), "load case").get("load", {})
    return [f"load.{k}={_toml_text(v)}" for k, v in raw.items()]


def _overrides(quick: bool) -> list:
    return (list(QUICK) if quick else []) + load_overrides()


def _pump_curves(out: Path, quick: bool, workers, log, progress: bool):
    from ehdflow.errors import EhdflowError
    from ehdflow.jobs.pump_curve import pump_curves
    from ehdflow.sweep import failure_text

    ov = _overrides(quick)
    paths = sorted(glob.glob(str(shipped("cases/gap_family") / "*.toml")))
    kind = "quick: one-way coupled Stokes flow, coarse grid" if quick else "full sweep"
    log(f"[1/5] pump curves of {len(paths)} gaps ({kind})")
    tasks, res, _ = pump_curves(paths, out / "pump_curves", ov, workers=workers, progress=progress)
    if not res.ok:
        raise EhdflowError("pump curves failed: " + "; ".join(failure_text(f) for f in res.failures.values()))
    return {t.label: Path(res.results[t.key]["out"]) for t in tasks}


def coupled_check_result(point: dict) -> dict:
    """The ``--quick`` check of one two-way coupled pump point (a ``points`` entry of its pump_curve.json): the
    computed and stored per-pair values (``QUICK_COUPLED_REFERENCE``), their relative differences, and
    ``passed`` when each is within ``QUICK_COUPLED_RTOL``, every state is steady and stable, the efficiency lies in
    (0, 1) and the energy identity closes (residual below 1e-6)."""
    values = {k: float(point[k]) for k in QUICK_COUPLED_REFERENCE}
    diff = {k: (values[k] - ref) / ref for k, ref in QUICK_COUPLED_REFERENCE.items()}
    eff, res = point.get("efficiency"), point.get("energy_identity_residual")
    checks = {"values_within_tolerance": all(abs(d) <= QUICK_COUPLED_RTOL for d in diff.values()),
              "steady_stable": point.get("flow_state") == "steady_stable",
              "efficiency_in_0_1": isinstance(eff, (int, float)) and 0.0 < eff < 1.0,
              "energy_identity_closes": isinstance(res, (int, float)) and abs(res) < 1e-6}
    return {"case": QUICK_COUPLED_CASE, "overrides": list(QUICK_COUPLED), "voltage_kV": float(point["voltage_kV"]),
            "computed": values, "reference": dict(QUICK_COUPLED_REFERENCE),
            "relative_difference": diff, "rtol": QUICK_COUPLED_RTOL, "flow_state": point.get("flow_state"),
            "efficiency": eff, "energy_identity_residual": res, "checks": checks, "passed": all(checks.values())}


def _coupled_check(out: Path, workers, log, progress: bool) -> dict:
    """``--quick``: the two-way coupled point ``QUICK_COUPLED`` computed and checked (``coupled_check_result``)."""
    from ehdflow.errors import EhdflowError
    from ehdflow.jobs.pump_curve import pump_curves
    from ehdflow.sweep import failure_text

    log("      quick check: the two-way coupled model at 1 kV on the coarse grid (1.2 mm gap)")
    tasks, res, _ = pump_curves([str(shipped(QUICK_COUPLED_CASE))], out / "coupled_check", list(QUICK_COUPLED),
                                workers=workers, progress=progress)
    if not res.ok:
        raise EhdflowError("quick check of the coupled model failed: "
                           + "; ".join(failure_text(f) for f in res.failures.values()))
    d = Path(res.results[tasks[0].key]["out"])
    check = coupled_check_result(json.loads((d / "pump_curve.json").read_text(encoding="utf-8"))["points"][0])
    check["folder"] = str(d)
    if not check["passed"]:
        failed = ", ".join(k for k, ok in check["checks"].items() if not ok)
        _warn(f"quick check of the two-way coupled model FAILED ({failed}): {d / 'pump_curve.json'}")
    return check


def _read_curve(d: Path) -> dict:
    return read_simulated_curve(d / "pump_curve.csv", str(d / "pump_curve.csv"))


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Step 2: the factors at the operating point (``cal``), those against the free flow (``free``, for
    comparison), what ``cal`` was fitted against, and the aV² + bV fits of the calibrated P and Q."""

    cal: object       # CalibrationResult
    free: object      # CalibrationResult against Δp0, Q0
    fitted_against: str
    fp: object        # QuadraticFit of the calibrated pressure [Pa]
    fq: object        # QuadraticFit of the calibrated flow the measurement was compared with [mL/min]
    table: Path

    def as_dict(self) -> dict:
        return {**self.cal.as_dict(), "fitted_against": self.fitted_against, "load_case": LOAD_CASE,
                "against_free_flow": self.free.as_dict()}


def _calibrate(out: Path, curve_dir: Path, log) -> Calibration:
    from ehdflow.jobs.calibrate import apply_factors, calibrated_outputs, fitted_columns
    from ehdflow.pump.calibrate import calibrate_factors
    from ehdflow.pump.fit import fit_quadratic

    log("[2/5] calibrating C_p, C_q against eqs. 8-9 at the operating point on the test loop")
    c = _read_curve(curve_dir)
    Vm, Pm, Qm = read_measured_curve(shipped("data/paper_eq8_eq9.csv"), "measured")
    inside = (Vm >= c["voltage_kV"].min() - 1e-9) & (Vm <= c["voltage_kV"].max() + 1e-9)
    meas = (Vm[inside], Pm[inside], Qm[inside])
    what, P_fit, Q_fit = fitted_columns(c, "auto", "blocked", str(curve_dir / "pump_curve.csv"))
    cal = calibrate_factors(c["voltage_kV"], P_fit, Q_fit, *meas, "divide")
    free = cal if what == "free" else calibrate_factors(c["voltage_kV"], c["pressure_unfactored_Pa"],
                                                        c["flow_rate_unfactored_mL_min"], *meas, "divide")
    fp, _, table = calibrated_outputs(out, c["voltage_kV"], c["pressure_unfactored_Pa"],
                                      c["flow_rate_unfactored_mL_min"], cal, (Vm, Pm, Qm),
                                      "paper eqs. 8-9 (sampled)", fitted=(P_fit, Q_fit))
    fq = fit_quadratic(c["voltage_kV"], apply_factors(Q_fit, cal.Cq.value, cal.factor_mode))
    return Calibration(cal, free, what, fp, fq, table)


def _breakdown(out: Path, curves: dict, quick: bool, log, progress=None):
    from ehdflow.breakdown import paper_model
    from ehdflow.breakdown.report import write_report
    from ehdflow.breakdown.study import run_study
    from ehdflow.config.case import load_case
    from ehdflow.pump.table import load_pump_table

    log("[3/5] breakdown margins and the gap recommendation at 10 kV")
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

    log("[4/5] ring model driven by the calibrated ehdflow pump curve")
    from rom.pump_report import pump_model_line

    params = load_params(None, pump_table=table)
    log(f"      {pump_model_line(params)}")
    d = out / "ring"
    duties = np.linspace(0.1, 0.9, 9) if quick else None
    step = step or (lambda label: None)
    ds = duty_sweep(params, d, duties=duties, duration=8.0 if quick else 15.0, progress=step("  duty sweep"))
    tr = time_response(params, d, duration=8.0 if quick else 20.0)
    sw = sway(params, d, duration=4.0 if quick else 10.0)
    fs = fill_sweep(params, d, progress=step("  fill sweep"))
    return ds, tr, sw, fs


def identify_robot(spec, pump_file):
    """The identify spec with its robot driven by ``pump_file`` (an ehdflow pump curve) instead of eq. 8."""
    raw = copy.deepcopy(spec.robot_raw)
    pump = raw.setdefault("pump", {})
    for k in ("pressure_coefficients_Pa", "flow_coefficients_mL_min", "flow_coefficients_unit", "curve_pairs"):
        pump.pop(k, None)       # the pairs, pressure and flow come from the file
    pump.update(source="table", table=str(Path(pump_file).resolve()))
    return dataclasses.replace(spec, robot_raw=raw)


def _identify(out: Path, pump_file, samples: int, workers, log, progress: bool):
    """Step 5: the claims on the robot as it is (``nominal``) and the search over the unknowns (``summary``,
    None when ``samples`` is 0). Returns (spec, nominal, summary)."""
    from rom.identify import evaluate, load_spec, run_identify

    # identify keys each sample's cache entry by the content of the pump files it reads (rom.identify.tasks_for):
    # a rerun with a recalibrated curve at the same path recomputes, an unchanged one resumes
    spec = identify_robot(load_spec(shipped(IDENTIFY_SPEC)), pump_file)
    log(f"[5/5] robot claims: the model as it is, then ring identify over {samples} samples")
    s = spec.search
    nominal = evaluate(spec.robot_raw, spec.robot_dir, spec.claims, s.duration_s, s.rtol, s.output_rate_Hz,
                       s.method)
    summary = None
    if samples:
        summary = run_identify(spec, out / "identify", samples=samples, workers=workers, progress=progress,
                               need_valid=False)   # identify.json says why (summary.invalid_reasons)
    return spec, nominal, summary


def claim_statement(name: str, c) -> str:
    """What the paper claims, from the ``[claims]`` section ``c`` (ehdflow.config.ring.ClaimsSection)."""
    at = f"{c.voltage_kV:g} kV, {c.frequency_Hz:g} Hz"
    return {
        "peak": f"fastest at {100 * c.peak_duty:.0f} ± {100 * c.peak_duty_tolerance:.0f} % duty, at least "
                f"{100 * c.fall_after_peak_min:.0f} % slower at {100 * c.duty_last:.0f} %, rolling at the peak at "
                f"least {c.peak_speed_fraction * c.steady_speed_rad_s:g} rad/s ({at})",
        "sway": f"sways at {100 * c.sway_duty:.0f} % duty, at least {c.sway_min_deg:g} deg peak to peak ({at})",
        "steady": f"settles at {c.steady_speed_rad_s:g} ± {c.steady_speed_tolerance_rad_s:g} rad/s at "
                  f"{100 * c.steady_duty:.0f} % ({at})",
        "response": f"90 % of the steady speed within {c.time_to_90pct_max_s:g} s ({100 * c.steady_duty:.0f} %, "
                    f"{at})",
        "continuous": f"rolls on at {c.continuous_voltage_kV:g} kV, {c.frequency_Hz:g} Hz, "
                      f"{100 * c.continuous_duty:.0f} %",
        "fill": f"{c.fill_best_mL:g} mL lifts higher than " + " and ".join(f"{v:g}" for v in c.fill_others_mL)
                + f" mL at {c.fill_voltage_kV:g} kV (static)",
    }[name]


def _value_text(value) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_value_text(v)}" for k, v in value.items())
    return _fmt(value)


def verdict_text(count: int, valid: int) -> str:
    """The feasibility verdict of a claim met in ``count`` of ``valid`` sampled robots."""
    if valid == 0:
        return "not searched" if count == 0 else "—"
    if count == 0:
        return f"not met in any of {valid} samples"
    return f"feasible: met in {count} of {valid} samples ({100 * count / valid:.0f} %)"


def claims_table(claims, nominal: dict, summary: dict | None) -> list:
    """One row per checked claim: the paper's statement, the model's value and verdict on the robot as it is
    (``nominal``: rom.identify.evaluate), and the feasible fraction, count and verdict of the search
    (``summary``: rom.identify.analyse / run_identify; None: not searched), with the claims it conflicts with."""
    from rom.identify import checked_claims

    rows = []
    valid = summary["valid_samples"] if summary else 0
    for name in checked_claims(claims):
        v = (nominal.get("claims") or {}).get(name, {})
        count = int(summary["feasible_count"][name]) if summary else 0
        conflicts = sorted({other + ("" if cf["significant"] else " (too few samples to tell)")
                            for cf in (summary or {}).get("conflicts", []) if name in cf["claims"]
                            for other in cf["claims"] if other != name})
        value = v.get("value")
        if name == "fill" and not isinstance(value, dict):   # identify gives the volume that lifts highest
            value = {"best_volume_mL": value}
        rows.append({"claim": name, "source": CLAIM_SOURCES.get(name, ""), "paper": claim_statement(name, claims),
                     "model_value": value, "model_meets_claim": bool(v.get("ok", False)),
                     "model_violation": v.get("violation"),
                     "feasible_fraction": float(summary["feasible_fraction"][name]) if summary else None,
                     "feasible_count": count, "valid_samples": valid,
                     "verdict": verdict_text(count, valid) if summary else "not searched (identify_samples = 0)",
                     "conflicts_with": conflicts})
    return rows


def _claims_markdown(rows: list, summary: dict | None, nominal: dict, samples: int) -> list:
    lines = ["", "## Robot claims: the model's value and their feasibility", "",
             f"Each claim of `{IDENTIFY_SPEC}` is checked on the robot driven by the calibrated ehdflow pump curve "
             "(the model as it is), then over the unknowns of that file sampled by `ehdflow ring identify` with "
             f"{samples} samples (`--identify-samples`; `ring identify` with more samples narrows the fractions). "
             "A claim not met in any sample is infeasible over the sampled ranges only at this sample count.", ""]
    if not nominal.get("valid", True):
        lines += [f"The robot as it is could not be evaluated: {nominal.get('error')}", ""]
    lines += ["| claim | paper | model value | model meets it | feasible fraction | verdict | conflicts with |",
              "|---|---|---|---|---|---|---|"]
    for r in rows:
        frac = "—" if r["feasible_fraction"] is None else f"{r['feasible_fraction']:.3g}"
        lines.append(f"| {r['claim']} ({r['source']}) | {r['paper']} | {_value_text(r['model_value'])} | "
                     f"{'yes' if r['model_meets_claim'] else 'no'} | {frac} | {r['verdict']} | "
                     f"{', '.join(r['conflicts_with']) or '—'} |")
    if summary:
        lines += ["", f"All checked claims together: met in {summary['joint_count']} of {summary['valid_samples']} "
                      f"valid samples (joint fraction {summary['joint_fraction']:.3g}; "
                      f"{summary['invalid_samples']} invalid). Details: `identify/identify.json`, "
                      "`identify/samples.csv`."]
        for pair in summary.get("never_met_together", []):
            lines.append(f"- never met together: {pair[0]} and {pair[1]}")
    return lines


def calibration_rows(calib: Calibration) -> list:
    """The table rows of step 2: eqs. 8-9 refitted after calibration, and C_p, C_q with their intervals."""
    cal, fp, fq = calib.cal, calib.fp, calib.fq
    on_load = calib.fitted_against.startswith("operating")
    where = ("at the operating point on the test loop (cases/paper_pump_test_loop_load.toml, ASSUMED)"
             if on_load else "against the free flow Q0 (the curve has no [load])")
    rows = [
        _row("eq. 8 pressure coefficient a (P = aV² + bV)", PAPER_EQ8[0], fp.a, "Pa/kV²",
             f"after calibrating C_p = {cal.Cp.value:.4g} (paper 15; factors divide). ehdflow's curve has no "
             "linear term (injection strength C fixed, so P ∝ V²)"),
        _row("eq. 8 pressure coefficient b", PAPER_EQ8[1], fp.b, "Pa/kV",
             "the paper's negative b is an onset; a field-dependent injection law gives one "
             "(charge.injection_law = 'linear_onset')", rel=False),
        _row("eq. 9 flow coefficient a (Q = aV² + bV)", PAPER_EQ9[0], fq.a, "mL/(min·kV²)",
             f"the calibrated flow {where}, C_q = {cal.Cq.value:.4g} (paper 11). On a one-way coupled curve the "
             "free flow outruns the ion drift (electric Reynolds number >= 0.05), so Q0 is an upper estimate"),
        _row("eq. 9 flow coefficient b", PAPER_EQ9[1], fq.b, "mL/(min·kV)", "as for a", rel=False),
        _row("C_p", 15.0, cal.Cp.value, "", f"against the blocked pressure; {cal.Cp.interval_text} (95 %: "
             "least-squares standard error; per voltage: the factor at each voltage alone). C = 10 injection "
             "strength is an assumption (no supplement data)"),
        _row("C_q", 11.0, cal.Cq.value, "", f"{where}; {cal.Cq.interval_text}"),
    ]
    if on_load:
        f = calib.free.Cq
        rows.append(_row("C_q against the free flow Q0 (for comparison)", 11.0, f.value, "",
                         f"{f.interval_text}; Q0 is not what a test loop measures (docs/pump_characteristic.md)"))
    for row, fit in zip(rows[4:], (cal.Cp, cal.Cq, calib.free.Cq)):
        row["ci95"] = None if fit.ci95 is None else [float(c) for c in fit.ci95]
        row["per_voltage_range"] = None if fit.per_voltage_range is None else [float(c) for c in
                                                                               fit.per_voltage_range]
    return rows


def _table(calib: Calibration, study, model, ring) -> list:
    from ehdflow.breakdown.data import PAPER_FIG6

    ds, tr, sw, fs = ring
    rows = calibration_rows(calib)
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


#: the first paragraph of a ``--quick`` report
QUICK_NOTICE = ("**Quick run (`--quick`): a smoke test of the whole chain, not results.** The gap family's pump "
                "curves are one-way coupled Stokes flow on a coarse grid (1-11 kV in 2 kV steps, three states a "
                "voltage), an approximation outside its validity on this pump (every row is flagged), so the "
                "calibration factors, the breakdown pressures and the ring numbers below only show that the "
                "commands compose. The two-way coupled model itself is checked at one operating point against "
                "stored values (below). For results run `ehdflow reproduce` without `--quick` "
                "(docs/reproduce.md).")


def quick_check_markdown(check: dict) -> list:
    """The report's section on the ``--quick`` check of the two-way coupled model."""
    word = "passed" if check["passed"] else "FAILED"
    lines = ["", f"## Quick check of the two-way coupled model: {word}", "",
             f"`{check['case']}` with {', '.join(check['overrides'])}: the shipped model (two-way coupled, "
             f"Navier-Stokes) at {check['voltage_kV']:g} kV, per pair, against the values stored in "
             f"docs/coupled.md (relative tolerance {check['rtol']:g}). Folder: `coupled_check/`.", "",
             "| quantity | computed | stored | difference |", "|---|---|---|---|"]
    for k, v in check["computed"].items():
        diff = 100 * check["relative_difference"][k]
        lines.append(f"| {k} | {v:.6g} | {check['reference'][k]:.6g} | {diff:+.3f} % |")
    lines += ["", "Checks: " + ", ".join(f"{k.replace('_', ' ')} {'yes' if ok else 'NO'}"
                                        for k, ok in check["checks"].items())
              + f" (flow state {check['flow_state']}, efficiency {_fmt(check['efficiency'])}, "
                f"energy residual {_fmt(check['energy_identity_residual'])})."]
    return lines


def _markdown(rows, figures, meta, warnings=(), claims=(), quick_check=None) -> str:
    lines = ["# ehdflow reproduction of the seed paper" + (" (quick smoke run)" if meta["mode"] == "quick" else ""),
             "", f"ehdflow {meta['version']}, {meta['mode']} run, {meta['wall_time_s']:.0f} s. "
             "Corrections to the paper: docs/theory.md and docs/reference.md §2.", ""]
    if meta["mode"] == "quick":
        lines += [QUICK_NOTICE, ""]
    if quick_check is not None:   # the quick run's one check of the coupled model comes first
        lines += quick_check_markdown(quick_check)[1:] + ["", "## Paper and ehdflow", ""]
    lines += ["| quantity | paper | ehdflow | difference | unit | comment |", "|---|---|---|---|---|---|"]
    for r in rows:
        d = r["difference"]
        ds = "—" if d is None else (f"{100 * d:+.1f} %" if r["difference_kind"] == "relative" else f"{d:+.4g}")
        lines.append(f"| {r['quantity']} | {_fmt(r['paper'])} | {_fmt(r['ehdflow'])} | {ds} | {r['unit']} | "
                     f"{r['comment'].replace('|', '/')} |")
    lines += list(claims)
    if warnings:
        lines += ["", "## Outside the model's validity", "",
                  "These rows are computed but lie outside what the model is valid for; each line names the "
                  "key to change.", ""]
        lines += [f"- {w}" for w in warnings]
    lines += ["", "## Figures", ""]
    for title, rel in figures:
        lines += [f"### {title}", "", f"![{title}]({rel})", ""]
    return "\n".join(lines) + "\n"


def reproduce(out_dir, quick: bool = False, workers=None, log=print, progress: bool = True,
              identify_samples: int | None = None) -> dict:
    """Run the whole reproduction into ``out_dir``; returns the summary (also report.json).

    ``identify_samples``: samples of the feasibility search of step 5 (None: ``IDENTIFY_SAMPLES``, or
    ``QUICK_IDENTIFY_SAMPLES`` with ``quick``; 0 skips the search, the claims are still evaluated on the
    robot as it is).

    ``log``: the step lines (``[1/5] ...``); ``progress``: per-item progress lines on stderr inside each step
    (voltages of every pump curve, cases of the breakdown study, duties and fills of the ring studies).
    """
    from ehdflow.io.progress import step_progress

    def step(label):
        return step_progress(label, progress)

    t0 = time.perf_counter()
    stages, mark = {}, [t0]

    def lap(name):   # wall time of each stage, in report.json (stage_wall_time_s)
        now = time.perf_counter()
        stages[name], mark[0] = now - mark[0], now

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    check = None
    if quick and workers != 0:
        # the coupled check (one worker process, no progress lines) runs beside the gap family's sweep
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(1, thread_name_prefix="ehdflow-quick-check") as pool:
            pending = pool.submit(_coupled_check, out, 1, log, False)
            curves = _pump_curves(out, quick, workers, log, progress)
            check = pending.result()
        lap("pump_curves_and_quick_coupled_check")
    else:
        curves = _pump_curves(out, quick, workers, log, progress)
        lap("pump_curves")
        if quick:
            check = _coupled_check(out, workers, log, progress)
            lap("quick_coupled_check")
    if identify_samples is None:
        identify_samples = QUICK_IDENTIFY_SAMPLES if quick else IDENTIFY_SAMPLES
    if not (isinstance(identify_samples, int) and 0 <= identify_samples <= 100000):
        from ehdflow.errors import CaseError

        raise CaseError("identify_samples", identify_samples, "an integer in [0, 100000]")
    calib = _calibrate(out, curves["gap1.2"], log)
    cal = calib.cal
    lap("calibration")
    study, model = _breakdown(out, curves, quick, log, step("  breakdown peak fields"))
    lap("breakdown")
    from rom.pump import recalibrated  # the ring reads pairs, range and Δp–Q from the calibrated pump curve

    ring_pump = recalibrated(curves["gap1.2"], cal.Cp.value, cal.Cq.value, out / "ring_pump")
    ring = _ring(out, ring_pump, quick, log, step)
    lap("ring")
    rows = _table(calib, study, model, ring)
    spec, nominal, ident = _identify(out, ring_pump, identify_samples, workers, log, progress)
    lap("claims")
    claim_rows = claims_table(spec.claims, nominal, ident)
    figures = [("Pump curves of the gap family", "pump_curves/pump_curves_combined.png"),
               ("Pump curve of the paper's pump (1.2 mm)", "pump_curves/gap1.2/pump_curve.png"),
               ("Calibrated against eqs. 8-9", "calibration.png")]
    figures += [(f"Breakdown: {p.stem.replace('_', ' ')}", f"breakdown/{p.name}")
                for p in sorted((out / "breakdown").glob("*.png"))]
    figures += [(f"Ring model: {p.stem.replace('_', ' ')}", f"ring/{p.name}")
                for p in sorted((out / "ring").glob("*.png"))]
    meta = {"version": __version__, "mode": "quick" if quick else "full", "wall_time_s": time.perf_counter() - t0,
            "stage_wall_time_s": stages}
    warnings = _validity(curves)
    kinds = set()
    for w in warnings:  # the console gets each kind once; the report lists every curve
        kind = w.split(": ", 1)[1].split(" at ")[0]
        if kind not in kinds:
            kinds.add(kind)
            _warn(w)
    md = _markdown(rows, figures, meta, warnings,
                   claims=_claims_markdown(claim_rows, ident, nominal, identify_samples), quick_check=check)
    write_report(out, md, "ehdflow reproduction of the seed paper" + (" (quick smoke run)" if quick else ""))
    summary = {**meta, "rows": rows, "claims": claim_rows,
               "identify": None if ident is None else {k: ident[k] for k in (
                   "samples", "valid_samples", "invalid_samples", "feasible_fraction", "feasible_count",
                   "joint_fraction", "joint_count", "conflicts", "never_met_together") if k in ident},
               "nominal_robot": {"valid": nominal.get("valid"), "error": nominal.get("error"),
                                 "claims": nominal.get("claims"), "screens": nominal.get("screens")},
               "calibration": calib.as_dict(),
               "fits_after_calibration": {"pressure_Pa": calib.fp.as_dict(), "flow_rate_mL_min": calib.fq.as_dict()},
               "recommendation": study.recommendation, "validity_warnings": warnings}
    if quick:
        summary["quick"] = {"notice": QUICK_NOTICE, "coupled_check": check}
    config = {"quick": quick, "overrides": _overrides(quick),
              "quick_coupled_overrides": QUICK_COUPLED if quick else None,
              "cases": {label: load_case(shipped("cases/gap_family") / f"{label}.toml", _overrides(quick)).to_dict()
                        for label in curves},
              "measured": str(shipped("data/paper_eq8_eq9.csv")), "breakdown": study.input_hash,
              "identify": {"spec": IDENTIFY_SPEC, "samples": identify_samples}}
    summary = with_metadata(summary, config, tool="ehdflow reproduce")
    write_json_atomic(out / "report.json", summary)
    log(f"wrote {out / 'report.md'} and {out / 'report.html'} ({meta['wall_time_s']:.0f} s)")
    return summary

