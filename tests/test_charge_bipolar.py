"""Bipolar conduction: heterocharge layers between plates, and charge relaxation exp(-sigma t/eps)."""

import numpy as np
import pytest
from scipy.constants import epsilon_0

from ehdflow.config.case import case_from_dict
from ehdflow.electric.registry import get_model
from ehdflow.electric.space_charge import equilibrium_density
from ehdflow.verification.plates import plate_problem

D_GAP = 1e-3


def _plates(C0, V=100.0, ny=800, **charge):
    case = case_from_dict({"charge": {"diffusion": False, "field_enhanced_dissociation": False, **charge}})
    eps = case.liquid.permittivity_rel * epsilon_0
    K = case.liquid.mobility_m2_Vs
    sigma = C0 * eps * K * V / D_GAP ** 2          # C0 = sigma d^2/(eps K V)
    case = case.replace("liquid", conductivity_S_m=sigma)
    p = plate_problem(ny, D_GAP)
    r = get_model("bipolar_conduction").solve(p, case, V)
    z, dz = p.grid.yc, p.grid.dy
    rho = r.charge[1]
    half = z < D_GAP / 2
    Eb = r.Ey[1][z.size // 2]
    scale = eps * K * Eb / sigma                   # eps K E / sigma: the layer thickness scale
    anode = np.sum(z[half] * rho[half] * dz[half]) / np.sum(rho[half] * dz[half])
    cathode = np.sum((D_GAP - z[~half]) * rho[~half] * dz[~half]) / np.sum(rho[~half] * dz[~half])
    return dict(r=r, rho=rho, peq=equilibrium_density(case), anode=anode / scale, cathode=cathode / scale,
                z=z)


C0S = (20.0, 40.0, 80.0)


@pytest.fixture(scope="module")
def layers():
    return {(C0, ny): _plates(C0, ny=ny) for C0 in C0S for ny in (1600, 3200)}


def test_heterocharge_layers(layers):
    for s in layers.values():
        rho, peq = s["rho"], s["peq"]
        assert rho[0] < -0.5 * peq          # negative ions pile up at the anode (emitter, at +V)
        assert rho[-1] > 0.5 * peq          # positive ions at the cathode (collector)
        # neutral bulk: the layers' tails fall as exp(-z/delta), delta ~ d/C0 (<= d/20 here)
        mid = np.abs(s["z"] - 0.5 * D_GAP) < 0.1 * D_GAP
        assert np.max(np.abs(rho[mid])) < 1e-3 * peq
        assert min(np.min(v) for v in s["r"].extra_fields.values()) >= 0.0
        cur = s["r"].currents
        assert abs(cur["emitter"] + cur["collector"]) < 1e-9 * abs(cur["emitter"])


def test_layer_thickness_scales_as_eps_K_E_over_sigma(layers):
    """Thickness delta (first moment of rho over each half gap) in units of eps K E_bulk / sigma.

    Upwinding smears the layer by O(h): the raw values depend on h/delta, so each is extrapolated
    (first order, grids 1600 and 3200). The extrapolated delta sigma/(eps K E) must be the same for
    sigma, 2 sigma, 4 sigma (the thin-layer scaling law), and equal at both electrodes for equal
    mobilities.
    """
    ext = {}
    for C0 in C0S:
        a, b = layers[(C0, 1600)]["anode"], layers[(C0, 3200)]["anode"]
        ext[C0] = 2 * b - a
        assert layers[(C0, 3200)]["anode"] == pytest.approx(layers[(C0, 3200)]["cathode"], rel=1e-6)
    print("layer thickness / (eps K E / sigma), extrapolated:", {k: round(v, 4) for k, v in ext.items()})
    assert 0.5 < ext[80.0] < 1.5
    for C0 in C0S:
        assert ext[C0] == pytest.approx(ext[80.0], rel=5e-3)


def test_mobility_ratio_breaks_symmetry():
    """K- = 2 K+: the anode layer, fed by slow positive ions leaving it, is the thinner one."""
    s = _plates(80.0, ny=800, mobility_ratio=2.0)
    assert s["anode"] < s["cathode"]


def _blob_decay(n_steps, t_end_tau=2.0, delta=1e-4):
    case = case_from_dict({"charge": {"diffusion": False, "field_enhanced_dissociation": False}})
    eps = case.liquid.permittivity_rel * epsilon_0
    sigma = case.liquid.conductivity_S_m
    tau = eps / sigma
    p = plate_problem(60, D_GAP, nx=3)
    m = get_model("bipolar_conduction")
    peq = equilibrium_density(case)
    n = p.grid.nx * p.grid.ny
    z = np.tile(p.grid.yc, p.grid.nx)
    blob = delta * peq * np.exp(-((z - 0.5 * D_GAP) / (0.1 * D_GAP)) ** 2)
    x0 = np.zeros(3 * n)
    x0[n:2 * n] = peq + blob
    x0[2 * n:] = peq
    sysm = m.system(p, case, 0.0)
    # start from the potential of the blob's charge (both plates grounded)
    R, J = sysm.evaluate(x0, 0.0, jacobian=True)
    import scipy.sparse.linalg as spla
    x0[:n] = spla.spsolve(sysm.A.tocsc(), sysm.area * blob)
    h = m.transient(p, case, 0.0, t_end_tau * tau, n_steps, x0=x0)
    centre = int(np.argmin(np.abs(p.grid.yc - 0.5 * D_GAP)))
    rho = np.array([x[n + centre] - x[2 * n + centre] for x in h["x"]])
    rate = -np.polyfit(h["t"], np.log(rho / rho[0]), 1)[0]
    return rate * tau, h


def test_charge_relaxation_rate():
    """A blob of net charge in the Ohmic (equilibrium) liquid decays as exp(-sigma t / eps)."""
    r1, _ = _blob_decay(100)
    r2, h = _blob_decay(200)
    print(f"relaxation rate * eps/sigma: dt = tau/50: {r1:.5f}, tau/100: {r2:.5f}, "
          f"Richardson {2 * r2 - r1:.5f}")
    assert abs(r2 - 1) < 0.01                      # backward Euler: rate error ~ dt/(2 tau)
    assert abs((2 * r2 - r1) - 1) < 1e-3           # first order in dt, to sigma/eps
    assert abs(r1 - 1) > abs(r2 - 1)
    n = len(h["x"][0]) // 3
    assert min(float(np.min(x[n:])) for x in h["x"]) >= 0.0
