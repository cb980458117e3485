"""Command line of the ring model: ``ring simulate | duty-sweep | regime-map | fill-sweep | identify | fit |
optimise | frequency-sweep | dynamic-fill-sweep``.

``add_ring_parser(subparsers)`` plugs the ``ring`` command into the main
``ehdflow`` parser: ``ehdflow ring ...`` is the way into the ring model.
Voltages are given in kV and frequencies in Hz on the command line; each
number is checked like the same key of the robot case file
(``ehdflow.config.ring``).
"""

from __future__ import annotations

import argparse
import json
import math

from ehdflow.cli.options import add_figure_option, add_quiet_option, add_values_option, parse_values, progress_for
from ehdflow.config.files import shipped_root
from ehdflow.config.ring import EXTRAPOLATIONS, PAPER_ROBOT_FILE, check_key
from ehdflow.config.units import KV
from ehdflow.errors import CaseError

#: the shipped paper robot (``rom.params.PAPER_ROBOT``; not imported from rom, whose import loads SciPy: the
#: parser stays light, so that a locked or refused --out is reported before any heavy import)
PAPER_ROBOT = shipped_root() / PAPER_ROBOT_FILE

#: default --out of each study sub-command: one folder each, so that running one after another keeps both
#: (a run into a folder removes the files of the previous run there, ehdflow.io.outputs)
DEFAULT_OUT = {cmd: f"out/ring/{cmd}" for cmd in ("simulate", "duty-sweep", "regime-map", "fill-sweep")}

EXAMPLES = {
    "simulate": "example: ehdflow ring simulate --voltage-kV 4.5 --frequency-Hz 5 "
                "--duty 0.7 --duration-s 20 --out out/ring/simulate",
    "duty-sweep": "example: ehdflow ring duty-sweep --voltage-kV 4.5 --frequency-Hz 5 "
                  "--points 19 --out out/ring/duty-sweep",
    "regime-map": "example: ehdflow ring regime-map --voltages-kV 2 6 9 "
                  "--duties 0.1 0.9 9 --out out/ring/regime-map",
    "fill-sweep": "example: ehdflow ring fill-sweep --voltage-kV 5 --out out/ring/fill-sweep",
    "pump-response": "example: ehdflow ring pump-response cases/paper_pump_injection.toml --voltages-kV 1 2 "
                     "--set grid.h_min_mm=0.03 --set grid.h_max_mm=0.2 --out out/pump_curve",
    "identify": "example: ehdflow ring identify --spec cases/ring/identify_paper.toml --samples 200 "
                "--workers 2 --out out/identify",
}


def _common(p, command: str):
    p.add_argument("--params", default=str(PAPER_ROBOT), metavar="TOML",
                   help="robot case file (default: the shipped paper robot)")
    p.add_argument("--pump-table", default=None, metavar="FILE",
                   help="ehdflow pump curve (pump_curve.json, its pump_curve.csv or their folder: pairs, C_p, C_q, "
                        "voltage range and Δp–Q characteristic from the file), or a plain "
                        "voltage_kV,pressure_Pa,flow_rate_mL_min CSV (pairs from pump.curve_pairs)")
    p.add_argument("--pump-file", default=None, metavar="JSON",
                   help="pump file of `ehdflow calibrate` (calibrated_pump.json: pairs, Δp(Q) characteristic, "
                        "calibrated C_p, C_q with intervals and provenance); not with --pump-table")
    p.add_argument("--extrapolate", default=None, choices=EXTRAPOLATIONS,
                   help="a drive outside the pump curve's voltage range: none (error, default pump.extrapolate), "
                        "constant (last row), linear (last segment) or fit (least-squares a V^2 + b V through the "
                        "origin on the curve's rows, pressure and flow; the summary gives the coefficients)")
    p.add_argument("--pump-response", default=None, metavar="JSON",
                   help="pump_response.json of `ehdflow ring pump-response` (default: pump.response, or the one "
                        "beside the pump curve; else the fallback pump.response_time_ms)")
    p.add_argument("--out", default=DEFAULT_OUT[command], metavar="DIR",
                   help="output directory (default: %(default)s)")
    add_quiet_option(p)
    add_figure_option(p)


