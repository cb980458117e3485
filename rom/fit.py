"""Fit robot parameters to measurements by least squares (``ehdflow ring fit``).

The fitted parameters (``FIT_PARAMETERS``, by short name or case key):

* ``k1``: ``ring.rolling_resistance_coefficient`` (eq. 11's k1, dimensionless);
* ``xi_m1``: ``ring.viscous_coefficient_uN_m_s`` (eq. 26's ξ_m1, the ring's viscous loss) [µN·m·s];
* ``tau_p``: ``pump.response_time_ms``, the pump's first-order response time [ms] (not with a pump response
  file, whose τ_on, τ_off replace it);
* ``pump_scale``: a factor on the robot's pump pressure (``pump.pressure_scale``; 1 = the pump as loaded).

Each is fitted as its logarithm (all are positive), within its search range (``FIT_PARAMETERS``), by
``scipy.optimize.least_squares`` (trust-region reflective, finite-difference Jacobian). The residual of a
measurement (``rom.measured``) is (model − value)/u, u its stated uncertainty, or 1 in its file unit (rad/s,
mm) when none is given; a bound (``>=``, ``<=``) counts only on its wrong side. Rows with ``in_fit = 0`` are
compared, not fitted.

Intervals: the covariance of the log parameters is s² (JᵀJ)⁻¹, J the Jacobian at the optimum and
s² = Σr²/(n − p) the residual variance (n residuals, p parameters); the interval of a parameter is
exp(x ± t σ_x) with t the Student quantile of ``confidence`` at n − p degrees of freedom (asymmetric in the
parameter, symmetric in its logarithm). A linearised (local) interval: it holds when the model is close to
linear in the parameters over the interval. With n ≤ p or a rank-deficient J (a parameter the data do not
determine) the intervals are not given and the summary says why.

Each drive (voltage, frequency, duty, fill) of the time-response rows is one simulation per evaluation, as
long as its latest time (at least ``steady_duration`` when it has a steady mean speed); the steady mean speed
is the classifier's net speed over its last window (``rom.metrics``).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ehdflow.config.units import KV, ML, MS, UN_M_S
from ehdflow.errors import CaseError
from rom.measured import DYNAMIC_KINDS, KIND_LABELS, KIND_SCALE, KIND_UNITS

#: name -> (case key, file unit, SI per file unit, what it is, search range in file units)
FIT_PARAMETERS = {
    "k1": ("ring.rolling_resistance_coefficient", "", 1.0, "rolling resistance k1 (eq. 11)", (1e-6, 0.5)),
    "xi_m1": ("ring.viscous_coefficient_uN_m_s", "uN m s", UN_M_S, "ring viscous loss ξ_m1 (eq. 26)",
              (1e-4, 1e3)),
    # below 1 ms the lag is immaterial against the on-times (>= 25 ms) of a drive within the circuit's 20 Hz,
    # and it makes the ODE stiff
    "tau_p": ("pump.response_time_ms", "ms", MS, "pump response time τ_p", (1.0, 1000.0)),
    "pump_scale": ("pump.pressure_scale", "", 1.0, "factor on the pump pressure", (1e-2, 1e2)),
}
DEFAULT_FIT = tuple(FIT_PARAMETERS)
#: the rank of J counts singular values above this fraction of the largest
RANK_TOL = 1e-8
#: a parameter whose log has a larger standard error is reported as poorly determined
POORLY_DETERMINED = math.log(2.0)


def parameter_name(name: str) -> str:
    """The short name of ``name`` (a short name or its case key); CaseError for any other."""
    if name in FIT_PARAMETERS:
        return name
    for short, (key, *_) in FIT_PARAMETERS.items():
        if name == key:
            return short
    raise CaseError("--fit", name, "one of " + ", ".join(FIT_PARAMETERS) + " (or their case keys "
                    + ", ".join(v[0] for v in FIT_PARAMETERS.values()) + ")")


def get_parameter(params, name: str) -> float:
    """The value of a fitted parameter of RobotParams ``params`` [SI; pump_scale: 1]."""
    if name == "k1":
        return params.ring.rolling_resistance
    if name == "xi_m1":
        return params.ring.viscous_coefficient
    if name == "tau_p":
        return params.pump.response_time
    return 1.0


def with_parameters(params, values: dict, base_curve=None):
    """RobotParams with the fitted parameters ``values`` {name: SI value} put in (``pump_scale`` scales
    ``base_curve``, by default the robot's own curve)."""
    from rom.pump import scaled

    ring, pump = params.ring, params.pump
    if "k1" in values:
        ring = replace(ring, rolling_resistance=float(values["k1"]))
    if "xi_m1" in values:
        ring = replace(ring, viscous_coefficient=float(values["xi_m1"]))
    if "tau_p" in values:
        pump = replace(pump, response_time=float(values["tau_p"]))
    if "pump_scale" in values:
        pump = replace(pump, curve=scaled(base_curve if base_curve is not None else pump.curve,
                                          float(values["pump_scale"])))
    return replace(params, ring=ring, pump=pump)


@dataclass(frozen=True)
class Conditions:
    """Defaults of the conditions a measured row leaves blank (SI) and the run settings."""

    voltage: float
    frequency: float
    duty: float
    steady_duration: float = 10.0   # s, the run of a steady mean speed
    rtol: float = 1e-6
    atol: float = 1e-10
    output_rate: float = 200.0      # Hz
    method: str = "auto"


def conditions_from(params, voltage=None, frequency=None, duty=None, **kw) -> Conditions:
    """Conditions with the robot's drive where ``voltage`` [V], ``frequency`` [Hz], ``duty`` are None."""
    d = params.drive
    return Conditions(d.voltage if voltage is None else voltage, d.frequency if frequency is None else frequency,
                      d.duty if duty is None else duty, **kw)


def _drive_key(m, cond: Conditions):
    return (m.voltage if m.voltage is not None else cond.voltage,
            m.frequency if m.frequency is not None else cond.frequency,
            m.duty if m.duty is not None else cond.duty, m.volume)


def drives(rows, cond: Conditions) -> dict:
    """{(voltage, frequency, duty, volume or None): duration [s]} of the simulations the time-response rows need."""
    out = {}
    for m in rows:
        if m.kind not in DYNAMIC_KINDS:
            continue
        k = _drive_key(m, cond)
        need = cond.steady_duration if m.kind == "mean_omega" else float(m.time)
        out[k] = max(out.get(k, 0.0), need, 1e-3)
    return out


def check_rows(rows, params, cond: Conditions) -> None:
    """CaseError for a row whose drive the robot cannot take (duty outside (0, 1], a voltage above the robot's
    limit, a fill that overfills the ring), naming the line."""
    from rom.drive import check_drive_periods
    from rom.slug import slug_geometry

    for m in rows:
        v, f, d, vol = _drive_key(m, cond)
        if m.kind == "lift":
            v = m.voltage
        if abs(v) > params.drive.max_voltage:
            raise CaseError(f"measured data line {m.line} column voltage_kV", v / KV,
                            f"at most drive.max_voltage_kV = {params.drive.max_voltage / KV:g}")
        if not 0.0 < d <= 1.0:
            raise CaseError(f"measured data line {m.line} column duty_pct", d * 100, "in (0, 100]")
        if vol is not None:
            try:
                slug_geometry(params.with_volume(vol))
            except CaseError as exc:
                raise CaseError(f"measured data line {m.line} column volume_mL", vol / ML, exc.allowed) from None
        if m.kind in DYNAMIC_KINDS:
            check_drive_periods(f, drives([m], cond)[_drive_key(m, cond)], d, f"measured data line {m.line}")


def _simulate(params, key, duration, cond: Conditions):
    from rom.dynamics import PumpFlowWarning, RingModel, simulate

    v, f, d, vol = key
    p = params.with_volume(vol) if vol is not None else params
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PumpFlowWarning)
        return simulate(RingModel.from_params(p.with_drive(voltage=v, frequency=f, duty=d)), v, f, d, duration,
                        rtol=cond.rtol, atol=cond.atol, output_rate=cond.output_rate, method=cond.method)


