"""The charge grid refined at a frozen two-way velocity: which grid error comes from the charge transport.

The measurement of ``docs/grid_convergence.md``: a coupled (two-way) state of one case supplies the
velocity; on another grid of the same pair cell the charge is re-solved in that velocity (no flow
feedback), and the flow of its Coulomb force gives Δp₀ and Q₀ (the one-way characteristic of
``coupled.one_way.flow_characteristic``, inertial as the case says). Only the charge (and potential) see the
new grid's resolution of the plume; the flow solve of a fixed force converges at order 1.3–1.9 on these
grids, so the change of Δp₀ between charge grids is the charge transport's grid error.

The velocity is carried between grids through its stream function (``coupled.grid_transfer``: node ψ
interpolated bilinearly and differenced over the target's faces), so the target velocity is discretely
divergence-free and keeps the walls' no-penetration exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehdflow.coupled.grid_transfer import face_velocities, interpolate_nodes, stream_function
from ehdflow.coupled.one_way import flow_characteristic
from ehdflow.coupled.pair import CoupledPair
from ehdflow.coupled.two_grid import flow_grid_characteristic, net_force, two_grid_problems
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model


@dataclass(frozen=True, eq=False)
class FrozenVelocity:
    """ψ [m²/s] on the nodes (xf × yf) of the grid of a solved coupled state (the frozen flow)."""

    xf: np.ndarray
    yf: np.ndarray
    psi: np.ndarray
    branch: str
    voltage: float
    pressure_rise: float
    flow_rate: float


def coupled_velocity(case, voltage: float, branch: str = "blocked", problem=None) -> FrozenVelocity:
    """The steady two-way state of ``branch`` at ``voltage`` [V] on the case's grid (no stability check),
    as its stream function."""
    problem = build_problem(case) if problem is None else problem
    model = get_model(case.electric.model)
    pair = CoupledPair(problem, case, model, stability=False, average=False)
    state = pair.solve_state(branch, voltage)
    u, _, _ = pair.system.flow.full_fields(pair.system.split(state.x)[1])
    g = problem.grid
    return FrozenVelocity(np.asarray(g.xf), np.asarray(g.yf), stream_function(g, u), branch, voltage,
                          state.pressure_rise, state.flow_rate)


def frozen_flow_point(case, frozen: FrozenVelocity, problem=None, state=None, flow_grid: bool = False) -> dict:
    """Re-solve the charge of ``case`` (its grid and transport scheme) in the frozen velocity, then the
    one-way flow of its force: {"pressure_rise_Pa" (Δp₀ per pair), "flow_rate_m2_s" (Q₀ per unit depth),
    "force_N_m" (net x Coulomb force per unit depth), "cells", "electric" (the result, to warm-start the
    next grid)}.

    ``flow_grid``: the flow on the case's base grid (its charge-grid keys ``grid.injection_layer_cells``,
    ``charge_layer_*``, ``charge_refine`` shape the charge grid only; ``coupled.two_grid``), the force
    restricted to it: on the shipped pump's band grids 15–35 s a level instead of 10 minutes for the flow on
    the 42 000-cell charge grid, and the same Δp₀ to 0.06 % (the flow of a fixed force converges)."""
    if flow_grid:
        problems = two_grid_problems(case, problem)
        problem = problems.charge
    problem = build_problem(case) if problem is None else problem
    g = problem.grid
    psi = interpolate_nodes(frozen.xf, frozen.yf, frozen.psi, np.asarray(g.xf), np.asarray(g.yf))
    model = get_model(case.electric.model)
    electric = model.solve(problem, case, frozen.voltage, state=state, velocity=face_velocities(g, psi))
    pc = flow_grid_characteristic(problems, case, electric) if flow_grid else flow_characteristic(problem, case,
                                                                                                  electric)
    force = net_force(problem, electric)
    return {"pressure_rise_Pa": pc.blocked_pressure_rise, "flow_rate_m2_s": pc.free_flow_rate,
            "force_N_m": force, "cells": g.nx * g.ny, "shape": g.shape, "electric": electric}
