"""The pump curve's intervals carried to the ring's angular velocity by sampling.

Sources, each a relative 95 % half-width h at the drive voltage (``interval_sources``):

* the rows' grid bands (``dp0_grid_band_Pa``, ``Q0_grid_band_mL_min``) and statistical intervals of time-averaged
  rows (``dp0_ci95_Pa``, ``Q0_ci95_mL_min``) of an ehdflow pump curve or pump file, as fractions of the row's
  pressure and flow, interpolated linearly in V over the rows that carry one (held beyond them);
* the calibration factors' 95 % intervals (``scaling.Cp_ci95``, ``Cq_ci95`` of a pump file): h = the larger
  distance of an end from the factor, relative;
* above the last row with ``pump.extrapolate = 'fit'``: the 95 % interval of the fit a V² + b V at the drive
  voltage (the rows' scatter about it, from the fit's covariance s² (XᵀX)⁻¹, Student t).

Sample i multiplies the pump's pressure by Π exp(σ z) over the pressure sources and its flow (free flow and the
Δp(Q) table's flows) by the same over the flow sources, with z ~ N(0, 1) independent per source and sample and
σ = ln(1 + h)/1.96 (a log-normal factor whose 95 % range is [1/(1 + h), 1 + h]); each factor is one number for the
whole curve (fully correlated over V). Each sample is simulated like the nominal run and its steady ω
(``rom.metrics``) taken; the interval is the 2.5 and 97.5 percentiles of the samples (seeded: reproducible). The
flow sources change ω only with a flow-limited pump.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy import stats

from ehdflow.config.units import KV, MM

Z95 = 1.959963984540054
BAND_QUANTITY = {"dp0_grid_band": "pressure", "Q0_grid_band": "flow", "dp0_ci95": "pressure", "Q0_ci95": "flow"}
BAND_TEXT = {"dp0_grid_band": "grid band of Δp₀ (dp0_grid_band_Pa)", "Q0_grid_band": "grid band of Q₀ "
             "(Q0_grid_band_mL_min)", "dp0_ci95": "statistical interval of Δp₀ (dp0_ci95_Pa)",
             "Q0_ci95": "statistical interval of Q₀ (Q0_ci95_mL_min)"}


def _fit_half_width(V_kV, y, v_kV: float) -> float | None:
    """Relative 95 % half-width of the least-squares a V² + b V through (V_kV, y) at v_kV (None: < 3 rows)."""
    V, y = np.asarray(V_kV, float), np.asarray(y, float)
    if V.size < 3:
        return None
    X = np.column_stack([V ** 2, V])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    s2 = float(np.sum((y - X @ coef) ** 2) / (V.size - 2))
    x = np.array([v_kV ** 2, v_kV])
    value = float(x @ coef)
    se = math.sqrt(max(float(x @ (s2 * np.linalg.inv(X.T @ X)) @ x), 0.0))
    return stats.t.ppf(0.975, V.size - 2) * se / abs(value) if value else None


def interval_sources(params, voltage: float) -> tuple:
    """([{"name", "quantity" (pressure or flow), "relative_half_width_95", "from"}], [notes on what is absent])
    of the pump of RobotParams ``params`` at drive ``voltage`` [V] (module docstring)."""
    curve = params.pump.curve
    sources, notes = [], []
    v = abs(voltage)
    V = np.asarray(curve.voltage_V, float)
    for name, rel in getattr(curve, "bands", ()):
        rel = np.asarray(rel, float)
        ok = np.isfinite(rel) & (V > 0)
        h = float(np.interp(v, V[ok], rel[ok]))
        held = v < V[ok][0] or v > V[ok][-1]
        sources.append({"name": name, "quantity": BAND_QUANTITY[name], "relative_half_width_95": h,
                        "from": BAND_TEXT[name] + (", held at the end of the rows that carry it" if held else "")})
    scaling = getattr(curve, "scaling", None) or {}
    for name, quantity in (("Cp", "pressure"), ("Cq", "flow")):
        ci = scaling.get(f"{name}_ci95")
        if ci:
            c = float(scaling[name])
            sources.append({"name": f"{name}_ci95", "quantity": quantity,
                            "relative_half_width_95": max(ci[1] / c - 1.0, 1.0 - ci[0] / c),
                            "from": f"95 % interval of the calibration factor {name} ({ci[0]:.4g}-{ci[1]:.4g})"})
    if getattr(curve, "extrapolation", None) == "fit" and v > curve.voltage_range[1]:
        rows = V > 0
        for quantity, y in (("pressure", curve.pressure_Pa), ("flow", curve.flow_rate_m3_s)):
            h = _fit_half_width(V[rows] / KV, np.asarray(y, float)[rows], v / KV) if len(y) else None
            if h is not None:
                sources.append({"name": f"{quantity}_fit", "quantity": quantity, "relative_half_width_95": h,
                                "from": f"95 % interval of the a V² + b V fit of the {quantity} at {v / KV:g} kV"})
    if not getattr(curve, "bands", ()):
        notes.append("no grid band or statistical interval in the pump curve")
    if "calibrated_against" not in scaling:
        notes.append("no calibration-factor interval (a pump file of `ehdflow calibrate` carries them)")
    for name in ("Cp", "Cq"):
        if scaling.get(f"{name}_ci95_note"):
            notes.append(f"{name} interval {scaling[f'{name}_ci95_note']}")
    return sources, notes


def sample_factors(sources, n: int, seed: int) -> tuple:
    """(pressure factors, flow factors), arrays of ``n`` (module docstring), from ``np.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    fp, fq = np.ones(n), np.ones(n)
    for s in sources:
        sigma = math.log1p(s["relative_half_width_95"]) / Z95
        f = np.exp(sigma * rng.standard_normal(n))
        if s["quantity"] == "pressure":
            fp *= f
        else:
            fq *= f
    return fp, fq


