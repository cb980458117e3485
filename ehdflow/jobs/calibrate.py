"""The calibration job: C_p and C_q of an ehdflow ``pump_curve.csv`` against a measured curve.

Where the pump curve was computed on a stated load (``[load]``: its CSV has
the ``operating_*`` columns), the measured flow rate is compared with the
model's **operating point on that load**, not with its free flow Q₀: a test
rig measures the flow through its loop, and Q₀/Q_op can be large
(docs/pump_characteristic.md). The measured pressure is compared with the
blocked pressure rise (a dead-headed manometer) by default, or with the
pressure at the operating point (``pressure_at = "operating"``, a pressure
tap across the running pump; on one load it is tied to the flow by the load
curve, so it carries no independent information). ``against = "free"``
keeps the comparison with Δp₀ and Q₀.

With ``parameter`` (e.g. ``charge.injection_strength_C``) and a ``family`` of
further pump_curve.csv files computed at other values of it (``ehdflow
pump-curve --vary``), the parameter is also fitted
(ehdflow.pump.calibrate.fit_parameter): each curve's value is read from the
``config`` of the pump_curve.json beside it; ``parameter_factors = "fit"``
profiles C_p, C_q out (the parameter is identified by the curve's shape
only, and reported not identifiable where it only scales the curve),
``"fixed"`` holds C_p = C_q = 1 (the parameter replaces the factors).

Only the measured voltages inside the simulated range are used (the overlap of
the two; ``ehdflow.pump.calibrate.voltage_overlap``): ``calibration.json``
names them (``voltages_used_kV``, ``voltages``), and an empty overlap is an
error naming both ranges.

Writes ``calibration.json`` (the factors with their intervals, the calibrated
curve's fitted aV² + bV, and the metadata of every ehdflow JSON),
``calibrated_pump_curve.csv`` (``voltage_kV,pressure_Pa,flow_rate_mL_min``,
what ``ehdflow ring --pump-table`` and ``[pump] table`` read) and
``calibration.png`` (the calibrated curve over the measured points) and, where the pair count is known (the
pump_curve.json beside the CSV, or its per-pair column), the pump file ``calibrated_pump.json``
(``rom.pump_file``: pairs, the Δp(Q) characteristic of ``pump_characteristic.csv``, the factors with their
intervals and their provenance), what ``ehdflow ring --pump-file`` reads.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np

from ehdflow.io.atomic import write_json_atomic, write_text_atomic
from ehdflow.io.metadata import with_metadata


def apply_factors(values, factor: float, mode: str):
    """The pump value of an unfactored value: ``values / factor`` (mode divide) or ``values * factor``."""
    return np.asarray(values, dtype=float) / factor if mode == "divide" else np.asarray(values, dtype=float) * factor


def plot_calibration(path, V, P, Q, cal, measured, measured_label: str) -> Path:
    """P(V) and Q(V) of the calibrated curve beside the measured points ``measured = (V, P, Q)`` [kV, Pa, mL/min]:
    those the factors were fitted on (``cal.voltages.used_kV``) filled, those outside the simulated range hollow
    and grey."""
    from ehdflow.io.figures import new_figure, save_figure

    Vm = np.asarray(measured[0], dtype=float)
    used = np.ones(Vm.size, bool) if cal.voltages is None else np.isin(Vm, np.asarray(cal.voltages.used_kV))
    fig, axes = new_figure(1, 2, figsize=(10, 4))
    for ax, y, ym, lab, c in ((axes[0], P, measured[1], "pressure P [Pa]", cal.Cp),
                              (axes[1], Q, measured[2], "flow rate Q [mL/min]", cal.Cq)):
        ym = np.asarray(ym, dtype=float)
        ax.plot(V, y, "o-", label=f"ehdflow, calibrated (factor {c.value:.4g})")
        ax.plot(Vm[used], ym[used], "k^", label=f"{measured_label}, used")
        if not used.all():
            ax.plot(Vm[~used], ym[~used], "^", color="0.6", mfc="none",
                    label="measured, outside the simulated range (not used)")
        ax.set(xlabel="voltage V [kV]", ylabel=lab)
        ax.legend()
        ax.grid(alpha=0.3)
    return save_figure(fig, path)


def calibrated_outputs(out, V, P_raw, Q_raw, cal, measured, measured_label: str, fitted=None) -> tuple:
    """Write ``calibrated_pump_curve.csv`` (``P_raw``, ``Q_raw`` with the factors) and ``calibration.png`` (the
    ``fitted`` = (P, Q) columns the factors were fitted on, default ``P_raw``, ``Q_raw``, beside the measured
    points) in ``out``; returns (fit_P, fit_Q, csv path)."""
    from ehdflow.pump.fit import fit_quadratic
    from ehdflow.pump.table import pump_table_csv_text

    out = Path(out)
    P = apply_factors(P_raw, cal.Cp.value, cal.factor_mode)
    Q = apply_factors(Q_raw, cal.Cq.value, cal.factor_mode)
    table = write_text_atomic(out / "calibrated_pump_curve.csv", pump_table_csv_text(V, P, Q))
    Pf, Qf = (P, Q) if fitted is None else (apply_factors(fitted[0], cal.Cp.value, cal.factor_mode),
                                            apply_factors(fitted[1], cal.Cq.value, cal.factor_mode))
    plot_calibration(out / "calibration.png", V, Pf, Qf, cal, measured, measured_label)
    return fit_quadratic(V, P), fit_quadratic(V, Q), table


def _file_hash(path) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


def fitted_columns(sim: dict, against: str = "auto", pressure_at: str = "blocked", source: str = "simulated"):
    """(what, simulated pressure [Pa], simulated flow rate [mL/min]) the measurement is compared with.

    ``against``: ``auto`` (the operating point where the CSV has one, else free), ``operating`` or ``free``;
    ``pressure_at``: ``blocked`` or ``operating`` (with ``against`` operating)."""
    from ehdflow.errors import CaseError
    from ehdflow.pump.table import OPERATING_COLUMNS

    if against not in ("auto", "operating", "free"):
        raise CaseError("against", against, "'auto', 'operating' or 'free'")
    if pressure_at not in ("blocked", "operating"):
        raise CaseError("pressure_at", pressure_at, "'blocked' or 'operating'")
    has_op = all(c in sim for c in OPERATING_COLUMNS)
    if against == "auto":
        against = "operating" if has_op else "free"
    if against == "free":
        return "free", sim["pressure_unfactored_Pa"], sim["flow_rate_unfactored_mL_min"]
    if not has_op:
        raise CaseError("against", "operating", f"a {source} pump_curve.csv computed with a [load] section",
                        "it has no operating_* columns")
    p = sim["pressure_unfactored_Pa"] if pressure_at == "blocked" else sim["operating_pressure_unfactored_Pa"]
    return f"operating (pressure {pressure_at})", p, sim["operating_flow_rate_unfactored_mL_min"]


def _load_of(simulated):
    """The load of the pump_curve.json beside ``simulated`` (None when absent)."""
    import json

    path = Path(simulated).with_name("pump_curve.json")
    try:
        return (json.loads(path.read_text()).get("characteristic") or {}).get("load")
    except (OSError, ValueError):
        return None


def parameter_value(simulated, key: str) -> float:
    """The value of ``key`` (``section.name``) in the case of the pump_curve.json beside ``simulated``."""
    import json

    from ehdflow.errors import CaseError

    path = Path(simulated).with_name("pump_curve.json")
    try:
        config = json.loads(path.read_text(encoding="utf-8"))["config"]
    except (OSError, ValueError, KeyError):
        raise CaseError("--family", str(simulated), "a pump_curve.csv with its pump_curve.json (and its config) "
                        "beside it") from None
    section, _, name = key.partition(".")
    value = (config.get(section) or {}).get(name)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CaseError("--fit-parameter", key, f"a numeric case key of {path}", hint=f"found {value!r}")
    return float(value)


def fit_family_parameter(simulated, family, key: str, Vm, Pm, Qm, against: str, pressure_at: str,
                         factors: str, mode: str):
    """``fit_parameter`` over ``simulated`` and the ``family`` curves (their values from their JSON)."""
    from ehdflow.pump.calibrate import fit_parameter
    from ehdflow.pump.table import read_simulated_curve

    paths = [simulated, *family]
    values, curves = [], []
    for path in paths:
        sim = read_simulated_curve(path, "--family")
        _, P, Q = fitted_columns(sim, against, pressure_at, str(path))
        values.append(parameter_value(path, key))
        curves.append((sim["voltage_kV"], P, Q))
    return fit_parameter(key, values, curves, Vm, Pm, Qm, factors=factors, mode=mode)


def calibrate_curve(simulated, measured, out, mode: str = "divide", against: str = "auto",
                    pressure_at: str = "blocked", parameter: str | None = None, family=(),
                    parameter_factors: str = "fit"):
    """Fit the factors (``mode`` divide or multiply); write calibration.json, the calibrated CSV and plot.

    ``against``/``pressure_at``: what the measurement is compared with (module docstring; ``fitted_columns``).
    ``parameter``, ``family``, ``parameter_factors``: the optional physical-parameter fit (module docstring); its
    result is ``calibration.json``'s ``parameter_fit``.
    The calibrated CSV is the pump's blocked pressure and free flow with the fitted factors applied (what
    ``[pump] table`` reads); the plot shows the fitted quantities. Returns the ``CalibrationResult``.
    """
    from ehdflow.pump.calibrate import calibrate_factors
    from ehdflow.pump.table import read_measured_curve, read_simulated_curve
    from rom.pump_file import PUMP_FILE, pump_file_document

    sim = read_simulated_curve(simulated, "simulated")
    Vm, Pm, Qm = read_measured_curve(measured, "--measured")
    what, P_fit, Q_fit = fitted_columns(sim, against, pressure_at)
    cal = calibrate_factors(sim["voltage_kV"], P_fit, Q_fit, Vm, Pm, Qm, mode)
    fp, fq, _ = calibrated_outputs(out, sim["voltage_kV"], sim["pressure_unfactored_Pa"],
                                   sim["flow_rate_unfactored_mL_min"], cal, (Vm, Pm, Qm),
                                   f"measured ({Path(measured).name})", fitted=(P_fit, Q_fit))
    if len(sim["voltage_kV"]) < 2:  # one simulated operating point: no curve to fit (fit_summary says so)
        from ehdflow.pump.fit import fit_summary

        fp, fq = fit_summary(sim["voltage_kV"], None), fit_summary(sim["voltage_kV"], None)
    else:
        fp, fq = fp.as_dict(), fq.as_dict()
    pfit = None
    if parameter:
        pfit = fit_family_parameter(simulated, family, parameter, Vm, Pm, Qm, against, pressure_at,
                                    parameter_factors, mode)
    config = {"simulated": str(simulated), "measured": str(measured), "mode": mode, "against": what,
              "simulated_sha256": _file_hash(simulated), "measured_sha256": _file_hash(measured),
              "parameter": parameter, "family": [str(f) for f in family],
              "family_sha256": [_file_hash(f) for f in family], "parameter_factors": parameter_factors}
    pump_doc, pump_note = pump_file_document(simulated, measured, cal, what,
                                             {"pressure_Pa": fp, "flow_rate_mL_min": fq, "voltage_unit": "kV"},
                                             _file_hash)
    if pump_doc is not None:
        write_json_atomic(Path(out) / PUMP_FILE, with_metadata(pump_doc, config, tool="ehdflow calibrate"))
    write_json_atomic(Path(out) / "calibration.json", with_metadata(
        {"simulated": str(simulated), "measured": str(measured), **cal.as_dict(), "fitted_against": what,
         "voltages_used_kV": list(cal.voltages.used_kV), "voltages_note": cal.voltages.text,
         "load": _load_of(simulated) if what.startswith("operating") else None,
         "fits_after_calibration": {"pressure_Pa": fp, "flow_rate_mL_min": fq, "voltage_unit": "kV"},
         "parameter_fit": None if pfit is None else pfit.as_dict(),
         "pump_file": PUMP_FILE if pump_doc is not None else None, "pump_file_note": pump_note,
         "files": ["calibrated_pump_curve.csv", "calibration.png"] + ([PUMP_FILE] if pump_doc is not None else [])},
        config, tool="ehdflow calibrate"))
    cal = dataclasses.replace(cal, pump_file_note=pump_note)
    return cal if pfit is None else dataclasses.replace(cal, parameter=pfit)
