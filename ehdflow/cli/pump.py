"""``ehdflow pump-curve``, ``ehdflow pump-point`` (one voltage of it) and ``ehdflow calibrate``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ehdflow.cli.errors import EXIT_FAILED, EXIT_OK
from ehdflow.cli.options import (
    add_execution_options,
    add_figure_option,
    add_quiet_option,
    add_set_option,
    add_values_option,
    add_vary_option,
    parse_values,
    poly_text,
    say,
    values_text,
)
from ehdflow.config.pump import CALIBRATION_MODES

PUMP_EPILOG = """examples:
  ehdflow pump-curve cases/paper_pump_injection.toml --out out/pump
  ehdflow pump-curve cases/gap_family/*.toml --out out/gaps --workers 2
  ehdflow pump-curve cases/paper_pump_injection.toml --out out/pump --grid-study --set pump.voltage_max_kV=8
  ehdflow pump-curve cases/gap_family/*.toml --out out/gaps --scheduler tcp://127.0.0.1:8786
  ehdflow pump-curve cases/paper_pump_curve.toml --out out/gaps --vary geometry.gap_mm=0.6,0.9,1.2
"""

CAL_EPILOG = """examples:
  ehdflow calibrate out/pump/pump_curve.csv --measured data/paper_eq8_eq9.csv --out out/cal
  ehdflow calibrate out/pump/pump_curve.csv --measured data/paper_eq8_eq9.csv --out out/cal --against free
  ehdflow calibrate out/C10/pump_curve.csv --measured data/paper_eq8_eq9.csv --out out/cal
    --fit-parameter charge.injection_strength_C --family out/C3/pump_curve.csv out/C30/pump_curve.csv
"""


def _cmd_pump_curve(args) -> int:
    from ehdflow.jobs.pump_curve import pump_curves
    from ehdflow.jobs.sweep_cases import point_label, point_overrides, vary_points

    out = say(args)
    overrides = list(args.set or [])
    if args.voltage_kV is not None:  # one operating point (pump-point, or pump-curve --voltage-kV)
        from ehdflow.jobs.pump_curve import point_overrides as one_voltage

        overrides += one_voltage(args.voltage_kV)
    if args.grid_study:
        overrides.append("pump.grid_study=true")
    points = [(point_label(p), point_overrides(p)) for p in vary_points(args.vary)] or None
    tasks, res, record = pump_curves(args.cases, args.out, overrides, workers=args.workers,
                                     scheduler=args.scheduler, progress=not args.quiet, points=points)
    warned = set()
    for t in tasks:
        r = record[t.label]
        if r["status"] != "ok":
            continue
        fp, fq = r["fits"]["pressure_Pa"], r["fits"]["flow_rate_mL_min"]
        if fp.get("fitted", True):
            out(f"{t.label}: P = {poly_text(fp['a'], fp['b'])} [Pa], Q = {poly_text(fq['a'], fq['b'])} "
                f"[mL/min] (V in kV) -> {r['out']}")
        else:  # one voltage: one operating point, no curve
            from ehdflow.jobs.pump_curve import point_text

            point = point_text((r.get("rows") or [{}])[0])
            out(f"{t.label}: {point} ({fp['note']}) -> {r['out']}")
        if r["breakdown_marked"]:
            print(f"WARNING: {t.label}: beyond the breakdown margin at {values_text(r['breakdown_marked'], 'kV')} "
                  "(marked in the CSV)", file=sys.stderr)
        for w in r.get("validity_warnings", []):
            if w["kind"] not in warned:  # once per run, with the key to change
                warned.add(w["kind"])
                print(f"WARNING: {t.label}: {w['message']}", file=sys.stderr)
    for t in tasks:
        if t.key in res.failures:
            print(f"ehdflow pump-curve: {t.label} failed: {record[t.label]['error']}", file=sys.stderr)
    return EXIT_OK if all(t.key in res.results for t in tasks) else EXIT_FAILED  # duplicates share a key


def _cmd_calibrate(args) -> int:
    from ehdflow.jobs.calibrate import calibrate_curve

    out = say(args)
    if bool(args.fit_parameter) != bool(args.family):
        from ehdflow.errors import CaseError

        raise CaseError("--fit-parameter", args.fit_parameter, "given together with --family CSV [CSV ...]")
    cal = calibrate_curve(args.simulated, args.measured, args.out, args.mode, against=args.against,
                          pressure_at=args.pressure_at, parameter=args.fit_parameter, family=args.family or (),
                          parameter_factors=args.parameter_factors)
    out(cal.voltages.text)
    out(f"C_p = {cal.Cp.value:.4g} ({cal.Cp.interval_text})")
    out(f"C_q = {cal.Cq.value:.4g} ({cal.Cq.interval_text})")
    out(f"factor mode: {args.mode} (pump value = simulated {'/' if args.mode == 'divide' else '*'} C); "
        f"wrote {Path(args.out) / 'calibration.json'}, calibrated_pump_curve.csv, calibration.png")
    if cal.pump_file_note:
        out(cal.pump_file_note + ("" if cal.pump_file_note.startswith("no ") else
                                  f" -> {Path(args.out) / 'calibrated_pump.json'} (ehdflow ring ... --pump-file)"))
    if cal.parameter is not None:
        f = cal.parameter
        out(f"{f.key} = {f.value:.4g} (family {f.family_range[0]:g}-{f.family_range[1]:g}, factors {f.factors}: "
            f"C_p {f.Cp:.4g}, C_q {f.Cq:.4g})" + ("" if f.identifiable else
                                                  " NOT identifiable: it only scales the curve"))
    return 0


def add_pump_parsers(sub) -> None:
    p = sub.add_parser("pump-curve", help="sweep voltages, solve blocked and open pair cells, write P(V), Q(V)",
                       epilog=PUMP_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("cases", nargs="+", help="case TOML files (one curve each, run in parallel)")
    p.add_argument("--out", required=True, help="output directory")
    add_set_option(p)
    add_vary_option(p)
    add_execution_options(p)
    p.add_argument("--voltage-kV", type=float, default=None, metavar="V",
                   help="one operating point at V [kV] instead of the [pump] sweep (pump.voltage_min_kV = "
                        "pump.voltage_max_kV = V; the same as ehdflow pump-point)")
    p.add_argument("--grid-study", action="store_true", help="three grids: Richardson and GCI per point")
    p.set_defaults(func=_cmd_pump_curve)
    add_pump_point_parser(sub)
    c = sub.add_parser("calibrate", help="fit C_p and C_q to a measured P(V), Q(V) CSV",
                       epilog=CAL_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("simulated", help="an ehdflow pump_curve.csv")
    c.add_argument("--measured", required=True, help="CSV with voltage_kV, pressure_Pa, flow_rate_mL_min")
    c.add_argument("--mode", choices=CALIBRATION_MODES, default="divide")
    c.add_argument("--against", choices=("auto", "operating", "free"), default="auto",
                   help="compare the measured flow with the operating point on the curve's [load] ('auto': "
                        "where the CSV has operating_* columns) or with the free flow Q0 (default: auto)")
    c.add_argument("--fit-parameter", default=None, metavar="SECTION.KEY",
                   help="also fit one physical parameter, e.g. charge.injection_strength_C, from the curves of "
                        "--family (their values read from the pump_curve.json beside each)")
    c.add_argument("--family", nargs="+", default=None, metavar="CSV",
                   help="pump_curve.csv files computed at other values of --fit-parameter (pump-curve --vary)")
    c.add_argument("--parameter-factors", choices=("fit", "fixed"), default="fit",
                   help="with --fit-parameter: fit C_p, C_q as well (the shape identifies the parameter) or hold "
                        "them at 1 (default: fit)")
    c.add_argument("--pressure-at", choices=("blocked", "operating"), default="blocked",
                   help="compare the measured pressure with the blocked pressure rise or the pressure at the "
                        "operating point (default: blocked)")
    c.add_argument("--out", required=True,
                   help="output directory for calibration.json, calibrated_pump_curve.csv, calibration.png and the "
                        "pump file calibrated_pump.json (ehdflow ring --pump-file)")
    add_quiet_option(c)
    add_figure_option(c)
    c.set_defaults(func=_cmd_calibrate)
    add_switch_on_parser(sub)


POINT_EPILOG = """examples:
  ehdflow pump-point cases/paper_pump_curve.toml --voltage-kV 4.5 --out out/point
  ehdflow pump-point cases/paper_pump_curve.toml --voltage-kV 3 --out out/point --grid-study
"""


def add_pump_point_parser(sub) -> None:
    """``pump-point``: one operating point, the pump-curve job at one voltage (the same files, one row)."""
    p = sub.add_parser("pump-point", help="one operating point: the pump-curve job at one voltage (pump_curve.csv "
                                          "with one row, pump_curve.json, no fit)",
                       epilog=POINT_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("cases", nargs="+", metavar="case", help="case TOML file(s), one point each")
    p.add_argument("--voltage-kV", type=float, required=True, metavar="V", help="the voltage [kV], in (0, 100]")
    p.add_argument("--out", default="out/pump_point", help="output directory (default: out/pump_point)")
    add_set_option(p)
    add_execution_options(p)
    p.add_argument("--grid-study", action="store_true", help="three grids: Richardson and GCI of the point")
    p.set_defaults(func=_cmd_pump_curve, vary=None)


SWITCH_EPILOG = """examples:
  ehdflow switch-on cases/paper_pump_curve.toml --voltages-kV 1 2 --out out/switch_on
  ehdflow switch-on cases/paper_pump_curve.toml --voltages-kV 1 --branches free --out out/switch_on
"""


def _cmd_switch_on(args) -> int:
    from ehdflow.jobs.switch_on import switch_on_study

    out = say(args)
    voltages_kV = parse_values("--voltages-kV", args.voltages_kV, "kV")
    d = switch_on_study(args.case, voltages_kV, args.out, tuple(args.branches), args.set or (),
                        log=None if args.quiet else print, allow_breakdown=args.allow_breakdown)
    for r in d["rows"]:
        verdict = ("the continued state" if r["same_state"] else
                   "a different steady state" if r["settled"] else "no steady state (still changing)")
        out(f"{r['voltage_kV']:g} kV {r['branch']}: switched on from rest, the pump reaches {verdict} "
            f"({r['quantity']}: continued {r['continued']:.5g}, switched on {r['switched_on_end']:.5g})")
    out(f"-> {Path(args.out) / 'switch_on.csv'}, switch_on.json, switch_on_history.csv, switch_on.png")
    return EXIT_OK


def add_switch_on_parser(sub) -> None:
    """``switch-on``: which state a pump switched on at full voltage reaches (ehdflow.jobs.switch_on)."""
    p = sub.add_parser("switch-on", help="switch the pair cell on from rest and compare with the continued state",
                       epilog=SWITCH_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("case", help="case TOML file")
    add_values_option(p, "--voltages-kV", "kV", "voltages", required=True)
    p.add_argument("--branches", nargs="+", choices=("free", "blocked"), default=["free", "blocked"],
                   help="closures to switch on (default: free blocked)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--allow-breakdown", action="store_true",
                   help="solve voltages beyond the gap's breakdown voltage (refused by default)")
    add_set_option(p)
    add_quiet_option(p)
    add_figure_option(p)
    p.set_defaults(func=_cmd_switch_on)