def _load(ns):
    """The robot of ``--params`` with the pump options; a note on stderr when a response file replaces the robot's
    fallback response time (``rom.pump_report``). The pump model and why are in the summary and the progress lines
    (``_progress``), not in a line of their own: a command that fails prints one line only."""
    import sys

    from rom.params import load_params
    from rom.pump_report import response_summary

    options = {"extrapolate": ns.extrapolate, "response": ns.pump_response}
    if getattr(ns, "pump_file", None):
        from rom.pump_file import load_params_with_pump_file

        if ns.pump_table:
            raise CaseError("--pump-table", ns.pump_table, "unset with --pump-file (one pump drives the ring)")
        params = load_params_with_pump_file(ns.params, ns.pump_file, options)
    else:
        params = load_params(ns.params, pump_table=ns.pump_table, pump_options=options)
    note = response_summary(params)["pump_response_note"]
    if note:
        print(f"NOTE: {note}", file=sys.stderr)
    return params


def _progress(ns, params, label: str):
    """The progress callback of ``label`` (None with ``--quiet``), each line's item tagged with the pump model:
    ``ring duty-sweep: 3/19 duties, 15 % [ideal source] | ...``."""
    from rom.pump_report import pump_model_summary

    step = progress_for(ns, label)
    if step is None:
        return None
    tag = f"[{pump_model_summary(params)['model']}]"

    def progress(done: int, total: int, text: str = "") -> None:
        step(done, total, f"{text} {tag}" if text else tag)

    return progress


def _check_table(ns, params, voltages) -> None:
    """Every drive voltage within the pump curve's range (CaseError naming it and the range), unless
    extrapolation was asked for: then a warning that the curve is used beyond its rows."""
    import sys

    curve = params.pump.curve
    check = getattr(curve, "check_voltage", None)
    if check is None:
        return
    for v in voltages:
        check(v)
    hi = curve.voltage_range[1]
    out = [v for v in voltages if abs(v) > hi * (1 + 1e-9)]
    if out:
        print(f"WARNING: {', '.join(f'{v / KV:g}' for v in out)} kV beyond the pump curve {curve.source} "
              f"(0-{hi / KV:g} kV): extrapolated ({curve.extrapolation})", file=sys.stderr)


def _report(summary, ns=None) -> int:
    if not getattr(ns, "quiet", False):
        print(json.dumps(summary, indent=2, default=float))
    return 0


MAX_POINTS = 1000          # per swept axis
MAX_SAMPLES = 10_000_000   # output samples of one time response


def _arg(flag: str, section: str, key: str, value):
    """Check a command-line value like the same key of the case file; return it unchanged (CLI units)."""
    try:
        check_key(section, key, value)
    except CaseError as exc:
        raise CaseError(flag, value, exc.allowed, hint=f"as {section}.{key}") from None
    return value


def _count(flag: str, value) -> int:
    """A number of points: an integer in [1, MAX_POINTS]."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value == int(value)
            and 1 <= value <= MAX_POINTS):
        raise CaseError(flag, value, f"an integer in [1, {MAX_POINTS}]")
    return int(value)


def _duration(flag: str, value, params) -> float:
    _arg(flag, "simulation", "duration_s", value)
    rate = params.simulation.output_rate
    if value * rate > MAX_SAMPLES:
        raise CaseError(flag, value, f"at most {MAX_SAMPLES / rate:g} s ({MAX_SAMPLES:g} output samples "
                                     f"at {rate:g} Hz)")
    return value


def _periods(flag: str, frequency, duration, duty, params) -> None:
    """The drive's periods within the simulated time bounded (``rom.drive.check_drive_periods``), before any work."""
    from rom.drive import check_drive_periods

    check_drive_periods(frequency, duration, duty, flag, params.drive.max_frequency)


def _name(value: str) -> str:
    if not value or value in (".", "..") or any(c in value for c in "/\\\0"):
        raise CaseError("--name", value, "a file stem without path separators")
    return value


def _simulate(ns) -> int:
    from rom import studies

    p = _load(ns)
    name = _name(ns.name)
    v = _arg("--voltage-kV", "drive", "voltage_kV", ns.voltage_kV) * KV if ns.voltage_kV is not None \
        else p.drive.voltage
    f = _arg("--frequency-Hz", "drive", "frequency_Hz", ns.frequency_Hz) if ns.frequency_Hz is not None \
        else p.drive.frequency
    d = _arg("--duty", "drive", "duty", ns.duty) if ns.duty is not None else p.drive.duty
    dur = _duration("--duration-s", ns.duration_s, p) if ns.duration_s is not None else p.simulation.duration
    _periods("--frequency-Hz" if ns.frequency_Hz is not None else "drive.frequency_Hz", f, dur, d, p)
    _check_table(ns, p, [v])
    return _report(studies.time_response(p, ns.out, v, f, d, dur, name=name, **_simulate_extras(ns, p)), ns)