def predict(params, rows, cond: Conditions) -> np.ndarray:
    """The model's value [SI] of every measured row."""
    from rom.metrics import classify, period_speed
    from rom.slug import slug_geometry
    from rom.statics import static_lift

    runs = {k: _simulate(params, k, dur, cond) for k, dur in drives(rows, cond).items()}
    cache = {}
    out = np.empty(len(rows))
    for i, m in enumerate(rows):
        if m.kind == "lift":
            p = params.with_volume(m.volume) if m.volume is not None else params
            s = static_lift(p, m.voltage)
            out[i] = s.lift_height if math.isfinite(s.lift_height) else slug_geometry(p).com_radius
            continue
        k = _drive_key(m, cond)
        res = runs[k]
        if m.kind == "omega":
            out[i] = np.interp(m.time, res.t, res.omega)
        elif m.kind == "distance":
            out[i] = params.ring.outer_radius * np.interp(m.time, res.t, res.theta)
        elif m.kind == "mean_omega_t":
            if (k, "w") not in cache:
                cache[(k, "w")] = period_speed(res.t, res.theta, k[1])
            out[i] = np.interp(m.time, res.t, cache[(k, "w")])
        else:
            if (k, "net") not in cache:
                cache[(k, "net")] = classify(res, params.classifier).net_speed
            out[i] = cache[(k, "net")]
    return out


