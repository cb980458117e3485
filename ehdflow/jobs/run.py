"""The `ehdflow run` job: solve one case at its voltage and write its outputs.

``DIR/fields.vtu`` (ParaView), ``DIR/fields.png`` (and with ``[flow] enabled``
the flow fields and ``DIR/flow.png``) and, last of all,
``DIR/summary.json``: the effective configuration with defaults, package
version, input hash, dimensionless groups, currents, peak field, solver
iterations and residuals, wall time and the model's notes. summary.json is
the completion marker: a directory without it holds no finished run.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

import numpy as np

from ehdflow._version import __version__
from ehdflow.config.case import Case
from ehdflow.config.units import KV, UA
from ehdflow.domain.problem import build_problem
from ehdflow.electric.figures import draw_electrodes, plot_fields_png
from ehdflow.electric.registry import get_model
from ehdflow.io.atomic import write_json_atomic
from ehdflow.io.vtu import write_fields_vtu


def _validity(pump: dict) -> list[dict]:
    """Warnings for a pump point outside the model's validity, each with the key to change."""
    from ehdflow.pump.report import validity_warnings

    if not pump:
        return []
    return validity_warnings([{"voltage_kV": None, "one_way_adequate": pump.get("one_way_adequate"),
                               "coupling_adequate": pump.get("coupling_adequate"),
                               "efficiency": pump.get("efficiency_matched"),
                               "electric_reynolds": pump.get("electric_reynolds")}])


def solve_case(case: Case, voltage: float | None = None, state=None, refine_extra: int = 0):
    """Build the problem of ``case`` and solve its charge model at ``voltage`` [V] (default: the case's)."""
    V = case.electric.voltage_kV * KV if voltage is None else voltage
    problem = build_problem(case, refine_extra)
    model = get_model(case.electric.model)
    result = model.solve(problem, case, V, state=state)
    return problem, result


def summarize(case: Case, problem, result, voltage: float, wall_time: float) -> dict:
    """The summary.json dictionary of one solve."""
    geom = problem.geometry
    depth, pairs = geom.depth, geom.section.pairs
    currents = {f"{name}_A_per_m": val for name, val in result.currents.items()}
    currents.update({f"{name}_per_pump_uA": val * depth * pairs / problem.pairs_per_cell / UA
                     for name, val in result.currents.items()})
    return {
        "ehdflow_version": __version__,
        "input_hash": case.input_hash(),
        "case_file": case.source,
        "config": case.to_dict(),
        "voltage_kV": voltage / KV,
        "grid": {"nx": problem.grid.nx, "ny": problem.grid.ny, "cells": problem.grid.nx * problem.grid.ny,
                 "h_min_m": float(min(problem.grid.dx.min(), problem.grid.dy.min())),
                 "h_max_m": float(max(problem.grid.dx.max(), problem.grid.dy.max()))},
        "currents": currents,
        "current_balance_A_per_m": float(sum(result.currents.values())),
        "fields": {
            "peak_field_V_m": result.peak_field,
            "peak_field_definition": f"largest mean |E| on a circle of radius {case.output.peak_field_distance_mm:g}"
                                     " mm around an electrode edge (in the liquid, 0.25 radius clear of walls "
                                     "and electrode surfaces)",
            "peak_field_arc_max_V_m": result.peak_field_arc_max,
            "peak_field_location_m": list(result.peak_field_location),
            "midgap_wall_field_V_m": result.midgap_wall_field,
            "mean_field_V_over_G_V_m": voltage / geom.gap,
        },
        "scalars": result.scalars,
        "dimensionless_groups": result.groups,
        "solver": result.diagnostics,
        "notes": result.notes,
        "wall_time_s": wall_time,
        "platform": {"python": platform.python_version(), "machine": platform.machine()},
    }


def case_title(case: Case, voltage: float | None = None) -> str:
    """A figure title from the effective values (not the case name, which may name other values)."""
    V = case.electric.voltage_kV if voltage is None else voltage / KV
    name, gap = case.geometry.name, f"gap {case.geometry.gap_mm:g} mm"
    where = name if gap in name else f"{name}, {gap}"
    return f"{where}, {V:g} kV, {case.electric.model.replace('_', ' ')} model"