def _simulate_extras(ns, params) -> dict:
    """The animation, uncertainty and progress keywords of ``studies.time_response`` from the simulate options."""
    fps = ns.animate_fps if ns.animate else None
    if fps is not None and not (math.isfinite(fps) and 0 < fps <= 100):
        raise CaseError("--animate-fps", fps, "frames per simulated second in (0, 100]")
    n = ns.uncertainty_samples
    if not (isinstance(n, int) and 0 <= n <= MAX_POINTS):
        raise CaseError("--uncertainty-samples", n, f"an integer in [0, {MAX_POINTS}]")
    return {"animate_fps": fps, "uncertainty_samples": n, "seed": ns.seed,
            "progress": _progress(ns, params, "ring simulate")}


def add_simulate_extras(p) -> None:
    """``ring simulate``'s --animate, --animate-fps, --uncertainty-samples and --seed."""
    p.add_argument("--animate", action="store_true",
                   help="also write <name>.gif: ring, slug arc and contact point over time (rom.animation)")
    p.add_argument("--animate-fps", type=float, default=10.0,
                   help="animation frames per simulated second, real-time playback (default: %(default)s; "
                        "lowered to at most 300 frames)")
    p.add_argument("--uncertainty-samples", type=int, default=0, metavar="N",
                   help="sample the pump curve's intervals (grid bands, statistical intervals, C_p/C_q intervals) "
                        "N times into an interval of ω (default 0: not estimated; 0.4-2.5 s per 10 s sample)")
    p.add_argument("--seed", type=int, default=0, help="seed of the uncertainty samples (default: %(default)s)")


def _duty_sweep(ns) -> int:
    import numpy as np

    from rom import studies

    p = _load(ns)
    lo, hi = _arg("--min-duty", "drive", "duty", ns.min_duty), _arg("--max-duty", "drive", "duty", ns.max_duty)
    if lo > hi:
        raise CaseError("--min-duty", lo, f"at most --max-duty ({hi:g})")
    duties = np.linspace(lo, hi, _count("--points", ns.points))
    v = _arg("--voltage-kV", "drive", "voltage_kV", ns.voltage_kV) * KV
    f = _arg("--frequency-Hz", "drive", "frequency_Hz", ns.frequency_Hz)
    dur = _duration("--duration-s", ns.duration_s, p)
    _periods("--frequency-Hz", f, dur, 0.5, p)
    _check_table(ns, p, [v])
    n = ns.uncertainty_samples
    if not (isinstance(n, int) and 0 <= n <= MAX_POINTS):
        raise CaseError("--uncertainty-samples", n, f"an integer in [0, {MAX_POINTS}]")
    return _report(studies.duty_sweep(p, ns.out, v, f, duties, dur, progress=_progress(ns, p, "ring duty-sweep"),
                                      uncertainty_samples=n, seed=ns.seed), ns)


def _regime_map(ns) -> int:
    import numpy as np

    from rom import studies

    p = _load(ns)
    v0, v1 = (_arg("--voltages-kV", "drive", "voltage_kV", x) for x in ns.voltages_kV[:2])
    d0, d1 = (_arg("--duties", "drive", "duty", x) for x in ns.duties[:2])
    nv, nd = _count("--voltages-kV N", ns.voltages_kV[2]), _count("--duties N", ns.duties[2])
    if nv * nd > MAX_POINTS:
        raise CaseError("--voltages-kV N × --duties N", nv * nd, f"at most {MAX_POINTS} simulations")
    f = _arg("--frequency-Hz", "drive", "frequency_Hz", ns.frequency_Hz)
    dur = _duration("--duration-s", ns.duration_s, p)
    _periods("--frequency-Hz", f, dur, 0.5, p)
    _check_table(ns, p, [v0 * KV, v1 * KV])
    return _report(studies.regime_map(p, ns.out, np.linspace(v0, v1, nv) * KV, np.linspace(d0, d1, nd), f, dur,
                                      progress=_progress(ns, p, "ring regime-map")), ns)


def _fill_sweep(ns) -> int:
    import numpy as np

    from rom import studies

    p = _load(ns)
    v0, v1, n = ns.volumes_mL
    if not all(math.isfinite(x) and x > 0 for x in (v0, v1)):
        raise CaseError("--volumes-mL", [v0, v1], "finite volumes > 0 mL")
    vols = np.linspace(v0, v1, _count("--volumes-mL N", n))
    v = _arg("--voltage-kV", "drive", "voltage_kV", ns.voltage_kV) * KV
    _check_table(ns, p, [v])
    return _report(studies.fill_sweep(p, ns.out, vols, v, progress=_progress(ns, p, "ring fill-sweep")), ns)


