"""The pump-curve job: one curve per case, computed in parallel through the sweep engine.

``curve_worker`` computes and writes the curve of one case (a sweep task) through
``ehdflow.pump.curve.pump_curve``;
``pump_curves`` runs several cases and writes ``OUT/pump_curves.json`` with
the status of each and, for more than one, the combined plot.
"""

from __future__ import annotations

from pathlib import Path

from ehdflow.io.atomic import write_json_atomic
from ehdflow.io.metadata import with_metadata
from ehdflow.sweep import Task, distinct_stems, failure_text, run_sweep, task_key
from ehdflow.sweep.cache import copy_outputs

#: the columns of a one-voltage curve (one operating point) the worker returns, for the command line to print
POINT_COLUMNS = ("voltage_kV", "pressure_Pa", "flow_rate_mL_min", "current_uA", "efficiency", "dp0_ci95_Pa",
                 "Q0_ci95_mL_min", "dp0_grid_band_Pa", "Q0_grid_band_mL_min", "grid_band_source", "flow_states",
                 "dp0_average_status", "Q0_average_status")


def point_text(row: dict) -> str:
    """One operating point as the command line prints it, with how sure each value is: ``one operating point at
    2 kV: P = 12.3 Pa (± 0.2 Pa statistical, 95 %; grid band ± 4.8 Pa), Q = …``; a steady value's interval and a
    missing band say ``not estimated`` (a value without an interval: its status, e.g. ``not estimated (steady
    state)`` or ``too_short``)."""
    def sure(ci, band, unit):
        status = row.get(ci.split("_")[0] + "_average_status") or "not estimated"
        stat = f"± {row[ci]:.2g} {unit} statistical, 95 %" if isinstance(row.get(ci), (int, float)) else \
            f"statistical interval {status}"
        grid = f"grid band ± {row[band]:.2g} {unit}" if isinstance(row.get(band), (int, float)) else \
            "grid band not estimated"
        return f"{stat}; {grid}"

    if row.get("voltage_kV") is None:
        return "one operating point"
    return (f"one operating point at {row['voltage_kV']:g} kV: P = {row['pressure_Pa']:.4g} Pa "
            f"({sure('dp0_ci95_Pa', 'dp0_grid_band_Pa', 'Pa')}), Q = {row['flow_rate_mL_min']:.4g} mL/min "
            f"({sure('Q0_ci95_mL_min', 'Q0_grid_band_mL_min', 'mL/min')})")


def point_overrides(voltage_kV: float) -> list[str]:
    """The ``--set`` texts of one operating point: ``pump.voltage_min_kV = pump.voltage_max_kV = voltage_kV``
    [kV]; a CaseError naming ``--voltage-kV`` unless 0 < voltage_kV <= 100 kV (the range of the [pump] keys)."""
    import math

    from ehdflow.errors import CaseError

    if not (isinstance(voltage_kV, (int, float)) and math.isfinite(voltage_kV) and 0.0 < voltage_kV <= 100.0):
        raise CaseError("--voltage-kV", voltage_kV, "a voltage in (0, 100] kV")
    return [f"pump.voltage_min_kV={voltage_kV!r}", f"pump.voltage_max_kV={voltage_kV!r}"]


def curve_monitor(case, label: str, stream=None):
    """The progress of one curve on stderr (``ehdflow.io.progress.CurveMonitor``): plain lines (several workers
    may print at once, and the sweep's own bar owns the terminal line), an ETA from the measured cost of a
    state (the voltage's ``pump.characteristic_points`` states), a heartbeat while a voltage runs, and the
    time averages' lines per pair in Pa or mL/min (the files' units) with an estimate to the stated
    ``pump.average_rel_interval``."""
    import inspect

    from ehdflow.config.units import KV, ML_PER_MIN, MM
    from ehdflow.io.progress import AverageTracker, CurveMonitor
    from ehdflow.numerics.solvers.bdf import time_average

    burn = int(inspect.signature(time_average).parameters["burn_in"].default)
    levels = 3 if case.pump.grid_study else 1
    items = [f"{V / KV:g} kV" + (f" (grid +{lv})" if levels > 1 else "") for lv in range(levels)
             for V in case.pump.voltages()]
    average = AverageTracker(case.geometry.depth_mm * MM / ML_PER_MIN, case.pump.average_rel_interval,
                             burn_in=burn, limit=burn + 40)   # the time average's t_max: burn_in + 40 windows
    return CurveMonitor(label, items, average, states_per_item=case.pump.characteristic_points, stream=stream)


