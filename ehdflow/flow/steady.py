"""Steady incompressible Navier–Stokes: damped Newton (``numerics.solvers.newton``) and density continuation."""

from __future__ import annotations

import numpy as np

from ehdflow.errors import CaseError, ConvergenceError
from ehdflow.flow.discretisation import MACSystem
from ehdflow.flow.parameters import FlowParameters, check_inputs, make_solution
from ehdflow.numerics.solvers.newton import newton_damped

__all__ = ["solve_steady_flow", "newton_solve"]


def newton_solve(system: MACSystem, x0, rho, mu, fu, fv, tol, max_iter, r_ref, history=None,
                 chord_ratio: float = 0.05, stall_after: int = 4):
    """Damped Newton on ``system`` from ``x0`` (``numerics.solvers.newton.newton_damped``); returns
    (x, history, converged). ``r_ref`` normalises the residual; ``max_iter`` counts LU factorisations."""
    return newton_damped(lambda x: system.residual(x, rho, mu, fu, fv), lambda x: system.jacobian(x, rho, mu),
                         lambda r: system.residual_norm(r, mu) / r_ref, x0, tol, max_iter, history,
                         chord_ratio=chord_ratio, stall_after=stall_after)


def solve_steady_flow(grid, rho: float, mu: float, body_force=None, solid=None,
                      pressure_gradient: float = 0.0, lid_velocity: float = 0.0,
                      tol: float = 1e-10, max_iter: int = 30, initial=None,
                      face_force=None, continuation_steps: int = 8, convection_scheme: str = "central"):
    """Steady incompressible Navier–Stokes flow on ``grid``.

    Parameters
    ----------
    grid : StructuredGrid; walls at y = 0 and y = height, x periodic if
        ``grid.periodic_x`` else walls.
    rho : density [kg/m³]; mu : dynamic viscosity [Pa·s].
    body_force : (fx, fy) force density at cell centres [N/m³] (arrays of
        shape (nx, ny) or scalars), interpolated linearly to the faces.
    solid : boolean mask (nx, ny) of blocked cells (no-slip on their faces).
    pressure_gradient : imposed mean gradient G [Pa/m] (periodic x only;
        p = -G x + periodic part).
    lid_velocity : x-velocity of the top wall [m/s].
    tol : convergence threshold on the residual infinity norm (continuity
        scaled by mu/h_min) relative to the forcing (residual at zero flow).
    initial : optional FlowSolution to start Newton from.
    face_force : optional force density already on the faces,
        (x-faces (nx+1, ny), y-faces (nx, ny+1)) [N/m³], added to body_force.
    continuation_steps : maximum number of density-continuation stages tried
        when Newton from the Stokes solution fails.
    convection_scheme : "central" (default), "upwind" or "hybrid" (``flow.convection``).

    Returns a FlowSolution; raises ConvergenceError if the tolerance is not reached.
    """
    params = FlowParameters(rho=rho, mu=mu, pressure_gradient=pressure_gradient, lid_velocity=lid_velocity)
    body_force, solid, face_force = check_inputs(grid, params, body_force, solid, face_force)
    if not (0 < tol < 1):
        raise CaseError("flow.tol", tol, "0 < tol < 1")
    system = MACSystem(grid, solid, lid_velocity=lid_velocity, convection_scheme=convection_scheme)
    fu, fv = system.forcing(body_force, face_force, pressure_gradient)
    x0 = np.zeros(system.n_unknowns)
    r0 = system.residual_norm(system.residual(x0, rho, mu, fu, fv), mu)
    if r0 == 0.0:
        return make_solution(system, x0, params, history=[0.0], iterations=0)
    history: list[float] = []
    if initial is not None:
        x0 = system.pack(initial.u_faces, initial.v_faces, initial.p)
        x, history, ok = newton_solve(system, x0, rho, mu, fu, fv, tol, max_iter, r0, history)
        if ok:
            return make_solution(system, x, params, history, len(history) - 1)
        x0 = np.zeros(system.n_unknowns)
    # Stokes solution (linear: one Newton step), then straight to rho, else continuation in rho
    # polished towards 1e-12 where round-off allows, but judged against the requested tolerance: on fine
    # grids the LU round-off floor of the linear Stokes step lies above 1e-12 (2e-12 at 338 x 66 cells)
    x, history, _ = newton_solve(system, x0, 0.0, mu, fu, fv, min(tol, 1e-12), 3, r0, history)
    ok = history[-1] <= tol
    if rho == 0.0:
        if ok:
            return make_solution(system, x, params, history, len(history) - 1)
        raise ConvergenceError("steady Stokes flow (sparse LU)", history, tol,
                               make_solution(system, x, params, history))
    rho_done, rho_try, stages = 0.0, rho, 0
    while True:
        xt, history, ok = newton_solve(system, x, rho_try, mu, fu, fv,
                                       tol if rho_try == rho else max(tol, 1e-6), max_iter, r0, history)
        if ok:
            x, rho_done = xt, rho_try
            if rho_done == rho:
                return make_solution(system, x, params, history, len(history) - 1,
                                     extra={"continuation_stages": stages})
            rho_try = rho  # after an intermediate stage, aim for the target again
        else:
            stages += 1
            if stages > continuation_steps:
                raise ConvergenceError("steady Navier-Stokes Newton (density continuation)", history, tol,
                                       make_solution(system, x, params, history, len(history) - 1))
            rho_try = 0.5 * (rho_done + rho_try)
