"""Static model: hydrostatic slug lift, driving torque and start-to-roll voltage.

With the ring held still (theta = 0, so phi = psi) the pump pressure p
balances the head difference of the slug's two ends,

    p = N_wet(psi) p_pair(V) = rho g * 2 R2 sin(beta) sin(psi),

which is the same statement as the torque balance p A R2 = m2 g r sin(psi)
(m2 = 2 rho A R2 beta, r = R2 sin(beta)/beta). The gravity torque of the
lifted slug about the contact point, m2 g r sin(psi), must exceed the
break-away rolling-resistance torque k1 R1 (m1 + m2) g for the ring to start.
The slug's centre of mass rises by r (1 - cos psi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from rom.slug import electrode_half_extents, slug_geometry, wetted_pairs


@dataclass(frozen=True)
class StaticLift:
    """Static equilibrium of the slug at one voltage (SI)."""

    voltage: float          # V
    pressure: float         # Pa, pump pressure at equilibrium
    wetted_pairs: float
    slug_angle: float       # psi [rad]; nan if the pump pushes the slug over the top
    lift_height: float      # m, rise of the slug's centre of mass
    driving_torque: float   # N m, m2 g r sin(psi) about the contact point
    over_the_top: bool


def rolling_resistance_torque(params, static: bool = True) -> float:
    """k1 R1 (m1 + m2) g [N m] (times the break-away ratio if ``static``)."""
    r = params.ring
    tau = r.rolling_resistance * r.outer_radius * (r.mass + params.liquid_mass) \
        * params.simulation.gravity
    return tau * (r.static_resistance_ratio if static else 1.0)


def static_lift(params, voltage: float) -> StaticLift:
    """Hydrostatic equilibrium of the slug with the ring held (voltage in V)."""
    slug = slug_geometry(params)
    ext = electrode_half_extents(params)
    pairs = params.electrodes.pairs
    mech = params.mechanisms
    centres = tuple(mech.arc_centres) if mech.electrode_arc_positions else None
    p_pair = params.pump.curve.pressure_per_pair(voltage)
    rho_g = params.liquid.density * params.simulation.gravity
    head = rho_g * slug.head_factor  # Pa per unit sin(psi)
    m2gr = slug.mass * params.simulation.gravity * slug.com_radius

    def imbalance(psi):
        return p_pair * wetted_pairs(psi, slug.half_angle, pairs, ext, centres) - head * math.sin(psi)

    if p_pair <= 0.0:
        return StaticLift(voltage, 0.0, wetted_pairs(0.0, slug.half_angle, pairs, ext, centres),
                          0.0, 0.0, 0.0, False)
    if imbalance(math.pi / 2) > 0.0:
        n = wetted_pairs(math.pi / 2, slug.half_angle, pairs, ext, centres)
        return StaticLift(voltage, p_pair * n, n, math.nan, math.nan, m2gr, True)
    # first equilibrium above the bottom: scan, then bracket
    grid = np.linspace(0.0, math.pi / 2, 181)
    vals = [imbalance(x) for x in grid]
    k = next(i for i in range(1, len(grid)) if vals[i] <= 0.0)
    psi = brentq(imbalance, grid[k - 1], grid[k], xtol=1e-14) if vals[k] < 0 else grid[k]
    n = wetted_pairs(psi, slug.half_angle, pairs, ext, centres)
    return StaticLift(voltage, p_pair * n, n, psi, slug.com_radius * (1.0 - math.cos(psi)),
                      m2gr * math.sin(psi), False)


def threshold_voltage(params, v_max=None) -> float:
    """Smallest DC voltage [V] whose static lift breaks the ring away (nan if none up to ``v_max``: the drive's
    largest voltage, or the pump curve's last row when the curve may not be extrapolated)."""
    if v_max is None:
        v_max = params.drive.max_voltage
        curve = params.pump.curve
        if getattr(curve, "extrapolation", "constant") == "none":
            v_max = min(v_max, curve.voltage_range[1])
    tau = rolling_resistance_torque(params, static=True)

    def margin(v):
        return static_lift(params, v).driving_torque - tau

    if margin(v_max) < 0.0:
        return math.nan
    lo = 0.0
    if margin(lo) >= 0.0:
        return 0.0
    return brentq(margin, lo, v_max, xtol=1e-6)
