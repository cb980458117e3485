"""Studies of the ring robot: duty sweep, time response, sway, regime map, fills.

Each study writes a CSV (units in the headers), a PNG and a JSON of the full
configuration into ``out_dir`` and returns its summary numbers. Every run is
classified by ``rom.metrics.classify`` (stuck / creep / sway / roll, with the
thresholds of ``params.classifier``), and every summary carries the
thresholds, the time to 90 % of the steady speed and the first arrival at the
target speed.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from ehdflow.config.units import KV, ML, ML_PER_MIN, MM
from ehdflow.io.atomic import write_json_atomic
from ehdflow.io.figures import new_figure, outside_legend, save_figure, series_label
from ehdflow.io.tables import write_csv
from rom.dynamics import PumpFlowWarning, RingModel, simulate
from rom.measured import overlay_steady_speeds
from rom.metrics import REGIMES, thresholds_summary
from rom.metrics import classify as classify_motion
from rom.published import angular_velocity_eq17
from rom.pump_report import extrapolation_summary, pump_model_summary, response_summary
from rom.statics import static_lift, threshold_voltage


def _num(x):
    """A CSV cell: None (never reached) as nan."""
    return math.nan if x is None else x



def write_meta(path, params, study: str, options: dict, summary: dict):
    """JSON of the full effective configuration (with the pump table it was driven by), the package version,
    the input hash and the study's summary numbers."""
    from ehdflow.io.metadata import with_metadata

    curve = params.pump.curve
    config = {"params_SI": params.as_dict(), "source": params.source, "options": options,
              "pump_curve": {"source": curve.source, "voltage_V": list(curve.voltage_V),
                             "pressure_Pa": list(curve.pressure_Pa), "flow_rate_m3_s": list(curve.flow_rate_m3_s),
                             "polynomial": curve.polynomial}}
    return write_json_atomic(path, with_metadata({"study": study, "options": options, "summary": summary,
                                                  "params_SI": params.as_dict(), "source": params.source},
                                                 config, tool=f"ehdflow ring {study}"))


def pump_flow_summary(params, res, voltage) -> dict:
    """The slug's largest relative flow while on against the pump's free flow Q0(V) (None where unknown)."""
    ratio = getattr(res, "flow_ratio", None)
    curve = params.pump.curve
    try:
        q0 = curve.flow_rate(voltage) / ML_PER_MIN if curve.flow_rate_m3_s else None
    except Exception:  # noqa: BLE001 - outside the range or no flow column
        q0 = None
    return {"pump_free_flow_mL_min": q0, "relative_flow_over_pump_free_flow": ratio,
            "pump_flow_exceeded": None if ratio is None else bool(ratio > 1.0 + 1e-6),
            "pump_flow_limited": bool(getattr(curve, "flow_limited", False))}


def pump_summary(params) -> dict:
    """What drives the ring, for every study's summary (``"pump"``): the pump model and why (``model``,
    ``characteristic``, ``reason``, ``curve``), the pump's response and where it comes from, and the curve's use
    beyond its last row (``extrapolation``; ``rom.pump_report``)."""
    return {**pump_model_summary(params), **response_summary(params),
            "extrapolation": extrapolation_summary(params.pump.curve)}


def _run(params, voltage, frequency, duty, duration, model=None):
    """One simulation; its PumpFlowWarning is held back (``warn_flow`` gives one per study)."""
    model = RingModel.from_params(params) if model is None else model
    s = params.simulation
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PumpFlowWarning)
        return simulate(model, voltage, frequency, duty, duration, rtol=s.rtol, atol=s.atol, method="auto",
                        output_rate=s.output_rate, drive=params.with_drive(
                            voltage=voltage, frequency=frequency, duty=duty).drive)


def warn_flow(study: str, runs) -> None:
    """One PumpFlowWarning for a study whose runs ``[(voltage [V], flow ratio or None), ...]`` exceed the pump's
    free flow (``SimulationResult.flow_ratio``)."""
    bad = [(q, v) for v, q in runs if q is not None and q > 1 + 1e-6]
    if bad:
        ratio, v = max(bad)
        warnings.warn(f"ring {study}: the slug's relative flow exceeds the pump's free flow Q0 in {len(bad)} of "
                      f"{len(runs)} runs, up to {ratio:.3g} x Q0 (at {v / KV:g} kV); the pump cannot pass it "
                      "(see relative_flow_over_pump_free_flow in the summary)", PumpFlowWarning, stacklevel=3)


