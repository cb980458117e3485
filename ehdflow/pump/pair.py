"""One electrode pair as a pump: the blocked pressure rise, the free flow and the matched load.

For a periodic pair cell at voltage V this gives the blocked pressure rise
Δp₀ (no net flow), the free flow rate Q₀ (no pressure rise), a loaded state
between them, the electrical power VI, the hydraulic power and the
efficiency = hydraulic power / electrical power.

Coupling (``[flow] coupling``; the coupled solves are in ``ehdflow.coupled``: the two-way one in
``coupled.pair``, the one-way and Picard ones in ``coupled.one_way``; this module makes the pump point
of them):

- ``two_way`` (default): the monolithic Newton solve of potential, charge and
  flow (``ehdflow.coupled``): the charge is convected by the flow it drives.
  Three states per voltage: free (G = 0), loaded (Q = Q₀/2, whose Q·Δp is
  the hydraulic power) and blocked (Q = 0), each checked for stability and
  time-averaged where it is unstable.
- ``one_way`` (approximation): one electric solve without flow, its force
  drives the flow. The efficiency is then Q₀Δp₀/(4VI) of the linear
  characteristic; it is valid only while the flow is slow against the ion
  drift, Re_E = U₀/(K V/G) < 0.05, and a warning says when it is not.
- ``picard`` (for comparison): alternating electric and flow solves with the
  velocity under-relaxed by ``coupling_relaxation`` until Δp₀ and Q₀ change
  by less than ``coupling_tol``.

Every point reports Re = ρU₀h/μ with the liquid's density and the solved
bulk velocity U₀ = Q₀/h (also when the momentum equation is solved as
Stokes flow, which is valid only for Re < 1).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ehdflow.config.units import KV, ML_PER_MIN
from ehdflow.coupled.one_way import CouplingSolve, one_way_coupling, picard_coupling
from ehdflow.flow.characteristic import PairCharacteristic

ONE_WAY_RE_E = 0.05  # one-way coupling is adequate below this electric Reynolds number (docs/coupled.md)
STOKES_RE = 1.0      # Stokes flow is adequate below this Reynolds number


@dataclass(eq=False)
class PumpPoint:
    """Pair-cell pump characteristic at one voltage (SI, per pair; per unit depth where 2D)."""

    voltage: float
    electric: object
    characteristic: object
    scalars: dict
    coupling_history: list = field(default_factory=list)
    wall_time: float = 0.0
    state: object = None
    states: dict = field(default_factory=dict)
    characteristic_samples: list = field(default_factory=list)
    #: the problem the flow fields of ``characteristic`` live on, when not ``electric``'s (two-grid coupling)
    flow_problem: object = None


def pair_pump_point(problem, case, voltage: float, model, state=None, log=None, execution=None) -> PumpPoint:
    """Δp₀, Q₀ and the loaded state of one pair cell at ``voltage`` [V] with ``model`` (a charge model).

    ``state`` is the ``.state`` of the previous voltage's point (continuation); ``execution`` (a
    ``numerics.solvers.ensemble.EnsembleExecution``) where the trajectories of an ensemble time average run
    and are cached (two-way only; None: ``[pump] average_workers`` processes, not cached)."""
    if case.flow.coupling == "two_way" and model.convects_charge:
        return coupled_pump_point(problem, case, voltage, model, state, log=log, execution=execution)
    # a model without charge convection (ohmic conduction): its charge cannot depend on the flow,
    # so the one-way solve is its exact two-way solution
    t0 = time.perf_counter()
    if case.flow.coupling == "two_grid":
        from ehdflow.coupled.two_grid import two_grid_coupling, two_grid_problems

        # ``problem`` is the charge grid (built with the charge-grid keys); the flow keeps the base grid
        problems = two_grid_problems(case, problem)
        flow_problem = problems.flow
        solve = two_grid_coupling(problems, case, voltage, model, state, log=log)
    else:
        coupling = picard_coupling if case.flow.coupling == "picard" else one_way_coupling
        solve = coupling(problem, case, voltage, model, state)
        flow_problem = None
    electric, pc, one_way, history = solve.electric, solve.characteristic, solve.one_way, solve.history
    dp0, q0 = pc.blocked_pressure_rise, pc.free_flow_rate
    current = abs(electric.currents.get("collector", 0.0)) / problem.pairs_per_cell  # A/m per pair
    power = voltage * current  # W/m per unit depth
    scalars = point_scalars(case, problem, voltage, dp0, q0, pc.mean_velocity, pc.linearity_deviation, electric,
                            current, power, q0 * dp0 / 4.0, (q0 * dp0 / (4.0 * power)) if power > 0 else 0.0,
                            case.flow.coupling)
    scalars["flow_state"] = "steady"
    # With one-way coupling the charge ignores the flow, so the mechanical power f·u can exceed the
    # electrical power VI once the flow outruns the ion drift (the ratio of the two is ~Re_E):
    # flag the point rather than report an efficiency that violates energy conservation.
    exact = case.flow.coupling == "two_way" and not model.convects_charge
    scalars["coupling"] = "two_way (no charge convection in the model)" if exact else case.flow.coupling
    scalars.update(coupling_adequacy(case.flow.coupling, scalars["electric_reynolds"]))
    scalars["validity_warnings"] = validity_warnings(case, scalars)
    if history:
        scalars["two_way_change_dp0"] = (dp0 - one_way[0]) / one_way[0] if one_way[0] else float("nan")
        scalars["two_way_change_Q0"] = (q0 - one_way[1]) / one_way[1] if one_way[1] else float("nan")
    samples = [_sample("free" if k == 0 else ("blocked" if k == pc.pressure_rises.size - 1 else f"load_{k}"),
                       q, dp, power, current, "steady")
               for k, (q, dp) in enumerate(zip(pc.flow_rates, pc.pressure_rises))]
    # two-grid: the whole solve (flows and both branches' charges) starts the next voltage
    nxt = solve if flow_problem is not None else electric.state
    return PumpPoint(voltage, electric, pc, scalars, history, time.perf_counter() - t0, state=nxt,
                     characteristic_samples=samples, flow_problem=flow_problem)


def coupling_adequacy(coupling: str, electric_reynolds: float) -> dict:
    """``one_way_adequate``: would the one-way approximation hold at this point (Re_E < ``ONE_WAY_RE_E``),
    whatever coupling was solved; ``coupling_adequate``: does the coupling that was solved hold (two-way and
    Picard always, one-way only where ``one_way_adequate``)."""
    one_way = bool(electric_reynolds < ONE_WAY_RE_E)
    return {"one_way_adequate": one_way, "coupling_adequate": one_way if coupling == "one_way" else True}


def point_scalars(case, problem, voltage, dp0, q0, mean_velocity, linearity_deviation, electric, current, power,
                  hydraulic_power, efficiency, coupling) -> dict:
    """The record of a pump point that every coupling mode reports (SI per pair, per unit depth): the
    voltage [kV], Δp₀ [Pa], Q₀ [m²/s and mL/min per pair], the bulk velocity, Re with the liquid's density,
    the linearity deviation, the electric pressure, current [A/m], electrical and hydraulic power [W/m],
    the efficiency, Re_E = U₀/(KV/G) and the coupling; each mode adds its own keys to it."""
    geom = problem.geometry
    drift = case.liquid.mobility_m2_Vs * voltage / geom.gap
    return {
        "voltage_kV": voltage / KV,
        "blocked_pressure_rise_Pa": dp0,
        "free_flow_rate_m2_s": q0,
        "free_flow_rate_per_pair_mL_min": q0 * geom.depth / ML_PER_MIN,
        "mean_velocity_m_s": mean_velocity,
        "reynolds_height": _reynolds(case, q0),
        "linearity_deviation": linearity_deviation,
        "electric_pressure_rise_Pa": electric.scalars.get("electric_pressure_rise_Pa", float("nan")),
        "current_A_m": current,
        "electrical_power_W_m": power,
        "hydraulic_power_W_m": hydraulic_power,
        "efficiency_matched": efficiency,
        "electric_reynolds": abs(mean_velocity) / drift if drift > 0 else float("inf"),
        "coupling": coupling,
    }


def _sample(branch, flow_rate, pressure_rise, power, current, flow_state, average=None) -> dict:
    """One point of the Δp(Q) characteristic of a pair (SI per unit depth: m²/s, Pa, W/m, A/m).

    A time-averaged state (``average``, a ``numerics.solvers.bdf.TimeAverage`` of its Q for the free state
    and its Δp otherwise) adds the RMS fluctuation, the 95 % half-width of the mean, the half-width at the
    stated confidence (``average_ci``, ``average_confidence``), the window [s], the status of the estimate
    (converged, imprecise, drifting, too_short, inconsistent), its burn-in [s], effective samples, batches and
    the trajectories pooled (with more than one: their means, the p-value that they share one mean and the
    interval's method)."""
    out = {"branch": branch, "flow_rate_m2_s": float(flow_rate), "pressure_rise_Pa": float(pressure_rise),
           "electrical_power_W_m": float(power), "current_A_m": float(current), "flow_state": flow_state}
    if average is not None:
        out.update({"average_rms": float(average.rms), "average_ci95": float(average.ci95),
                    "average_window_s": [float(average.t_start), float(average.t_end)],
                    "average_converged": bool(average.converged),
                    "average_ci": float(average.ci), "average_confidence": float(average.confidence),
                    "average_status": average.status, "average_burn_in_s": float(average.burn_in_s),
                    "average_effective_samples": float(average.effective_samples),
                    "average_batches": int(average.batches),
                    "average_trajectories": int(getattr(average, "trajectories", 1))})
        if getattr(average, "trajectories", 1) > 1:
            out.update({"average_trajectory_means": [float(m) for m in average.trajectory_means],
                        "average_consistency_p": float(average.consistency_p),
                        "average_interval_method": average.interval_method})
    return out


def _reynolds(case, q0: float) -> float:
    """Re = ρ U₀ h / μ = ρ Q₀' / μ with the liquid's density (whatever the momentum equation solved)."""
    liq = case.liquid
    return liq.density_kg_m3 * abs(q0) / liq.viscosity_Pa_s


def validity_warnings(case, scalars) -> list[str]:
    """Plain-language warnings for a point outside its own model's validity, with the key to change."""
    out = []
    if case.flow.coupling == "one_way" and scalars["electric_reynolds"] >= ONE_WAY_RE_E:
        out.append(f"one-way coupling beyond its range: Re_E = {scalars['electric_reynolds']:.3g} >= {ONE_WAY_RE_E} "
                   "(the flow outruns the ion drift); set flow.coupling = \"two_way\"")
    if not case.flow.inertia and scalars["reynolds_height"] >= STOKES_RE:
        out.append(f"Stokes flow beyond its range: Re = {scalars['reynolds_height']:.3g} >= {STOKES_RE:g}; "
                   "set flow.inertia = true")
    eff = scalars.get("efficiency_matched", 0.0)
    if eff > 1.0:
        out.append(f"efficiency {eff:.3g} > 1 violates the energy balance of the approximation; "
                   "set flow.coupling = \"two_way\"")
    return out


def stored_state(state):
    """A pump point's ``.state`` (a ``CoupledPair``, an electric state dict or None) as the plain tree the point
    cache stores without pickle; ``restored_state`` turns it back. A two-grid solve (``CouplingSolve``) is stored
    as its charge state: a resumed curve restarts that voltage's flows from the one-way state."""
    from ehdflow.coupled.pair import CoupledPair

    if isinstance(state, CoupledPair):
        return {"coupled_pair": state.stored()}
    if isinstance(state, CouplingSolve):
        return {"plain": state.electric.state}
    return {"plain": state}


def restored_state(tree):
    """The state of a ``stored_state`` tree (a ``CoupledPair`` unattached until the next point attaches it);
    ValueError for a tree that is neither."""
    from ehdflow.coupled.pair import CoupledPair

    if isinstance(tree, dict) and set(tree) == {"coupled_pair"}:
        return CoupledPair.from_stored(tree["coupled_pair"])
    if isinstance(tree, dict) and set(tree) == {"plain"}:
        return tree["plain"]
    raise ValueError("not a stored pump-point state")


def coupled_pump_point(problem, case, voltage: float, model, state=None, log=None, execution=None) -> PumpPoint:
    """The two-way point: the coupled states of the characteristic, free to blocked (``ehdflow.coupled.pair``)."""
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.flow.parameters import FlowParameters, make_solution

    if not model.convects_charge:
        from ehdflow.errors import CaseError

        raise CaseError("flow.coupling", "two_way", "'one_way' for the model "
                        f"{case.electric.model!r}", "it has no charge convection")
    t0 = time.perf_counter()
    if isinstance(state, CoupledPair):
        pair = state if state.problem is problem else state.attach(problem, case, model, log)
        pair.execution = execution
    else:
        pair = CoupledPair(problem, case, model, log=log, execution=execution)
    states = pair.point(voltage)
    free, loaded, blocked = states["free"], states["loaded"], states["blocked"]
    sysm = pair.system
    ch = sysm.charge
    xe, xf, _ = sysm.split(free.x)
    un = sysm.normal_velocity(xf)
    electric = model.result(problem, case, voltage, ch, xe, un,
                            {"newton_iterations": free.info.iterations, "newton_residuals": free.info.residuals})
    liq = case.liquid
    L, h = problem.pair_length, problem.grid.height
    rho = liq.density_kg_m3 if case.flow.inertia else 0.0

    def flow_solution(st):
        g = -st.pressure_rise / L if st.branch != "free" else 0.0
        return make_solution(sysm.flow, st.x[sysm.sl_f], FlowParameters(rho, liq.viscosity_Pa_s, g),
                             history=st.info.residuals, iterations=st.info.iterations)

    q0, dp0 = free.flow_rate, blocked.pressure_rise
    ordered = sorted(states.values(), key=lambda st: -st.flow_rate)   # free … blocked
    rises = np.array([0.0 if st.branch == "free" else st.pressure_rise for st in ordered])
    rates = np.array([st.flow_rate for st in ordered])
    line_q = q0 * (1.0 - loaded.pressure_rise / dp0) if dp0 else q0
    dev = abs(loaded.flow_rate - line_q) / abs(q0) if q0 else 0.0
    line_all = q0 * (1.0 - rises / dp0) if dp0 else np.full(rates.size, q0)
    dev_all = float(np.max(np.abs(rates - line_all)) / abs(q0)) if q0 else 0.0
    samples = [_sample(st.branch, st.flow_rate, 0.0 if st.branch == "free" else st.pressure_rise,
                       st.power["electric_power_W_m"], st.power["emitter_current_A_m"], st.flow_state,
                       st.average) for st in ordered]
    pc = PairCharacteristic(length=L, height=h, depth=problem.geometry.depth, free_flow_rate=q0,
                            blocked_pressure_rise=dp0, blocked_pressure_gradient=-dp0 / L,
                            pressure_rises=rises, flow_rates=rates, linearity_deviation=dev,
                            mean_velocity=q0 / h, reynolds=_reynolds(case, q0),
                            free_flow=flow_solution(free), blocked_flow=flow_solution(blocked))
    p_el = loaded.power["electric_power_W_m"]
    p_hyd = loaded.flow_rate * loaded.pressure_rise
    scalars = point_scalars(case, problem, voltage, dp0, q0, q0 / h, dev, electric, loaded.power["emitter_current_A_m"],
                            p_el, p_hyd, p_hyd / p_el if p_el > 0 else 0.0, "two_way")
    scalars.update({
        "loaded_flow_rate_m2_s": loaded.flow_rate,
        "loaded_pressure_rise_Pa": loaded.pressure_rise,
        "characteristic_linearity_deviation": dev_all,
        "current_free_A_m": free.power["emitter_current_A_m"],
        "current_blocked_A_m": blocked.power["emitter_current_A_m"],
        "energy_identity_residual": max(st.power["energy_identity_residual"] for st in states.values()),
        **coupling_adequacy("two_way", scalars["electric_reynolds"]),
    })
    for name, st in states.items():
        scalars[f"{name}_flow_state"] = st.flow_state
        scalars[f"{name}_growth_rate_1_s"] = st.growth_rate
        scalars[f"{name}_frequency_Hz"] = st.frequency_Hz
        scalars[f"{name}_newton_iterations"] = st.info.iterations
        if st.average is not None:
            scalars[f"{name}_rms"] = st.average.rms
            scalars[f"{name}_ci95"] = st.average.ci95
            scalars[f"{name}_ci"] = st.average.ci
            scalars[f"{name}_average_confidence"] = st.average.confidence
            scalars[f"{name}_average_status"] = st.average.status
            scalars[f"{name}_average_window_s"] = [st.average.t_start, st.average.t_end]
    order = ("time_averaged", "steady_unstable", "steady_stable")
    scalars["flow_state"] = next(s for s in order if any(st.flow_state == s for st in states.values()))
    scalars["validity_warnings"] = validity_warnings(case, scalars) + [n for st in states.values() for n in st.notes]
    history = [r for st in states.values() for r in st.info.residuals]
    return PumpPoint(voltage, electric, pc, scalars, history, time.perf_counter() - t0, state=pair, states=states,
                     characteristic_samples=samples)
