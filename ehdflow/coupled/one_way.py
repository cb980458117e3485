"""The one-way and the Picard electric–flow coupling of one pair cell.

- ``one_way_coupling``: one electric solve without flow; its Coulomb force
  (``coupled.forces``) drives the flow of the characteristic (free, loaded,
  blocked). Exact for a model without charge convection (ohmic conduction);
  otherwise an approximation valid while the flow is slow against the ion
  drift (docs/coupled.md).
- ``picard_coupling`` (for comparison with the monolithic solve of
  ``coupled.pair``): from the one-way state, alternating electric solves in
  the free and the blocked flow and flow solves in their force, the
  velocities under-relaxed by ``flow.coupling_relaxation``, until Δp₀ and Q₀
  change by less than ``flow.coupling_tol`` (at most ``flow.max_coupling``
  iterations).

Both return a ``CouplingSolve``; ``ehdflow.pump.pair`` makes the pump point of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ehdflow.coupled.forces import face_coulomb_force
from ehdflow.errors import CaseError, ConvergenceError
from ehdflow.flow.characteristic import PairCharacteristic, pair_characteristic

__all__ = ["CouplingSolve", "one_way_coupling", "picard_coupling", "flow_characteristic", "merge_characteristics"]


@dataclass(eq=False)
class CouplingSolve:
    """The electric state and the flow characteristic of one pair cell at one voltage.

    ``electric``: the charge model's result (under Picard, the one in the free flow);
    ``characteristic``: the ``PairCharacteristic`` (SI, per pair and unit depth);
    ``one_way``: (Δp₀ [Pa], Q₀ [m²/s]) of the first, uncoupled solve;
    ``history``: the relative change of Δp₀ and Q₀ per Picard iteration (empty for one-way).
    """

    electric: object
    characteristic: PairCharacteristic
    one_way: tuple
    history: list = field(default_factory=list)
    #: two-grid coupling: the charge-grid electric result of each branch ({"free": …, "blocked": …})
    branch_electric: dict = field(default_factory=dict)


def flow_characteristic(problem, case, result, face=None) -> PairCharacteristic:
    """The Δp(Q) characteristic of the pair cell driven by the Coulomb force of ``result`` (an electric result),
    or by the face force ``face`` [N/m³] on ``problem``'s faces when given (a force from another grid).

    Inertial with the liquid's density when ``flow.inertia``, else Stokes; ``max(flow.load_points,
    pump.characteristic_points)`` points from free to blocked."""
    liq = case.liquid
    rho = liq.density_kg_m3 if case.flow.inertia else 0.0
    if face is None:
        face = face_coulomb_force(problem.grid, result.phi, result.charge)
    return pair_characteristic(problem.grid, rho, liq.viscosity_Pa_s, None, ~problem.tags.fluid,
                               face_force=face, depth=problem.geometry.depth,
                               n_points=max(case.flow.load_points, case.pump.characteristic_points),
                               tol=case.flow.tol,
                               pairs_per_cell=problem.pairs_per_cell, convection_scheme=case.flow.convection_scheme)


def one_way_coupling(problem, case, voltage: float, model, state=None) -> CouplingSolve:
    """One electric solve of ``model`` at ``voltage`` [V] (from ``state``), then the flow in its force."""
    try:
        electric = model.solve(problem, case, voltage, state=state)
    except ConvergenceError as exc:
        raise exc.add_context("electric solve (before the flow states)") from None
    try:
        pc = flow_characteristic(problem, case, electric)
    except ConvergenceError as exc:
        raise exc.add_context("flow of the free (G = 0) and blocked (Q = 0) states") from None
    return CouplingSolve(electric, pc, (pc.blocked_pressure_rise, pc.free_flow_rate))


def picard_coupling(problem, case, voltage: float, model, state=None) -> CouplingSolve:
    """The one-way solve, then Picard iterations of the charge in the free and the blocked flow.

    ``CaseError`` for a model without charge convection (its one-way solve is exact);
    ``ConvergenceError`` (with the last characteristic as its state) after ``flow.max_coupling`` iterations."""
    first = one_way_coupling(problem, case, voltage, model, state)
    electric, pc = first.electric, first.characteristic
    history = []
    if not model.convects_charge:
        raise CaseError("flow.coupling", "two_way", "'one_way' for the model "
                        f"{case.electric.model!r}", "it has no charge convection")
    dp, q = first.one_way
    w = case.flow.coupling_relaxation
    u_free = (pc.free_flow.u_faces, pc.free_flow.v_faces)
    u_blk = (pc.blocked_flow.u_faces, pc.blocked_flow.v_faces)
    for _ in range(case.flow.max_coupling):
        e_free = model.solve(problem, case, voltage, state=electric.state, velocity=u_free)
        e_blk = model.solve(problem, case, voltage, state=electric.state, velocity=u_blk)
        pc_free = flow_characteristic(problem, case, e_free)
        pc_blk = flow_characteristic(problem, case, e_blk)
        dp_new, q_new = pc_blk.blocked_pressure_rise, pc_free.free_flow_rate
        change = max(abs(dp_new - dp) / max(abs(dp_new), 1e-300), abs(q_new - q) / max(abs(q_new), 1e-300))
        history.append(change)
        dp, q = dp_new, q_new
        pc = merge_characteristics(pc_free, pc_blk)
        electric = e_free
        if change <= case.flow.coupling_tol:
            break
        # under-relaxed velocities for the next charge solves
        u_free = tuple(w * a + (1 - w) * b for a, b in zip((pc_free.free_flow.u_faces, pc_free.free_flow.v_faces),
                                                           u_free))
        u_blk = tuple(w * a + (1 - w) * b for a, b in zip((pc_blk.blocked_flow.u_faces,
                                                          pc_blk.blocked_flow.v_faces), u_blk))
    else:
        raise ConvergenceError("two-way electric-flow coupling (Picard)", history, case.flow.coupling_tol,
                               state=pc)
    return CouplingSolve(electric, pc, first.one_way, history)


def merge_characteristics(pc_free, pc_blocked) -> PairCharacteristic:
    """Characteristic with Q₀ from the free-flow solve and Δp₀ from the blocked one (Picard)."""
    rises = np.linspace(0.0, pc_blocked.blocked_pressure_rise, pc_free.pressure_rises.size)
    dp0 = pc_blocked.blocked_pressure_rise
    line = pc_free.free_flow_rate * (1.0 - rises / dp0) if dp0 else np.full(rises.size, pc_free.free_flow_rate)
    # Q0 and dp0 come from two different charge states: the line between them is an interpolation,
    # so no curvature is claimed for it
    return replace(pc_free, blocked_pressure_rise=dp0, blocked_pressure_gradient=pc_blocked.blocked_pressure_gradient,
                   blocked_flow=pc_blocked.blocked_flow, pressure_rises=rises, flow_rates=line,
                   linearity_deviation=float("nan"))