def _sigma(m) -> float:
    return m.uncertainty if m.uncertainty is not None else KIND_SCALE[m.kind]


def residuals(model, rows) -> np.ndarray:
    """(model − value)/u of every row; a bound only on its wrong side (module docstring)."""
    r = np.empty(len(rows))
    for i, m in enumerate(rows):
        d = model[i] - m.value
        if m.relation == ">=":
            d = min(d, 0.0)
        elif m.relation == "<=":
            d = max(d, 0.0)
        elif m.relation == "max":
            d = math.nan
        r[i] = d / _sigma(m)
    return r


def check_max_groups(rows, model) -> list:
    """The ``max`` statements: rows of one kind with relation ``max``, alike in all but one condition, state that
    the model is largest where the value (the stated order) is largest. [{lines, stated_best_line,
    model_best_line, ok}]"""
    groups = {}
    for i, m in enumerate(rows):
        if m.relation == "max":
            groups.setdefault(m.kind, []).append(i)
    out = []
    for kind, idx in groups.items():
        best_stated = max(idx, key=lambda i: rows[i].value)
        best_model = max(idx, key=lambda i: model[i])
        out.append({"kind": kind, "lines": [rows[i].line for i in idx], "stated_best_line": rows[best_stated].line,
                    "model_best_line": rows[best_model].line, "ok": best_stated == best_model,
                    "model_values": [rows[i].in_file_unit(model[i]) for i in idx]})
    return out


@dataclass
class FitResult:
    """What ``fit`` found: estimates (SI), intervals, misfit, the optimiser's status and the model values."""

    names: tuple
    start: dict
    estimate: dict
    interval: dict            # name -> (lo, hi) [SI] or None
    log_sigma: dict           # name -> standard error of log(value) or None
    correlation: list | None
    confidence: float
    dof: int
    residual_variance: float
    rms_by_kind: dict         # kind -> RMS of model - value (bounds: their violation) in the kind's unit
    weighted_rms: float
    status: str
    nfev: int
    model: np.ndarray         # SI, every row (fitted or not)
    residual: np.ndarray      # weighted, every row
    note: str = ""
    wall_time_s: float = 0.0
    total_evaluations: int = 0   # the Jacobian's included


