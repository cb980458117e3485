"""EHD coupling check: the strong-injection plate problem embedded in a blocked channel.

Space-charge-limited unipolar injection between plates (C = 1e4, no
diffusion). The Coulomb force f = qE = d/dy(εE²/2) is a pure gradient, so
in the closed (blocked) channel the liquid stays at rest and the pressure
rise between the plates equals the electric one: (9/8)εV²/d² in the limit,
and ∫f_y dy of the discrete force exactly. The pressure is read from the
Navier–Stokes solution at the first and last cell centres and extrapolated
to the walls with the force of the half cells.
"""

import numpy as np
import pytest
from scipy.constants import epsilon_0

from ehdflow.config.case import case_from_dict
from ehdflow.electric.registry import get_model
from ehdflow.flow import solve_steady_flow
from ehdflow.verification.plates import plate_problem

D, V = 1e-3, 1000.0


def test_pressure_rise_equals_electric_pressure():
    case = case_from_dict({"charge": {"diffusion": False, "injection_strength_C": 1e4},
                           "solver": {"max_nonlinear": 200}})
    eps = case.liquid.permittivity_rel * epsilon_0
    p = plate_problem(1600, D, nx=4)
    r = get_model("unipolar_injection").solve(p, case, V)
    flow = solve_steady_flow(p.grid, case.liquid.density_kg_m3, case.liquid.viscosity_Pa_s,
                             body_force=(r.fx, r.fy), tol=1e-12)
    speed = float(np.max(np.hypot(flow.u_cells, flow.v_cells)))
    # a velocity scale of the force: f h^2 / mu
    scale = float(np.max(np.abs(r.fy))) * D ** 2 / case.liquid.viscosity_Pa_s
    assert speed < 1e-8 * scale
    prof = flow.total_pressure().mean(axis=0)
    fy = r.fy.mean(axis=0)
    dy = p.grid.dy
    dp_centres = prof[-1] - prof[0]
    dp_walls = dp_centres + 0.5 * (fy[0] * dy[0] + fy[-1] * dy[-1])
    exact = 9.0 / 8.0 * eps * V ** 2 / D ** 2
    discrete = float(np.sum(fy * dy))
    assert dp_walls == pytest.approx(discrete, rel=1e-9)   # pressure balances the discrete force
    assert dp_walls == pytest.approx(exact, rel=5e-3)      # and the exact electric pressure within 0.5 %
    # (the charge solution converges at first order: +0.68 %, +0.38 %, +0.21 % on 400, 800, 1600 cells)