def _identify(ns) -> int:
    from rom.identify import load_spec, run_identify

    spec = load_spec(ns.spec)
    n = _count_samples(ns.samples) if ns.samples is not None else None
    summary = run_identify(spec, ns.out, samples=n, workers=ns.workers, scheduler=ns.scheduler,
                           progress=not (getattr(ns, "no_progress", False) or getattr(ns, "quiet", False)))
    return _report(summary, ns)


def _count_samples(value) -> int:
    if not (isinstance(value, int) and 1 <= value <= MAX_SAMPLES):
        raise CaseError("--samples", value, f"an integer in [1, {MAX_SAMPLES}]")
    return value


def _pump_response(ns) -> int:
    from ehdflow.jobs.pump_response import pump_response

    volts = list(parse_values("--voltages-kV", ns.voltages_kV, "kV"))
    d = pump_response(ns.case, volts, ns.out, ns.set or (), log=None if ns.quiet else print,
                      steps_per_transit=ns.steps_per_transit, on_transit_times=ns.on_transit_times,
                      off_transit_times=ns.off_transit_times)
    keep = ("voltage_kV", "tau_on_s", "delay_on_s", "tau_off_s", "delay_off_s", "steady_pressure_per_pair_Pa",
            "transit_time_s", "off_note")
    return _report({"law": d["law"], "out": str(ns.out),
                    "voltages": [{**{k: r[k] for k in keep}, "on_rms_residual": r["on_fit"]["rms_residual"],
                                  "off_rms_residual": r["off_fit"]["rms_residual"]} for r in d["voltages"]]}, ns)


def add_pump_response_parser(sub, fmt):
    """``ring pump-response``: the pump's step response from the blocked pair cell (ehdflow.jobs.pump_response)."""
    p = sub.add_parser("pump-response", help="pump response times from a transient solve of the pair cell",
                       description="BDF2 step on (from rest) and off (from the steady blocked state) of the "
                                   "blocked pair cell, fitted to a first-order lag with dead time; writes "
                                   "pump_response.json for the ring (docs/ring_model.md).",
                       epilog=EXAMPLES["pump-response"], formatter_class=fmt)
    p.add_argument("case", help="EHD case file of the pump (the one its pump curve was computed from)")
    add_values_option(p, "--voltages-kV", "kV", "voltages of the step", required=True)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="case override (repeatable)")
    p.add_argument("--steps-per-transit", type=int, default=20, help="BDF2 steps per ion transit time")
    p.add_argument("--on-transit-times", type=float, default=10.0, help="length of the step-on run")
    p.add_argument("--off-transit-times", type=float, default=5.0, help="length of the step-off run")
    p.add_argument("--out", default="out/pump_response", metavar="DIR", help="output directory")
    add_quiet_option(p)
    p.set_defaults(func=_pump_response)
    return p


def add_identify_parser(sub, fmt):
    """``ring identify``: the paper's claims against sampled unknowns (rom.identify)."""
    from ehdflow.cli.options import add_execution_options

    p = sub.add_parser("identify", help="feasibility of the paper's robot claims over sampled unknowns",
                       description="Screens, then a sampled, parallel, resumable search (docs/ring_model.md).",
                       epilog=EXAMPLES["identify"], formatter_class=fmt)
    p.add_argument("--spec", default=str(PAPER_ROBOT.parent / "identify_paper.toml"), metavar="TOML",
                   help="identify file: [identify] [claims] [unknowns] (default: the paper's claims)")
    p.add_argument("--samples", type=int, default=None, help="parameter sets (default: identify.samples)")
    p.add_argument("--out", default="out/identify", metavar="DIR",
                   help="output directory (its .cache/ makes a rerun resume)")
    add_execution_options(p)
    p.set_defaults(func=_identify)
    return p