def fit(params, data, names=None, cond: Conditions | None = None, start: dict | None = None,
        confidence: float = 0.95, max_evaluations: int = 100, diff_step: float = 1e-3, tol: float = 1e-5,
        progress=None) -> FitResult:
    """Least-squares fit of the parameters ``names`` of RobotParams ``params`` to the MeasuredData ``data``.

    ``names``: default all four (without ``tau_p`` when a pump response file is read); ``start``: {name: SI value}
    replacing the robot's values as the starting point; ``max_evaluations``: of the
    residuals, not counting the Jacobian's; ``tol``: the relative change of the cost and of the log parameters
    that ends the search (``ftol``, ``xtol``); ``progress(done, total, text)`` after each evaluation.
    """
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    t0 = time.perf_counter()
    responded = getattr(params.pump.curve, "response", None) is not None
    if names is None:   # all four; τ_p only where no pump response file replaces it
        names = tuple(n for n in DEFAULT_FIT if not (n == "tau_p" and responded))
    names = tuple(dict.fromkeys(parameter_name(n) for n in names))
    if not names:
        raise CaseError("--fit", [], "at least one of " + ", ".join(FIT_PARAMETERS))
    if not 0.5 <= confidence < 1.0:
        raise CaseError("--confidence", confidence, "in [0.5, 1)")
    if "tau_p" in names and responded:
        raise CaseError("--fit", "tau_p", "left out with a pump response file (its τ_on, τ_off replace "
                        "pump.response_time_ms)", hint=f"response: {params.pump.curve.response.source}")
    cond = cond or conditions_from(params)
    rows = list(data.rows)
    fitted = [i for i, m in enumerate(rows) if m.in_fit and m.relation in ("=", ">=", "<=")]
    if not fitted:
        raise CaseError("measured data", data.path, "at least one row with in_fit = 1 and relation =, >= or <=")
    check_rows(rows, params, cond)
    start = dict(start or {})
    for k in start:
        if parameter_name(k) not in names:
            raise CaseError("--start", k, "one of the fitted parameters " + ", ".join(names))
    x0 = {}
    for n in names:
        v = float(start.get(n, get_parameter(params, n)))
        if not (math.isfinite(v) and v > 0):
            raise CaseError(f"--start {n}", v / FIT_PARAMETERS[n][2], "a starting value > 0 (fitted as its logarithm)")
        lo_f, hi_f = FIT_PARAMETERS[n][4]
        si = FIT_PARAMETERS[n][2]
        if not lo_f * si <= v <= hi_f * si:
            raise CaseError(f"--start {n}", v / si, f"within the search range [{lo_f:g}, {hi_f:g}]"
                            + (f" {FIT_PARAMETERS[n][1]}" if FIT_PARAMETERS[n][1] else ""))
        x0[n] = v
    base_curve = params.pump.curve
    fit_rows = [rows[i] for i in fitted]
    evaluations = [0]
    expected = max_evaluations * (len(names) + 1)   # each iteration: one evaluation and a Jacobian of len(names)

    def model_of(x, which):
        p = with_parameters(params, dict(zip(names, np.exp(x))), base_curve)
        return predict(p, which, cond)

    def fun(x):
        evaluations[0] += 1
        r = residuals(model_of(x, fit_rows), fit_rows)
        if progress:
            progress(min(evaluations[0], expected), expected, "evaluations (Jacobian included; most)")
        return r

    lx0 = np.log([x0[n] for n in names])
    lo = np.log([FIT_PARAMETERS[n][4][0] * FIT_PARAMETERS[n][2] for n in names])
    hi = np.log([FIT_PARAMETERS[n][4][1] * FIT_PARAMETERS[n][2] for n in names])
    sol = least_squares(fun, lx0, bounds=(lo, hi), method="trf", diff_step=diff_step, max_nfev=max_evaluations,
                        x_scale=1.0, ftol=tol, xtol=tol)
    x = sol.x
    est = dict(zip(names, np.exp(x)))
    model = model_of(x, rows)
    r_all = residuals(model, rows)
    r = r_all[fitted]
    n, p = len(r), len(names)
    dof = n - p
    ssr = float(np.sum(r * r))
    s2 = ssr / dof if dof > 0 else math.nan
    interval = {k: None for k in names}
    lsig = {k: None for k in names}
    corr = None
    note = ""
    jac = np.asarray(sol.jac, dtype=float)
    sv = np.linalg.svd(jac, compute_uv=False) if jac.size else np.array([])
    rank = int(np.sum(sv > RANK_TOL * sv[0])) if sv.size and sv[0] > 0 else 0
    if dof <= 0:
        note = f"intervals not given: {n} fitted rows for {p} parameters (n - p = {dof} degrees of freedom)"
    elif rank < p:
        active = int(np.count_nonzero(np.any(jac != 0.0, axis=1)))
        note = (f"intervals not given: the Jacobian has rank {rank} < {p} parameters ({active} of {n} rows depend "
                "on them; a satisfied bound does not): the data do not determine every parameter; fit fewer "
                "(--fit) or add data")
    elif s2 == 0.0:
        note = "intervals of zero width: the model meets every row exactly (s² = 0)"
    if not note or s2 == 0.0:
        cov = s2 * np.linalg.inv(jac.T @ jac)
        sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        q = float(student_t.ppf(0.5 + confidence / 2, dof))
        for k, xi, si in zip(names, x, sd):
            lsig[k] = float(si)
            with np.errstate(over="ignore"):
                interval[k] = (float(np.exp(xi - q * si)), float(np.exp(xi + q * si)))
        with np.errstate(invalid="ignore", divide="ignore"):
            c = cov / np.outer(sd, sd)
        corr = [[float(v) if math.isfinite(v) else None for v in row] for row in c]
        loose = [k for k in names if lsig[k] is not None and lsig[k] > POORLY_DETERMINED]
        if loose:
            note = (f"poorly determined by these data (interval wider than a factor "
                    f"{math.exp(POORLY_DETERMINED):.3g} either way at one standard error): " + ", ".join(loose))
    rms = {}
    for kind in KIND_UNITS:
        idx = [i for i in fitted if rows[i].kind == kind]
        if idx:
            dev = [r_all[i] * _sigma(rows[i]) / KIND_SCALE[kind] for i in idx]
            rms[kind] = float(math.sqrt(np.mean(np.square(dev))))
    status = "converged" if sol.status > 0 else ("evaluation limit" if sol.status == 0 else "failed")
    return FitResult(names, x0, {k: float(v) for k, v in est.items()}, interval, lsig, corr, confidence, dof,
                     s2, rms, float(math.sqrt(ssr / n)), f"{status}: {sol.message}", int(sol.nfev), model, r_all,
                     note, time.perf_counter() - t0, evaluations[0] + 1)


