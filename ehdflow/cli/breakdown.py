"""``ehdflow breakdown``: breakdown margins of a set of cases, and the gap to choose.

``add_breakdown_parser(subparsers)`` adds the command to any argparse
subparsers object; the parsed namespace's ``func(ns)`` runs the job
(``ehdflow.jobs.breakdown``); ``ehdflow.cli.errors.exit_code`` maps its errors.
Options in kV and mm are converted to SI right after parsing.
"""

from __future__ import annotations

import argparse
import time

from ehdflow.cli.options import (
    add_figure_option,
    add_quiet_option,
    add_set_option,
    add_values_option,
    parse_values,
    progress_for,
    say,
)

EXAMPLE = """example:
  ehdflow breakdown cases/paper_pump_ohmic.toml --gaps-mm 0.3,0.6,0.9,1.2 \\
      --out out/breakdown --voltages-kV 1:11:1 --margin 1.2 --target-kV 10

  CASES are case TOML files; --gaps-mm repeats every case at each gap (the
  paper's gap family). --data CSV (gap_mm,breakdown_voltage_kV,censored
  [,uncertainty_kV]) replaces the paper's Fig. 6 observations. --pump-curves
  takes what `ehdflow pump-curve` writes (its pump_curve.csv, its output
  folder, or a folder of such folders) or any CSV of voltage_kV,pressure_Pa
  [,gap_mm]; without them the paper's eq. 8 is used and labelled as a
  fallback.
  Writes DIR/breakdown.csv, breakdown.json, report.md, report.html, *.png.
"""


def _gaps(words):
    """``--gaps-mm`` '0.3,0.6' (any form of ``parse_values``) → gaps in m."""
    from ehdflow.config.units import MM

    return [v * MM for v in parse_values("--gaps-mm", words, "mm")]


def _target(value):
    """``--target-kV`` → volts."""
    import math

    from ehdflow.config.units import KV
    from ehdflow.errors import CaseError

    if not (math.isfinite(value) and value > 0):
        raise CaseError("--target-kV", value, "a voltage > 0 kV")
    return value * KV


def _breakdown(ns) -> int:
    from ehdflow.config.units import KV
    from ehdflow.jobs.breakdown import breakdown_report

    t0 = time.perf_counter()
    voltages = tuple(v * KV for v in parse_values("--voltages-kV", ns.voltages_kV, "kV"))  # [V]
    study = breakdown_report(ns.cases, ns.out, voltages, _target(ns.target_kV), ns.margin,
                             gaps=_gaps(ns.gaps_mm) if ns.gaps_mm else None, overrides=ns.set or (),
                             data_file=ns.data, calibration_case=ns.calibration_case, criterion=ns.criterion,
                             fit=ns.fit, confidence=ns.confidence, pump_curve_paths=ns.pump_curves,
                             progress=progress_for(ns, "breakdown peak fields"))
    rec = study.recommendation
    gap = "none" if rec["gap_mm"] is None else f"{rec['gap_mm']:g} mm ({rec['status']})"
    say(ns)(f"breakdown: {len(study.per_case)} case(s) × {len(voltages)} voltage(s) -> {ns.out} "
          f"in {time.perf_counter() - t0:.1f} s; recommended gap at {ns.target_kV:g} kV, "
          f"margin {study.config['required_margin']:g}: {gap}")
    return 0


def add_breakdown_parser(subparsers):
    """Add the ``breakdown`` command to an argparse ``subparsers`` object; returns its parser."""
    from ehdflow.config.breakdown import CRITERIA, DEFAULT_MARGIN, FIT_METHODS

    p = subparsers.add_parser(
        "breakdown", help="breakdown margins per gap and voltage, and the gap to choose",
        description="Breakdown-margin report (docs/breakdown.md): converged peak field, fitted breakdown "
                    "law V_bd = A·G^n and field criterion, margins, verdicts, recommended gap.",
        epilog=EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("cases", nargs="+", metavar="CASES", help="case TOML files")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    add_values_option(p, "--voltages-kV", "kV", "voltages (default 1:11:1)", default=["1:11:1"])
    add_values_option(p, "--gaps-mm", "mm", "repeat every case at these gaps", default=None)
    p.add_argument("--data", default=None, metavar="CSV",
                   help="breakdown observations gap_mm,breakdown_voltage_kV,censored[,uncertainty_kV] "
                        "(default: the paper's Fig. 6)")
    p.add_argument("--margin", type=float, default=DEFAULT_MARGIN,
                   help=f"required margin > 0 (default {DEFAULT_MARGIN:g})")
    p.add_argument("--target-kV", type=float, default=10.0, help="voltage the recommendation is for [kV]")
    p.add_argument("--pump-curves", nargs="*", default=(), metavar="DIR_OR_CSV",
                   help="pump-curve output (pump_curve.csv or its folder) or CSVs voltage_kV,pressure_Pa[,gap_mm] "
                        "(default: paper eq. 8 fallback)")
    p.add_argument("--criterion", choices=tuple(CRITERIA), default="voltage",
                   help="; ".join(f"{k}: {v}" for k, v in CRITERIA.items()))
    p.add_argument("--fit", choices=tuple(FIT_METHODS), default="failures",
                   help="; ".join(f"{k}: {v}" for k, v in FIT_METHODS.items()))
    p.add_argument("--confidence", type=float, default=0.95, help="confidence level of the fit intervals")
    p.add_argument("--calibration-case", default=None, metavar="TOML",
                   help="geometry the field criterion is calibrated on (default: the paper pump)")
    add_set_option(p)
    add_quiet_option(p)
    add_figure_option(p)
    p.set_defaults(func=_breakdown)
    return p
