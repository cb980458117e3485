"""Pump-curve records → the pump's Δp(Q) characteristic per voltage and its operating point on the case's load.

A pump-curve record (``ehdflow.pump.curve``) carries the characteristic of
one pair as a list of samples (``characteristic``). Here it is staged to the
pump (``[geometry] pairs`` in ``[pump] arrangement``, ideal staging), with
the empirical factors applied as in ``pump_curve.csv`` (``factored``) or not
(the model), and intersected with ``[load]``.

Columns at the file edge carry their units: ``flow_rate_*_mL_min``,
``pressure_rise_*_Pa``, ``*_power_*_W``.
"""

from __future__ import annotations

import numpy as np

from ehdflow.config.units import ML_PER_MIN, MM
from ehdflow.pump.characteristic import Characteristic, operating_point
from ehdflow.pump.load import load_from_case, side_wall_factor
from ehdflow.pump.scaling import PumpScaling


def pair_characteristic(case, rec) -> Characteristic | None:
    """The per-pair characteristic of a record in SI (m³/s, Pa, W), or None for a record without one."""
    samples = rec.get("characteristic") or []
    if len(samples) < 2:
        return None
    depth = case.geometry.depth_mm * MM
    q = [c["flow_rate_per_pair_m2_s"] * depth for c in samples]
    dp = [c["pressure_rise_per_pair_Pa"] for c in samples]
    pw = [c["electrical_power_per_pair_W"] for c in samples]
    if len(set(q)) < len(q):
        return None
    return Characteristic.from_samples(q, dp, pw, [c["flow_state"] for c in samples], rec["voltage_kV"])


def pump_characteristic(case, rec, factored: bool = False) -> Characteristic | None:
    """The pump's characteristic (ideal staging; with ``factored`` the C_p/C_q of ``pump_curve.csv``)."""
    ch = pair_characteristic(case, rec)
    if ch is None:
        return None
    s = PumpScaling.from_case(case)
    ch = ch.staged(s.pairs, s.arrangement)
    return ch.factored(s.factor("pressure"), s.factor("flow")) if factored else ch


def characteristic_rows(case, rows) -> list[dict]:
    """Rows of ``pump_characteristic.csv``: every sample of every voltage, per pair and for the pump."""
    s = PumpScaling.from_case(case)
    n_p, n_q = (s.pairs, 1) if s.arrangement == "series" else (1, s.pairs)
    out = []
    for r in rows:
        for c in r.get("characteristic") or []:
            q_pair = c["flow_rate_per_pair_mL_min"]
            dp_pair = c["pressure_rise_per_pair_Pa"]
            p_h = q_pair * ML_PER_MIN * dp_pair
            p_el = c["electrical_power_per_pair_W"]
            out.append({
                "voltage_kV": r["voltage_kV"], "state": c["branch"], "flow_state": c["flow_state"],
                "flow_rate_per_pair_mL_min": q_pair, "pressure_rise_per_pair_Pa": dp_pair,
                "flow_rate_pump_mL_min": q_pair * n_q, "pressure_rise_pump_Pa": dp_pair * n_p,
                "flow_rate_factored_mL_min": q_pair * n_q * s.factor("flow"),
                "pressure_rise_factored_Pa": dp_pair * n_p * s.factor("pressure"),
                "current_per_pair_uA": c["current_per_pair_uA"], "electrical_power_per_pair_W": p_el,
                "hydraulic_power_per_pair_W": p_h, "efficiency": p_h / p_el if p_el > 0 else float("nan"),
                # a time-averaged state: the RMS and 95 % half-width of its averaged quantity (Q for free, Δp else),
                # the half-width at the stated confidence, the status, burn-in [s], effective samples and
                # the trajectories pooled
                "average_rms": c.get("flow_rate_per_pair_mL_min_rms", c.get("pressure_rise_per_pair_Pa_rms", "")),
                "average_ci95": c.get("flow_rate_per_pair_mL_min_ci95", c.get("pressure_rise_per_pair_Pa_ci95", "")),
                "average_ci": c.get("flow_rate_per_pair_mL_min_ci", c.get("pressure_rise_per_pair_Pa_ci", "")),
                "average_confidence": c.get("average_confidence", ""),
                "average_status": c.get("average_status", ""),
                "average_burn_in_s": c.get("average_burn_in_s", ""),
                "average_effective_samples": c.get("average_effective_samples", ""),
                "average_trajectories": c.get("average_trajectories", ""),
            })
    return out


def _joined(values) -> str:
    """Several numbers in one CSV cell: ``number_text`` of each, ``; ``-separated."""
    from ehdflow.io.tables import number_text

    return "; ".join(number_text(v) for v in values)


