"""Grid convergence of the coupled 1.2 mm pump at 1 kV (docs/grid_convergence.md), slow.

The first cell height across the channel (``grid.h_min_y_mm``) at h_min_y = 2.5, 1.25 and 0.625 µm
(h_min 10 µm at the electrode edges, h_max 0.4 mm; 151 x 56, 71 and 86 cells): the free flow and the
blocked pressure fall monotonically with contracting changes, the finest level lies inside the GCI band
of the coarser two at the formal order 1 (the issue's criterion), and the shipped first cell (10 µm)
over-predicts both by more than 10 % against the finest. Measured: Q' = 1.0871e-5, 1.0231e-5,
1.0114e-5 m²/s; Δp₀ = 4.9245, 4.8210, 4.7622 Pa. About 8 minutes on two cores.
"""

from __future__ import annotations

import pytest

from ehdflow.config.case import load_case
from ehdflow.coupled.pair import CoupledPair
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model

CASE = "cases/paper_pump_curve.toml"
BASE = ["grid.h_min_mm=0.01", "grid.h_max_mm=0.4"]


def _free_and_blocked(overrides):
    case = load_case(CASE, [*BASE, *overrides])
    pair = CoupledPair(build_problem(case), case, get_model(case.electric.model), solver="superlu",
                       stability=False, average=False)
    return pair.steady_free_and_blocked(1e3)


@pytest.mark.slow
def test_wall_cell_height_sequence_converges():
    coarse, medium, fine = (_free_and_blocked([f"grid.h_min_y_mm={h}"]) for h in (0.0025, 0.00125, 0.000625))
    shipped_first_cell = _free_and_blocked([])
    for k in (0, 1):                                  # Q₀, Δp₀
        f3, f2, f1 = coarse[k], medium[k], fine[k]
        assert f3 > f2 > f1 > 0                       # monotone
        assert abs(f1 - f2) < 0.7 * abs(f2 - f3)      # contracting
        band = 1.25 * abs(f2 - f3) / (2.0 ** 1 - 1.0)  # GCI of the medium level from the coarser two, p = 1
        assert abs(f1 - f2) <= band
        assert shipped_first_cell[k] > 1.10 * f1
