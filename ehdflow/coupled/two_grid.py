"""Two-way coupling with the charge on its own grid (``flow.coupling = "two_grid"``).

The grid error of the pump's numbers is the charge transport's: the injected plume's edge is a contact
discontinuity at the pump's cell Péclet numbers, carried by the wall jet, and its first-order flux converges
at order ½ (docs/grid_convergence.md). The flow of a fixed force converges at order 1.3–1.9 on the shipped
grid. So the charge and potential are solved on a charge grid that resolves the plume's edge and the
injection layer (the ``grid.injection_layer_cells`` / ``grid.charge_layer_*`` keys shape it), and the flow on
the base grid without them:

    velocity (flow grid) --ψ--> charge grid: charge and potential in that velocity (Newton, warm-started)
    Coulomb force (charge grid) --conservative restriction--> flow grid: free or blocked flow (Navier–Stokes)

alternated per branch (free: G = 0; blocked: Q = 0): a fixed point of the flow-grid velocity, under-relaxed
by ``flow.coupling_relaxation`` and Anderson-accelerated, until Δp₀ and Q₀ change by less than
``flow.coupling_tol`` and the velocity's residual |G(x) − x|/|G(x)| is below it (``flow.max_coupling``
iterations). On one grid (no charge-grid keys) it converges to the monolithic solve's states.
Transfers: ``coupled.grid_transfer``. Steady states only: no stability check or time average (the
monolithic solve of ``coupled.pair`` has them, on one grid).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ehdflow.coupled.forces import face_coulomb_force
from ehdflow.coupled.grid_transfer import free_faces, restrict_face_force, transfer_velocity
from ehdflow.coupled.one_way import CouplingSolve
from ehdflow.domain.problem import build_problem
from ehdflow.errors import CaseError, ConvergenceError
from ehdflow.flow.characteristic import PairCharacteristic, blocked_state, stokes_conductance
from ehdflow.flow.steady import solve_steady_flow
from ehdflow.numerics.anderson import AndersonMixer

__all__ = ["TwoGridProblems", "two_grid_problems", "two_grid_coupling"]


@dataclass(frozen=True, eq=False)
class TwoGridProblems:
    """The pair cell on its flow grid (``flow``) and on its charge grid (``charge``)."""

    flow: object
    charge: object

    @cached_property
    def free_faces(self) -> tuple:
        """(the charge grid's, the flow grid's) free faces (``grid_transfer.free_faces``), computed once."""
        return free_faces(self.charge.tags.fluid), free_faces(self.flow.tags.fluid)


def flow_grid_case(case):
    """``case`` with the charge-grid keys off: the grid the flow is solved on."""
    return replace(case, grid=replace(case.grid, injection_layer_cells=0.0, charge_layer_h_mm=0.0, charge_refine=0,
                                      charge_growth_x=0.0))


def two_grid_problems(case, charge_problem=None) -> TwoGridProblems:
    """The flow grid's problem and the charge grid's (``charge_problem`` if given, else built) of ``case``; the
    flow grid gets the charge problem's extra refinements (a grid study refines both)."""
    charge = build_problem(case) if charge_problem is None else charge_problem
    return TwoGridProblems(build_problem(flow_grid_case(case), charge.refine_extra), charge)


#: iterates kept by the Anderson acceleration of the two-grid fixed point
ANDERSON_DEPTH = 5


def _pack(flow) -> np.ndarray:
    return np.concatenate([flow.u_faces.ravel(), flow.v_faces.ravel()])


def _unpack(grid, x):
    n = (grid.nx + 1) * grid.ny
    return x[:n].reshape(grid.nx + 1, grid.ny), x[n:].reshape(grid.nx, grid.ny + 1)


def restricted_force(problems: TwoGridProblems, electric):
    """The Coulomb face force [N/m³] of a charge-grid ``electric`` result on the flow grid's faces."""
    g = problems.charge.grid
    source = face_coulomb_force(g, electric.phi, electric.charge)
    free_src, free_dst = problems.free_faces
    source = (np.where(free_src[0], source[0], 0.0), np.where(free_src[1], source[1], 0.0))
    return restrict_face_force(g, source, problems.flow.grid, target_free=free_dst)


