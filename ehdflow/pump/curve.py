"""Compute a pump curve: one pair-cell pump point per voltage, scaled to the pump.

Voltages run in order with continuation (each starts from the last state).
Each finished voltage is cached (``PointCache``) under a hash of the inputs
a point depends on (not the sweep range or the scaling), the grid level and
the voltage, so a killed run resumes where it stopped and an extended sweep
computes only its new voltages. (Continuation makes a point's converged
value depend on its start only within the solver tolerance.) With ``[pump] grid_study``
every voltage is solved on the case grid
and two nested refinements, and the finest values carry a Richardson
extrapolation and a grid convergence index.

``pump_curve`` is the one pipeline (points, rows, files) the job, the API and
the example run; ``point_record`` builds a voltage's record and ``pump_rows``
its pump_curve.csv row, each in one place.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from ehdflow.config.schema import section_dict
from ehdflow.config.units import KV, ML_PER_MIN, MM, UA
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model
from ehdflow.errors import ConvergenceError
from ehdflow.io.progress import report_item
from ehdflow.numerics.gci import grid_convergence
from ehdflow.numerics.solvers.ensemble import EnsembleExecution
from ehdflow.pump.grid_band import grid_band_columns, stored_grid_study
from ehdflow.pump.operating import operating_columns
from ehdflow.pump.pair import pair_pump_point, restored_state, stored_state
from ehdflow.pump.scaling import PumpScaling, scale_to_pump
from ehdflow.pump.table import INTERVAL_COLUMNS
from ehdflow.sweep.cache import PointCache
from ehdflow.sweep.task import task_key

#: formal order of the pair solve with first-order charge transport: the GCI caps the observed order here
FORMAL_ORDER = 1.0


def formal_order(case) -> float:
    """The GCI's order cap for ``case``: 2 with TVD charge transport (``charge.transport_scheme``) and a
    second-order momentum convection (central, van_albada, or none: Stokes), else ``FORMAL_ORDER``."""
    second = case.charge.transport_scheme == "tvd" and (
        not case.flow.inertia or case.flow.convection_scheme in ("central", "van_albada"))
    return 2.0 if second else FORMAL_ORDER


def point_record(case, problem, pt, voltage) -> dict:
    """The record of one voltage's pair pump point ``pt`` (a ``PumpPoint``), as cached and as the base of its
    pump_curve.csv row (``pump_rows``): per-pair values (per pair of the pump, times the depth), the current
    of the pump, Reynolds numbers, efficiency, powers, coupling, warnings and the Δp(Q) samples
    (``characteristic``, pump_characteristic.csv)."""
    s = pt.scalars
    depth, pairs = problem.geometry.depth, problem.geometry.section.pairs
    return {
        "voltage_kV": voltage / KV,
        "pressure_per_pair_Pa": s["blocked_pressure_rise_Pa"],
        "flow_rate_per_pair_mL_min": s["free_flow_rate_m2_s"] * depth / ML_PER_MIN,
        "flow_rate_per_pair_m2_s": s["free_flow_rate_m2_s"],
        "electric_pressure_per_pair_Pa": s["electric_pressure_rise_Pa"],
        "current_per_pair_uA": s["current_A_m"] * depth / UA,
        "current_uA": s["current_A_m"] * depth * pairs / UA,
        "reynolds": s["reynolds_height"],
        "electric_reynolds": s["electric_reynolds"],
        "linearity_deviation": s["linearity_deviation"],
        "efficiency": s["efficiency_matched"],
        "electrical_power_per_pair_W": s["electrical_power_W_m"] * depth,
        "hydraulic_power_per_pair_W": s.get("hydraulic_power_W_m", float("nan")) * depth,
        "energy_identity_residual": s.get("energy_identity_residual", float("nan")),
        "flow_state": s.get("flow_state", "steady"),
        "peak_field_V_m": pt.electric.peak_field,
        "wall_time_s": pt.wall_time,
        "coupling": s["coupling"],
        "one_way_adequate": s["one_way_adequate"],
        "coupling_adequate": s.get("coupling_adequate"),
        "two_way_change_dp0": s.get("two_way_change_dp0"),
        "two_way_change_Q0": s.get("two_way_change_Q0"),
        "validity_warnings": "; ".join(s.get("validity_warnings", [])),
        # the same messages one by one (pump_curve.json; a message may itself hold "; ")
        "validity_warning_list": list(s.get("validity_warnings", [])),
        "characteristic": [{"branch": c["branch"], "flow_state": c["flow_state"],
                            "flow_rate_per_pair_m2_s": c["flow_rate_m2_s"],
                            "flow_rate_per_pair_mL_min": c["flow_rate_m2_s"] * depth / ML_PER_MIN,
                            "pressure_rise_per_pair_Pa": c["pressure_rise_Pa"],
                            "electrical_power_per_pair_W": c["electrical_power_W_m"] * depth,
                            "current_per_pair_uA": abs(c["current_A_m"]) * depth / UA,
                            **_average_columns(c, depth)}
                           for c in pt.characteristic_samples],
    }


def point_inputs_hash(case) -> str:
    """Hash of what a pair pump point depends on: the configuration without [case], [pump], [load] and
    ``solver.direct_solver`` (labels, the sweep range, the pair-to-pump scaling, the load and the LU library
    do not change a point) but with the
    points of the characteristic (``pump.characteristic_points``), the precision of its time averages
    (``pump.average_rel_interval``, ``pump.average_confidence``) and, above one, the trajectories they pool
    (``pump.average_trajectories``), plus the version."""
    from ehdflow._version import __version__

    cfg = case.to_dict()
    cfg.pop("case", None)
    cfg.pop("pump", None)
    cfg.pop("load", None)
    cfg["solver"].pop("direct_solver", None)             # SuperLU or PARDISO: one answer to solver tolerance
    cfg["characteristic_points"] = case.pump.characteristic_points
    cfg["average_precision"] = [case.pump.average_rel_interval, case.pump.average_confidence]
    if case.pump.average_trajectories > 1:                # one trajectory keeps the hashes of earlier versions
        cfg["average_trajectories"] = case.pump.average_trajectories
    return task_key(cfg, __version__)


def compute_levels(case, levels, cache_dir=None, log=None, progress=None, detail=None):
    """Per-voltage records for each grid level (refine_extra values): {level: [record, ...]}.

    ``progress(done, total, text)`` (see ``ehdflow.io.progress``) is called after every voltage of
    every level, cached or computed (a ``StepProgress`` learns which, so its ETA counts the computed ones);
    ``detail(text)``, if given, receives the solver's lines within a voltage (the coupled solve's eigenvalues
    and time-average windows).
    """
    cache = PointCache(cache_dir) if cache_dir else None
    voltages = case.pump.voltages()
    model = get_model(case.electric.model)
    out = {}
    base = point_inputs_hash(case)
    total, done = len(voltages) * len(levels), 0
    # the trajectories of ensemble time averages: cached beside the points (a resumed curve reuses them)
    execution = EnsembleExecution(workers=case.pump.average_workers,
                                  cache_dir=str(Path(cache_dir) / "trajectories") if cache_dir else None)
    for level in levels:
        problem = build_problem(case, level)
        state, rows = None, []
        for V in voltages:
            key = task_key(base, "pump-point", int(level), float(V))
            rec = cache.get(key) if cache else None
            computed = rec is None
            if rec is not None:  # resume from the stored state, so the next voltage starts as it would have
                found, saved = cache.get_state(key, float(V))
                if found:
                    try:
                        state = restored_state(saved)
                    except ValueError:
                        found = False
                if not found:  # no state stored (or not this point's): recompute, so the chain of starting
                    rec, computed = None, True  # states stays the same
            if rec is None:
                t0 = time.perf_counter()
                try:
                    pt = pair_pump_point(problem, case, float(V), model, state=state, log=detail,
                                         execution=execution)
                except ConvergenceError as exc:   # which voltage (and grid) of the curve did not converge
                    grid = "case grid" if not level else f"case grid refined {2 ** int(level)}x"
                    raise exc.add_context(f"pump curve {case.case.name!r} at {V / KV:g} kV ({grid})") from None
                state = pt.state
                rec = point_record(case, problem, pt, float(V))
                if cache:
                    cache.put(key, rec)
                    cache.put_state(key, stored_state(state), float(V))
                    rec = cache.get(key) or rec  # the stored record (strict JSON), exactly as a resumed run reads it
                if log:
                    log(f"    {case.case.name}: {V / KV:g} kV (grid +{level}) done in "
                        f"{time.perf_counter() - t0:.1f} s")
            rows.append(rec)
            done += 1
            report_item(progress, done, total, f"voltages, {V / KV:g} kV" + (f" (grid +{level})" if len(levels) > 1
                                                                           else ""), measured=computed)
        out[level] = rows
    return out


def pump_rows(case, per_level, breakdown=None, study=None) -> list[dict]:
    """Rows of pump_curve.csv from ``compute_levels``'s records: each finest-grid record (``point_record``) with
    the pump values after scaling, the case's electrode gap ``gap_mm``, the grid uncertainty (three levels),
    the statistical interval of a time-averaged Δp₀ and Q₀ (``interval_columns``), the grid band
    (``ehdflow.pump.grid_band``: this run's grid study, else the stored ``study``, by default the one the case
    names in ``pump.grid_band_file``), the operating point on the ``[load]`` and, with ``breakdown``
    (``check_breakdown(case, V)``), the margin and verdict."""
    if study is None:
        study = stored_grid_study(case)
    grid = section_dict(case.grid)
    scaling = PumpScaling.from_case(case)
    levels = sorted(per_level)
    fine = per_level[levels[-1]]
    rows = []
    for k, rec in enumerate(fine):
        row = dict(rec)
        q_m3s = rec["flow_rate_per_pair_m2_s"] * case.geometry.depth_mm * MM
        P, Q = scale_to_pump(rec["pressure_per_pair_Pa"], q_m3s, scaling)
        raw = PumpScaling(scaling.pairs, scaling.arrangement, 1.0, 1.0, "none")
        P_raw, Q_raw = scale_to_pump(rec["pressure_per_pair_Pa"], q_m3s, raw)
        row.update({"pressure_Pa": float(P), "flow_rate_mL_min": float(Q) / ML_PER_MIN,
                    "pressure_unfactored_Pa": float(P_raw), "flow_rate_unfactored_mL_min": float(Q_raw) / ML_PER_MIN,
                    "gap_mm": case.geometry.gap_mm})
        if len(levels) >= 3:
            f3, f2, f1 = (per_level[lv][k] for lv in levels[-3:])
            for name, col in (("pressure", "pressure_per_pair_Pa"), ("flow_rate", "flow_rate_per_pair_mL_min")):
                g = grid_convergence(f1[col], f2[col], f3[col], order_cap=formal_order(case))
                factor = row["pressure_Pa"] / f1[col] if name == "pressure" and f1[col] else \
                    (row["flow_rate_mL_min"] / f1[col] if f1[col] else 0.0)
                row[f"{name}_gci"] = g.gci_fine
                row[f"{name}_band_{'Pa' if name == 'pressure' else 'mL_min'}"] = g.band * abs(factor)
                row[f"{name}_richardson_{'Pa' if name == 'pressure' else 'mL_min'}"] = g.extrapolated * factor
                row[f"{name}_observed_order"] = g.order
        row.update(interval_columns(rec, row))
        row.update(state_columns(rec))
        row.update(coupling_columns(rec))
        row.update(grid_band_columns(row, study, grid))
        row.update(operating_columns(case, rec))
        if breakdown is not None:
            verdict, margin, _ = breakdown(case, rec["voltage_kV"] * KV)
            row["breakdown_margin"], row["breakdown_verdict"] = margin, verdict
        rows.append(row)
    return rows


@dataclass
class CurveRun:
    """A computed pump curve: ``rows`` (pump_curve.csv, one per voltage, ``pump_rows``), ``per_level``
    ({grid level: [record per voltage]}, ``compute_levels``) and ``summary`` (pump_curve.json; None when
    nothing was written)."""

    rows: list
    per_level: dict
    summary: dict | None = None


def pump_curve(case, out=None, cache_dir=None, breakdown=None, progress=None, detail=None, log=None) -> CurveRun:
    """The pump-curve pipeline of ``case``: every ``[pump]`` voltage with continuation on the case grid (and two
    nested refinements with ``pump.grid_study``), the rows of pump_curve.csv and, with ``out``, its files.

    ``out``: the output folder (``pump_curve.csv``, ``.png``, ``pump_characteristic.csv``/``.png`` and, last,
    ``pump_curve.json``; see ``ehdflow.pump.report.write_curve``), None: nothing written;
    ``cache_dir``: the point cache (resume, extended sweeps), None: no cache; ``breakdown``: a
    ``check_breakdown(case, V)`` whose margin and verdict each row carries (None: no breakdown columns);
    ``progress``, ``detail``, ``log``: as ``compute_levels`` takes them. The job (``ehdflow pump-curve``),
    the API (``ehdflow.pump_curve``) and examples/pump_curve.py all compute their curve here.
    """
    t0 = time.perf_counter()
    study = stored_grid_study(case)  # a bad pump.grid_band_file is a CaseError before any solve
    levels = [0, 1, 2] if case.pump.grid_study else [0]
    per_level = compute_levels(case, levels, cache_dir, log=log, progress=progress, detail=detail)
    rows = pump_rows(case, per_level, breakdown, study)
    summary = None
    if out is not None:
        from ehdflow.pump.report import write_curve

        summary = write_curve(out, case, rows, time.perf_counter() - t0, study)
    return CurveRun(rows, per_level, summary)


#: the ``*_average_status`` of a state that is steady: it has no statistical interval (its cells are empty)
STEADY_STATUS = "not estimated (steady state)"


def interval_columns(rec, row) -> dict:
    """The 95 % half-width of the mean of a time-averaged Δp₀ (the blocked state) and Q₀ (the free state), in
    the units and scaling of the row's ``pressure_Pa`` and ``flow_rate_mL_min``: ``dp0_ci95_Pa``,
    ``Q0_ci95_mL_min``; the half-widths at the stated confidence ``dp0_ci_Pa``, ``Q0_ci_mL_min`` with
    ``average_confidence``; the statuses ``dp0_average_status``, ``Q0_average_status``: a time average's
    (converged, imprecise, drifting, too_short), or ``STEADY_STATUS`` for a steady state, whose half-width
    cells are empty (so are a ``too_short`` run's, which has none)."""
    samples = {c.get("branch"): c for c in rec.get("characteristic") or []}
    blocked, free = samples.get("blocked", {}), samples.get("free", {})
    per_p, per_q = rec["pressure_per_pair_Pa"], rec["flow_rate_per_pair_mL_min"]
    sp = abs(row["pressure_Pa"] / per_p) if per_p else None
    sq = abs(row["flow_rate_mL_min"] / per_q) if per_q else None

    def scaled(c, key, s):       # no interval (a too_short run's is infinite): an empty cell
        return None if c.get(key) is None or s is None or not math.isfinite(c[key]) else c[key] * s

    def status(c):
        if c.get("average_status"):
            return c["average_status"]
        state = c.get("flow_state") or rec.get("flow_state")
        return None if state == "time_averaged" else STEADY_STATUS

    dp0, q0 = INTERVAL_COLUMNS
    conf = blocked.get("average_confidence", free.get("average_confidence"))
    return {dp0: scaled(blocked, "pressure_rise_per_pair_Pa_ci95", sp),
            q0: scaled(free, "flow_rate_per_pair_mL_min_ci95", sq),
            "dp0_ci_Pa": scaled(blocked, "pressure_rise_per_pair_Pa_ci", sp),
            "Q0_ci_mL_min": scaled(free, "flow_rate_per_pair_mL_min_ci", sq),
            "average_confidence": conf,
            "dp0_average_status": status(blocked), "Q0_average_status": status(free)}


#: the states whose flow state has a column of its own: those Q₀, the efficiency (Q₀/2) and Δp₀ come from
NAMED_STATES = ("free", "loaded", "blocked")


def state_columns(rec) -> dict:
    """The flow state of every state of a row (``flow_state`` is the least steady of them): ``flow_states``
    (``branch: state`` of each, free to blocked, ``; ``-separated) and ``free_flow_state``,
    ``loaded_flow_state``, ``blocked_flow_state`` (an empty cell where the row has no such state)."""
    samples = rec.get("characteristic") or []
    states = {c.get("branch"): c.get("flow_state") for c in samples}
    out = {"flow_states": "; ".join(f"{c.get('branch')}: {c.get('flow_state')}" for c in samples) or None}
    out.update({f"{b}_flow_state": states.get(b) for b in NAMED_STATES})
    return out


def coupling_columns(rec) -> dict:
    """What the row's coupling is worth (``ehdflow.pump.pair.coupling_adequacy``): ``one_way_adequate`` (would
    the one-way approximation hold here, Re_E = ``electric_reynolds`` < 0.05, whatever coupling was solved)
    and ``coupling_adequate`` (does the coupling that was solved hold). From the record's Re_E and coupling,
    so a record cached before the second column existed gets both."""
    from ehdflow.pump.pair import coupling_adequacy

    re_e = rec.get("electric_reynolds")
    if not isinstance(re_e, (int, float)) or math.isnan(re_e):
        return {k: rec.get(k) for k in ("one_way_adequate", "coupling_adequate")}
    return coupling_adequacy(str(rec.get("coupling", "")), float(re_e))


def _average_columns(sample, depth) -> dict:
    """A time-averaged state's RMS, 95 % half-width of its mean and half-width at its stated confidence
    (``<unit>_ci``, ``average_confidence``), in the unit of its averaged quantity (the free state's flow per
    pair [mL/min], the others' pressure rise per pair [Pa]), its window [s], status, burn-in [s], effective
    samples and the trajectories pooled."""
    if "average_rms" not in sample:
        return {}
    if sample["branch"] == "free":
        f, unit = depth / ML_PER_MIN, "flow_rate_per_pair_mL_min"
    else:
        f, unit = 1.0, "pressure_rise_per_pair_Pa"
    return {f"{unit}_rms": sample["average_rms"] * f, f"{unit}_ci95": sample["average_ci95"] * f,
            f"{unit}_ci": sample.get("average_ci", sample["average_ci95"]) * f,
            "average_confidence": sample.get("average_confidence", 0.95),
            "average_window_s": sample["average_window_s"], "average_converged": sample["average_converged"],
            "average_status": sample.get("average_status", "converged" if sample["average_converged"] else ""),
            "average_burn_in_s": sample.get("average_burn_in_s"),
            "average_effective_samples": sample.get("average_effective_samples"),
            "average_trajectories": sample.get("average_trajectories", 1)}
