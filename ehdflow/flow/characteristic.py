"""Pump characteristic of one periodic electrode-pair cell.

For a periodic cell of length L (one electrode pair) driven by the body force
f, an imposed mean pressure gradient G mimics the load: the pressure rise
across the cell is Δp = p(x0 + L) - p(x0) = -G L. The characteristic is the
flow rate as a function of that pressure rise:

* free flow Q₀ : Δp = 0 (no load);
* blocked pressure rise Δp₀ : the Δp at which the net flow vanishes;
* the Δp(Q) curve in between, sampled at a few loads; at low Reynolds number
  the problem is linear and the curve is the straight line Q = Q₀ (1 - Δp/Δp₀).

The 2-D results are per unit depth (Q' in m²/s). The per-pump flow rate uses
the channel depth (the electrode overlap, 8 mm by default) as the third
dimension: Q = Q' · depth [m³/s], side-wall friction ignored. Pressures from a
cell of N pairs in series add: Δp₀(N pairs) = N Δp₀ (ideal staging).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehdflow.errors import CaseError, ConvergenceError
from ehdflow.flow.steady import solve_steady_flow

__all__ = ["PairCharacteristic", "pair_characteristic", "blocked_state", "stokes_conductance"]


@dataclass(frozen=True, eq=False)
class PairCharacteristic:
    """Pump characteristic of one electrode-pair cell (SI units).

    free_flow_rate Q₀ [m²/s] per unit depth (Δp = 0);
    blocked_pressure_rise Δp₀ [Pa] across one pair cell (Q = 0), = -G_blocked L;
    blocked_pressure_gradient G_blocked [Pa/m];
    pressure_rises [Pa] and flow_rates [m²/s]: the sampled Δp(Q) curve;
    linearity_deviation : max |Q(Δp) - Q₀ (1 - Δp/Δp₀)| / |Q₀| over the samples
        (0 for a linear characteristic; the curvature caused by inertia);
    depth [m] : third dimension; free_flow_rate_per_pump Q₀·depth [m³/s];
    mean_velocity U₀ = Q₀ / height [m/s];
    reynolds Re = ρ U₀ height / μ (channel height as length scale);
    hydraulic_resistance Δp₀ / Q₀ [Pa·s/m²] per unit depth;
    free_flow, blocked_flow : the two FlowSolutions.
    """

    length: float
    height: float
    depth: float
    free_flow_rate: float
    blocked_pressure_rise: float
    blocked_pressure_gradient: float
    pressure_rises: np.ndarray
    flow_rates: np.ndarray
    linearity_deviation: float
    mean_velocity: float
    reynolds: float
    free_flow: object
    blocked_flow: object

    @property
    def free_flow_rate_per_pump(self) -> float:
        """Q₀ · depth [m³/s]: the 2-D result extruded over the channel depth."""
        return self.free_flow_rate * self.depth

    @property
    def hydraulic_resistance(self) -> float:
        return self.blocked_pressure_rise / self.free_flow_rate if self.free_flow_rate else np.inf

    def summary(self) -> dict:
        return {
            "free_flow_rate_m2_per_s": self.free_flow_rate,
            "free_flow_rate_per_pump_m3_per_s": self.free_flow_rate_per_pump,
            "depth_m": self.depth,
            "blocked_pressure_rise_Pa": self.blocked_pressure_rise,
            "mean_velocity_m_per_s": self.mean_velocity,
            "reynolds_height": self.reynolds,
            "linearity_deviation": self.linearity_deviation,
            "pressure_rises_Pa": self.pressure_rises.tolist(),
            "flow_rates_m2_per_s": self.flow_rates.tolist(),
        }


#: the |Q|/|Q₀| accepted as blocked when the secant stagnates (two solves returning the same Q: the flow solve's
#: tolerance, relative to the forcing, reached before |Q| ≤ flow_tol |Q₀|); Δp₀ is then off by about this fraction
STAGNATION_ACCEPT = 1e-6


def pair_characteristic(grid, rho: float, mu: float, body_force=None, solid=None, depth: float = 8e-3,
                        n_points: int = 5, face_force=None, tol: float = 1e-10,
                        flow_tol: float = 1e-9, max_secant: int = 20, pairs_per_cell: int = 1,
                        convection_scheme: str = "central") -> PairCharacteristic:
    """Free flow, blocked pressure rise and Δp(Q) curve of one periodic pair cell.

    grid must be periodic in x (length L = grid.length [m]); body_force (fx, fy)
    [N/m³] at cell centres (e.g. the Coulomb force q E), solid the electrode
    mask, depth [m] the channel depth used as third dimension. The blocked
    state is found by secant iteration on Q(G) until |Q| <= flow_tol |Q₀|
    (one step when the flow is linear in G), or until two successive solves
    return the same Q with |Q| <= ``STAGNATION_ACCEPT`` |Q₀| (the flow solve's
    own precision, seen with wall-concentrated forces); n_points >= 2 loads
    Δp = Δp₀ k / (n_points - 1) are sampled. A cell of ``pairs_per_cell``
    pairs in series reports the pressure rise per pair, −G L / pairs_per_cell.
    ``convection_scheme``: of the momentum equation (``flow.convection``).
    """
    if not grid.periodic_x:
        raise CaseError("grid.periodic_x", False, "True (a pair cell is periodic in x)")
    if not (depth > 0 and np.isfinite(depth)):
        raise CaseError("flow.depth", depth, "> 0 m")
    if n_points < 2:
        raise CaseError("flow.n_points", n_points, ">= 2")
    L, h = grid.length / pairs_per_cell, grid.height
    kw = dict(body_force=body_force, solid=solid, face_force=face_force, tol=tol,
              convection_scheme=convection_scheme)

    free = solve_steady_flow(grid, rho, mu, **kw)
    q0 = free.flow_rate
    # hydraulic conductance dQ/dG of the cell from the Stokes problem (exact when linear)
    conductance = stokes_conductance(grid, mu, solid, tol)
    g, blocked = blocked_state(grid, rho, mu, free, conductance, flow_tol=flow_tol, max_secant=max_secant, **kw)
    dp0 = -g * L
    rises = dp0 * np.linspace(0.0, 1.0, n_points)
    rates = np.empty(n_points)
    rates[0], rates[-1] = q0, blocked.flow_rate
    prev = free
    for k in range(1, n_points - 1):
        prev = solve_steady_flow(grid, rho, mu, pressure_gradient=-rises[k] / L, initial=prev, **kw)
        rates[k] = prev.flow_rate
    line = q0 * (1.0 - rises / dp0) if dp0 != 0.0 else np.full(n_points, q0)
    dev = float(np.max(np.abs(rates - line)) / abs(q0)) if q0 != 0.0 else 0.0
    u0 = q0 / h
    return PairCharacteristic(length=L, height=h, depth=float(depth), free_flow_rate=q0,
                              blocked_pressure_rise=dp0, blocked_pressure_gradient=g,
                              pressure_rises=rises, flow_rates=rates, linearity_deviation=dev,
                              mean_velocity=u0, reynolds=rho * abs(u0) * h / mu,
                              free_flow=free, blocked_flow=blocked)


def stokes_conductance(grid, mu: float, solid, tol: float = 1e-10) -> float:
    """dQ'/dG [m⁴/(Pa·s)] of the cell: the Stokes flow rate of a unit pressure gradient."""
    return solve_steady_flow(grid, 0.0, mu, solid=solid, pressure_gradient=1.0, tol=tol).flow_rate


