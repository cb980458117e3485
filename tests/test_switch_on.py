"""Branch selection: the state a pump switched on at full voltage reaches, against the continued one."""

from pathlib import Path

import numpy as np
import pytest

from ehdflow.config.case import load_case
from ehdflow.coupled.pair import CoupledPair
from ehdflow.coupled.switch_on import switch_on
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper_pump_curve.toml"
COARSE = ["grid.h_min_mm=0.05", "grid.h_max_mm=0.4"]


@pytest.mark.parametrize("branch", ["free", "blocked"])
def test_switched_on_pump_settles_on_the_continued_state_at_1_kV(branch):
    """Coarse 1.2 mm pair at 1 kV, from rest (Laplace potential, no charge, no flow) with the voltage
    applied at t = 0: after six viscous times the cell has settled (its end state lies within 1e-3 of the
    scales from the steady state Newton reaches from it; measured 5e-7 free, 1.5e-4 blocked, whose slowest
    mode decays at 0.76 s⁻¹), and that steady state is the one the voltage continuation reached, to 1e-6 of
    the scales (the Newton tolerance is 1e-8 of the residual scales)."""
    case = load_case(CASE, COARSE)
    pair = CoupledPair(build_problem(case), case, get_model(case.electric.model), solver="superlu",
                       stability=False, average=False)
    x, _ = pair.steady(branch, 1000.0)
    sw = switch_on(pair, branch, 1000.0)
    assert sw.steady is not None and sw.distance < 1e-3
    assert sw.matches(x, tol=1e-6), sw.difference(x)
    assert np.all(np.diff(sw.history.times) > 0) and sw.history.times[-1] == pytest.approx(sw.t_end)
    if branch == "blocked":
        assert abs(pair.system.flow_rate(sw.x_end)) < 1e-12      # no net flow at any instant
