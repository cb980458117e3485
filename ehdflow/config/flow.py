"""The ``[flow]`` case section: Navier–Stokes and electric–flow coupling controls."""

from __future__ import annotations

from dataclasses import dataclass

from ehdflow.config.schema import meta

#: electric–flow coupling modes (``[flow] coupling``)
COUPLINGS = ("two_way", "one_way", "picard", "two_grid")
#: momentum convection schemes (``[flow] convection_scheme``; ehdflow.flow.convection)
CONVECTION_SCHEMES = ("central", "upwind", "hybrid", "van_albada")


@dataclass(frozen=True)
class FlowSection:
    """Flow of the pair cell driven by the Coulomb force (used by `run` when enabled, and by pump curves)."""

    enabled: bool = meta(False, doc="`ehdflow run`: also solve the flow (blocked Δp₀, free Q₀, Δp(Q))")
    coupling: str = meta("two_way", choices=COUPLINGS,
                         doc="two_way: monolithic Newton solve, the flow convects the charge it is driven by; "
                             "one_way: force → flow only (valid for Re_E < 0.05); picard: two-way by alternating "
                             "solves (for comparison); two_grid: two-way by alternating solves with the charge "
                             "on its own grid (the grid.injection_layer_cells, charge_layer_* and charge_refine "
                             "keys shape it, the flow keeps the base grid; steady states only, "
                             "docs/grid_convergence.md)")
    inertia: bool = meta(True, doc="Navier–Stokes (true) or Stokes (false, ρ = 0 in the momentum equation)")
    coupling_tol: float = meta(1e-4, "", "picard, two_grid: relative change of Δp₀ and Q₀ (two_grid: and of the "
                               "velocity) that ends the Picard loop",
                               lo=1e-12, hi=0.5)
    coupling_relaxation: float = meta(0.5, "", "picard, two_grid: weight of the new velocity in the next charge solve",
                                      lo=0.0, hi=1.0, lo_open=True)
    max_coupling: int = meta(20, "", "picard, two_grid: Picard iterations", lo=1, hi=1000)
    load_points: int = meta(3, "", "loads sampled on the Δp(Q) line (≥ 2: free and blocked)", lo=2, hi=50)
    convection_scheme: str = meta("central", choices=CONVECTION_SCHEMES,
                                  doc="momentum convection: central (second order, unbounded at cell Reynolds "
                                      "number > 2), upwind (first order, bounded), hybrid (central below cell "
                                      "Re 2, upwind above) or van_albada (TVD, second order where smooth, "
                                      "bounded); docs/flow.md")
    tol: float = meta(1e-10, "", "Navier–Stokes residual tolerance (relative to the forcing)", lo=1e-14,
                      hi=1e-3)
