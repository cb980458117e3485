"""The shipped pump cases on the 2D electrode-pair cell, the Jacobian, backends and failure handling."""

from pathlib import Path

import numpy as np
import pytest

from ehdflow.config.case import case_from_dict, load_case
from ehdflow.config.charge import INJECTION_LAWS
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model, model_names
from ehdflow.errors import ConvergenceError
from ehdflow.verification.plates import plate_problem

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def injection():
    case = load_case(ROOT / "cases/paper_pump_injection.toml")
    p = build_problem(case)
    m = get_model(case.electric.model)
    return case, p, m, m.solve(p, case, case.electric.voltage_kV * 1e3)


def test_models_registered():
    assert {"unipolar_injection", "bipolar_conduction", "ohmic"} <= set(model_names())


def test_injection_pumps_from_emitter_to_collector(injection):
    case, p, m, r = injection
    e, c = p.geometry.electrodes
    assert c.x0 > e.x1                                  # collector downstream (+x) of the emitter
    assert r.scalars["force_x_N_m"] > 0.0
    assert r.scalars["electric_pressure_rise_Pa"] > 0.0
    # bounded by the space-charge-limited plate value (9/8) eps V^2 / G^2 over the whole channel
    eps = case.liquid.permittivity_rel * 8.8541878128e-12
    V, G = 1e4, p.geometry.gap
    assert r.scalars["electric_pressure_rise_Pa"] < 9 / 8 * eps * V ** 2 / G ** 2
    print("pair cell, injection C = 10, 10 kV:", {k: r.scalars[k] for k in
          ("force_x_N_m", "electric_pressure_rise_Pa", "current_emitter_A_m", "current_collector_A_m")})


def test_injection_current_conserved_and_charge_positive(injection):
    _, p, _, r = injection
    I = r.currents
    assert I["emitter"] < 0 < I["collector"]            # current leaves the emitter, enters the collector
    assert abs(I["emitter"] + I["collector"]) < 1e-8 * abs(I["emitter"])
    assert np.min(r.charge) >= 0.0
    assert r.groups["C"] == pytest.approx(10.0, rel=1e-12)
    for key in ("T", "M", "Fe", "C0"):
        assert np.isfinite(r.groups[key]) and r.groups[key] > 0


def test_continuation_matches_cold_start(injection):
    case, p, m, r10 = injection
    warm = m.solve(p, case, 9e3, state=r10.state)
    cold = m.solve(p, case, 9e3)
    assert warm.diagnostics["continued"] and not cold.diagnostics["continued"]
    assert warm.diagnostics["newton_iterations"] < cold.diagnostics["newton_iterations"]
    np.testing.assert_allclose(warm.charge, cold.charge, rtol=0, atol=1e-7 * np.max(cold.charge))


def test_conduction_case_positive_and_conserving():
    case = load_case(ROOT / "cases/paper_pump_conduction.toml")
    p = build_problem(case)
    r = get_model(case.electric.model).solve(p, case, case.electric.voltage_kV * 1e3)
    for dens in r.extra_fields.values():
        assert np.min(dens) >= 0.0
    I = r.currents
    assert abs(I["emitter"] + I["collector"]) < 1e-8 * abs(I["emitter"])
    # symmetric electrodes, equal mobilities: the two heterocharge layers push equally both ways
    assert abs(r.scalars["force_x_N_m"]) < 1e-8 * np.sum(np.abs(r.fx) * p.grid.cell_area)
    assert r.groups["C0"] > 0


@pytest.mark.parametrize("law", sorted(INJECTION_LAWS))
def test_every_injection_law_runs_positive(law):
    case = case_from_dict({"charge": {"injection_law": law, "injection_q_ref_C_m3": 0.05,
                                      "injection_E_ref_V_m": 1e6, "injection_onset_V_m": 2e5}})
    p = plate_problem(100)
    r = get_model("unipolar_injection").solve(p, case, 1000.0)
    assert np.min(r.charge) >= 0.0 and np.max(r.charge) > 0.0
    assert abs(r.currents["emitter"] + r.currents["collector"]) < 1e-8 * abs(r.currents["emitter"])
    # below onset nothing is injected
    if law != "constant":
        r0 = get_model("unipolar_injection").solve(p, case, 100.0)   # 1e5 V/m < onset
        assert np.max(r0.charge) == 0.0


@pytest.mark.parametrize("model,charge", [
    ("unipolar_injection", {"diffusion": False}),
    ("unipolar_injection", {"diffusion": True, "injection_law": "schottky", "injection_E_ref_V_m": 1e5,
                            "injection_q_ref_C_m3": 1e-4}),
    ("bipolar_conduction", {"diffusion": True, "field_enhanced_dissociation": False}),
])
def test_jacobian_against_finite_differences(model, charge):
    case = case_from_dict({"charge": charge})
    p = plate_problem(10, 1e-3, nx=3)
    m = get_model(model)
    V = 100.0
    sysm = m.system(p, case, V)
    rng = np.random.default_rng(0)
    x = m.cold(sysm, V).copy()
    n = sysm.n
    qs = sysm.charge_scale(V)
    x[n:] = np.abs(x[n:] + qs * rng.uniform(0.5, 2, x[n:].size))
    x[:n] += V * 0.05 * rng.normal(size=n)
    _, J = sysm.evaluate(x, V)
    J = J.toarray()
    for k in range(x.size):
        h = 1e-6 * (V if k < n else qs)
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd = (sysm.evaluate(xp, V, jacobian=False)[0] - sysm.evaluate(xm, V, jacobian=False)[0]) / (2 * h)
        assert np.max(np.abs(J[:, k] - fd)) <= 1e-6 * np.max(np.abs(fd)), k


def test_numpy_backend_gives_the_same_solution():
    base = {"charge": {"injection_strength_C": 3.0}}
    p = plate_problem(60)
    r1 = get_model("unipolar_injection").solve(p, case_from_dict(base), 1000.0)
    r2 = get_model("unipolar_injection").solve(p, case_from_dict({**base, "solver": {"backend": "numpy"}}),
                                               1000.0)
    np.testing.assert_allclose(r2.charge, r1.charge, rtol=1e-10, atol=1e-14 * np.max(r1.charge))


def test_no_silent_result_on_failure():
    case = case_from_dict({"charge": {"injection_strength_C": 1e3}, "solver": {"max_nonlinear": 2}})
    with pytest.raises(ConvergenceError) as err:
        get_model("unipolar_injection").solve(plate_problem(50), case, 1000.0)
    assert len(err.value.history) >= 2 and err.value.state is not None