def curve_worker(payload: dict, cache_dir: str) -> dict:
    """Sweep worker: compute and write the pump curve of one case (top level: picklable)."""
    import contextlib

    from ehdflow.breakdown import check_breakdown
    from ehdflow.config.case import load_case
    from ehdflow.pump.curve import pump_curve

    case = load_case(payload["case"], payload["overrides"])
    label = payload.get("label", case.case.name)
    # inside a voltage (minutes on the shipped grid): each state's leading eigenvalues and time-average windows
    monitor = curve_monitor(case, label) if payload.get("progress") else None
    with monitor if monitor else contextlib.nullcontext():
        run = pump_curve(case, payload["out"], cache_dir, check_breakdown, progress=monitor,
                         detail=monitor.detail if monitor else None)
    summary = run.summary
    return {"out": payload["out"], "fits": summary["fits"], "breakdown_marked": summary["breakdown_marked"],
            "points": len(run.rows), "validity_warnings": summary.get("validity_warnings", []),
            "rows": [{k: r.get(k) for k in POINT_COLUMNS} for r in run.rows] if len(run.rows) == 1 else None}


def pump_curve_tasks(paths, out, overrides=(), progress: bool = False, points=None) -> list[Task]:
    """One sweep task per case file (and per ``points`` entry); every case and its voltage sweep are checked
    before any work starts.

    ``points``: a list of ``(label, extra_overrides)`` (``--vary``): every case is computed at each, into
    ``out/<stem>/<label>`` (or ``out/<label>`` for one case).
    """
    from ehdflow.config.case import load_case
    from ehdflow.pump.grid_band import stored_grid_study

    out = Path(out)
    points = list(points) if points else [("", [])]
    many = len(paths) * len(points) > 1
    tasks = []
    for path in paths:
        stem = distinct_stems(paths)[str(path)]  # two cases sharing a stem get distinct folders
        for label, extra in points:
            ov = list(overrides) + list(extra)
            case = load_case(path, ov)
            case.pump.voltages()  # a bad sweep is a CaseError here (exit 2), not a failed task
            study = stored_grid_study(case)  # so is a bad pump.grid_band_file
            name = stem if not label else (label if len(paths) == 1 else f"{stem}/{label}")
            # a changed stored grid study rewrites the curve's files (the points come from the point cache)
            key = task_key(case.input_hash(), "pump-curve", *([study.sha256] if study else []))
            tasks.append(Task(key, name, {"case": str(Path(path).resolve()), "overrides": ov,
                                          "out": str((out / name) if many else out), "label": name,
                                          "progress": bool(progress), "input_hash": case.input_hash()}))
    return tasks


def pump_curves(paths, out, overrides=(), workers=None, scheduler=None, progress=True, points=None):
    """Compute the pump curve of every case in ``paths`` into ``out``; returns ``(tasks, SweepResult, record)``.

    ``record`` (also ``out/pump_curves.json``) maps each case label to its status, output folder and fits,
    or to its error, beside the metadata of every ehdflow JSON. A case with the same inputs as an earlier one
    is computed once and gets a copy of its files in its own folder (``same_inputs_as`` names the earlier
    label). With more than one curve ``out/pump_curves_combined.png`` compares them. ``progress``: the sweep's
    bar and each curve's per-voltage lines on stderr. ``points``: see ``pump_curve_tasks``.
    """
    from ehdflow.io.metadata import hash_inputs
    from ehdflow.pump.report import plot_combined

    out = Path(out)
    tasks = pump_curve_tasks(list(paths), out, overrides, progress, points)
    # one curve: its own per-voltage lines (progress, ETA, heartbeat) say it all; the sweep's bar of "0/1 done,
    # ETA unknown" every minute beside them only repeated that nothing had finished
    res = run_sweep(tasks, curve_worker, out / ".cache", workers=workers, scheduler=scheduler,
                    progress=progress and len(tasks) > 1)
    first: dict = {}   # key -> the label of the first task with it (the one the sweep computed)
    per_task: dict = {}
    for t in tasks:  # a cached result names the folder it was computed in: report where it is now (moved --out)
        if t.key not in res.results or t.label in per_task:   # (the same file given twice: one label, one folder)
            continue
        per_task[t.label] = {**res.results[t.key], "out": t.payload["out"]}
        # the same inputs under several names are computed once: each of their folders gets the files
        copy_outputs(res.records.get(t.key) or {}, out, [u.payload["out"] for u in tasks if u.key == t.key],
                     t.payload["out"])
        if t.key not in first:
            first[t.key] = t.label
            res.results[t.key] = per_task[t.label]
        else:
            per_task[t.label]["same_inputs_as"] = first[t.key]
    done = [(t.label, per_task[t.label]) for t in tasks if t.label in per_task]
    record = {t.label: ({"status": "ok", **per_task[t.label]} if t.label in per_task else
                        {"status": "failed", "error": failure_text(res.failures.get(t.key))}) for t in tasks}
    config = {"curves": [{"label": t.label, "case": t.payload["case"], "overrides": t.payload["overrides"],
                          "input_hash": t.payload["input_hash"]} for t in tasks],
              "scheduler": None if scheduler is None else str(scheduler)}
    write_json_atomic(out / "pump_curves.json", with_metadata(
        {"curves": record}, config, hash_inputs([t.payload["input_hash"] for t in tasks]),
        tool="ehdflow pump-curve"))
    if len(done) > 1:
        plot_combined(out, done)
    res.raise_if_aborted()  # a record could not be written: one clear error, after pump_curves.json
    return tasks, res, record