def classify(result, params):
    """rom.metrics.Motion of a run under the thresholds of ``params.classifier``."""
    return classify_motion(result, params.classifier)


def period_mean(t, x, frequency):
    """Trailing average of x over one drive period (shorter at the start)."""
    n = max(1, int(round(1.0 / (frequency * (t[1] - t[0])))))
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(1, len(x) + 1)
    lo = np.maximum(i - n, 0)
    return (c[i] - c[lo]) / (i - lo)


def duty_sweep(params, out_dir, voltage=4.5e3, frequency=5.0, duties=None, duration=15.0, progress=None,
               uncertainty_samples=0, seed=0):
    """Mean angular velocity vs duty (Fig. 9a), beside the published eq. 17.

    ``progress(done, total, text)`` is called after each duty (``ehdflow.io.progress``).
    ``uncertainty_samples``, ``seed``: the pump curve's intervals sampled into a 95 % band of the speed at
    every duty and an interval of the best duty and its speed (``rom.uncertainty.sweep_intervals``; 0: not
    estimated).
    """
    duties = np.linspace(0.05, 0.95, 19) if duties is None else np.asarray(duties)
    model = RingModel.from_params(params)
    speeds, regimes, sways, eq17, motions = [], [], [], [], []
    r, g = params.ring, params.simulation.gravity
    flows = []
    for d in duties:
        res = _run(params, voltage, frequency, float(d), duration, model)
        flows.append((voltage, res.flow_ratio))
        mo = classify(res, params)
        motions.append(mo)
        speeds.append(mo.net_speed), regimes.append(mo.regime), sways.append(mo.sway)
        eq17.append(angular_velocity_eq17(d, 1.0 / frequency, r.inertia, r.mass,
                                          params.liquid_mass, g, r.outer_radius, r.inner_radius,
                                          r.rolling_resistance, params.channel.area,
                                          voltage / KV))
        if progress:
            progress(len(speeds), len(duties), f"duties, {d * 100:g} %")
    from rom.uncertainty import sweep_intervals

    def sweep_speeds(pp):
        m = RingModel.from_params(pp)
        return [classify(_run(pp, voltage, frequency, float(d), duration, m), pp).net_speed for d in duties]

    band = sweep_intervals(params, voltage, uncertainty_samples, seed, sweep_speeds, speeds,
                           progress=(lambda i, n, t: progress(len(duties) + i, len(duties) + n, t)) if progress
                           else None)
    out = Path(out_dir)
    columns = {"duty": duties, "angular_velocity_rad_s": speeds}
    if band["estimated"]:
        columns.update({"angular_velocity_lo95_rad_s": band["lo95"], "angular_velocity_hi95_rad_s": band["hi95"]})
    columns.update({"regime": regimes, "sway_peak_to_peak_rad": sways,
                    "time_to_90pct_s": [_num(m.time_to_90pct) for m in motions],
                    "time_to_target_s": [_num(m.time_to_target) for m in motions],
                    "published_eq17_rad_s": eq17})
    write_csv(out / "duty_sweep.csv", columns)
    fig, ax = new_figure()
    if band["estimated"]:
        ax.fill_between(duties * 100, band["lo95"], band["hi95"], color="C0", alpha=0.2,
                        label=f"95 % band, pump curve's intervals ({band['samples']} samples)")
    ax.plot(duties * 100, speeds, "o-", label="corrected 2-DOF model")
    ax.plot(duties * 100, eq17, "s--", label="paper eq. 17 (repaired)")
    ax.axvline(70, color="grey", ls=":", label="paper's optimum (70 %)")
    overlay_steady_speeds(ax, voltage, frequency)   # data/paper_ring_results.csv at this drive
    ax.set(xlabel="duty [%]", ylabel="mean angular velocity [rad/s]",
           title=f"{voltage / KV:g} kV, {frequency:g} Hz")
    outside_legend(ax)
    save_figure(fig, out / "duty_sweep.png", bbox_inches="tight")
    k = int(np.argmax(speeds))
    best = speeds[k]
    summary = {"best_duty": float(duties[k]), "best_angular_velocity_rad_s": float(best),
               "angular_velocity_at_70pct_rad_s": float(np.interp(0.7, duties, speeds)),
               "fall_after_peak_fraction": float((best - speeds[-1]) / best) if best > 0 else 0.0,
               "time_to_90pct_s": motions[k].time_to_90pct, "time_to_target_s": motions[k].time_to_target,
               "classifier": thresholds_summary(params.classifier), "pump": pump_summary(params),
               "points": [{"duty": float(d), **m.summary()} for d, m in zip(duties, motions)]}
    if band["estimated"]:
        best_duties = duties[np.asarray(band["best_index"])]
        summary["uncertainty"] = {**{k: v for k, v in band.items() if k not in ("best_index", "best_speed")},
                                  "best_duty_interval_95": np.percentile(best_duties, [2.5, 97.5]).tolist(),
                                  "best_angular_velocity_interval_95_rad_s":
                                      np.percentile(band["best_speed"], [2.5, 97.5]).tolist()}
    else:
        summary["uncertainty"] = band
    warn_flow("duty-sweep", flows)
    write_meta(out / "duty_sweep.json", params, "duty-sweep",
               {"voltage_V": voltage, "frequency_Hz": frequency, "duration_s": duration},
               summary)
    return summary