def perturbed(params, fp: float, fq: float):
    """``params`` with the pump's pressure times ``fp`` and its flows (free flow, Δp(Q) table) times ``fq``."""
    from rom.pump import RingPumpCurve, scaled

    curve = params.pump.curve
    if isinstance(curve, RingPumpCurve):
        curve = replace(curve, scale=curve.scale * fp,
                        flow_rate_m3_s=tuple(np.asarray(curve.flow_rate_m3_s, float) * fq),
                        characteristics=tuple((v, tuple(np.asarray(q) * fq), p) for v, q, p in curve.characteristics))
    else:
        curve = scaled(curve, fp)
        if curve.flow_rate_m3_s:
            curve = replace(curve, flow_rate_m3_s=tuple(np.asarray(curve.flow_rate_m3_s, float) * fq))
    return replace(params, pump=replace(params.pump, curve=curve))


def not_estimated(why: str) -> dict:
    return {"estimated": False, "note": f"not estimated: {why}"}


def _draw(params, voltage: float, samples: int, seed: int, suggested: int):
    """(sources, absent, pressure factors, flow factors) of ``samples`` draws, or the "not estimated" record
    (no samples asked for, or a pump curve without intervals)."""
    if samples <= 0:
        return not_estimated(f"--uncertainty-samples 0 (give e.g. {suggested} to sample the pump curve's intervals)")
    sources, notes = interval_sources(params, voltage)
    if not sources:
        return {**not_estimated("the pump curve carries no intervals (" + "; ".join(notes) + ")"),
                "sources": [], "absent": notes}
    return (sources, notes, *sample_factors(sources, samples, seed))


def angular_velocity_interval(params, voltage: float, samples: int, seed: int, run, nominal: float,
                              progress=None) -> dict:
    """The steady angular velocity's 95 % interval over ``samples`` pump curves (module docstring).

    ``run(params)`` simulates one robot and returns its steady ω [rad/s] (the nominal run's drive and
    integrator); ``nominal`` [rad/s] is the nominal run's; ``progress(done, total, text)`` after each sample."""
    drawn = _draw(params, voltage, samples, seed, 30)
    if isinstance(drawn, dict):
        return drawn
    sources, notes, fp, fq = drawn
    omega = []
    for i in range(samples):
        omega.append(run(perturbed(params, float(fp[i]), float(fq[i]))))
        if progress:
            progress(i + 1, samples, "uncertainty samples")
    omega = np.array(omega)
    lo, med, hi = np.percentile(omega, [2.5, 50.0, 97.5])
    r1 = params.ring.outer_radius / MM
    return {"estimated": True, "samples": samples, "seed": seed, "nominal_rad_s": nominal,
            "angular_velocity_interval_95_rad_s": [float(lo), float(hi)], "angular_velocity_median_rad_s": float(med),
            "linear_speed_interval_95_mm_s": [float(lo) * r1, float(hi) * r1],
            "sample_range_rad_s": [float(omega.min()), float(omega.max())],
            "pressure_factor_range": [float(fp.min()), float(fp.max())],
            "flow_factor_range": [float(fq.min()), float(fq.max())], "sources": sources, "absent": notes,
            "method": "log-normal factors on the pump's pressure and flow, one per source and sample, "
                      "ω percentiles 2.5-97.5 (rom.uncertainty)"}


def sweep_intervals(params, voltage: float, samples: int, seed: int, run_sweep, nominal, progress=None) -> dict:
    """95 % intervals of a whole sweep's speeds over ``samples`` pump curves (the factors of
    ``angular_velocity_interval``, one pair per sample for every point of the sweep: the curve's error is
    one error whatever the duty). ``run_sweep(params) -> speeds`` runs the sweep; ``nominal``: the nominal
    sweep's speeds. Returns {"estimated", "lo95", "hi95" (per point), "best_index" (per sample), ...}."""
    drawn = _draw(params, voltage, samples, seed, 20)
    if isinstance(drawn, dict):
        return drawn
    sources, notes, fp, fq = drawn
    rows = []
    for i in range(samples):
        rows.append(np.asarray(run_sweep(perturbed(params, float(fp[i]), float(fq[i]))), float))
        if progress:
            progress(i + 1, samples, "uncertainty samples")
    speeds = np.array(rows)
    lo, hi = np.percentile(speeds, [2.5, 97.5], axis=0)
    return {"estimated": True, "samples": samples, "seed": seed, "lo95": lo.tolist(), "hi95": hi.tolist(),
            "best_index": np.argmax(speeds, axis=1).tolist(), "best_speed": speeds.max(axis=1).tolist(),
            "nominal": [float(x) for x in nominal], "pressure_factor_range": [float(fp.min()), float(fp.max())],
            "flow_factor_range": [float(fq.min()), float(fq.max())], "sources": sources, "absent": notes,
            "method": "log-normal factors on the pump's pressure and flow, one per source and sample for the whole "
                      "sweep, percentiles 2.5-97.5 per point (rom.uncertainty)"}
