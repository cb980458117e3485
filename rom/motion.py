"""The ring's motion in the paper's terms: linear speed [mm/s] and distance [mm] beside rad/s, and the cost of
transport (Fig. 9d, Table 1).

Rolling without slip on its outer radius R1 (``ring.outer_radius_mm``), the
ring's centre moves x = R1 θ: the linear speed is v = R1 ω and the distance
travelled R1 (θ_end − θ_0).

The cost of transport is the dimensionless CoT = P / (m g v), with m = m1 + m2 (ring and liquid), g gravity,
v = R1 |ω| the steady linear speed (``rom.metrics`` window) and P the mean electrical power over the same
window, P = ⟨V(t) I_pair(V(t)) N_wet(t)⟩: the drive voltage times the current of one pair from the pump curve
(``current_per_pair_uA`` of an ehdflow pump curve or pump file, not calibrated: C_p and C_q scale pressure and
flow only) times the pairs the slug wets (a dry pair conducts no current). Without a current in the pump curve
(the polynomial eqs. 8-9) it is "not available".
"""

from __future__ import annotations

import numpy as np

from ehdflow.config.units import KV, MM

NOT_AVAILABLE = "not available: the pump curve carries no current (eqs. 8-9 have none; an ehdflow pump curve or " \
                "pump file does)"


def motion_columns(params, res) -> dict:
    """CSV columns of a run (all samples but the last, as ``time_response.csv``): the ring centre's position
    ``ring_centre_position_mm`` = R1 (θ − θ0) and ``linear_speed_mm_s`` = R1 ω."""
    r1 = params.ring.outer_radius
    return {"ring_centre_position_mm": r1 * (res.theta[:-1] - res.theta[0]) / MM,
            "linear_speed_mm_s": r1 * res.omega[:-1] / MM}


def _window(params, res):
    t = np.asarray(res.t)
    window = min(params.classifier.window_periods / res.frequency, t[-1] - t[0]) if res.frequency > 0 else t[-1]
    return t >= t[-1] - window


def electrical_power(params, res) -> tuple:
    """(mean electrical power [W] over the classifier's window, note); (None, why) without a pump current."""
    from rom.dynamics import RingModel

    curve = params.pump.curve
    if getattr(curve, "current_per_pair", None) is None or curve.current_per_pair(0.0) is None:
        return None, NOT_AVAILABLE
    model = RingModel.from_params(params)
    sel = _window(params, res)
    v = np.abs(np.asarray(res.voltage)[sel])
    current = np.array([curve.current_per_pair(x) for x in v])
    wet = np.array([model.wetted_pairs(p) for p in np.asarray(res.phi)[sel]])
    note = "V(t) × current per pair of the pump curve × wetted pairs, averaged over the classifier window " \
           "(current not calibrated)"
    last = getattr(curve, "voltage_range", (0.0, np.inf))[1]
    if v.size and v.max() > last * (1 + 1e-9):
        note += (f"; above the curve's last row ({last / KV:g} kV) the current is held at that row's value "
                 "(an underestimate: it grows with V)")
    return float(np.mean(v * current * wet)), note


def motion_summary(params, res, motion) -> dict:
    """Linear speed and distance (mm, mm/s) and the cost of transport of run ``res`` with ``motion``
    (``rom.metrics.Motion``) for a ring summary."""
    r1 = params.ring.outer_radius
    duration = float(res.t[-1] - res.t[0])
    distance = r1 * float(res.theta[-1] - res.theta[0])
    speed = r1 * motion.net_speed
    power, note = electrical_power(params, res)
    mass = params.ring.mass + params.liquid_mass
    out = {"ring_radius_mm": r1 / MM, "steady_linear_speed_mm_s": speed / MM,
           "distance_travelled_mm": distance / MM,
           "mean_linear_speed_mm_s": distance / duration / MM if duration > 0 else 0.0,
           "linear_speed_note": "v = R1 ω, x = R1 θ: rolling without slip on ring.outer_radius_mm",
           "electrical_power_W": power, "robot_mass_g": mass * 1e3}
    moving = abs(motion.net_speed) >= params.classifier.creep_speed
    if power is None:
        out.update(cost_of_transport=None, cost_of_transport_note=note)
    elif not moving:
        out.update(cost_of_transport=None, cost_of_transport_note="not defined: the ring does not move")
    else:
        out.update(cost_of_transport=power / (mass * params.simulation.gravity * abs(speed)),
                   cost_of_transport_note=f"P / (m g v), m = ring + liquid; P = {note}")
    return out