def _listed(op) -> list[dict]:
    """The intersections of an ``OperatingPoint`` as pump_curve.json lists them (mL/min, Pa)."""
    n = len(op.intersections)
    return [{"flow_rate_mL_min": i.flow_rate / ML_PER_MIN, "pressure_Pa": i.pressure_rise, "stable": i.stable,
             "reported": k == n - 1} for k, i in enumerate(op.intersections)]


def operating_columns(case, rec) -> dict:
    """The operating point of one record on the case's load, as ``pump_curve.csv`` columns ({} without a load).

    ``operating_*_unfactored_*``, the powers and the efficiency: the model's pump (ideal staging, no factors) on
    the load; ``operating_flow_rate_mL_min`` and ``operating_pressure_Pa``: the pump of ``pump_curve.csv`` (its
    characteristic with the factors applied) on the same load. A characteristic that is not monotone can cut
    the load more than once: ``operating_points_count`` says how often (the factored pump),
    ``operating_flow_rates_mL_min``, ``operating_pressures_Pa`` and ``operating_points_stable`` list every
    intersection in one cell each (``; ``-separated, ascending in Q; the reported point is the last, the
    largest flow); ``operating_points_unfactored_count`` and the ``*_unfactored_*`` lists the same for the
    model's pump; ``operating_intersections`` and ``operating_intersections_unfactored`` (pump_curve.json
    only) hold them as lists of {flow_rate_mL_min, pressure_Pa, stable, reported}."""
    load = load_from_case(case)
    if load is None:
        return {}
    model = pump_characteristic(case, rec)
    if model is None:
        return {"operating_point_note": "no characteristic in this record"}
    op = operating_point(model, load)
    fac = operating_point(pump_characteristic(case, rec, factored=True), load)
    return {
        "operating_flow_rate_unfactored_mL_min": op.flow_rate / ML_PER_MIN,
        "operating_pressure_unfactored_Pa": op.pressure_rise,
        "operating_hydraulic_power_W": op.hydraulic_power,
        "operating_electrical_power_W": op.electrical_power,
        "operating_efficiency": op.efficiency,
        "operating_flow_fraction": op.flow_rate / model.free_flow_rate if model.free_flow_rate else float("nan"),
        "operating_flow_rate_mL_min": fac.flow_rate / ML_PER_MIN,
        "operating_pressure_Pa": fac.pressure_rise,
        "operating_points_count": len(fac.intersections),
        "operating_flow_rates_mL_min": _joined(i.flow_rate / ML_PER_MIN for i in fac.intersections),
        "operating_pressures_Pa": _joined(i.pressure_rise for i in fac.intersections),
        "operating_points_stable": "; ".join(str(i.stable).lower() for i in fac.intersections),
        "operating_points_unfactored_count": len(op.intersections),
        "operating_flow_rates_unfactored_mL_min": _joined(i.flow_rate / ML_PER_MIN for i in op.intersections),
        "operating_pressures_unfactored_Pa": _joined(i.pressure_rise for i in op.intersections),
        "operating_points_unfactored_stable": "; ".join(str(i.stable).lower() for i in op.intersections),
        "operating_intersections": _listed(fac),
        "operating_intersections_unfactored": _listed(op),
        "operating_point_note": "; ".join(op.notes),
    }


def characteristic_summary(case, rows) -> dict:
    """What ``pump_curve.json`` says about the characteristic, the staging, the side walls and the load."""
    s = PumpScaling.from_case(case)
    load = load_from_case(case)
    mono = [r["voltage_kV"] for r in rows if (ch := pair_characteristic(case, r)) is not None and not ch.monotone]
    return {
        "points_per_voltage": case.pump.characteristic_points,
        "staging": f"ideal: {s.pairs} pairs in {s.arrangement}, "
                   + ("Δp_pump(Q) = N Δp_pair(Q)" if s.arrangement == "series" else "Q_pump(Δp) = N Q_pair(Δp)")
                   + "; no inlet/outlet loss between pairs",
        "side_walls": side_wall_factor(case),
        "not_monotone_at_kV": mono,
        "load": None if load is None else load.describe(),
        "operating_points": None if load is None else [
            {"voltage_kV": r["voltage_kV"], **{k: v for k, v in r.items() if k.startswith("operating_")}}
            for r in rows],
        "files": ["pump_characteristic.csv", "pump_characteristic.png"],
    }


def load_curve_mL_min(case, q_max_mL_min: float, n: int = 100):
    """(Q [mL/min], Δp_load [Pa]) of the case's load on [0, q_max] (None without a load), for plots."""
    load = load_from_case(case)
    if load is None:
        return None
    q = np.linspace(0.0, q_max_mL_min, n)
    return q, load.pressure_drop(q * ML_PER_MIN)
