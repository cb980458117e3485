"""Design optimisation of the ring robot (``ehdflow ring optimise``) and the dynamic frequency sweep.

``maximise(objective, bounds)`` is the optimiser: SciPy's ``differential_evolution`` (seeded, Sobol start,
no polish) over the box, then a bounded Nelder–Mead polish from its best point; a fixed variable (lo = hi)
is held out of both. ``design_objective`` makes the objective of a robot: the steady mean speed [rad/s] (the
classifier's net speed over the last window of a run, ``rom.metrics``) of the design x = (fill volume [mL],
duty, frequency [Hz], voltage [kV]), or that speed per watt, with the drive power P = V I(V) D from a pump
curve's current.

The search box is cut to what the robot may take: the drive circuit's limits (``drive.max_frequency_Hz``,
20 Hz, and the voltage it was shown at, ``drive.max_frequency_voltage_kV``, 5.2 kV), a pump curve's last row
when it may not be extrapolated, a fill below the full ring, and, with a pump curve that carries
``breakdown_margin``, the voltages whose margin is at least the required one (``design_bounds``).

``neighbourhood_check`` samples a small grid about an optimum (a direct sweep): no grid point may beat it
by more than a tolerance. ``frequency_sweep`` is the mean speed against the drive frequency beside the
slug's linearised natural frequency (``natural_frequency``).
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ehdflow.config.units import KV, ML
from ehdflow.errors import CaseError

#: the design variables, in order: (name, file unit, SI per file unit)
VARIABLES = (("volume_mL", "mL", ML), ("duty", "", 1.0), ("frequency_Hz", "Hz", 1.0), ("voltage_kV", "kV", KV))
GOALS = ("speed", "speed_per_watt")
#: default search box in file units (cut to the robot's limits by ``design_bounds``)
DEFAULT_BOUNDS = {"volume_mL": (0.2, 1.6), "duty": (0.05, 0.95), "frequency_Hz": (1.0, 20.0),
                  "voltage_kV": (2.0, 5.2)}
#: a fill must leave this fraction of the channel empty (a full ring has no slug ends to lift)
MAX_FILL_FRACTION = 0.95


@dataclass
class Optimum:
    """The best point found: x (the variables' values), its objective value, the evaluations and the history."""

    x: np.ndarray
    value: float
    evaluations: int
    history: list = field(default_factory=list)   # [(x, value)] of every distinct evaluation
    polished: bool = False
    message: str = ""


def maximise(objective, bounds, seed: int = 1, popsize: int = 8, generations: int = 20, tol: float = 1e-3,
             polish: bool = True, polish_evaluations: int = 60, progress=None) -> Optimum:
    """Maximise ``objective(x)`` over the box ``bounds`` [(lo, hi), ...] (module docstring).

    A variable with lo == hi is fixed. ``popsize`` is the population per free variable, ``generations`` the
    most differential-evolution generations; ``progress(done, total, text)`` after each evaluation. Every
    distinct point is evaluated once (a cache).
    """
    from scipy.optimize import differential_evolution, minimize

    bounds = [(float(lo), float(hi)) for lo, hi in bounds]
    for k, (lo, hi) in enumerate(bounds):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise CaseError(f"bounds[{k}]", [lo, hi], "two finite numbers, lo <= hi")
    free = [k for k, (lo, hi) in enumerate(bounds) if hi > lo]
    fixed = np.array([lo for lo, _ in bounds])
    cache, history = {}, []
    total = (generations + 1) * popsize * max(1, len(free)) + (polish_evaluations if polish else 0)

    def full(z):
        x = fixed.copy()
        x[free] = np.clip(z, [bounds[k][0] for k in free], [bounds[k][1] for k in free])
        return x

    def value(x):
        key = tuple(np.round(x, 12))
        if key not in cache:
            v = float(objective(x))
            cache[key] = v if math.isfinite(v) else -math.inf
            history.append((x.copy(), cache[key]))
            if progress:
                progress(min(len(cache), total), total, "evaluations")
        return cache[key]

    if not free:
        x = fixed.copy()
        return Optimum(x, value(x), len(cache), history, False, "every variable fixed")
    z_bounds = [bounds[k] for k in free]
    de = differential_evolution(lambda z: -value(full(z)), z_bounds, seed=seed, popsize=popsize,
                                maxiter=generations, tol=tol, polish=False, init="sobol", updating="immediate")
    z_best, v_best, msg = np.asarray(de.x, dtype=float), -float(de.fun), str(de.message)
    polished = False
    if polish:
        span = np.array([hi - lo for lo, hi in z_bounds])
        simplex = [z_best] + [np.clip(z_best + np.eye(len(free))[i] * 0.05 * span * (1 if z_best[i] <
                                      (z_bounds[i][0] + z_bounds[i][1]) / 2 else -1),
                                      [b[0] for b in z_bounds], [b[1] for b in z_bounds]) for i in range(len(free))]
        nm = minimize(lambda z: -value(full(z)), z_best, method="Nelder-Mead", bounds=z_bounds,
                      options={"maxfev": polish_evaluations, "initial_simplex": np.array(simplex),
                               "xatol": 1e-4, "fatol": 1e-6})
        if -float(nm.fun) > v_best:
            z_best, v_best, polished = np.asarray(nm.x, dtype=float), -float(nm.fun), True
    return Optimum(full(z_best), v_best, len(cache), history, polished, msg)


def natural_frequency(model) -> float:
    """Linearised natural frequency [Hz] of the slug against the rolling ring about psi = 0:
    ω² = m2 g r I/(I b − a²), I = J1 + m1 R1² + m2 R1² (``rom.dynamics.RingModel``'s a, b)."""
    i = model.ring_inertia_contact + model.slug_mass * model.outer_radius ** 2
    k = model.slug_mass * model.gravity * model.com_radius
    return math.sqrt(k * i / (i * model.b - model.a ** 2)) / (2 * math.pi)


# ---------------------------------------------------------------- the robot's objective


@dataclass(frozen=True)
class PowerCurve:
    """Drive current and breakdown margin against voltage, from a pump-curve CSV (SI: V, A)."""

    voltage: tuple
    current: tuple
    margin: tuple = ()
    source: str = ""
    current_from: str = ""

    def current_at(self, v: float) -> float:
        return float(np.interp(abs(v), self.voltage, self.current))

    def power(self, v: float, duty: float) -> float:
        """P = V I(V) D [W]."""
        return abs(v) * self.current_at(v) * duty


def load_power_curve(path, robot_pairs: int, key: str = "--power-curve") -> PowerCurve:
    """PowerCurve of a pump-curve CSV: ``voltage_kV`` and ``current_per_pair_uA`` (times the robot's
    ``robot_pairs``) or ``current_uA`` (as given), and ``breakdown_margin`` where present."""
    from ehdflow.pump.table import read_table

    path = Path(path)
    if not path.is_file():
        raise CaseError(key, str(path), "an existing pump-curve CSV (voltage_kV, current_uA or current_per_pair_uA)")
    t = read_table(path, key, ("voltage_kV",), optional=("current_uA", "current_per_pair_uA", "breakdown_margin"))
    if "current_per_pair_uA" in t:
        current, how = t["current_per_pair_uA"] * 1e-6 * robot_pairs, \
            f"current_per_pair_uA x the robot's {robot_pairs} pairs"
    elif "current_uA" in t:
        current, how = t["current_uA"] * 1e-6, "current_uA as given"
    else:
        raise CaseError(key, str(path), "a pump-curve CSV with a current_uA or current_per_pair_uA column")
    v = t["voltage_kV"] * KV
    order = np.argsort(v)
    margin = tuple(t["breakdown_margin"][order]) if "breakdown_margin" in t else ()
    return PowerCurve(tuple(v[order]), tuple(np.abs(current[order])), margin, str(path), how)


def margin_voltage_limit(curve: PowerCurve, required: float) -> float | None:
    """The largest voltage [V] up to which the curve's breakdown margin stays >= ``required`` (linear between
    rows); None without a margin column."""
    if not curve.margin:
        return None
    v, m = np.asarray(curve.voltage), np.asarray(curve.margin)
    if m[0] < required:
        return 0.0
    bad = np.nonzero(m < required)[0]
    if not bad.size:
        return float(v[-1])
    k = int(bad[0])
    return float(v[k - 1] + (required - m[k - 1]) / (m[k] - m[k - 1]) * (v[k] - v[k - 1]))


def design_bounds(params, bounds: dict | None = None, power_curve: PowerCurve | None = None,
                  min_margin: float = 1.2) -> tuple:
    """([(lo, hi)] in file units per ``VARIABLES``, {variable: why its upper bound}) for the robot ``params``:
    ``bounds`` (file units) over ``DEFAULT_BOUNDS``, checked against the circuit limits, the pump curve's range,
    the full ring and the breakdown margin (module docstring). A bound the user set beyond a limit is a
    CaseError naming the option and the limit; a default bound is cut to it."""
    from rom.slug import slug_geometry

    given = dict(bounds or {})
    unknown = [k for k in given if k not in DEFAULT_BOUNDS]
    if unknown:
        raise CaseError("bounds", unknown[0], "one of " + ", ".join(DEFAULT_BOUNDS))
    box = {**DEFAULT_BOUNDS, **given}
    why = {}
    d = params.drive
    full_mL = params.channel.area * 2 * math.pi * params.ring.inner_radius / ML
    v_cap = [(d.max_frequency_voltage / KV, f"the drive circuit's limit drive.max_frequency_voltage_kV = "
                                           f"{d.max_frequency_voltage / KV:g}"),
             (d.max_voltage / KV, f"drive.max_voltage_kV = {d.max_voltage / KV:g}")]
    curve = params.pump.curve
    if getattr(curve, "extrapolation", "constant") == "none" and hasattr(curve, "voltage_range"):
        v_cap.append((curve.voltage_range[1] / KV, f"the pump curve's last row ({curve.source})"))
    if power_curve is not None:
        vm = margin_voltage_limit(power_curve, min_margin)
        if vm is not None:
            v_cap.append((vm / KV, f"breakdown margin >= {min_margin:g} ({power_curve.source})"))
        v_cap.append((max(power_curve.voltage) / KV, f"the power curve's last row ({power_curve.source})"))
    caps = {"volume_mL": [(MAX_FILL_FRACTION * full_mL, f"{MAX_FILL_FRACTION:g} of the full ring ({full_mL:.3g} mL)")],
            "duty": [(1.0, "duty 1")],
            "frequency_Hz": [(d.max_frequency, f"the drive circuit's limit drive.max_frequency_Hz = "
                                               f"{d.max_frequency:g}")],
            "voltage_kV": v_cap}
    out = []
    for name, _, _ in VARIABLES:
        lo, hi = (float(x) for x in box[name])
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
            raise CaseError(f"--{name.replace('_', '-')}", [lo, hi], "two finite numbers 0 < LO <= HI")
        cap, reason = min(caps[name])
        why[name] = ("as given" if name in given else "default") + (f", at {reason}" if abs(hi - cap) <= 1e-9 * cap
                                                                   else "")
        if hi > cap * (1 + 1e-12):
            if name in given:
                raise CaseError(f"--{name.replace('_', '-')}", [lo, hi], f"HI at most {cap:g} ({reason})")
            hi, why[name] = cap, f"cut to {reason}"
        if lo > hi:
            raise CaseError(f"--{name.replace('_', '-')}", [lo, hi], f"LO at most {hi:g} ({reason})")
        out.append((lo, hi))
    slug_geometry(params.with_volume(out[0][1] * ML))   # a CaseError if even this fill does not fit
    return out, why


def design_point(x) -> dict:
    """{variable: value} in file units of a design x."""
    return {name: float(v) for (name, _, _), v in zip(VARIABLES, x)}


def evaluate_design(params, x, duration: float = 10.0, goal: str = "speed", power_curve=None,
                    rtol: float = 1e-6, method: str = "auto") -> dict:
    """The steady mean speed [rad/s] (and the power [W], speed per watt) of the design x (file units)."""
    from rom.drive import DriveLimitWarning
    from rom.dynamics import PumpFlowWarning, RingModel, simulate
    from rom.metrics import classify

    vol, duty, freq, v_kV = (float(a) for a in x)
    p = params.with_volume(vol * ML).with_drive(voltage=v_kV * KV, frequency=freq, duty=duty)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PumpFlowWarning)
        warnings.simplefilter("ignore", DriveLimitWarning)
        res = simulate(RingModel.from_params(p), v_kV * KV, freq, duty, duration, rtol=rtol,
                       atol=min(1e-10, rtol * 1e-4), output_rate=max(100.0, 20 * freq), method=method)
    mo = classify(res, params.classifier)
    out = {"mean_angular_velocity_rad_s": mo.net_speed, "regime": mo.regime}
    if power_curve is not None:
        watts = power_curve.power(v_kV * KV, duty)
        out["power_W"] = watts
        out["speed_per_watt_rad_s_W"] = mo.net_speed / watts if watts > 0 else math.nan
    out["objective"] = out["speed_per_watt_rad_s_W"] if goal == "speed_per_watt" else mo.net_speed
    return out


