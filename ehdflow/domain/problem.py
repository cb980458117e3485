"""A pair-cell problem: geometry, grid and electrode tags built from a Case."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehdflow.config.case import Case
from ehdflow.config.units import MM
from ehdflow.domain.geometry import (
    COLLECTOR,
    EMITTER,
    GridTags,
    PairGeometry,
    build_pair_geometry,
    check_gap_resolution,
    check_peak_distance,
    injection_layer_thickness,
    pair_grid,
    tag_grid,
)
from ehdflow.numerics.diffusion import DirichletData
from ehdflow.numerics.grid import StructuredGrid


@dataclass(frozen=True, eq=False)
class PairProblem:
    """Geometry, grid and tags of one electrode-pair cell."""

    geometry: PairGeometry
    grid: StructuredGrid
    tags: GridTags
    #: the 2× refinements added to the case's grid (a grid study's level), 0 otherwise
    refine_extra: int = 0

    @property
    def pairs_per_cell(self) -> int:
        """Electrode pairs in the periodic cell (1 unless ``geometry.pairs_per_cell`` says more).

        Quantities summed over the cell (currents, forces, powers, the pressure
        rise across it) are this many times the per-pair ones; divide by it
        for per-pair outputs. The flow rate Q' is the same.
        """
        return int(getattr(self.geometry, "pairs_per_cell", 1))

    @property
    def pair_length(self) -> float:
        """Length of one pair [m]: Δp_pair = −G · pair_length."""
        return self.grid.length / self.pairs_per_cell

    def electrode_bc(self, voltage: float) -> DirichletData:
        """Dirichlet data for the potential: emitter at ``voltage`` [V], collector at 0 V."""
        volts = {EMITTER: voltage, COLLECTOR: 0.0}

        def values(tag_array):
            out = np.full(tag_array.shape, np.nan)
            for t, v in volts.items():
                out[tag_array == t] = v
            return out

        nx, ny = self.grid.shape
        return DirichletData(
            bottom=values(self.tags.bottom), top=values(self.tags.top),
            left=np.full(ny, np.nan), right=np.full(ny, np.nan), fixed=values(self.tags.solid),
            bottom_tag=self.tags.bottom, top_tag=self.tags.top, fixed_tag=self.tags.solid)


#: endings of the keys of a result dictionary that sum over the cell (per unit depth): W/m, A/m, N/m
EXTENSIVE_SUFFIXES = ("_W_m", "_A_m", "_N_m")


def per_pair(problem, values: dict) -> dict:
    """``values`` with every cell-summed entry (key ending in ``EXTENSIVE_SUFFIXES``) divided by the pairs in the cell.

    For a power balance or a force integral of a multi-pair cell; ratios and
    other entries are kept. One-pair cells (and problems without the notion)
    return the values unchanged.
    """
    n = int(getattr(problem, "pairs_per_cell", 1))
    if n == 1:
        return values
    return {k: (v / n if k.endswith(EXTENSIVE_SUFFIXES) else v) for k, v in values.items()}


#: charge models that inject at the emitter (their injection layer is what ``grid.injection_layer_cells`` resolves)
INJECTING_MODELS = ("unipolar_injection", "injection_conduction")


def injection_cell(case: Case, geom) -> float:
    """The first cell size [m] normal to the emitter's faces from ``grid.injection_layer_cells`` (0: none).

    The injection layer's thickness is ``injection_layer_thickness`` of the gap and the constant law's C;
    a model without injection has no layer (0)."""
    cells = case.grid.injection_layer_cells
    if cells <= 0 or case.electric.model not in INJECTING_MODELS:
        return 0.0
    ch = case.charge
    if ch.injection_law != "constant" or ch.q0_C_m3 > 0:
        from ehdflow.errors import CaseError

        raise CaseError("grid.injection_layer_cells", cells, "0 unless [charge] injection_law = 'constant' with "
                        "injection_strength_C (q0_C_m3 = 0)", "the layer thickness 9 d/(16 C^2) needs C")
    return injection_layer_thickness(geom.gap, ch.injection_strength_C) / cells


def build_problem(case: Case, refine_extra: int = 0) -> PairProblem:
    """Lay out the pair cell of ``case`` on its graded grid and tag the electrodes."""
    geom = build_pair_geometry(case.geometry)
    g = case.grid
    for key, value in (("h_min_mm", g.h_min_mm), ("h_min_y_mm", g.h_min_y_mm)):
        if value > g.h_max_mm:
            from ehdflow.errors import CaseError

            raise CaseError(f"grid.{key}", value, f"<= grid.h_max_mm = {g.h_max_mm:g} mm"
                            + (" (0: h_min_mm)" if key == "h_min_y_mm" else ""))
    if g.charge_growth_x and not 1.0 <= g.charge_growth_x <= 2.0:
        from ehdflow.errors import CaseError

        raise CaseError("grid.charge_growth_x", g.charge_growth_x, "0 (grid.growth) or 1.0 to 2.0")
    if g.charge_refine and case.flow.coupling != "two_grid":
        from ehdflow.errors import CaseError

        raise CaseError("grid.charge_refine", g.charge_refine, "0 unless flow.coupling = 'two_grid'",
                        "only the two-grid coupling has a charge grid apart from the flow's")
    grid = pair_grid(geom, g.h_min_mm * MM, g.h_max_mm * MM, g.growth, g.refine + g.charge_refine + refine_extra,
                     g.periodic,
                     max_cells=g.max_cells, flow=case.flow.enabled, h_min_y=(g.h_min_y_mm or g.h_min_mm) * MM,
                     h_injection=injection_cell(case, geom),
                     charge_layer=(g.charge_layer_y_mm * MM, g.charge_layer_h_mm * MM) if g.charge_layer_h_mm else None,
                     growth_x=g.charge_growth_x or None)
    check_gap_resolution(geom, grid)
    check_peak_distance(geom, case.output.peak_field_distance_mm * MM, g.h_min_mm * MM)
    tags = tag_grid(geom, grid)
    return PairProblem(geom, grid, tags, refine_extra)