def run_case(case: Case, out_dir, log=print, allow_breakdown: bool = False, warn=None) -> dict:
    """Solve ``case`` and write fields.vtu, fields.png and summary.json into ``out_dir``.

    A voltage the breakdown law says the gap cannot hold is refused (CaseError)
    unless ``allow_breakdown``; a margin below the required one is a warning
    recorded in summary.json. ``log``: the informational lines; ``warn``: the
    warnings (default: ``log`` with a ``WARNING:`` prefix), also listed in
    summary.json under ``validity_warnings``.
    """
    if warn is None:
        def warn(message):
            log(f"  WARNING: {message}")
    out = Path(out_dir)
    t0 = time.perf_counter()
    V = case.electric.voltage_kV * KV
    log(f"ehdflow {__version__}: {case.case.name} — model {case.electric.model}, {case.electric.voltage_kV:g} kV")
    from ehdflow.breakdown import check_breakdown

    get_model(case.electric.model)  # an unknown model is the error, before any warning is printed
    verdict, margin, message = check_breakdown(case, V)
    if verdict == "fails" and not allow_breakdown:
        from ehdflow.errors import CaseError

        raise CaseError("electric.voltage_kV", case.electric.voltage_kV,
                        "below the breakdown voltage of the smallest electrode separation (margin >= 1)",
                        f"{message}; pass --allow-breakdown to solve anyway")
    if verdict != "safe":
        warn(message)
    point = None
    if case.flow.enabled:
        from ehdflow.pump.pair import pair_pump_point

        problem = build_problem(case)
        point = pair_pump_point(problem, case, V, get_model(case.electric.model))
        result = point.electric
    else:
        problem, result = solve_case(case)
    g = problem.grid
    log(f"  grid {g.nx} x {g.ny} cells, solved in {time.perf_counter() - t0:.2f} s")
    if point is not None and point.flow_problem is not None:
        fg = point.flow_problem.grid
        log(f"  two grids: charge on {g.nx} x {g.ny} cells, flow on {fg.nx} x {fg.ny} cells")
    if point is not None:
        log(f"  flow ({case.flow.coupling}): blocked pressure rise {point.scalars['blocked_pressure_rise_Pa']:.4g} Pa, "
            f"free flow {point.scalars['free_flow_rate_per_pair_mL_min']:.4g} mL/min per pair, "
            f"Re {point.scalars['reynolds_height']:.3g}")
    summary = summarize(case, problem, result, V, time.perf_counter() - t0)
    summary["breakdown"] = {"verdict": verdict, "margin": margin, "message": message}
    if point is not None:
        summary["pump"] = point.scalars
        summary["pump"]["coupling_history"] = point.coupling_history
    summary["validity_warnings"] = _validity(summary.get("pump") or {})
    for w in summary["validity_warnings"]:
        warn(w["message"])
    out.mkdir(parents=True, exist_ok=True)
    flow_grid = point.flow_problem.grid if point is not None and point.flow_problem is not None else g
    if case.output.write_fields:
        fields = {"phi_V": result.phi, "Ex_V_m": result.Ex, "Ey_V_m": result.Ey, "Emag_V_m": result.Emag,
                  "charge_C_m3": result.charge, "fx_N_m3": result.fx, "fy_N_m3": result.fy,
                  "electrode_tag": problem.tags.solid.astype(float)}
        fields.update({k: v for k, v in result.extra_fields.items() if np.shape(v) == g.shape})
        flow_fields = {}
        if point is not None:
            free = point.characteristic.free_flow
            flow_fields = {"u_free_m_s": free.u_cells, "v_free_m_s": free.v_cells,
                           "p_blocked_Pa": np.nan_to_num(point.characteristic.blocked_flow.total_pressure())}
        if flow_grid is g:
            fields.update(flow_fields)
        elif flow_fields:   # two-grid coupling: the flow on its own grid, in its own file
            write_fields_vtu(out / "flow_fields.vtu", flow_grid, flow_fields)
        write_fields_vtu(out / "fields.vtu", g, fields)
    if case.output.write_plots:
        plot_fields_png(out / "fields.png", problem, result, V, case_title(case))
        if point is not None:
            from ehdflow.flow import plot_flow

            plot_flow(out / "flow.png", flow_grid, point.characteristic.free_flow,
                      title=f"{case_title(case)}: free flow",
                      decorate=lambda ax: draw_electrodes(ax, problem.geometry))
    summary["wall_time_s"] = time.perf_counter() - t0
    write_json_atomic(out / "summary.json", summary)
    for name, val in result.currents.items():
        per_pump = val * problem.geometry.depth * problem.geometry.section.pairs / problem.pairs_per_cell / UA
        log(f"  current into {name}: {val:.4e} A/m ({per_pump:.4g} µA per pump)")
    log(f"  peak field {result.peak_field:.4e} V/m at {case.output.peak_field_distance_mm:g} mm from the edges; "
        f"mean V/G {V / problem.geometry.gap:.4e} V/m")
    for note in result.notes:
        log(f"  note: {note}")
    log(f"  wrote {out / 'summary.json'}")
    return summary