def time_response(params, out_dir, voltage=4.5e3, frequency=5.0, duty=0.7, duration=20.0,
                  name="time_response", animate_fps=None, uncertainty_samples=0, seed=0, progress=None):
    """Angular velocity vs time (Fig. 9c) or the sway at 50 % duty (Fig. 9b), with linear speed, distance and cost
    of transport (``rom.motion``).

    ``animate_fps``: also write ``<name>.gif`` at this many frames per simulated second (``rom.animation``);
    ``uncertainty_samples``, ``seed``: the pump curve's intervals sampled into an ω interval
    (``rom.uncertainty``; 0: not estimated); ``progress(done, total, text)`` after the run and each sample."""
    from rom.motion import motion_columns, motion_summary
    from rom.uncertainty import angular_velocity_interval

    res = _run(params, voltage, frequency, duty, duration)
    if progress:
        progress(1, 1 + max(uncertainty_samples, 0), "nominal run")
    warn_flow(name, [(voltage, res.flow_ratio)])
    mo = classify(res, params)
    reg = mo.regime
    t = res.t[:-1]
    w_avg = period_mean(t, res.omega[:-1], frequency)
    out = Path(out_dir)
    write_csv(out / f"{name}.csv", {
        "time_s": t, "ring_angle_rad": res.theta[:-1], "angular_velocity_rad_s": res.omega[:-1],
        "period_mean_angular_velocity_rad_s": w_avg, "slug_angle_rad": res.psi[:-1],
        "pump_pressure_Pa": res.pressure[:-1], "voltage_kV": res.voltage[:-1] / KV, **motion_columns(params, res)})
    fig, axes = new_figure(3, 1, sharex=True, figsize=(7, 7))
    axes[0].plot(t, res.omega[:-1], lw=0.6, label="instantaneous")
    axes[0].plot(t, w_avg, lw=2, label="period mean")
    axes[0].set_ylabel("angular velocity [rad/s]")
    outside_legend(axes[0])
    axes[1].plot(t, np.degrees(res.psi[:-1]))
    axes[1].set_ylabel("slug angle [deg]")
    axes[2].plot(t, np.degrees(res.theta[:-1]))
    axes[2].set(ylabel="ring angle [deg]", xlabel="time [s]")
    axes[0].set_title(f"{voltage / KV:g} kV, {frequency:g} Hz, duty {duty * 100:g} %: {reg}")
    save_figure(fig, out / f"{name}.png", bbox_inches="tight")
    summary = {**mo.summary(),
               "slug_angle_peak_to_peak_deg": float(np.degrees(np.ptp(res.psi[len(t) // 2:]))),
               "mode_switches": res.switches, "classifier": thresholds_summary(params.classifier),
               **pump_flow_summary(params, res, voltage), "pump": pump_summary(params),
               **motion_summary(params, res, mo)}

    def sample(p):
        return classify(_run(p, voltage, frequency, duty, duration), p).net_speed

    step = (lambda i, n, text: progress(1 + i, 1 + n, text)) if progress else None
    summary["uncertainty"] = angular_velocity_interval(params, voltage, uncertainty_samples, seed, sample,
                                                       mo.net_speed, step)
    if animate_fps:
        from rom.animation import animation_summary, write_animation

        path, frames = write_animation(out / f"{name}.gif", params, res, animate_fps,
                                       title=f"{voltage / KV:g} kV, {frequency:g} Hz, duty {duty * 100:g} %")
        summary["animation"] = animation_summary(path, frames)
    write_meta(out / f"{name}.json", params, name,
               {"voltage_V": voltage, "frequency_Hz": frequency, "duty": duty,
                "duration_s": duration}, summary)
    return summary


def sway(params, out_dir, voltage=4.5e3, frequency=5.0, duty=0.5, duration=10.0):
    """The 50 % duty case of Fig. 9b."""
    return time_response(params, out_dir, voltage, frequency, duty, duration, name="sway")


def regime_map(params, out_dir, voltages=None, duties=None, frequency=5.0, duration=6.0, progress=None):
    """Oscillate / roll / stuck over voltage and duty; ``progress(done, total, text)`` after each simulation."""
    voltages = np.linspace(2e3, 6e3, 9) if voltages is None else np.asarray(voltages)
    duties = np.linspace(0.1, 0.9, 9) if duties is None else np.asarray(duties)
    model = RingModel.from_params(params)
    rows = {"voltage_kV": [], "duty": [], "regime": [], "angular_velocity_rad_s": [],
            "sway_peak_to_peak_rad": [], "time_to_90pct_s": [], "time_to_target_s": []}
    code = {name: i for i, name in enumerate(REGIMES)}
    grid = np.zeros((len(voltages), len(duties)))
    flows = []
    for i, v in enumerate(voltages):
        for j, d in enumerate(duties):
            res = _run(params, float(v), frequency, float(d), duration, model)
            flows.append((float(v), res.flow_ratio))
            mo = classify(res, params)
            for k, x in zip(rows, (v / KV, d, mo.regime, mo.net_speed, mo.sway, _num(mo.time_to_90pct),
                                   _num(mo.time_to_target))):
                rows[k].append(x)
            grid[i, j] = code[mo.regime]
            if progress:
                progress(i * len(duties) + j + 1, grid.size, f"simulations, {v / KV:g} kV, duty {d * 100:g} %")
    out = Path(out_dir)
    write_csv(out / "regime_map.csv", rows)
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    palette = ["#7f7f7f", "#ff7f0e", "#9467bd", "#2ca02c", "#1f77b4", "#d62728"]  # one colour per regime
    colours = [palette[i % len(palette)] for i in range(len(code))]
    fig, ax = new_figure()
    ax.pcolormesh(duties * 100, voltages / KV, grid, shading="nearest", cmap=ListedColormap(colours),
                  vmin=-0.5, vmax=len(code) - 0.5)
    handles = [Patch(color=c, label=k) for k, c in zip(code, colours)]  # a categorical legend, not a colour bar
    ax.legend(handles=handles, title="regime", loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax.set(xlabel="duty [%]", ylabel="voltage [kV]", title=f"regimes at {frequency:g} Hz")
    ax.grid(False)
    save_figure(fig, out / "regime_map.png", bbox_inches="tight")
    summary = {k: int(np.sum(grid == c)) for k, c in code.items()}
    summary["classifier"] = thresholds_summary(params.classifier)
    summary["pump"] = pump_summary(params)
    warn_flow("regime-map", flows)
    write_meta(out / "regime_map.json", params, "regime-map",
               {"frequency_Hz": frequency, "duration_s": duration}, summary)
    return summary


def fill_configurations(params) -> dict:
    """The shipped electrodes both ways, and a larger ring where slugs stay short."""
    arc = replace(params.electrodes, layout="arc")
    big = replace(params.ring, inner_radius=0.025, outer_radius=0.029)
    return {"uniform": replace(params, electrodes=replace(params.electrodes, layout="uniform")),
            "arc": replace(params, electrodes=arc),
            "arc_R2_25mm": replace(params, electrodes=arc, ring=big)}


#: the lift-vs-voltage panel of the fill sweep spans 0 to this voltage [V] (Fig. 7 of the paper) ...
LIFT_PANEL_MAX_V = 5e3
#: ... in this many voltages
LIFT_PANEL_POINTS = 26


def lift_panel_range(params, voltage: float) -> dict:
    """The voltages [V] of the fill sweep's lift-vs-voltage panel and why: 0 to Fig. 7's 5 kV, cut at the last
    row of a pump curve that may not be extrapolated (``pump.extrapolate = 'none'``), and never below the
    sweep's own ``voltage`` [V] (which has been checked against the curve already).

    Returns ``{"voltages_V": array, "voltage_range_kV": [0, top], "range_from": text}``.
    """
    curve = params.pump.curve
    top, why = LIFT_PANEL_MAX_V, f"0-{LIFT_PANEL_MAX_V / KV:g} kV (Fig. 7)"
    if getattr(curve, "extrapolation", "constant") == "none" and hasattr(curve, "voltage_range"):
        last = curve.voltage_range[1]
        if last < top:
            top, why = last, f"the pump curve's range 0-{last / KV:g} kV (no extrapolation; Fig. 7 spans 0-5 kV)"
    if abs(voltage) > top:
        top, why = abs(voltage), f"0 to the sweep's voltage {abs(voltage) / KV:g} kV"
    return {"voltages_V": np.linspace(0.0, top, LIFT_PANEL_POINTS), "voltage_range_kV": [0.0, top / KV],
            "range_from": why}


def fill_sweep(params, out_dir, volumes_mL=None, voltage=5e3, curve_volumes_mL=(0.9, 1.2, 1.5), progress=None):
    """Static lift of the slug's centre of mass vs fill volume (Fig. 7) at ``voltage`` [V], and the lift vs voltage
    of ``curve_volumes_mL`` over ``lift_panel_range`` (reported in the summary as ``lift_vs_voltage``);
    ``progress(done, total, text)`` after each configuration."""
    volumes = np.linspace(0.3, 1.6, 27) if volumes_mL is None else np.asarray(volumes_mL)
    configs = fill_configurations(params)
    cols = {"volume_mL": volumes}
    summary = {}
    for name, p in configs.items():
        lifts, pairs = [], []
        for v in volumes:
            s = static_lift(p.with_volume(v * ML), voltage)
            lifts.append(s.lift_height / MM), pairs.append(s.wetted_pairs)
        cols[f"lift_{name}_mm"] = lifts
        cols[f"wetted_pairs_{name}"] = pairs
        k = int(np.nanargmax(lifts))
        summary[name] = {"best_volume_mL": float(volumes[k]), "best_lift_mm": float(lifts[k]),
                         "threshold_voltage_kV_at_0.4mL":
                             threshold_voltage(p.with_volume(0.4 * ML)) / KV}
        if progress:
            progress(len(summary), len(configs), f"configurations, {name}")
    out = Path(out_dir)
    write_csv(out / "fill_sweep.csv", cols)
    panel = lift_panel_range(params, voltage)
    vs = panel["voltages_V"]
    curve_cols = {"voltage_kV": vs / KV}
    fig, axes = new_figure(1, 2, figsize=(11, 4))
    for name in configs:
        axes[0].plot(volumes, cols[f"lift_{name}_mm"], "o-", ms=3, label=series_label(name))
    axes[0].set(xlabel="fill volume [mL]", ylabel=f"CoM lift at {voltage / KV:g} kV [mm]")
    outside_legend(axes[0])
    for vol in curve_volumes_mL:
        for name, p in configs.items():
            lift = [static_lift(p.with_volume(vol * ML), v).lift_height / MM for v in vs]
            curve_cols[f"lift_{name}_{vol:g}mL_mm"] = lift
            if name == "arc_R2_25mm":
                axes[1].plot(vs / KV, lift, label=f"{vol:g} mL ({series_label(name)})")
    axes[1].set(xlabel="voltage [kV]", ylabel="CoM lift [mm]", title=f"range: {panel['range_from']}")
    outside_legend(axes[1])
    write_csv(out / "fill_lift_vs_voltage.csv", curve_cols)
    save_figure(fig, out / "fill_sweep.png", bbox_inches="tight")
    summary["lift_vs_voltage"] = {"voltage_range_kV": panel["voltage_range_kV"], "range_from": panel["range_from"],
                                  "volumes_mL": [float(v) for v in curve_volumes_mL]}
    summary["pump"] = pump_summary(params)
    write_meta(out / "fill_sweep.json", params, "fill-sweep", {"voltage_V": voltage}, summary)
    return summary
