"""The conduction problem ∇·(σ∇φ) = 0 of one electrode pair.

Dirichlet electrodes (emitter at V, collector at 0 V), insulating walls,
periodic ends. σ is uniform, or field-enhanced σ(|E|) = σ₀√F(w(|E|))
(Onsager), which makes the problem nonlinear; it is solved by Picard
iteration on σ (each step a linear solve started from the last potential)
with Anderson acceleration of depth 5.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.constants import epsilon_0

from ehdflow.config.sections import BACKENDS, LINEAR_SOLVERS, SolverSection
from ehdflow.domain.geometry import ELECTRODE_NAMES
from ehdflow.electric.fields import charge_density, electric_field, midgap_wall_field, peak_field
from ehdflow.electric.onsager import onsager_conductivity
from ehdflow.electric.result import ElectricResult
from ehdflow.errors import CaseError, ConvergenceError
from ehdflow.numerics.anderson import AndersonMixer
from ehdflow.numerics.diffusion import assemble_diffusion, dirichlet_fluxes
from ehdflow.numerics.linear_solvers import solve_linear


def conductivity_field(law: str, Emag, sigma0: float, permittivity: float, temperature: float):
    """σ per cell [S/m] for the named law ('uniform' or 'onsager')."""
    if law == "uniform":
        return np.full(np.shape(Emag), sigma0)
    return onsager_conductivity(Emag, sigma0, permittivity, temperature)


def linear_solve(op, controls: SolverSection, x0=None):
    """``solve_linear`` of ``op`` under the ``[solver]`` keys of ``controls``, its errors named by key.

    The numerics raise plain errors; here an unknown solver or backend (ValueError) or a missing pyamg
    (ImportError) becomes the CaseError of ``solver.linear_solver`` / ``solver.backend``.
    """
    try:
        return solve_linear(op, controls.linear_solver, controls.backend, controls.tol, controls.max_iterations,
                            x0=x0)
    except ImportError:
        if controls.linear_solver != "pyamg":
            raise
        raise CaseError("solver.linear_solver", "pyamg", "'multigrid' or 'spsolve'",
                        "pyamg is not installed: pip install pyamg") from None
    except ValueError:
        if controls.linear_solver not in LINEAR_SOLVERS:
            raise CaseError("solver.linear_solver", controls.linear_solver,
                            " or ".join(repr(m) for m in LINEAR_SOLVERS)) from None
        if controls.backend not in BACKENDS:
            raise CaseError("solver.backend", controls.backend, " or ".join(repr(b) for b in BACKENDS)) from None
        raise


def solve_potential(problem, voltage: float, sigma0: float, permittivity_rel: float,
                    temperature: float = 298.15, law: str = "uniform",
                    controls: SolverSection = SolverSection(), peak_distance: float = 50e-6,
                    phi0=None) -> ElectricResult:
    """Solve ∇·(σ∇φ) = 0 on ``problem`` (a PairProblem) at emitter voltage ``voltage`` [V].

    Returns an ``ElectricResult``: ``charge`` is ε∇·E [C/m³], ``fx, fy`` = qE [N/m³],
    ``currents`` [A/m] into each electrode by name, ``peak_field`` [V/m] the largest arc-mean |E| at
    ``peak_distance`` [m] from an electrode edge (see ``fields.peak_field``), ``extra_fields["sigma_S_m"]``
    the conductivity, ``diagnostics`` the linear iterations and the Picard history (max |Δφ|/V per step).
    """
    t0 = time.perf_counter()
    eps = permittivity_rel * epsilon_0
    bc = problem.electrode_bc(voltage)
    nx, ny = problem.grid.shape
    sigma = np.full((nx, ny), sigma0)
    phi = None if phi0 is None else np.asarray(phi0, dtype=float)
    iters, resids, history = [], [], []
    n_outer = 1 if law == "uniform" else controls.max_nonlinear
    mixer = AndersonMixer(depth=5)
    for _ in range(n_outer):
        op = assemble_diffusion(problem.grid, sigma, bc)
        new, info = linear_solve(op, controls, phi)
        iters.append(info.iterations)
        resids.append(list(info.residuals))
        if law == "uniform":
            phi = new
            break
        change = 1.0 if phi is None else float(np.max(np.abs(new - phi))) / max(abs(voltage), 1e-300)
        phi = new if phi is None else mixer.update(phi, new)
        history.append(change)
        _, _, Ex, Ey = electric_field(op, phi)
        sigma = conductivity_field(law, np.hypot(Ex, Ey), sigma0, eps, temperature)
        if change <= controls.nonlinear_tol:
            break
    else:
        raise ConvergenceError("Onsager conductivity (Picard)", history, controls.nonlinear_tol, state=phi)
    if law != "uniform":
        op = assemble_diffusion(problem.grid, sigma, bc)
    Exf, Eyf, Ex, Ey = electric_field(op, phi)
    q = charge_density(problem.grid, op, Exf, Eyf, eps)
    raw = dirichlet_fluxes(op, phi)
    currents = {ELECTRODE_NAMES[t]: val for t, val in raw.items() if t in ELECTRODE_NAMES}
    peak, loc, arc_max = peak_field(problem, Ex, Ey, peak_distance)
    mid = midgap_wall_field(problem, Ex, Ey)
    return ElectricResult(
        phi=phi, Ex=Ex, Ey=Ey, charge=q, fx=q * Ex, fy=q * Ey, currents=currents, peak_field=peak,
        peak_field_location=loc, midgap_wall_field=mid, peak_field_arc_max=arc_max,
        diagnostics={"linear_iterations": iters, "linear_residuals_final": [r[-1] for r in resids],
                     "nonlinear_history": history, "wall_time_s": time.perf_counter() - t0},
        extra_fields={"sigma_S_m": sigma})
