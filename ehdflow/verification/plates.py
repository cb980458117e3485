"""Parallel-plate test problems: a strip a few cells wide, periodic in x.

Emitter = the bottom wall (y = 0, at the applied voltage), collector = the
top wall (y = d, grounded), both flush; used by the verification tests
against the exact solutions of ``ehdflow.verification.exact``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ehdflow.domain.geometry import COLLECTOR, EMITTER, GridTags
from ehdflow.domain.problem import PairProblem
from ehdflow.numerics.grid import StructuredGrid


@dataclass(frozen=True)
class PlateGeometry:
    """Just enough of a PairGeometry for the charge models: gap = height = d."""

    height: float
    length: float
    depth: float = 1.0
    electrodes: tuple = ()

    @property
    def gap(self) -> float:
        return self.height


def plate_problem(ny: int, d: float = 1e-3, nx: int = 3, yf=None, width: float | None = None):
    """A PairProblem: plates d apart [m] on ``ny`` uniform cells (or faces ``yf``), ``nx`` periodic columns."""
    width = d / 10.0 if width is None else width
    if yf is None:
        grid = StructuredGrid.uniform(nx, ny, width, d, periodic_x=True)
    else:
        grid = StructuredGrid(np.linspace(0.0, width, nx + 1), np.asarray(yf, dtype=float), True)
    tags = GridTags(np.full(grid.nx, EMITTER), np.full(grid.nx, COLLECTOR), np.zeros(grid.shape, int))
    return PairProblem(PlateGeometry(d, width), grid, tags)