def design_objective(params, duration: float = 10.0, goal: str = "speed", power_curve=None, rtol: float = 1e-6):
    """objective(x) of ``maximise``: ``evaluate_design``'s objective (module docstring)."""
    if goal not in GOALS:
        raise CaseError("--goal", goal, "one of " + ", ".join(GOALS))
    if goal == "speed_per_watt" and power_curve is None:
        raise CaseError("--goal", goal, "speed (or give --power-curve: a pump curve with its current)")

    def objective(x):
        return evaluate_design(params, x, duration, goal, power_curve, rtol)["objective"]

    return objective


def neighbourhood_check(objective, x, bounds, value: float, steps, tolerance: float, points: int = 3) -> dict:
    """A direct sweep about the optimum x: ``points`` values per free variable over x ± step (cut to the
    bounds). ``ok`` when no grid point beats ``value`` by more than ``tolerance``."""
    axes = []
    for xi, (lo, hi), s in zip(x, bounds, steps):
        if hi <= lo:
            axes.append([xi])
            continue
        axes.append(sorted({float(np.clip(xi + s * k, lo, hi)) for k in np.linspace(-1, 1, points)}))
    best, best_x, n = -math.inf, None, 0
    for pt in itertools.product(*axes):
        v = objective(np.array(pt))
        n += 1
        if v > best:
            best, best_x = v, np.array(pt)
    return {"grid_points": n, "best_grid_value": best, "best_grid_x": None if best_x is None else list(best_x),
            "optimum_value": value, "tolerance": tolerance, "ok": bool(best <= value + tolerance),
            "axes": [list(a) for a in axes]}