def blocked_state(grid, rho: float, mu: float, free, conductance: float, g_start: float | None = None,
                  initial=None, flow_tol: float = 1e-9, max_secant: int = 20, **kw):
    """(G_blocked [Pa/m], the FlowSolution with Q = 0) of the cell whose free flow (G = 0) is ``free``.

    Secant iteration on Q(G) from ``g_start`` (default −Q₀/conductance) warm-started from ``initial``
    (default ``free``), until |Q| <= flow_tol |Q₀|, |Q| at the round-off of the forcing, or two successive
    solves return the same Q with |Q| <= ``STAGNATION_ACCEPT`` |Q₀|; ``kw``: the forcing and solver
    arguments of ``solve_steady_flow`` (body_force, face_force, solid, tol, convection_scheme)."""
    q0 = free.flow_rate
    if q0 == 0.0:
        return 0.0, free
    h = grid.height
    g_prev, q_prev, sol = 0.0, q0, free if initial is None else initial
    g = -q0 / conductance if g_start is None else g_start
    # round-off level of a flow rate: the Poiseuille flow of the largest body force and of the gradient g
    body_force, face_force = kw.get("body_force"), kw.get("face_force")
    fmax = 0.0 if body_force is None else float(np.nanmax(np.abs(np.nan_to_num(np.asarray(body_force[0])))))
    if face_force is not None:
        fmax = max(fmax, float(np.max(np.abs(np.nan_to_num(np.asarray(face_force[0]))))))
    floor = 1e-12 * (fmax * h ** 3 / mu + abs(conductance * g))
    history = [abs(q0)]
    for _ in range(max_secant):
        blocked = solve_steady_flow(grid, rho, mu, pressure_gradient=g, initial=sol, **kw)
        q = blocked.flow_rate
        history.append(abs(q) / abs(q0))
        if abs(q) <= flow_tol * abs(q0) or abs(q) <= floor:
            return g, blocked  # converged, or |Q| at the round-off of the forcing (a nearly force-free cell)
        if len(history) > 2 and q == q_prev and abs(q) <= STAGNATION_ACCEPT * abs(q0):
            return g, blocked  # the warm-started solve returns the same state: |Q| is at the precision of the solve
        slope = (q - q_prev) / (g - g_prev) if g != g_prev else conductance
        if slope == 0.0 or not np.isfinite(slope):
            slope = conductance  # a flat secant (e.g. identical solves): fall back to the Stokes conductance
        g_prev, q_prev, sol = g, q, blocked
        g = g - q / slope
    raise ConvergenceError("blocked-flow secant on Q(G)", history, flow_tol, blocked)