class _Flows:
    """The free (G = 0) and blocked (Q = 0) flows of a face force on the flow grid, warm-started."""

    def __init__(self, problem, case):
        liq = case.liquid
        self.problem = problem
        self.rho = liq.density_kg_m3 if case.flow.inertia else 0.0
        self.mu = liq.viscosity_Pa_s
        self.kw = dict(solid=~problem.tags.fluid, tol=case.flow.tol, convection_scheme=case.flow.convection_scheme)
        self.conductance = stokes_conductance(problem.grid, self.mu, self.kw["solid"], case.flow.tol)

    def free(self, force, initial=None):
        return solve_steady_flow(self.problem.grid, self.rho, self.mu, face_force=force, initial=initial, **self.kw)

    def blocked(self, force, g_start=None, initial=None, free=None):
        """(G [Pa/m], the blocked FlowSolution); the secant starts at ``g_start`` from ``initial``, or (no
        ``g_start``) at −Q₀/conductance from ``free``, the free flow of this force."""
        grid = self.problem.grid
        if g_start is None:
            return blocked_state(grid, self.rho, self.mu, free, self.conductance, face_force=force, **self.kw)
        # warm: the free flow of this force is not needed; Q₀ only scales the secant's stopping test
        start = solve_steady_flow(grid, self.rho, self.mu, face_force=force, pressure_gradient=g_start,
                                  initial=initial, **self.kw)
        ref = replace(start, flow_rate=start.flow_rate - self.conductance * g_start)  # ≈ Q₀ (linear estimate)
        return blocked_state(grid, self.rho, self.mu, ref, self.conductance, g_start=g_start, initial=start,
                             face_force=force, **self.kw)

    def characteristic(self, free, g, blocked) -> PairCharacteristic:
        """The two-point characteristic (free, blocked; linear between) per pair and unit depth."""
        p = self.problem
        L, h = p.grid.length / p.pairs_per_cell, p.grid.height
        q0, dp0 = free.flow_rate, -g * L
        u0 = q0 / h
        return PairCharacteristic(length=L, height=h, depth=p.geometry.depth, free_flow_rate=q0,
                                  blocked_pressure_rise=dp0, blocked_pressure_gradient=g,
                                  pressure_rises=np.array([0.0, dp0]), flow_rates=np.array([q0, blocked.flow_rate]),
                                  linearity_deviation=float("nan"), mean_velocity=u0,
                                  reynolds=self.rho * abs(u0) * h / self.mu, free_flow=free, blocked_flow=blocked)


def flow_grid_characteristic(problems: TwoGridProblems, case, electric) -> PairCharacteristic:
    """The one-way free and blocked flows, on the flow grid, of the Coulomb force of a charge-grid
    ``electric`` result (restricted by ``restricted_force``): the two-point characteristic per pair."""
    flows = _Flows(problems.flow, case)
    force = restricted_force(problems, electric)
    free = flows.free(force)
    g, blocked = flows.blocked(force, free=free)
    return flows.characteristic(free, g, blocked)


