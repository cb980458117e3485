"""The pump's dynamic response from a transient solve of the blocked pair cell, for the ring model.

At each voltage V two BDF2 runs of the monolithic coupled system
(``ehdflow.coupled.step_response``, closure Q = 0 at every instant, the
blocked state of ``ehdflow.coupled.pair``) give the pressure rise per pair
Δp(t) = −G(t) L:

* **step on**: from rest (the Laplace potential, no charge, no flow) with V
  applied at t = 0, for ``on_transit_times`` ion transit times
  t_tr = d²/(K V), steps of t_tr/``steps_per_transit``;
* **step off**: from the steady blocked state at V (``CoupledPair.steady``)
  with 0 V from t = 0: first ``fine_steps`` steps of t_tr/(10 ×
  ``steps_per_transit``) to resolve a fast drop, then ``off_transit_times``
  transit times at the normal step. The Newton residual scales of the off
  run are those at V (at 0 V they would be zero).

Each record is fitted by least squares to the **first-order lag with dead
time** (the response law the ring model integrates)

    Δp(t) = p_start                                      for t ≤ t_d
    Δp(t) = p_end + (p_start − p_end) exp(−(t − t_d)/τ)  for t > t_d

with p_end, τ > 0 and 0 ≤ t_d free. The fit residual (RMS and largest
deviation, relative to |p_end − p_start|) is reported with every τ; a τ below
the first sample's spacing is reported as not resolved (the drop is faster
than the run can show, and the ring treats it as instantaneous).

Writes ``pump_response.json`` (``voltages``: voltage_kV, tau_on_s,
delay_on_s, tau_off_s, delay_off_s, the fits, the steady pressure per pair,
transit time and steps; what ``rom.pump.load_response`` reads) and
``pump_response.csv`` (the histories: voltage_kV, phase, time_s,
pressure_per_pair_Pa). Put the JSON beside the pump curve (or name it in
``[pump] response`` of the robot file) and the ring uses it.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ehdflow.config.units import KV

LAW = ("first-order lag with dead time: dp(t) = p_start for t <= t_d, "
       "p_end + (p_start - p_end) exp(-(t - t_d)/tau) after")


@dataclass(frozen=True)
class StepFit:
    """A fitted step response: τ [s], dead time [s], start and end pressures [Pa], relative residuals."""

    tau_s: float
    delay_s: float
    p_start_Pa: float
    p_end_Pa: float
    rms_residual: float     # RMS deviation / |p_end - p_start|
    max_residual: float     # largest deviation / |p_end - p_start|
    samples: int
    resolved: bool          # tau at least the first sample's spacing

    def as_dict(self) -> dict:
        return asdict(self)


def step_law(t, p_start: float, p_end: float, tau: float, delay: float):
    """The response law (module docstring) at times ``t`` [s]."""
    t = np.asarray(t, dtype=float)
    x = np.clip((t - delay) / max(tau, 1e-300), 0.0, None)
    return p_end + (p_start - p_end) * np.exp(-x)


def fit_step(t, p, p_start: float) -> StepFit:
    """Least-squares fit of ``step_law`` with a known start ``p_start`` [Pa] to samples ``p`` [Pa] at ``t`` [s]
    (t > 0, ascending); p_end, τ and the dead time are free."""
    from scipy.optimize import least_squares

    t, p = np.asarray(t, dtype=float), np.asarray(p, dtype=float)
    if t.size < 4 or np.any(np.diff(t) <= 0) or t[0] <= 0:
        raise ValueError("fit_step needs at least 4 samples at ascending times > 0")
    span = float(t[-1])
    p_end0 = float(p[-max(1, t.size // 10):].mean())
    amp0 = p_end0 - p_start
    # first guess of tau: the time to 63 % of the way
    reach = np.abs(p - p_start) >= 0.632 * abs(amp0) if amp0 else np.ones(t.size, bool)
    tau0 = float(t[np.argmax(reach)]) if np.any(reach) else span / 5
    scale = max(abs(amp0), abs(p_start), 1e-300)

    def res(q):
        return (step_law(t, p_start, q[0], q[1], q[2]) - p) / scale

    best = None
    for tau_guess in (tau0, t[0] / 2, span / 5):
        for d0 in (0.0, 0.2 * tau_guess):
            r = least_squares(res, [p_end0, max(tau_guess, 1e-3 * t[0]), d0],
                              bounds=([-np.inf, 1e-6 * t[0], 0.0], [np.inf, 10 * span, 0.5 * span]),
                              x_scale=[scale, span, span], xtol=1e-12, ftol=1e-12, gtol=1e-12)
            if best is None or r.cost < best.cost:
                best = r
    p_end, tau, delay = (float(x) for x in best.x)
    dev = step_law(t, p_start, p_end, tau, delay) - p
    amp = abs(p_end - p_start) or 1.0
    return StepFit(tau, delay, float(p_start), p_end, float(np.sqrt(np.mean(dev ** 2)) / amp),
                   float(np.max(np.abs(dev)) / amp), int(t.size), bool(tau >= t[0]))


def step_response(case, voltage: float, steps_per_transit: int = 20, on_transit_times: float = 10.0,
                  off_transit_times: float = 5.0, fine_steps: int = 20, log=None) -> dict:
    """The on and off runs of the blocked pair cell of ``case`` at ``voltage`` [V]
    (``ehdflow.coupled.step_response``) and their fits (a dict)."""
    from ehdflow.coupled.step_response import step_runs

    t0 = time.perf_counter()
    runs = step_runs(case, voltage, steps_per_transit, on_transit_times, off_transit_times, fine_steps, log=log)
    on, off, p_ss, tt, dt = runs.on, runs.off, runs.steady_pressure_Pa, runs.transit_time_s, runs.time_step_s
    fit_on = fit_step(on.times, on.values, runs.rest_pressure_Pa)
    fit_off = fit_step(off.times, off.values, p_ss)
    return {"voltage_kV": voltage / KV, "tau_on_s": fit_on.tau_s, "delay_on_s": fit_on.delay_s,
            "tau_off_s": fit_off.tau_s if fit_off.resolved else 0.0,
            "delay_off_s": fit_off.delay_s if fit_off.resolved else 0.0,
            "steady_pressure_per_pair_Pa": p_ss, "transit_time_s": tt, "time_step_s": dt,
            "on_fit": fit_on.as_dict(), "off_fit": fit_off.as_dict(),
            "off_note": None if fit_off.resolved else
            f"the off-drop is faster than the first step ({dt / 10:.3g} s): taken as instantaneous (tau_off = 0)",
            "wall_time_s": time.perf_counter() - t0,
            "history": {"on": (list(on.times), list(on.values)), "off": (list(off.times), list(off.values))}}


def pump_response(case_path, voltages_kV, out, overrides=(), log=None, **kw) -> dict:
    """Step responses at ``voltages_kV`` of the case ``case_path`` (with ``overrides``); writes
    ``out/pump_response.json`` and ``out/pump_response.csv`` and returns the JSON's content."""
    from ehdflow.config.case import load_case
    from ehdflow.io.atomic import write_json_atomic, write_text_atomic
    from ehdflow.io.metadata import with_metadata
    from ehdflow.io.tables import rows_csv_text

    case = load_case(case_path, list(overrides))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records, rows = [], []
    for v in voltages_kV:
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            from ehdflow.errors import CaseError
            raise CaseError("--voltages-kV", v, "voltages > 0 kV")
        rec = step_response(case, float(v) * KV, log=log, **kw)
        hist = rec.pop("history")
        for phase in ("on", "off"):
            for t, p in zip(*hist[phase]):
                rows.append({"voltage_kV": float(v), "phase": phase, "time_s": t, "pressure_per_pair_Pa": p})
        records.append(rec)
    data = {"law": LAW, "voltages": records,
            "units": {"tau_on_s": "s", "pressure": "Pa per pair, unfactored (blocked pair cell)"},
            "note": "times of the blocked pair cell; the ring interpolates tau*V in V (transit time ~ 1/V)"}
    write_text_atomic(out / "pump_response.csv",
                      rows_csv_text(rows, ["voltage_kV", "phase", "time_s", "pressure_per_pair_Pa"]))
    config = {"case": str(case_path), "overrides": list(overrides), "voltages_kV": list(voltages_kV),
              "case_config": case.to_dict(), "options": kw}
    full = with_metadata(data, config, case.input_hash(), tool="ehdflow ring pump-response")
    write_json_atomic(out / "pump_response.json", full)
    return full
