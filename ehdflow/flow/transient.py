"""Transient incompressible Navier–Stokes: fully implicit BDF2 (second order in time).

Each step solves the coupled momentum/continuity system for the new level by
Newton's method with sparse LU (``numerics.solvers.newton.newton_chord``); the
factorisation is reused across Newton iterations and time steps while it
keeps converging fast (chord iterations), and refreshed otherwise. The step
weights are ``numerics.solvers.bdf.bdf2_coefficients``. The first step is BDF1 (implicit Euler).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehdflow.errors import CaseError, ConvergenceError
from ehdflow.flow.discretisation import MACSystem
from ehdflow.flow.parameters import FlowParameters, FlowSolution, check_inputs, make_solution
from ehdflow.numerics.solvers.bdf import bdf2_coefficients
from ehdflow.numerics.solvers.newton import KeptFactors, newton_chord

__all__ = ["solve_transient_flow", "TransientFlowResult"]


@dataclass(frozen=True, eq=False)
class TransientFlowResult:
    """Time history of a transient run (SI units).

    times [s], kinetic_energy [J/m] (per unit depth), flow_rate Q' [m²/s] and
    change [1/s] (max |Δu| / (dt · max|u|) per step) at each stored step;
    ``final`` is the last state as a FlowSolution; ``steady`` says whether the
    steady-state criterion stopped the run.
    """

    times: np.ndarray
    kinetic_energy: np.ndarray
    flow_rate: np.ndarray
    change: np.ndarray
    final: FlowSolution
    steps: int
    factorisations: int
    steady: bool


def _initial_state(system, grid, initial):
    if initial is None:
        return np.zeros(system.n_unknowns)
    if isinstance(initial, FlowSolution):
        return system.pack(initial.u_faces, initial.v_faces, initial.p)
    u0, v0 = initial
    if callable(u0):
        yc = np.asarray(grid.yc)
        yfv = np.asarray(grid.yf)
        X, Y = np.meshgrid(grid.xf, yc, indexing="ij")
        uf = u0(X, Y)
        X, Y = np.meshgrid(grid.xc, yfv, indexing="ij")
        vf = v0(X, Y)
    else:
        uf, vf = np.asarray(u0, float), np.asarray(v0, float)
    if uf.shape != (grid.nx + 1, grid.ny) or vf.shape != (grid.nx, grid.ny + 1):
        raise CaseError("flow.initial", f"shapes {uf.shape}, {vf.shape}",
                        f"u on x-faces {(grid.nx + 1, grid.ny)} and v on y-faces {(grid.nx, grid.ny + 1)}")
    return system.pack(uf, vf)


def solve_transient_flow(grid, rho: float, mu: float, dt: float, t_end: float, body_force=None,
                         solid=None, pressure_gradient: float = 0.0, lid_velocity: float = 0.0,
                         initial=None, periodic_y: bool = False, face_force=None,
                         newton_tol: float = 1e-10, max_newton: int = 20,
                         steady_tol: float | None = None, convection_scheme: str = "central") -> TransientFlowResult:
    """Integrate incompressible Navier–Stokes from ``initial`` to ``t_end`` with step ``dt`` [s].

    Same physics arguments as :func:`solve_steady_flow`. ``initial`` is None
    (fluid at rest), a FlowSolution, or (u0, v0) as face arrays ((nx+1, ny),
    (nx, ny+1)) or callables u0(x, y), v0(x, y) [m/s] evaluated on the faces.
    ``periodic_y`` makes the box periodic in y as well (no walls; requires
    ``grid.periodic_x``). Each step's Newton iteration must reduce the residual
    (relative to the largest of the step's initial residual, the forcing and
    rho max|u| / dt) below
    ``newton_tol`` or ConvergenceError is raised. ``steady_tol`` [1/s] stops the
    run once max|u^{n+1} - u^n| / (dt max|u|) falls below it. ``convection_scheme``:
    "central" (default), "upwind" or "hybrid" (``flow.convection``).
    """
    params = FlowParameters(rho=rho, mu=mu, pressure_gradient=pressure_gradient,
                            lid_velocity=lid_velocity, periodic_y=periodic_y)
    if periodic_y and not grid.periodic_x:
        raise CaseError("flow.periodic_y", True, "only together with grid.periodic_x")
    if rho <= 0:
        raise CaseError("flow.rho", rho, "> 0 for a transient run")
    if not (dt > 0 and t_end > 0 and np.isfinite(dt) and np.isfinite(t_end)):
        raise CaseError("flow.dt", (dt, t_end), "dt > 0 and t_end > 0 (seconds)")
    body_force, solid, face_force = check_inputs(grid, params, body_force, solid, face_force)
    system = MACSystem(grid, solid, lid_velocity=lid_velocity, periodic_y=periodic_y,
                       convection_scheme=convection_scheme)
    fu, fv = system.forcing(body_force, face_force, pressure_gradient)
    nu_, nv_ = system.n_u, system.n_v
    x = _initial_state(system, grid, initial)
    x_prev = None
    n_steps = int(np.ceil(t_end / dt - 1e-9))
    times, energy, flow, change = [0.0], [system.kinetic_energy(x, rho)], [system.flow_rate(x)], [np.nan]
    kept = KeptFactors()
    # forcing scale: steady residual of the fluid at rest (body force, G, moving lid)
    forcing_norm = system.residual_norm(system.residual(np.zeros(system.n_unknowns), rho, mu, fu, fv), mu)
    steady = False
    t, h_prev = 0.0, None
    for step in range(n_steps):
        t_next = min((step + 1) * dt, t_end)
        h = t_next - t
        coef, a1, a2 = bdf2_coefficients(h, None if x_prev is None else h_prev)   # BDF1 start, then BDF2
        c0 = coef * rho
        rhs_vel = rho / h * (x[: nu_ + nv_] if x_prev is None else a1 * x[: nu_ + nv_] - a2 * x_prev[: nu_ + nv_])
        ref_extra = max(forcing_norm, c0 * np.max(np.abs(x[: nu_ + nv_]), initial=0.0))

        def step_residual(y):
            r = system.residual(y, rho, mu, fu, fv)
            r[: nu_ + nv_] += c0 * y[: nu_ + nv_] - rhs_vel
            return r

        # relative to the step's first residual, the forcing and rho |u| / dt
        xn, history, ok = newton_chord(step_residual, lambda y: system.jacobian(y, rho, mu, mass_coefficient=c0),
                                       lambda r: system.residual_norm(r, mu), x.copy(), newton_tol, max_newton,
                                       kept, c0, reference=lambda rn: max(rn, ref_extra, 1e-300))
        if not ok:
            raise ConvergenceError(f"transient BDF2 Newton at t = {t + h:.6g} s", history, newton_tol,
                                   make_solution(system, x, params, history, step, time=t))
        x_prev, x = x, xn
        t, h_prev = t_next, h
        du = np.max(np.abs(x[: nu_ + nv_] - x_prev[: nu_ + nv_]), initial=0.0)
        umax = max(np.max(np.abs(x[: nu_ + nv_]), initial=0.0), 1e-300)
        times.append(t)
        energy.append(system.kinetic_energy(x, rho))
        flow.append(system.flow_rate(x))
        change.append(du / (h * umax))
        if steady_tol is not None and change[-1] <= steady_tol:
            steady = True
            break
    final = make_solution(system, x, params, [], len(times) - 1, time=t)
    return TransientFlowResult(times=np.array(times), kinetic_energy=np.array(energy),
                               flow_rate=np.array(flow), change=np.array(change), final=final,
                               steps=len(times) - 1, factorisations=kept.count, steady=steady)