def fit_summary(result: FitResult, data, rows=None) -> dict:
    """JSON-able summary: estimates and intervals in file units, the misfit per data kind, every row's verdict."""
    rows = list(data.rows) if rows is None else rows
    est = {}
    for k in result.names:
        key, unit, si, what, rng = FIT_PARAMETERS[k]
        iv = result.interval[k]
        value = result.estimate[k] / si
        est[k] = {"key": key, "what": what, "unit": unit, "value": value, "search_range": list(rng),
                  "at_range_end": bool(value <= rng[0] * (1 + 1e-6) or value >= rng[1] * (1 - 1e-6)),
                  "start": result.start[k] / si,
                  "interval": None if iv is None else [iv[0] / si, iv[1] / si],
                  "relative_standard_error": result.log_sigma[k]}
    checked = []
    for i, m in enumerate(rows):
        mv = m.in_file_unit(result.model[i])
        value = m.in_file_unit(m.value)
        ok = None
        if m.relation in ("=", ">=", "<="):
            u = m.in_file_unit(_sigma(m))
            ok = {"=": abs(mv - value) <= 2 * u, ">=": mv >= value, "<=": mv <= value}[m.relation]
        checked.append({"line": m.line, "kind": m.kind, "relation": m.relation, "in_fit": m.in_fit,
                        "value": value, "model": mv, "unit": m.unit, "met": ok, "source": m.source})
    return {"estimates": est, "confidence": result.confidence,
            "interval_method": "linearised: covariance s² (JᵀJ)⁻¹ of the log parameters at the optimum, s² the "
                               "residual variance; exp(log value ± t σ), t the Student quantile at n - p degrees "
                               "of freedom",
            "intervals_note": result.note or None,
            "degrees_of_freedom": result.dof, "residual_variance": result.residual_variance,
            "correlation": result.correlation,
            "misfit": {"rms_residual_by_kind": {k: {"value": v, "unit": KIND_UNITS[k], "what": KIND_LABELS[k]}
                                                for k, v in result.rms_by_kind.items()},
                       "weighted_rms": result.weighted_rms},
            "status": result.status, "evaluations": result.nfev,
            "evaluations_with_jacobian": result.total_evaluations, "wall_time_s": result.wall_time_s,
            "rows": checked, "max_statements": check_max_groups(rows, result.model)}