# ---------------------------------------------------------------- outputs


def optimise_design(params, out_dir, bounds=None, goal: str = "speed", duration: float = 10.0, power_curve=None,
                    min_margin: float = 1.2, seed: int = 1, popsize: int = 6, generations: int = 12,
                    check: bool = True, rtol: float = 1e-6, progress=None) -> dict:
    """Maximise the robot's objective over the design box and write optimise.json / optimise.csv (every
    evaluation) / optimise.png (module docstring)."""
    from ehdflow.io.figures import new_figure, outside_legend, save_figure
    from ehdflow.io.tables import write_csv
    from rom.studies import pump_summary, write_meta

    t0 = time.perf_counter()
    box, why = design_bounds(params, bounds, power_curve, min_margin)
    objective = design_objective(params, duration, goal, power_curve, rtol)
    opt = maximise(objective, box, seed=seed, popsize=popsize, generations=generations, progress=progress)
    best = evaluate_design(params, opt.x, duration, goal, power_curve, rtol)
    summary = {"goal": goal, "optimum": design_point(opt.x), "objective": opt.value,
               "objective_unit": "rad/s/W" if goal == "speed_per_watt" else "rad/s", **best,
               "bounds": {name: list(b) for (name, _, _), b in zip(VARIABLES, box)}, "bounds_why": why,
               "evaluations": opt.evaluations, "polished": opt.polished, "optimiser": opt.message,
               "at_bound": {name: ("lower" if abs(v - lo) <= 1e-6 * max(1, abs(lo)) else
                                   "upper" if abs(v - hi) <= 1e-6 * max(1, abs(hi)) else None)
                            for (name, _, _), v, (lo, hi) in zip(VARIABLES, opt.x, box)}}
    if power_curve is not None:
        summary["power_curve"] = {"source": power_curve.source, "current": power_curve.current_from,
                                  "power": "P = V I(V) D", "min_breakdown_margin": min_margin}
    if check:
        steps = [0.05 * (hi - lo) for lo, hi in box]
        tol = 0.01 * abs(opt.value) + 1e-6
        summary["neighbourhood_check"] = neighbourhood_check(objective, opt.x, box, opt.value, steps, tol)
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["pump"] = pump_summary(params)
    out = Path(out_dir)
    xs = np.array([h[0] for h in opt.history])
    cols = {name: xs[:, k] for k, (name, _, _) in enumerate(VARIABLES)}
    cols["objective"] = [h[1] for h in opt.history]
    write_csv(out / "optimise.csv", cols)
    fig, axes = new_figure(1, 4, figsize=(12, 3), sharey=True)
    for k, (name, unit, _) in enumerate(VARIABLES):
        axes[k].plot(xs[:, k], cols["objective"], ".", ms=3, alpha=0.5, label="evaluations")
        axes[k].plot([opt.x[k]], [opt.value], "r*", ms=10, label="optimum")
        axes[k].set(xlabel=f"{name.split('_')[0]} [{unit}]" if unit else name)
    axes[0].set_ylabel(summary["objective_unit"])
    outside_legend(axes[-1])
    save_figure(fig, out / "optimise.png", bbox_inches="tight")
    write_meta(out / "optimise.json", params, "optimise",
               {"goal": goal, "duration_s": duration, "bounds": {n: list(b) for (n, _, _), b in zip(VARIABLES, box)},
                "seed": seed, "popsize": popsize, "generations": generations, "rtol": rtol,
                "power_curve": None if power_curve is None else power_curve.source,
                "min_breakdown_margin": min_margin}, summary)
    return summary


