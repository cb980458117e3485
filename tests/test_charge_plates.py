"""Unipolar injection between parallel plates against the exact hydrostatic solution.

Emitter = bottom plate at V, collector = top plate grounded, no diffusion,
no flow. Space-charge-limited (C -> inf): J = (9/8) eps K V^2/d^3,
phi = V (1 - (z/d)^{3/2}), static pressure rise (9/8) eps V^2/d^2.
Finite C: E^2 linear in z (ehdflow.verification.exact, derived in its docstring).
"""

import numpy as np
import pytest
from scipy.constants import epsilon_0

from ehdflow.config.case import case_from_dict
from ehdflow.electric.registry import get_model
from ehdflow.verification.exact import PlateInjection, current_factor
from ehdflow.verification.plates import plate_problem

D_GAP = 1e-3
V = 1000.0


def _case(C):
    return case_from_dict({"charge": {"diffusion": False, "injection_strength_C": C},
                           "solver": {"max_nonlinear": 200}})


def _errors(ny, C):
    case = _case(C)
    eps = case.liquid.permittivity_rel * epsilon_0
    K = case.liquid.mobility_m2_Vs
    p = plate_problem(ny, D_GAP)
    r = get_model("unipolar_injection").solve(p, case, V)
    ex = PlateInjection(C, D_GAP, V, eps, K)
    width = p.grid.length
    J = r.currents["collector"] / width
    dp = r.scalars["force_y_N_m"] / width
    phi_err = float(np.max(np.abs(r.phi - ex.potential(p.grid.yc)[None, :]))) / V
    return dict(J=J / ex.current_density - 1, dp=dp / ex.pressure_rise - 1, phi=phi_err,
                sum=(r.currents["emitter"] + r.currents["collector"]) / (ex.current_density * width),
                qmin=float(np.min(r.charge)), exact_j=ex.j)


def test_exact_solution_limits():
    """The closed form reproduces the two textbook limits it must contain."""
    assert current_factor(np.inf) == 9 / 8
    assert abs(current_factor(1e8) / (9 / 8) - 1) < 1e-12
    # weak injection: the field is hardly perturbed, J = K q0 V/d, i.e. j -> C
    assert abs(current_factor(1e-6) / 1e-6 - 1) < 1e-5
    ex = PlateInjection(np.inf, 1e-3, 1.0, 1.0, 1.0)
    z = np.linspace(0, 1e-3, 7)
    np.testing.assert_allclose(ex.potential(z), 1.0 - (z / 1e-3) ** 1.5, rtol=0, atol=1e-14)


GRIDS = (200, 400, 800, 1600, 3200)


def test_space_charge_limited_convergence():
    """C = 1e4 (j differs from 9/8 by 2e-8): J, phi, pressure within 0.5 % and order ~1 (upwind)."""
    C = 1e4
    errs = {n: _errors(n, C) for n in GRIDS}
    h = 1.0 / np.array(GRIDS)
    orders = {}
    for key in ("J", "dp", "phi"):
        e = np.array([abs(errs[n][key]) for n in GRIDS])
        orders[key] = float(np.polyfit(np.log(h), np.log(e), 1)[0])
        print(f"SCL plates {key}: errors " + ", ".join(f"{x:.3e}" for x in e) + f"; fitted order {orders[key]:.2f}")
    fine = errs[GRIDS[-1]]
    assert abs(fine["J"]) < 5e-3
    assert abs(fine["dp"]) < 5e-3
    assert fine["phi"] < 5e-3
    for key in ("J", "dp", "phi"):
        assert 0.75 < orders[key] < 1.3, orders
    for n in GRIDS:
        assert errs[n]["qmin"] >= 0.0
        assert abs(errs[n]["sum"]) < 1e-9


@pytest.mark.parametrize("C", [0.3, 1.0, 3.0, 10.0])
def test_finite_injection_strength(C):
    """Finite C against the closed form (E^2 linear in z) on 1600 cells: J and phi within 0.5 %."""
    e = _errors(1600, C)
    assert abs(e["J"]) < 5e-3, e
    assert abs(e["dp"]) < 5e-3, e
    assert e["phi"] < 5e-3, e
    assert e["qmin"] >= 0.0


def _graded_errors(C, h_first, h_max=1e-4):
    """Plate errors on faces graded from ``h_first`` at the injector (growth 1.15) to ``h_max``."""
    from ehdflow.numerics.grid import graded_faces

    case = _case(C)
    eps = case.liquid.permittivity_rel * epsilon_0
    yf = graded_faces([0.0, D_GAP], [0.0, D_GAP], h_max, h_max, 1.15, layers=[(0.0, h_first, 1.15)])
    p = plate_problem(yf.size - 1, D_GAP, yf=yf)
    r = get_model("unipolar_injection").solve(p, case, V)
    ex = PlateInjection(C, D_GAP, V, eps, case.liquid.mobility_m2_Vs)
    width = p.grid.length
    return (r.currents["collector"] / width / ex.current_density - 1,
            r.scalars["force_y_N_m"] / width / ex.pressure_rise - 1, yf.size - 1)


def test_injection_layer_grading_resolves_the_strong_injector():
    """C = 10: the density falls from q0 within x* = j d/(2C²) ≈ 5 µm (``injection_layer_thickness`` takes
    j = 9/8). Measured on 100 µm bulk cells (upwind, so J keeps its first-order bulk error of ~3.5 %): 10 µm
    cells at the injector give J −5.6 % and the pressure rise +1.1 %; grading to x*/8 gives 3.6 % and 0.14 %
    with 16 more cells, x*/32 3.4 % and 0.07 %: the layer's share of the error is gone at x*/8."""
    from ehdflow.domain.geometry import injection_layer_thickness

    C = 10.0
    xs = injection_layer_thickness(D_GAP, C)
    assert xs / D_GAP == pytest.approx(9 / 16 / C ** 2)
    coarse = _graded_errors(C, 1e-5)
    layer = _graded_errors(C, xs / 8)
    fine = _graded_errors(C, xs / 32)
    assert abs(coarse[1]) > 5 * abs(layer[1]) and abs(layer[1]) < 3e-3
    assert abs(coarse[0]) - abs(layer[0]) > 0.015            # the layer's share of the current error
    assert abs(fine[0] - layer[0]) < 2e-3 and abs(fine[1] - layer[1]) < 2e-3
