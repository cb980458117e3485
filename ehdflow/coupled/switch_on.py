"""Which state does a pump select when it is switched on? Time integration from rest.

The pump curve follows each branch by continuation in voltage from rest (the
order a bench test ramps its voltage). Steady states of the pair cell are not
unique, so that need not be the state a pump reaches when it is switched on at
full voltage. ``switch_on`` integrates the cell from rest — the Laplace
potential, no space charge, liquid at rest — with the voltage applied at t = 0
(variable-step BDF2, ``transient.AdaptiveBDF2``, its step from the local
error, so it lengthens as the cell settles), then polishes the end state by
Newton's method. ``SwitchOn.matches(x)`` tells whether that is the state a
continuation reached.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehdflow.config.units import KV
from ehdflow.errors import ConvergenceError
from ehdflow.numerics.solvers.bdf import AdaptiveBDF2, TimeHistory
from ehdflow.numerics.solvers.newton import NewtonInfo

#: integration time in viscous times h²ρ/μ of the channel (the spin-up of the flow), and at least this many
#: transit times of the ions
VISCOUS_TIMES, TRANSIT_TIMES = 6.0, 40.0
#: largest step in transit times (the constant step the time averages used before they became adaptive).
#: The error estimate sees a settling state, but longer steps step over the cell's oscillations, which BDF2
#: then damps (by ≈ (ωΔt)⁴/4 a step): at 2 transit times a step the shipped pump's free state at 2 kV, with
#: a growing 8 Hz mode, settled exactly on its unstable steady state. Even at this step a weakly growing
#: mode faster than about 1/(2 t_transit) is damped more than it grows, which is why ``ehdflow switch-on``
#: reports the leading eigenvalue of the state a run settles on.
MAX_STEP_TRANSITS = 0.25


@dataclass(eq=False)
class SwitchOn:
    """End of a switch-on run at ``voltage`` [V]: the state at ``t_end`` [s], the steady state Newton
    reaches from it (None if it did not converge: the cell has not settled, or settles on no steady
    state), the observed history (Δp per pair [Pa] or Q [m²/s] against t [s]) and the scaled
    unknowns' norm of (x_end − steady) (how far from steady the run ended)."""

    branch: str
    voltage: float
    t_end: float
    x_end: np.ndarray
    steady: np.ndarray | None
    history: TimeHistory
    distance: float
    scales: np.ndarray

    def matches(self, x, tol: float = 1e-6) -> bool:
        """Whether the polished switch-on state is ``x`` to ``tol`` of the unknown scales (max norm)."""
        if self.steady is None:
            return False
        return float(np.max(np.abs((self.steady - x) / self.scales))) <= tol

    def difference(self, x) -> float:
        """max |steady − x| over the unknown scales (inf without a steady end state)."""
        if self.steady is None:
            return float("inf")
        return float(np.max(np.abs((self.steady - x) / self.scales)))


def settle_time(pair, voltage: float) -> float:
    """Default integration time [s]: ``VISCOUS_TIMES`` viscous times of the channel height, at least
    ``TRANSIT_TIMES`` ion transit times."""
    sysm = pair.system_at(voltage)
    h = sysm.grid.height
    viscous = h * h * sysm.rho / sysm.mu if sysm.rho > 0 else 0.0
    return max(VISCOUS_TIMES * viscous, TRANSIT_TIMES * sysm.charge.transit_time(voltage))


def switch_on(pair, branch: str, voltage: float, t_end: float | None = None, rtol_time: float = 1e-3,
              log=None) -> SwitchOn:
    """Integrate ``pair`` (a ``CoupledPair``) from rest with ``voltage`` [V] applied at t = 0, under the
    closure of ``branch`` ("free": no mean pressure gradient; "blocked": no net flow; a load: its
    prescribed flow, which needs the free flow ``pair._q0``), to ``t_end`` [s] (default
    ``settle_time``), then Newton from the end state. Returns a ``SwitchOn``."""
    sysm = pair.system_at(voltage)
    sysm.set_closure(*pair.closure(branch, voltage))
    x0 = sysm.pack(pair.model.cold(sysm.charge, voltage))
    tt = sysm.charge.transit_time(voltage)
    t_end = settle_time(pair, voltage) if t_end is None else float(t_end)
    run = AdaptiveBDF2(sysm, voltage, x0, dt=tt / 50.0, dt_max=min(t_end / 20.0, MAX_STEP_TRANSITS * tt),
                       rtol=rtol_time, solver=pair.solver)
    hist = TimeHistory()
    observe = pair.observe(branch)
    n_win = 10
    for k in range(1, n_win + 1):
        run.advance(k * t_end / n_win, observe, hist)
        if log:
            log(f"    switch-on {branch} {voltage / KV:.4g} kV: t = {hist.times[-1]:.3g} s, {len(hist.times)} steps, "
                f"observed {hist.values[-1]:.5g}")
    x_end = run.x
    scales = sysm.unknown_scales(voltage, x_end)
    try:
        steady, _ = pair._newton(branch, voltage, x_end, NewtonInfo(), start="newton", fail_fast=True)
        distance = float(np.max(np.abs((x_end - steady) / scales)))
    except ConvergenceError:
        steady, distance = None, float("inf")
    return SwitchOn(branch, voltage, t_end, x_end, steady, hist, distance, scales)