def write_fit(params, data, result: FitResult, out_dir, cond: Conditions, options: dict) -> dict:
    """fit.json (configuration, version, input hash with the data file's sha256, summary), fit.csv (every row:
    conditions, value, model, residual) and fit.png (data against the fitted model) in ``out_dir``."""
    from pathlib import Path

    from ehdflow.io.tables import write_csv
    from rom.studies import pump_summary, write_meta

    out = Path(out_dir)
    rows = list(data.rows)
    fitted_params = with_parameters(params, result.estimate)
    summary = {**fit_summary(result, data), "data": {"path": data.path, "sha256": data.sha256,
                                                     "header": data.header, "rows": len(rows)},
               "pump": pump_summary(fitted_params)}

    def cond_of(m, attr, default, scale):
        v = getattr(m, attr)
        return (default if v is None else v) / scale

    write_csv(out / "fit.csv", {
        "line": [m.line for m in rows], "kind": [m.kind for m in rows],
        "time_s": [math.nan if m.time is None else m.time for m in rows],
        "voltage_kV": [cond_of(m, "voltage", cond.voltage, KV) for m in rows],
        "frequency_Hz": [cond_of(m, "frequency", cond.frequency, 1.0) for m in rows],
        "duty_pct": [cond_of(m, "duty", cond.duty, 0.01) for m in rows],
        "volume_mL": [cond_of(m, "volume", params.liquid.volume, ML) for m in rows],
        "relation": [m.relation for m in rows], "in_fit": [int(m.in_fit) for m in rows],
        "unit": [m.unit for m in rows], "value": [m.in_file_unit(m.value) for m in rows],
        "uncertainty": [math.nan if m.uncertainty is None else m.in_file_unit(m.uncertainty) for m in rows],
        "model": [m.in_file_unit(v) for m, v in zip(rows, result.model)],
        "weighted_residual": list(result.residual)})
    _plot_fit(out / "fit.png", rows, result.model, cond, params)
    opts = {**options, "data_sha256": data.sha256, "conditions_SI": cond.__dict__}
    write_meta(out / "fit.json", params, "fit", opts, summary)
    return summary


def _x_axis(kind, rows, cond, params):
    """(x of each row, axis label): time for a time response; duty (or voltage, or fill, whichever varies) for a
    steady speed; voltage (or fill) for a lift."""
    def val(m, attr, default, scale):
        v = getattr(m, attr)
        return (default if v is None else v) / scale

    cols = {"duty": ([val(m, "duty", cond.duty, 0.01) for m in rows], "duty [%]"),
            "voltage": ([val(m, "voltage", cond.voltage, KV) for m in rows], "voltage [kV]"),
            "volume": ([val(m, "volume", params.liquid.volume, ML) for m in rows], "fill [mL]")}
    if kind in ("omega", "mean_omega_t", "distance"):
        return [m.time for m in rows], "time [s]"
    order = ("duty", "voltage", "volume") if kind == "mean_omega" else ("voltage", "volume")
    for name in order:
        if len(set(cols[name][0])) > 1:
            return cols[name]
    return cols[order[0]]


