"""Charge models, selected by name in ``[electric] model`` through a registry.

Each model is a class with a ``name`` attribute, registered with
``@register``; ``get_model(name)`` returns an instance and raises a
CaseError listing the valid names for an unknown one. The CLI's list of
models comes from ``MODELS`` too.

Every model's ``solve(problem, case, voltage, state=None)`` returns an
``ElectricResult``; ``state`` is the ``result.state`` of a previous solve
(voltage continuation: each voltage of a sweep starts from the last).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import CaseError

MODELS: dict[str, type] = {}


def register(cls):
    """Class decorator: add a charge model to the registry under ``cls.name``."""
    MODELS[cls.name] = cls
    return cls


def get_model(name: str):
    """An instance of the charge model called ``name``."""
    _load_builtin()
    try:
        return MODELS[name]()
    except KeyError:
        raise CaseError("electric.model", name, "one of " + ", ".join(repr(m) for m in sorted(MODELS))) from None


def model_names() -> list[str]:
    _load_builtin()
    return sorted(MODELS)


def _load_builtin():
    from . import ohmic  # noqa: F401
    try:
        from .. import charge  # noqa: F401  (space-charge models register themselves)
    except ImportError:
        pass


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
    length of the 2D section).
    """
    area = problem.grid.cell_area
    Fx = float(np.sum(fx * area))
    Fy = float(np.sum(fy * area))
    return {"force_x_N_m": Fx, "force_y_N_m": Fy,
            "electric_pressure_rise_Pa": Fx / problem.geometry.height}
