"""injection_conduction: unipolar injection at the emitter into a liquid with its own conductivity.

Plates (emitter = bottom plate at V, collector = top plate grounded, periodic strip 3 cells wide),
d = 1 mm, no diffusion and F = 1 unless stated; C0 = sigma d^2/(eps K V) is the ratio of the ion
transit time d^2/(K V) to the charge relaxation time eps/sigma.

(a) sigma -> 0 reproduces unipolar_injection; the deviation falls as C0^2.
(b) no injection (C = 0) reproduces bipolar_conduction; the injected species stays 0.
(c) low voltage (C0 >> 1): J -> sigma0 V/d, the injected charge relaxes near the emitter and adds
    only a small, shrinking fraction of its unipolar current; high voltage (C0 << 1), strong
    injection: J -> (9/8) eps K V^2/d^3 and the pressure rise -> (9/8) eps V^2/d^2.
(d) the Jacobian against central finite differences of the residual.
(e) emitter current = -collector current at steady state (plates and the 2D pair cell).
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.constants import epsilon_0

from ehdflow.config.case import case_from_dict, load_case
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model, model_names
from ehdflow.verification.exact import current_factor
from ehdflow.verification.plates import plate_problem

ROOT = Path(__file__).resolve().parents[1]
D_GAP = 1e-3
NY = 400


def _case(sigma=None, C0=None, V=None, **charge):
    case = case_from_dict({"charge": {"diffusion": False, "field_enhanced_dissociation": False, **charge},
                           "solver": {"max_nonlinear": 200}})
    eps = case.liquid.permittivity_rel * epsilon_0
    if C0 is not None:
        sigma = C0 * eps * case.liquid.mobility_m2_Vs * V / D_GAP ** 2
    if sigma is not None:
        case = case.replace("liquid", conductivity_S_m=sigma)
    return case


def _solve(model, case, V, ny=NY):
    p = plate_problem(ny, D_GAP)
    r = get_model(model).solve(p, case, V)
    return r, p


def _J(r, p):
    """Collector current density [A/m^2]."""
    return r.currents["collector"] / p.grid.length


def _consts(case):
    liq = case.liquid
    return liq.permittivity_rel * epsilon_0, liq.mobility_m2_Vs, liq.conductivity_S_m


def test_registered_with_three_species():
    assert "injection_conduction" in model_names()
    m = get_model("injection_conduction")
    assert m.convects_charge is True
    r, _ = _solve("injection_conduction", _case(), 100.0, ny=20)
    assert set(r.extra_fields) == {"n_inj_C_m3", "n_plus_C_m3", "n_minus_C_m3"}
    assert r.groups["C"] == pytest.approx(10.0, rel=1e-12)
    assert r.groups["n_eq_m3"] > 0


# ---- (a) sigma -> 0: unipolar injection -------------------------------------------------------------

def test_tiny_conductivity_reproduces_unipolar_injection():
    """C = 10, 1 kV: at sigma = 1e-16 S/m (C0 = 1.1e-7) charge, current and force equal unipolar_injection
    to 1e-9 (relative); at sigma = 1e-12..1e-10 the current deviation grows as C0^2 (the conduction
    current sigma^2 d/(2 eps K) over the injection current ~ eps K V^2/d^3), fitted slope in [1.9, 2.1]."""
    V = 1000.0
    ru, p = _solve("unipolar_injection", _case(injection_strength_C=10.0), V)
    dev = {}
    for sigma in (1e-16, 1e-12, 1e-11, 1e-10):
        case = _case(sigma, injection_strength_C=10.0)
        r, _ = _solve("injection_conduction", case, V)
        eps, K, _ = _consts(case)
        C0 = sigma * D_GAP ** 2 / (eps * K * V)
        dev[C0] = dict(J=abs(_J(r, p) / _J(ru, p) - 1),
                       F=abs(r.scalars["force_y_N_m"] / ru.scalars["force_y_N_m"] - 1),
                       q=float(np.max(np.abs(r.charge - ru.charge)) / np.max(ru.charge)),
                       inj=float(np.max(np.abs(r.extra_fields["n_inj_C_m3"] - ru.charge)) / np.max(ru.charge)))
    print("sigma -> 0, deviation from unipolar_injection by C0:",
          {f"{c:.1e}": {k: f"{v:.1e}" for k, v in d.items()} for c, d in dev.items()})
    tiny = dev[min(dev)]
    for key in ("J", "F", "q", "inj"):
        assert tiny[key] < 1e-9, (key, tiny)
    c0s = sorted(c for c in dev if c > 1e-6)
    slope = np.polyfit(np.log(c0s), np.log([dev[c]["J"] for c in c0s]), 1)[0]
    print(f"current deviation ~ C0^{slope:.3f}")
    assert 1.9 < slope < 2.1
    assert dev[max(c0s)]["J"] > 1e-3            # conductivity does show at C0 = 0.1: the comparison can fail


# ---- (b) no injection: bipolar conduction -------------------------------------------------------------

@pytest.mark.parametrize("charge", [{"injection_strength_C": 0.0},
                                    {"injection_strength_C": 0.0, "diffusion": True,
                                     "field_enhanced_dissociation": True, "mobility_ratio": 1.5}])
def test_no_injection_reproduces_bipolar_conduction(charge):
    """C = 0 at 1 kV (C0 = 2.3 for the default liquid): n+, n-, currents and force equal bipolar_conduction
    to 1e-9 of their scale; no injected ion anywhere."""
    case = _case(**charge)
    V = 1000.0
    rb, p = _solve("bipolar_conduction", case, V, ny=200)
    r, _ = _solve("injection_conduction", case, V, ny=200)
    assert np.max(r.extra_fields["n_inj_C_m3"]) == 0.0
    for name in ("n_plus_C_m3", "n_minus_C_m3"):
        ref = rb.extra_fields[name]
        assert np.max(np.abs(r.extra_fields[name] - ref)) < 1e-9 * np.max(ref), name
    for k in ("emitter", "collector"):
        assert r.currents[k] == pytest.approx(rb.currents[k], rel=1e-9)
    scale = np.sum(np.abs(rb.fy) * p.grid.cell_area)
    assert abs(r.scalars["force_y_N_m"] - rb.scalars["force_y_N_m"]) < 1e-9 * scale
    assert np.max(np.abs(r.phi - rb.phi)) < 1e-9 * V


# ---- (c) low voltage: Ohmic; high voltage: space-charge-limited injection -----------------------------

LOW_V = (3.0, 30.0)        # C0 = 762 and 76 for the default liquid (sigma = 2.1e-9 S/m, K = 1.7e-8)


@pytest.fixture(scope="module")
def low_voltage():
    out = {}
    for V in LOW_V:
        for C in (0.0, 10.0):
            case = _case(injection_strength_C=C)
            out[(V, C)] = (*_solve("injection_conduction", case, V), case)
    return out


def test_low_voltage_current_is_ohmic(low_voltage):
    """C0 >> 1: J = sigma0 V/d to within 1.5/C0 + 1.5 h/d (the thin electrode layers, O(d/C0), and their
    first-order smearing on the grid, O(h)), with or without injection (C = 10)."""
    h = D_GAP / NY
    for (V, C), (r, p, case) in low_voltage.items():
        eps, K, sigma = _consts(case)
        C0 = sigma * D_GAP ** 2 / (eps * K * V)
        dev = _J(r, p) / (sigma * V / D_GAP) - 1
        print(f"V = {V} V, C = {C}, C0 = {C0:.0f}: J/(sigma V/d) - 1 = {dev:.3e}")
        assert abs(dev) < 1.5 / C0 + 1.5 * h / D_GAP


def test_low_voltage_injection_adds_little(low_voltage):
    """In the Ohmic regime the injected ions recombine within ~eps K E/sigma of the emitter, so the
    current is not sigma0 V/d + (unipolar current): the extra current of injection, J(C=10) - J(C=0), is
    positive, below 30 % of the unipolar current at C0 = 76 and falls by more than 3x at C0 = 762
    (measured: 22 % and 5.7 % on 400 cells, 20 % and 3.2 % on 1600)."""
    frac = {}
    for V in LOW_V:
        r0, p, case = low_voltage[(V, 0.0)]
        r1 = low_voltage[(V, 10.0)][0]
        eps, K, _ = _consts(case)
        J_uni = current_factor(10.0) * eps * K * V ** 2 / D_GAP ** 3
        frac[V] = (_J(r1, p) - _J(r0, p)) / J_uni
    print("(J(C=10) - J(C=0)) / J_unipolar by voltage:", frac)
    assert all(f > 0 for f in frac.values())
    assert frac[30.0] < 0.3
    assert frac[3.0] < frac[30.0] / 3


def test_high_voltage_current_is_space_charge_limited():
    """C0 = 0.01, C = 1e4, 1 kV: J within 2 % of (9/8) eps K V^2/d^3 and the pressure rise within 1 % of
    (9/8) eps V^2/d^2 (the first-order grid error of upwinding on 400 cells is 1.2 % and 0.7 %), and
    within 1e-3 of unipolar_injection on the same grid (the conduction share is ~ C0^2)."""
    V = 1000.0
    case = _case(C0=0.01, V=V, injection_strength_C=1e4)
    eps, K, _ = _consts(case)
    r, p = _solve("injection_conduction", case, V)
    ru, _ = _solve("unipolar_injection", _case(injection_strength_C=1e4), V)
    J_scl = 9 / 8 * eps * K * V ** 2 / D_GAP ** 3
    dp = r.scalars["force_y_N_m"] / p.grid.length
    print(f"high V: J/J_SCL - 1 = {_J(r, p) / J_scl - 1:.3e}, dp/dp_SCL - 1 = "
          f"{dp / (9 / 8 * eps * V ** 2 / D_GAP ** 2) - 1:.3e}, J/J_unipolar - 1 = {_J(r, p) / _J(ru, p) - 1:.3e}")
    assert abs(_J(r, p) / J_scl - 1) < 0.02
    assert abs(dp / (9 / 8 * eps * V ** 2 / D_GAP ** 2) - 1) < 0.01
    assert abs(_J(r, p) / _J(ru, p) - 1) < 1e-3


# ---- (d) Jacobian ---------------------------------------------------------------------------------------

def _random_state(m, sysm, V, rng):
    x = m.cold(sysm, V).copy()
    n = sysm.n
    qs = sysm.charge_scale(V)
    x[n:] = np.abs(x[n:] + qs * rng.uniform(0.5, 2, x[n:].size))
    x[:n] += V * 0.05 * rng.normal(size=n)
    return x


@pytest.mark.parametrize("charge", [
    {"diffusion": True, "field_enhanced_dissociation": False, "mobility_ratio": 1.5,
     "injected_mobility_ratio": 0.7},
    {"diffusion": True, "field_enhanced_dissociation": False, "injection_law": "schottky",
     "injection_E_ref_V_m": 1e5, "injection_q_ref_C_m3": 1e-4},
    {"diffusion": False, "field_enhanced_dissociation": True, "injected_mobility_ratio": 2.0},
])
def test_jacobian_against_finite_differences(charge):
    """Every column within 1e-6 of the largest central difference (h = 1e-6 of V or eps V/d^2), at a
    random state (densities 0.5-2 eps V/d^2). The recombination couplings dR_-/dq_inj, dR_inj/dq_- are
    checked to weigh more than 1 % of the column, so an error in them cannot hide under the tolerance.
    With Onsager dissociation the F(|E|) dependence is lagged (as in bipolar_conduction): only the
    charge columns are compared."""
    case = case_from_dict({"charge": charge})
    p = plate_problem(10, D_GAP, nx=3)
    m = get_model("injection_conduction")
    V = 100.0
    sysm = m.system(p, case, V)
    x = _random_state(m, sysm, V, np.random.default_rng(1))
    n = sysm.n
    qs = sysm.charge_scale(V)
    J = sysm.evaluate(x, V)[1].toarray()
    first = n if charge["field_enhanced_dissociation"] else 0
    c = n // 2                                            # a cell in mid-gap
    i_col, m_col = n + c, 3 * n + c                        # species order: n_inj, n_plus, n_minus
    for row, col in ((m_col, i_col), (i_col, m_col)):
        assert abs(J[row, col]) > 1e-2 * np.max(np.abs(J[:, col]))
    for k in range(first, x.size):
        h = 1e-6 * (V if k < n else qs)
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd = (sysm.evaluate(xp, V, jacobian=False)[0] - sysm.evaluate(xm, V, jacobian=False)[0]) / (2 * h)
        assert np.max(np.abs(J[:, k] - fd)) <= 1e-6 * np.max(np.abs(fd)), k


# ---- (e) conservation, positivity, continuation ---------------------------------------------------------

def test_plate_currents_conserved_and_densities_positive(low_voltage):
    for (V, C), (r, p, _) in low_voltage.items():
        I = r.currents
        assert I["emitter"] < 0 < I["collector"]
        assert abs(I["emitter"] + I["collector"]) < 1e-9 * abs(I["emitter"]), (V, C, I)
        assert min(float(np.min(d)) for d in r.extra_fields.values()) >= 0.0


def test_pair_cell_current_conserved():
    """The 2D pair cell (paper pump geometry, coarse grid), C = 10 at 3 kV, diffusion and Onsager
    dissociation on: emitter + collector current < 1e-9 of either; densities >= 0; force in +x."""
    case = load_case(ROOT / "cases/paper_pump_injection.toml",
                     overrides=["electric.model=injection_conduction", "grid.h_min_mm=0.04", "grid.h_max_mm=0.2"])
    p = build_problem(case)
    r = get_model("injection_conduction").solve(p, case, 3e3)
    I = r.currents
    print("pair cell, injection_conduction C = 10, 3 kV:", I, r.scalars["force_x_N_m"])
    assert I["emitter"] < 0 < I["collector"]
    assert abs(I["emitter"] + I["collector"]) < 1e-9 * abs(I["emitter"])
    assert min(float(np.min(d)) for d in r.extra_fields.values()) >= 0.0
    assert r.scalars["force_x_N_m"] > 0.0


def test_continuation_matches_cold_start():
    case = _case(injection_strength_C=10.0)
    m = get_model("injection_conduction")
    p = plate_problem(200, D_GAP)
    r1 = m.solve(p, case, 1000.0)
    warm = m.solve(p, case, 800.0, state=r1.state)
    cold = m.solve(p, case, 800.0)
    assert warm.diagnostics["continued"] and not cold.diagnostics["continued"]
    for name, ref in cold.extra_fields.items():
        np.testing.assert_allclose(warm.extra_fields[name], ref, rtol=0, atol=1e-7 * np.max(ref))