def add_ring_parser(subparsers):
    """Add the ``ring`` command (with its four sub-commands) to ``subparsers``."""
    ring = subparsers.add_parser("ring", help="reduced-order model of the rolling ring robot",
                                 description="Reduced-order ring-robot model (docs/ring_model.md).",
                                 epilog="examples:\n" + "\n".join(
                                     "  " + EXAMPLES[k].removeprefix("example: ")
                                     for k in ("simulate", "duty-sweep", "regime-map", "fill-sweep", "identify",
                                               "pump-response", "fit", "optimise", "frequency-sweep",
                                               "dynamic-fill-sweep")),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ring.add_subparsers(dest="ring_command", required=True)
    fmt = argparse.RawDescriptionHelpFormatter

    p = sub.add_parser("simulate", help="time response under a square-wave drive",
                       epilog=EXAMPLES["simulate"], formatter_class=fmt)
    _common(p, "simulate")
    p.add_argument("--voltage-kV", type=float, default=None, help="drive amplitude [kV]")
    p.add_argument("--frequency-Hz", type=float, default=None, help="drive frequency [Hz]")
    p.add_argument("--duty", type=float, default=None, help="duty in (0, 1]")
    p.add_argument("--duration-s", type=float, default=None, help="simulated time [s]")
    p.add_argument("--name", default="time_response", help="output file stem")
    add_simulate_extras(p)
    p.set_defaults(func=_simulate)

    p = sub.add_parser("duty-sweep", help="mean angular velocity vs duty (Fig. 9a)",
                       epilog=EXAMPLES["duty-sweep"], formatter_class=fmt)
    _common(p, "duty-sweep")
    p.add_argument("--voltage-kV", type=float, default=4.5)
    p.add_argument("--frequency-Hz", type=float, default=5.0)
    p.add_argument("--min-duty", type=float, default=0.05)
    p.add_argument("--max-duty", type=float, default=0.95)
    p.add_argument("--points", type=int, default=19)
    p.add_argument("--duration-s", type=float, default=15.0)
    p.add_argument("--uncertainty-samples", type=int, default=0, metavar="N",
                   help="sample the pump curve's intervals N times into a 95 %% band of the speed at every duty and "
                        "an interval of the best duty (default 0: not estimated; each sample reruns the sweep)")
    p.add_argument("--seed", type=int, default=0, help="seed of the uncertainty samples (default: %(default)s)")
    p.set_defaults(func=_duty_sweep)

    p = sub.add_parser("regime-map", help="stuck / creep / sway / roll over voltage and duty",
                       epilog=EXAMPLES["regime-map"], formatter_class=fmt)
    _common(p, "regime-map")
    p.add_argument("--voltages-kV", type=float, nargs=3, default=[2.0, 6.0, 9],
                   metavar=("FIRST", "LAST", "N"))
    p.add_argument("--duties", type=float, nargs=3, default=[0.1, 0.9, 9],
                   metavar=("FIRST", "LAST", "N"))
    p.add_argument("--frequency-Hz", type=float, default=5.0)
    p.add_argument("--duration-s", type=float, default=8.0)
    p.set_defaults(func=_regime_map)

    p = sub.add_parser("fill-sweep", help="static lift vs fill volume (Fig. 7)",
                       epilog=EXAMPLES["fill-sweep"], formatter_class=fmt)
    _common(p, "fill-sweep")
    p.add_argument("--voltage-kV", type=float, default=5.0)
    p.add_argument("--volumes-mL", type=float, nargs=3, default=[0.3, 1.6, 27],
                   metavar=("FIRST", "LAST", "N"))
    p.set_defaults(func=_fill_sweep)
    add_identify_parser(sub, fmt)
    add_pump_response_parser(sub, fmt)
    add_fit_parser(sub, fmt)
    add_optimise_parsers(sub, fmt)
    return ring


# ---------------------------------------------------------------- ring fit (rom.fit)

DEFAULT_OUT.update({"fit": "out/ring/fit"})
EXAMPLES.update({
    "fit": "example: ehdflow ring fit data/paper_ring_results.csv --fit k1 xi_m1 --out out/ring/fit",
})
#: the paper's stated results as a measured file (rom.measured.PAPER_RESULTS, not imported: SciPy)
PAPER_RESULTS = shipped_root() / "data" / "paper_ring_results.csv"


def _starts(values) -> dict:
    """``--start NAME=VALUE`` (file units) -> {short name: SI value}."""
    from rom.fit import FIT_PARAMETERS, parameter_name

    out = {}
    for item in values or ():
        name, sep, text = item.partition("=")
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        if not sep or not math.isfinite(x):
            raise CaseError("--start", item, "NAME=VALUE with a finite number (the parameter's file unit)")
        short = parameter_name(name.strip())
        out[short] = x * FIT_PARAMETERS[short][2]
    return out


def _fit(ns) -> int:
    from ehdflow.config.files import read_toml
    from ehdflow.io.atomic import write_text_atomic
    from rom.fit import conditions_from, fit, fitted_case_text, write_fit
    from rom.measured import load_measured

    p = _load(ns)
    from pathlib import Path

    data = load_measured(ns.data, f"measured data {Path(ns.data).name}")
    v = _arg("--voltage-kV", "drive", "voltage_kV", ns.voltage_kV) * KV if ns.voltage_kV is not None else None
    f = _arg("--frequency-Hz", "drive", "frequency_Hz", ns.frequency_Hz) if ns.frequency_Hz is not None else None
    d = _arg("--duty", "drive", "duty", ns.duty) if ns.duty is not None else None
    dur = _duration("--steady-duration-s", ns.steady_duration_s, p)
    _arg("--rtol", "simulation", "rtol", ns.rtol)
    if not (isinstance(ns.max_evaluations, int) and 1 <= ns.max_evaluations <= 100_000):
        raise CaseError("--max-evaluations", ns.max_evaluations, "an integer in [1, 100000]")
    cond = conditions_from(p, v, f, d, steady_duration=dur, rtol=ns.rtol, atol=min(1e-10, ns.rtol * 1e-3))
    names = ns.fit or None
    kw = {"names": names} if names else {}
    result = fit(p, data, cond=cond, start=_starts(ns.start), confidence=ns.confidence,
                 max_evaluations=ns.max_evaluations, progress=_progress(ns, p, "ring fit"), **kw)
    options = {"data": str(ns.data), "fit": list(result.names), "start": ns.start or [],
               "confidence": ns.confidence, "max_evaluations": ns.max_evaluations}
    summary = write_fit(p, data, result, ns.out, cond, options)
    write_text_atomic(Path(ns.out) / "fitted_robot.toml",
                      fitted_case_text(read_toml(ns.params, "--params"), str(Path(ns.params).parent), result))
    return _report(summary, ns)


def add_fit_parser(sub, fmt):
    """``ring fit``: k1, ξ_m1, the pump response time and a pump scale by least squares (rom.fit)."""
    p = sub.add_parser("fit", help="fit k1, xi_m1, the pump response time and scale to measurements",
                       description="Least squares (scipy.optimize.least_squares) of the robot's rolling resistance "
                                   "k1, viscous loss xi_m1, pump response time tau_p and a pump pressure scale "
                                   "against a measured CSV (omega(t), mean omega per drive, distance, static lift; "
                                   "units in the column names, rom/measured.py). Reports the estimates with "
                                   "intervals from the Jacobian at the optimum and the misfit per data kind; "
                                   "writes fit.json, fit.csv, fit.png and fitted_robot.toml (docs/ring_model.md).",
                       epilog=EXAMPLES["fit"], formatter_class=fmt)
    p.add_argument("data", nargs="?", default=str(PAPER_RESULTS), metavar="CSV",
                   help="measured CSV (default: the paper's stated results, data/paper_ring_results.csv)")
    _common(p, "fit")
    p.add_argument("--fit", nargs="+", default=None, metavar="NAME",
                   help="parameters to fit: k1, xi_m1, tau_p, pump_scale (or their case keys; default: all four, "
                        "tau_p left out when a pump response file is read)")
    p.add_argument("--start", action="append", metavar="NAME=VALUE",
                   help="starting value in the parameter's file unit (xi_m1 in uN m s, tau_p in ms; default: the "
                        "robot's), repeatable")
    p.add_argument("--voltage-kV", type=float, default=None, help="drive of rows without voltage_kV [kV]")
    p.add_argument("--frequency-Hz", type=float, default=None, help="drive of rows without frequency_Hz [Hz]")
    p.add_argument("--duty", type=float, default=None, help="duty (0-1) of rows without duty_pct")
    p.add_argument("--steady-duration-s", type=float, default=10.0,
                   help="simulated time of a steady mean speed [s] (default: %(default)s)")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence of the intervals (default: 0.95)")
    p.add_argument("--rtol", type=float, default=1e-6, help="integrator tolerance (default: %(default)s)")
    p.add_argument("--max-evaluations", type=int, default=100,
                   help="most residual evaluations of the least squares, not counting the finite-difference "
                        "Jacobian's (default: %(default)s)")
    p.set_defaults(func=_fit)
    return p


# ---------------------------------------------------------------- ring optimise, frequency-sweep (rom.optimise)

DEFAULT_OUT.update({"optimise": "out/ring/optimise", "frequency-sweep": "out/ring/frequency-sweep",
                    "dynamic-fill-sweep": "out/ring/dynamic-fill-sweep"})
EXAMPLES.update({
    "optimise": "example: ehdflow ring optimise --volume-mL 0.4 0.4 --generations 6 --out out/ring/optimise",
    "frequency-sweep": "example: ehdflow ring frequency-sweep --frequencies-Hz 1:20:1 --out out/ring/frequency-sweep",
    "dynamic-fill-sweep": "example: ehdflow ring dynamic-fill-sweep --volumes-mL 0.2 1.6 8 "
                          "--out out/ring/dynamic-fill-sweep",
})
#: ring optimise's box options: (option, design variable, CLI unit)
BOX_OPTIONS = (("--volume-mL", "volume_mL"), ("--duty", "duty"), ("--frequency-Hz", "frequency_Hz"),
               ("--voltage-kV", "voltage_kV"))


def _positive_int(flag: str, value, hi: int) -> int:
    if not (isinstance(value, int) and 1 <= value <= hi):
        raise CaseError(flag, value, f"an integer in [1, {hi}]")
    return value


def _optimise(ns) -> int:
    from rom.optimise import load_power_curve, optimise_design

    p = _load(ns)
    bounds = {}
    for flag, name in BOX_OPTIONS:
        pair = getattr(ns, name)
        if pair is not None:
            if not all(isinstance(x, (int, float)) and math.isfinite(x) for x in pair):
                raise CaseError(flag, pair, "two finite numbers LO HI")
            bounds[name] = tuple(pair)
    dur = _duration("--duration-s", ns.duration_s, p)
    _arg("--rtol", "simulation", "rtol", ns.rtol)
    power = load_power_curve(ns.power_curve, sum(p.electrodes.pairs)) if ns.power_curve else None
    if not (math.isfinite(ns.min_breakdown_margin) and ns.min_breakdown_margin > 0):
        raise CaseError("--min-breakdown-margin", ns.min_breakdown_margin, "a number > 0")
    summary = optimise_design(p, ns.out, bounds, ns.goal, dur, power, ns.min_breakdown_margin, ns.seed,
                              _positive_int("--popsize", ns.popsize, 100),
                              _positive_int("--generations", ns.generations, 1000), not ns.no_check, ns.rtol,
                              progress=_progress(ns, p, "ring optimise"))
    return _report(summary, ns)


def _frequency_sweep(ns) -> int:
    from rom.optimise import frequency_sweep

    p = _load(ns)
    freqs = list(parse_values("--frequencies-Hz", ns.frequencies_Hz, "Hz"))
    if len(freqs) > MAX_POINTS:
        raise CaseError("--frequencies-Hz", len(freqs), f"at most {MAX_POINTS} frequencies")
    for f in freqs:
        _arg("--frequencies-Hz", "drive", "frequency_Hz", f)
    v = _arg("--voltage-kV", "drive", "voltage_kV", ns.voltage_kV) * KV if ns.voltage_kV is not None \
        else p.drive.voltage
    d = _arg("--duty", "drive", "duty", ns.duty) if ns.duty is not None else p.drive.duty
    dur = _duration("--duration-s", ns.duration_s, p)
    _periods("--frequencies-Hz", max(freqs), dur, d, p)
    _check_table(ns, p, [v])
    return _report(frequency_sweep(p, ns.out, freqs, v, d, dur, progress=_progress(ns, p, "ring frequency-sweep")),
                   ns)


def add_optimise_parsers(sub, fmt):
    """``ring optimise`` (alias ``optimize``) and ``ring frequency-sweep`` (rom.optimise)."""
    p = sub.add_parser("optimise", aliases=["optimize"], help="best fill, duty, frequency and voltage for speed",
                       description="Maximises the steady mean speed (or the speed per watt, P = V I(V) D from "
                                   "--power-curve) over fill volume, duty, drive frequency and voltage within the "
                                   "drive circuit's limits (drive.max_frequency_Hz, drive.max_frequency_voltage_kV), "
                                   "the pump curve's range and, with a power curve carrying breakdown_margin, the "
                                   "breakdown margin: differential evolution (seeded), then a bounded Nelder-Mead "
                                   "polish, then a direct sweep about the optimum as a check (docs/ring_model.md). "
                                   "LO = HI fixes a variable.",
                       epilog=EXAMPLES["optimise"], formatter_class=fmt)
    _common(p, "optimise")
    p.add_argument("--goal", default="speed", choices=("speed", "speed_per_watt"), help="what to maximise")
    for flag, name in BOX_OPTIONS:
        p.add_argument(flag, dest=name, type=float, nargs=2, default=None, metavar=("LO", "HI"),
                       help=f"search range of {name} (default: rom.optimise.DEFAULT_BOUNDS, cut to the limits)")
    p.add_argument("--duration-s", type=float, default=10.0, help="simulated time of each design [s]")
    p.add_argument("--power-curve", default=None, metavar="CSV",
                   help="pump_curve.csv with voltage_kV and current_uA or current_per_pair_uA (and breakdown_margin)")
    p.add_argument("--min-breakdown-margin", type=float, default=1.2,
                   help="required breakdown margin with --power-curve (default: %(default)s)")
    p.add_argument("--seed", type=int, default=1, help="seed of the differential evolution")
    p.add_argument("--popsize", type=int, default=6, help="population per free variable (default: %(default)s)")
    p.add_argument("--generations", type=int, default=12, help="most generations (default: %(default)s)")
    p.add_argument("--rtol", type=float, default=1e-6, help="integrator tolerance (default: %(default)s)")
    p.add_argument("--no-check", action="store_true", help="skip the direct sweep about the optimum")
    p.set_defaults(func=_optimise)

    q = sub.add_parser("frequency-sweep", help="mean speed vs drive frequency, beside the slug's resonance",
                       epilog=EXAMPLES["frequency-sweep"], formatter_class=fmt)
    _common(q, "frequency-sweep")
    add_values_option(q, "--frequencies-Hz", "Hz", "drive frequencies", default=["1:20:1"])
    q.add_argument("--voltage-kV", type=float, default=None, help="drive amplitude [kV] (default: the robot's)")
    q.add_argument("--duty", type=float, default=None, help="duty in (0, 1] (default: the robot's)")
    q.add_argument("--duration-s", type=float, default=10.0, help="simulated time of each frequency [s]")
    q.set_defaults(func=_frequency_sweep)

    r = sub.add_parser("dynamic-fill-sweep", help="mean speed vs fill volume (the rolling ring, not the static lift)",
                       epilog=EXAMPLES["dynamic-fill-sweep"], formatter_class=fmt)
    _common(r, "dynamic-fill-sweep")
    r.add_argument("--volumes-mL", type=float, nargs=3, default=[0.2, 1.6, 8], metavar=("FIRST", "LAST", "N"))
    r.add_argument("--voltage-kV", type=float, default=None, help="drive amplitude [kV] (default: the robot's)")
    r.add_argument("--frequency-Hz", type=float, default=None, help="drive frequency [Hz] (default: the robot's)")
    r.add_argument("--duty", type=float, default=None, help="duty in (0, 1] (default: the robot's)")
    r.add_argument("--duration-s", type=float, default=10.0, help="simulated time of each fill [s]")
    r.set_defaults(func=_dynamic_fill_sweep)
    return p


def _dynamic_fill_sweep(ns) -> int:
    import numpy as np

    from rom.optimise import fill_speed_sweep
    from rom.slug import slug_geometry

    p = _load(ns)
    v0, v1, n = ns.volumes_mL
    if not all(math.isfinite(x) and x > 0 for x in (v0, v1)) or v0 > v1:
        raise CaseError("--volumes-mL", [v0, v1], "finite volumes 0 < FIRST <= LAST mL")
    vols = np.linspace(v0, v1, _count("--volumes-mL N", n))
    try:
        slug_geometry(p.with_volume(v1 * 1e-6))
    except CaseError as exc:
        raise CaseError("--volumes-mL", [v0, v1], exc.allowed) from None
    v = _arg("--voltage-kV", "drive", "voltage_kV", ns.voltage_kV) * KV if ns.voltage_kV is not None \
        else p.drive.voltage
    f = _arg("--frequency-Hz", "drive", "frequency_Hz", ns.frequency_Hz) if ns.frequency_Hz is not None \
        else p.drive.frequency
    d = _arg("--duty", "drive", "duty", ns.duty) if ns.duty is not None else p.drive.duty
    dur = _duration("--duration-s", ns.duration_s, p)
    _periods("--frequency-Hz", f, dur, d, p)
    _check_table(ns, p, [v])
    progress = _progress(ns, p, "ring dynamic-fill-sweep")
    return _report(fill_speed_sweep(p, ns.out, vols, v, f, d, dur, progress=progress), ns)