def two_grid_coupling(problems: TwoGridProblems, case, voltage: float, model, state=None,
                      log=None, branches=("free", "blocked")) -> CouplingSolve:
    """Δp₀ and Q₀ of the two-way steady states with the charge on ``problems.charge`` and the flow on
    ``problems.flow`` (module docstring). ``state``: a charge-grid electric state to start from, or the
    ``CouplingSolve`` of a previous voltage (its flows and charges start the iteration); ``log``:
    called with a line per iteration; ``branches``: the states iterated (one alone for a study; the other
    keeps its one-way value).

    The characteristic has the free and the blocked state only (linear between: they come from two charge
    states). ``CaseError`` for a model without charge convection; ``ConvergenceError`` after
    ``flow.max_coupling`` iterations (its state: the last characteristic)."""
    if not branches or any(b not in ("free", "blocked") for b in branches):
        raise ValueError(f"two-grid branches must be a non-empty subset of ('free', 'blocked'), not {branches!r}")
    if not model.convects_charge:
        raise CaseError("flow.coupling", "two_grid", "'one_way' or 'two_way' for the model "
                        f"{case.electric.model!r}", "it has no charge convection: nothing to couple")
    fp, cp = problems.flow, problems.charge
    flows = _Flows(fp, case)
    t0 = time.perf_counter()
    if isinstance(state, CouplingSolve) and state.branch_electric:
        # continuation in voltage: the previous voltage's flows and charges start the iteration (the one-way
        # force of a strong voltage drives an inertial flow the Navier–Stokes Newton does not reach from rest)
        prev = state.characteristic
        free, blocked, g = prev.free_flow, prev.blocked_flow, prev.blocked_pressure_gradient
        electric = dict(state.branch_electric)
        one_way = (float("nan"), float("nan"))
    else:
        first = model.solve(cp, case, voltage, state=state)
        force = restricted_force(problems, first)
        free = flows.free(force)
        g, blocked = flows.blocked(force, free=free)
        one_way = (flows.characteristic(free, g, blocked).blocked_pressure_rise, free.flow_rate)
        electric = {"free": first, "blocked": first}
    w = case.flow.coupling_relaxation
    # the fixed point is the flow-grid velocity of each branch, Anderson-accelerated (Picard alone contracts
    # by ~0.9 an iteration on the free branch at 1 kV)
    x = {"free": _pack(free), "blocked": _pack(blocked)}
    mixers = {name: AndersonMixer(ANDERSON_DEPTH) for name in x}
    dp, q = flows.characteristic(free, g, blocked).blocked_pressure_rise, free.flow_rate
    history = []
    for it in range(case.flow.max_coupling):
        for name in branches:
            vel = transfer_velocity(fp.grid, _unpack(fp.grid, x[name])[0], cp.grid)
            electric[name] = model.solve(cp, case, voltage, state=electric[name].state, velocity=vel)
        if "free" in branches:
            free = flows.free(restricted_force(problems, electric["free"]), initial=free)
        if "blocked" in branches:
            g, blocked = flows.blocked(restricted_force(problems, electric["blocked"]), g_start=g, initial=blocked)
        pc = flows.characteristic(free, g, blocked)
        dp_new, q_new = pc.blocked_pressure_rise, free.flow_rate
        change = max(abs(dp_new - dp) / max(abs(dp_new), 1e-300), abs(q_new - q) / max(abs(q_new), 1e-300))
        gx = {"free": _pack(free), "blocked": _pack(blocked)}
        # the fixed point's residual |G(x) − x| / |G(x)| of the velocity, the worse branch
        residual = max(np.linalg.norm(gx[n] - x[n]) / max(np.linalg.norm(gx[n]), 1e-300) for n in branches)
        history.append(max(change, residual))
        dp, q = dp_new, q_new
        if log is not None:
            log(f"two-grid Picard {it + 1}: dp0 {dp:.6g} Pa, Q0' {q:.6g} m^2/s, change {change:.2e}, velocity "
                f"residual {residual:.2e} ({time.perf_counter() - t0:.0f} s)")
        if history[-1] <= case.flow.coupling_tol:
            break
        for name in branches:
            x[name] = mixers[name].update(x[name], w * gx[name] + (1.0 - w) * x[name])
    else:
        raise ConvergenceError("two-way electric-flow coupling on two grids (Picard)", history,
                               case.flow.coupling_tol, state=pc)
    return CouplingSolve(electric["free"], pc, one_way, history, branch_electric=electric)


def net_force(problem, electric) -> float:
    """Net x Coulomb force per pair and unit depth [N/m] of an electric result on ``problem``'s grid."""
    g = problem.grid
    fu, _ = face_coulomb_force(g, electric.phi, electric.charge)
    n = g.nx
    return float(np.sum(fu[:n] * np.asarray(g.dxf)[:n, None] * np.diff(g.yf)[None, :])) / problem.pairs_per_cell
