"""What one electric solve returns: fields, currents, force integrals (SI, per unit depth)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(eq=False)
class ElectricResult:
    """Fields and integral quantities of one electric solve (SI, per unit depth).

    Cell fields: ``phi`` [V], ``Ex``, ``Ey`` [V/m], ``charge`` net q [C/m³],
    ``fx``, ``fy`` Coulomb force density qE [N/m³]; ``extra_fields`` holds
    model-specific ones (e.g. ``n_plus``, ``sigma``). ``currents`` [A/m] into
    each electrode by name. ``scalars``: named numbers for summary.json (with
    units in the names); ``groups``: dimensionless groups; ``diagnostics``:
    iterations and residual histories; ``notes``: plain-language remarks the
    run reports (e.g. that a model gives zero bulk force); ``state``: what a
    continuation step needs.
    """

    phi: np.ndarray
    Ex: np.ndarray
    Ey: np.ndarray
    charge: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    currents: dict
    peak_field: float
    peak_field_location: tuple
    midgap_wall_field: float
    peak_field_arc_max: float = float("nan")
    scalars: dict = field(default_factory=dict)
    groups: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    extra_fields: dict = field(default_factory=dict)
    state: object = None

    @property
    def Emag(self) -> np.ndarray:
        return np.hypot(self.Ex, self.Ey)


def force_integrals(problem, fx, fy) -> dict:
    """Total Coulomb force per unit depth [N/m] and the electric pressure rise [Pa].

    The pressure rise of a blocked pair cell is ∫f_x dA / h: the axial body
    force per unit depth divided by the channel height (the cross-section
    length of the 2D section); per pair in a cell of several pairs.
    """
    area = problem.grid.cell_area
    Fx = float(np.sum(fx * area))
    Fy = float(np.sum(fy * area))
    return {"force_x_N_m": Fx, "force_y_N_m": Fy,
            "electric_pressure_rise_Pa": Fx / problem.geometry.height / getattr(problem, "pairs_per_cell", 1)}