def _plot_fit(path, rows, model, cond, params) -> None:
    """fit.png: per data kind, the measured values (error bars; a bound as a triangle into its allowed side; a
    stated optimum as a star at its row) against the fitted model, one series per drive."""
    from ehdflow.io.figures import new_figure, outside_legend, save_figure

    kinds = sorted({m.kind for m in rows}, key=list(KIND_UNITS).index)
    fig, axes = new_figure(len(kinds), 1, figsize=(7, 2.6 * len(kinds)), squeeze=False)
    for ax, kind in zip(axes[:, 0], kinds):
        idx = [i for i, m in enumerate(rows) if m.kind == kind]
        x, xlabel = _x_axis(kind, [rows[i] for i in idx], cond, params)
        varied = xlabel.split(" ")[0]   # time, duty, voltage or fill: the other conditions make a series
        groups = {}
        for j, i in enumerate(idx):
            m = rows[i]
            key = (m.relation == "max",) + tuple(
                None if a is None else round(a, 9) for name, a in
                (("voltage", m.voltage), ("frequency", m.frequency), ("fill", m.volume), ("duty", m.duty))
                if name != varied)
            groups.setdefault(key, []).append(j)
        labelled = set()

        def once(label):
            out = None if label in labelled else label
            labelled.add(label)
            return out

        for j, i in enumerate(idx):
            m = rows[i]
            y = m.in_file_unit(m.value)
            if m.relation == "max":
                if m.value == max(rows[k].value for k in idx if rows[k].relation == "max"):
                    ax.plot([x[j]], [m.in_file_unit(model[i])], "*", ms=12, mfc="none", color="C3",
                            label=once("stated optimum"))
                continue
            if m.relation == "=":
                ax.errorbar([x[j]], [y], yerr=[m.in_file_unit(m.uncertainty)] if m.uncertainty else None, fmt="o",
                            ms=3, lw=0.8, color="C0", label=once("measured"))
            else:
                ax.plot([x[j]], [y], "^" if m.relation == ">=" else "v", ms=6, mfc="none", color="C0",
                        label=once("stated bound"))
        for g in groups.values():
            order = sorted(g, key=lambda j: x[j])
            ax.plot([x[j] for j in order], [rows[idx[j]].in_file_unit(model[idx[j]]) for j in order],
                    "-" if len(order) > 8 else "s:", lw=1, ms=3, color="C1", label=once("fitted model"))
        ax.set(xlabel=xlabel, ylabel=f"{KIND_LABELS[kind]} [{KIND_UNITS[kind]}]")
        outside_legend(ax)
    save_figure(fig, path, bbox_inches="tight")


def fitted_case_text(raw: dict, base_dir: str, result: FitResult) -> str:
    """The robot case file (TOML text) ``raw`` with the estimates put in (file units)."""
    import copy

    from rom.identify import robot_toml

    raw = copy.deepcopy(raw)
    for k in result.names:
        key, _, si, _, _ = FIT_PARAMETERS[k]
        section, name = key.split(".")
        value = result.estimate[k] / si
        if k == "pump_scale":
            value *= raw.get("pump", {}).get("pressure_scale", 1.0)
            if raw.get("pump", {}).get("pressure_per_pair_Pa", 0):
                raw["pump"]["pressure_per_pair_Pa"] *= result.estimate[k]
                continue
        raw.setdefault(section, {})[name] = float(value)
    return robot_toml(raw, base_dir, "robot case with the estimates of `ehdflow ring fit` put in")

