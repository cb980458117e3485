"""What drives the ring, in words for its summaries: the pump model and why, the pump's response and where it
comes from, and how its curve is used beyond its last row.

The pump model decides whether the robot rolls at all: the same eq. 8/9 data
creep as a flow-limited pump and roll as an ideal source, and the shipped
robot's k1 and ξ_m1 were calibrated against the ideal source. So every ring
summary names the model (``pump_model_summary``: ``model`` is
``IDEAL_SOURCE`` or ``FLOW_LIMITED_TABLE`` / ``FLOW_LIMITED_POLYNOMIAL``) and
the setting that chose it; the sweeps tag their progress lines with the model,
and ``pump_model_line`` is the one-line form (``reproduce`` logs it).

A pump response file (``pump_response.json`` of ``ehdflow ring pump-response``,
named by ``pump.response`` / ``--pump-response`` or found beside the pump
curve) gives τ_on, τ_off and the dead times; only without one is the
fallback ``pump.response_time_ms`` used. A robot that sets the fallback while
a file is read would otherwise lose it without a word: ``response_summary``
says so (``pump_response_note``), and the ring commands print that note.
"""

from __future__ import annotations

from ehdflow.config.units import KV, ML_PER_MIN, MS
from rom.pump_file import calibration_text

IDEAL_SOURCE = "ideal source"
FLOW_LIMITED_TABLE = "flow-limited pump table"
FLOW_LIMITED_POLYNOMIAL = "flow-limited polynomial"


def pump_model_summary(params) -> dict:
    """``{"model", "characteristic", "reason", "curve"}`` of RobotParams ``params``: which pump model drives the
    ring (an ideal pressure source, or a pressure source limited by its Δp–Q characteristic), the
    characteristic, why (the ``pump.characteristic`` setting and the pump's source) and the curve's source."""
    pump, curve = params.pump, params.pump.curve
    limited = bool(getattr(curve, "flow_limited", False))
    from_file = bool(pump.table_from)
    setting = f"pump.characteristic = '{pump.characteristic}'"
    if limited:
        model = FLOW_LIMITED_TABLE if from_file else FLOW_LIMITED_POLYNOMIAL
        characteristic = ("the file's Δp(Q) table per voltage" if getattr(curve, "characteristics", ()) else
                          "the line through Δp₀ and Q₀ (r = Δp₀/Q₀ per wetted pair)")
        if pump.characteristic == "auto":
            reason = (f"{setting} with a pump-curve file ({pump.table_from}): its Δp–Q characteristic limits the "
                      "slug's flow; 'ideal' drives the same curve as a pressure source")
        else:
            reason = f"{setting}: flow-limited" + ("" if from_file else ", eq. 9 read as the free flow Q₀")
    else:
        model, characteristic = IDEAL_SOURCE, "none: the curve's pressure whatever the flow"
        if pump.characteristic == "ideal":
            reason = f"{setting}: the curve's pressure without its flow limit"
        else:
            reason = (f"{setting} with the polynomial pump (eq. 8): an ideal pressure source, the model the shipped "
                      "k1 and ξ_m1 were calibrated against; a pump-curve file (--pump-table) is flow-limited")
    if pump.internal_resistance > 0:
        characteristic += f", plus pump.internal_resistance_Pa_s_m3 = {pump.internal_resistance:g} in series"
    out = {"model": model, "characteristic": characteristic, "reason": reason, "curve": curve.source}
    calibration = calibration_text(getattr(curve, "scaling", None))
    if calibration:   # a pump file of `ehdflow calibrate`: which calibration the user is driving the ring with
        out["calibration"] = calibration
        out["reason"] += f"; {calibration}"
    return out


def pump_model_line(params) -> str:
    """One line for the progress output: ``pump: <model> (<curve>): <reason>``."""
    m = pump_model_summary(params)
    return f"pump: {m['model']} ({m['curve']}): {m['reason']}"


def response_summary(params) -> dict:
    """``{"pump_response": what gives the pump's response, "pump_response_note": None or why the fallback
    pump.response_time_ms [ms] is not used}`` of RobotParams ``params``."""
    pump = params.pump
    resp = getattr(pump.curve, "response", None)
    fallback = pump.fallback_response_time
    if resp is None:
        text = "none (instant pump)" if fallback is None else \
            f"fallback pump.response_time_ms = {fallback / MS:g} ms (first-order lag, no response file)"
        return {"pump_response": text, "pump_response_note": None}
    note = None
    if fallback is not None:
        note = (f"pump.response_time_ms = {fallback / MS:g} ms is not used: the response file {resp.source} "
                "gives the pump's times (τ_on, τ_off, dead times per voltage)")
    return {"pump_response": f"file {resp.source}", "pump_response_note": note}


def _fit_summary(fit, last_V: float, last_value: float, factor: float, unit: str) -> dict:
    """The fit's coefficients (V in kV) in ``unit``, its R² and its deviation from the table at the last row."""
    at_last = fit(last_V / KV)
    return {f"a_{unit}_per_kV2": factor * fit.a, f"b_{unit}_per_kV": factor * fit.b, "r_squared": fit.r_squared,
            "points": fit.n, "fit_over_table_at_last_row": float(at_last / last_value) if last_value else None}


def extrapolation_summary(curve) -> dict | None:
    """How a pump curve with a voltage range (``rom.pump.RingPumpCurve``) is used above its last row:
    ``{"mode", "voltage_range_kV", "pressure_fit", "flow_fit"}`` (the fits only for mode 'fit': a V² + b V, V in
    kV, of the curve's pressure [Pa, its ``pairs`` pairs, times the pressure scale] and free flow [mL/min]); None
    for a curve without a range (eq. 8)."""
    if not hasattr(curve, "voltage_range") or not hasattr(curve, "extrapolation"):
        return None
    lo, hi = curve.voltage_range
    out = {"mode": curve.extrapolation, "voltage_range_kV": [lo / KV, hi / KV]}
    if curve.extrapolation == "fit":
        last = len(curve.voltage_V) - 1
        out["pressure_fit"] = {"of": f"pressure of {curve.pairs:g} pairs",
                               **_fit_summary(curve.pressure_fit, hi, curve.pressure_Pa[last], curve.scale, "Pa")}
        out["flow_fit"] = None if curve.flow_fit is None else {
            "of": "free flow", **_fit_summary(curve.flow_fit, hi, curve.flow_rate_m3_s[last], 1.0 / ML_PER_MIN,
                                              "mL_min")}
    return out