def frequency_sweep(params, out_dir, frequencies, voltage: float, duty: float, duration: float = 10.0,
                    rtol: float = 1e-6, progress=None) -> dict:
    """Steady mean speed against the drive frequency [Hz] at ``voltage`` [V], ``duty``; beside the slug's
    natural frequency. Writes frequency_sweep.csv / .png / .json."""
    return _dynamic_sweep(params, out_dir, "frequency", frequencies, voltage, duty, params.drive.frequency, duration,
                          rtol, progress)


def fill_speed_sweep(params, out_dir, volumes_mL, voltage: float, frequency: float, duty: float,
                     duration: float = 10.0, rtol: float = 1e-6, progress=None) -> dict:
    """Steady mean speed against the fill volume [mL] (the dynamic counterpart of the static ``fill_sweep``),
    with the slug's natural frequency of each fill. Writes dynamic_fill_sweep.csv / .png / .json."""
    return _dynamic_sweep(params, out_dir, "volume", volumes_mL, voltage, duty, frequency, duration, rtol, progress)


def _dynamic_sweep(params, out_dir, axis, values, voltage, duty, frequency, duration, rtol, progress) -> dict:
    from ehdflow.io.figures import new_figure, outside_legend, save_figure
    from ehdflow.io.tables import write_csv
    from rom.dynamics import RingModel
    from rom.studies import pump_summary, write_meta

    xs = np.asarray(values, dtype=float)
    volume = params.liquid.volume / ML
    rows, f_n = [], []
    for k, x in enumerate(xs):
        design = (volume, duty, x, voltage / KV) if axis == "frequency" else (x, duty, frequency, voltage / KV)
        rows.append(evaluate_design(params, design, duration, rtol=rtol))
        f_n.append(natural_frequency(RingModel.from_params(params.with_volume(design[0] * ML))))
        if progress:
            progress(k + 1, len(xs), f"{'frequencies' if axis == 'frequency' else 'fills'}, {x:g} "
                                     f"{'Hz' if axis == 'frequency' else 'mL'}")
    speeds = np.array([r["mean_angular_velocity_rad_s"] for r in rows])
    name, col, label = (("frequency_sweep", "frequency_Hz", "drive frequency [Hz]") if axis == "frequency" else
                        ("dynamic_fill_sweep", "volume_mL", "fill volume [mL]"))
    out = Path(out_dir)
    write_csv(out / f"{name}.csv", {col: xs, "angular_velocity_rad_s": speeds, "regime": [r["regime"] for r in rows],
                                    "natural_frequency_Hz": f_n})
    fig, ax = new_figure()
    if axis == "frequency":
        ax.plot(xs, speeds, "o-", label=f"{voltage / KV:g} kV, duty {duty * 100:g} %")
        ax.axvline(f_n[0], color="grey", ls=":", label=f"slug natural frequency {f_n[0]:.2f} Hz")
        ax.axvline(5.0, color="grey", ls="--", lw=0.8, label="paper's drive, 5 Hz")
    else:
        ax.plot(xs, speeds, "o-", label=f"{voltage / KV:g} kV, {frequency:g} Hz, duty {duty * 100:g} %")
        ax.axvline(1.2, color="grey", ls=":", label="paper's static optimum (1.2 mL, Fig. 7)")
    ax.set(xlabel=label, ylabel="mean angular velocity [rad/s]", title=f"{duration:g} s from rest")
    outside_legend(ax)
    save_figure(fig, out / f"{name}.png", bbox_inches="tight")
    k = int(np.argmax(speeds))
    best = "best_frequency_Hz" if axis == "frequency" else "best_volume_mL"
    summary = {best: float(xs[k]), "best_angular_velocity_rad_s": float(speeds[k]),
               "natural_frequency_Hz": f_n[0] if axis == "frequency" else None,
               "points": [{col: float(x), **r, "natural_frequency_Hz": fn} for x, r, fn in zip(xs, rows, f_n)],
               "pump": pump_summary(params)}
    opts = {"voltage_V": voltage, "duty": duty, "duration_s": duration, "rtol": rtol}
    if axis == "volume":
        opts["frequency_Hz"] = frequency
    write_meta(out / f"{name}.json", params, name.replace("_", "-"), opts, summary)
    return summary
