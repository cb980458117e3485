"""The step response of the blocked pair cell: the coupled system switched on from rest, and off.

Two BDF2 runs (``numerics.solvers.bdf.bdf2``) of the monolithic system with
the closure Q = 0 at every instant (the blocked state of ``pair``), recording
the pressure rise per pair Δp(t) = −G(t) L:

* **on**: from rest (the Laplace potential, no charge, no flow) with V
  applied at t = 0, for ``on_transit_times`` ion transit times
  t_tr = d²/(K V), steps of t_tr/``steps_per_transit``;
* **off**: from the steady blocked state at V with 0 V from t = 0: first
  ``fine_steps`` steps of t_tr/(10 ``steps_per_transit``), then
  ``off_transit_times`` transit times at the normal step. The Newton
  residual scales of the off run are those at V (at 0 V they would be zero).

``ehdflow.jobs.pump_response`` fits the runs and writes them.
"""

from __future__ import annotations

from dataclasses import dataclass

from ehdflow.config.units import KV
from ehdflow.numerics.solvers.bdf import TimeHistory, bdf2


class _FixedScales:
    """The coupled system with the residual and unknown scales of another voltage (the off run at 0 V)."""

    def __init__(self, system, voltage: float):
        self._system, self._voltage = system, voltage

    def __getattr__(self, name):
        return getattr(self._system, name)

    def scales(self, voltage):
        return self._system.scales(self._voltage)

    def unknown_scales(self, voltage, x):
        return self._system.unknown_scales(self._voltage, x)


@dataclass(frozen=True, eq=False)
class StepRuns:
    """The on and off histories (times [s], Δp per pair [Pa]), the pressure at rest and of the steady
    blocked state [Pa], the ion transit time and the time step [s]."""

    on: TimeHistory
    off: TimeHistory
    rest_pressure_Pa: float
    steady_pressure_Pa: float
    transit_time_s: float
    time_step_s: float


def step_runs(case, voltage: float, steps_per_transit: int = 20, on_transit_times: float = 10.0,
              off_transit_times: float = 5.0, fine_steps: int = 20, log=None) -> StepRuns:
    """The on and off runs of the blocked pair cell of ``case`` at ``voltage`` [V]."""
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model

    problem = build_problem(case, 0)
    model = get_model(case.electric.model)
    pair = CoupledPair(problem, case, model)
    sysm = pair.system_at(voltage)
    sysm.set_closure("flow", 0.0)
    tt = sysm.time_scale(voltage)
    dt = tt / steps_per_transit
    obs = pair.observe("blocked")        # Δp per pair = −G × the pair length

    x_rest = sysm.pack(model.cold(sysm.charge, voltage))
    _, _, on = bdf2(sysm, voltage, x_rest, dt, int(round(on_transit_times * steps_per_transit)), obs)
    if log:
        log(f"    {voltage / KV:g} kV: step on, {len(on.times)} steps in {on.wall_time:.1f} s")
    x_ss, _ = pair.steady("blocked", voltage)
    sysm = pair.system
    sysm.set_closure("flow", 0.0)
    p_ss = obs(x_ss)
    off_base = pair.system_at(0.0)   # the charge system at 0 V (no injection); same unknowns
    off_base.set_closure("flow", 0.0)
    off_sys = _FixedScales(off_base, voltage)
    x, _, off = bdf2(off_sys, 0.0, x_ss, dt / 10, fine_steps, obs)
    x, _, off = bdf2(off_sys, 0.0, x, dt, int(round(off_transit_times * steps_per_transit)), obs, history=off)
    if log:
        log(f"    {voltage / KV:g} kV: step off, {len(off.times)} steps in {off.wall_time:.1f} s")
    return StepRuns(on, off, 0.0, p_ss, tt, dt)
