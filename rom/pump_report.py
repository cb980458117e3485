"""What drives the ring, in words for its summaries: the pump's response and where it comes from.

A pump response file (``pump_response.json`` of ``ehdflow ring pump-response``,
named by ``pump.response`` / ``--pump-response`` or found beside the pump
curve) gives τ_on, τ_off and the dead times; only without one is the
fallback ``pump.response_time_ms`` used. A robot that sets the fallback while
a file is read would otherwise lose it without a word: ``response_summary``
says so (``pump_response_note``), and the ring commands print that note.
"""

from __future__ import annotations

from ehdflow.config.units import MS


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
