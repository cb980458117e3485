"""The small case sections: ``[case] [liquid] [electric] [grid] [solver] [output]`` (file units)."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass

from ehdflow.config.schema import meta
from ehdflow.errors import CaseError

#: linear solvers of the potential solve (``[solver] linear_solver``; ehdflow.numerics.linear_solvers)
LINEAR_SOLVERS = ("multigrid", "spsolve", "pyamg")
#: kernel backends (``[solver] backend``; ehdflow.numerics.kernels.get_backend)
BACKENDS = ("numba", "numpy")
#: sparse direct solvers of the coupled Newton, time-stepping and stability solves (``[solver]
#: direct_solver``; ehdflow.numerics.solvers.sparse)
DIRECT_SOLVERS = ("auto", "superlu", "pardiso")


@dataclass(frozen=True)
class CaseSection:
    """Case identification."""

    name: str = meta("unnamed case", doc="label used in outputs and reports")
    description: str = meta("", doc="free text")


@dataclass(frozen=True)
class LiquidSection:
    """Liquid properties (defaults: HFE-7300, docs/reference.md §1.1)."""

    name: str = meta("HFE-7300", doc="label")
    density_kg_m3: float = meta(1660.0, "kg/m³", "density ρ", lo=0.0, hi=1e5, lo_open=True)
    viscosity_Pa_s: float = meta(1.18e-3, "Pa·s", "dynamic viscosity η", lo=0.0, hi=1e3, lo_open=True)
    permittivity_rel: float = meta(6.1, "", "relative permittivity ε_r", lo=1.0, hi=1000.0)
    conductivity_S_m: float = meta(2.1e-9, "S/m", "ohmic conductivity σ₀", lo=0.0, hi=1.0, lo_open=True)
    temperature_K: float = meta(298.15, "K", "temperature (Onsager function, Einstein diffusivity)",
                                lo=1.0, hi=1000.0)
    mobility_m2_Vs: float = meta(1.7e-8, "m²/(V·s)", "ion mobility K (not in the paper; Walden's rule "
                                 "K·η ≈ 2e-11 C/m gives 1.7e-8)", lo=0.0, hi=1e-3, lo_open=True)
    surface_tension_N_m: float = meta(0.015, "N/m", "surface tension (maker's data; not used by the 2D solver)",
                                      lo=0.0, hi=1.0)


@dataclass(frozen=True)
class ElectricSection:
    """Electric problem: model, applied voltage, conductivity law."""

    model: str = meta("ohmic", doc="charge model, by registry name: ohmic, unipolar_injection, bipolar_conduction, "
                                   "injection_conduction (`ehdflow models` lists them; see space_charge.md)")
    voltage_kV: float = meta(10.0, "kV", "emitter voltage (collector grounded)", lo=0.0, hi=100.0,
                             lo_open=True)
    conductivity_law: str = meta("uniform", choices=("uniform", "onsager"),
                                 doc="σ uniform, or σ₀√F(w(|E|)) with Onsager field enhancement (nonlinear)")


@dataclass(frozen=True)
class GridSection:
    """Structured grid of the pair cell."""

    h_min_mm: float = meta(0.01, "mm", "cell size at electrode edges, and at the walls unless h_min_y_mm is set",
                           lo=1e-5, hi=10.0)
    h_min_y_mm: float = meta(0.0, "mm", "cell height (across the channel) at the walls and the electrodes' "
                             "faces, where the Coulomb force of the gap drives a thin wall jet "
                             "(docs/grid_convergence.md); 0: h_min_mm", lo=0.0, hi=10.0)
    h_max_mm: float = meta(0.1, "mm", "largest cell size", lo=1e-5, hi=10.0)
    injection_layer_cells: float = meta(0.0, "", "cells across the injection layer at the emitter's faces, where "
                                        "the injected density falls from q0 within x* = 9 d/(16 C^2) (6.75 um for "
                                        "the 1.2 mm pump at C = 10): the first cell normal to the emitter's faces "
                                        "is x*/cells, growing by 1.15 per cell (docs/grid_convergence.md); "
                                        "constant injection law only; 0: no layer grading", lo=0.0, hi=100.0)
    charge_layer_h_mm: float = meta(0.0, "mm", "cell height at the centre of the charge-layer band, the "
                                    "heights above the electrodes' wall where the gap's wall jet carries the "
                                    "injected charge's edge (a contact discontinuity at the pump's cell Peclet "
                                    "numbers): the spacing is this at charge_layer_y_mm and grows by 2 % per "
                                    "cell away from it (docs/grid_convergence.md); 0: no band", lo=0.0, hi=0.1)
    charge_layer_y_mm: float = meta(0.12, "mm", "height of the charge-layer band's centre above the wall that "
                                    "carries the electrodes", lo=0.0, hi=10.0)
    growth: float = meta(1.15, "", "cell-to-cell growth ratio away from edges", lo=1.0, hi=2.0)
    charge_growth_x: float = meta(0.0, "", "growth ratio of the x spacing away from the electrode edges on the "
                                  "charge grid (the plume edge also runs across x where it rises from the "
                                  "emitter; docs/grid_convergence.md); 0: growth. With flow.coupling = "
                                  "'two_grid' the flow keeps the base grid; 0 or 1.0 to 2.0", lo=0.0, hi=2.0)
    refine: int = meta(0, "", "number of uniform 2× refinements applied to the graded grid", lo=0, hi=6)
    charge_refine: int = meta(0, "", "further uniform 2× refinements of the charge grid only (flow.coupling = "
                              "'two_grid'; the flow keeps the base grid)", lo=0, hi=4)
    max_cells: int = meta(4_000_000, "", "largest grid a run may build (cells, refinements included); a finer "
                          "grid is refused before anything is allocated, with its cell count and memory estimate",
                          lo=1, hi=10**10)
    periodic: bool = meta(True, doc="periodic pair cell in x (false: insulating end walls)")


@dataclass(frozen=True)
class SolverSection:
    """Linear and nonlinear solver controls."""

    linear_solver: str = meta("multigrid", choices=LINEAR_SOLVERS,
                              doc="multigrid-preconditioned CG (numba), scipy's direct spsolve, or pyamg "
                                  "(if installed); the ohmic potential solve only: a space-charge model refuses a "
                                  "value other than the default")
    backend: str = meta("numba", choices=BACKENDS, doc="kernel implementation")
    tol: float = meta(1e-10, "", "relative residual of each linear solve (ohmic potential only, like "
                      "linear_solver)", lo=1e-15, hi=1e-2)
    max_iterations: int = meta(200, "", "iterations of each linear solve (ohmic potential only, like "
                               "linear_solver)", lo=1, hi=100000)
    nonlinear_tol: float = meta(1e-8, "", "relative potential change that ends a nonlinear iteration",
                                lo=1e-14, hi=1e-1)
    max_nonlinear: int = meta(60, "", "nonlinear (Picard) iterations", lo=1, hi=10000)
    direct_solver: str = meta("auto", choices=DIRECT_SOLVERS,
                              doc="sparse LU of the coupled (two-way) Newton, BDF2 and stability solves: 'auto' "
                                  "is SuperLU; 'pardiso' is MKL PARDISO (pip install ehdflow[pardiso]), which "
                                  "reuses one symbolic analysis for every Jacobian and checks every answer's "
                                  "residual, SuperLU taking over one that fails")

    def __post_init__(self):
        if self.direct_solver == "pardiso" and importlib.util.find_spec("pypardiso") is None:
            raise CaseError("solver.direct_solver", "pardiso", "'auto' or 'superlu'",
                            "pypardiso is not installed: pip install ehdflow[pardiso]")


@dataclass(frozen=True)
class OutputSection:
    """What a run writes, and how the peak field is measured."""

    peak_field_distance_mm: float = meta(0.05, "mm", "peak field = max |E| on arcs at this distance from "
                                         "each electrode edge (the edge field itself is singular)",
                                         lo=0.0, hi=10.0, lo_open=True)
    write_fields: bool = meta(True, doc="write the fields as VTU (ParaView) through meshio")
    write_plots: bool = meta(True, doc="write PNG plots")
