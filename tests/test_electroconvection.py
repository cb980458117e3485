"""Electroconvection between parallel plates with unipolar injection: the linear threshold.

The standard verification benchmark of two-way EHD codes (``ehdflow.verification.electroconvection``):
emitter (bottom) at V, collector grounded, constant injection q0 = C eps V/d^2, no diffusion,
Stokes flow, a periodic cell one wavelength 2 pi d/k long. The hydrostatic state loses
stability at the electric Rayleigh number T = eps V/(K mu) = T_c(C):

- published: T_c = 160.75 for C -> inf (Atten & Lacroix 1979; Lacroix, Atten & Hopfinger 1975),
  T_c = 164.1 for C = 10 (as quoted by Traore & Perez 2012; Luo et al. 2016);
- continuum reference: the linearised 1-D problem by Chebyshev collocation (``spectral_threshold``);
- finite volumes: the generalised eigenproblem (A + mu B) y = 0 of the monolithic Jacobian, on
  refined grids with Richardson extrapolation; and the growth rate of a small perturbation in a
  backward-Euler run against the leading eigenvalue of sigma M y = -J y.
"""

import time

import numpy as np
import pytest

from ehdflow.verification import electroconvection as ec

C = 10.0
K_NEAR = 5.14          # k d near the minimum (wavelength 1.22 d)


def test_continuum_reference_reproduces_published_thresholds():
    """Chebyshev reference: T_c(C=10) within 0.1 % of 164.1, T_c(C=1e4) within 0.1 % of 160.75, k_c d in 5.0-5.3."""
    t0 = time.perf_counter()
    ten = ec.spectral_critical_point(10.0, N=60)
    strong = ec.spectral_critical_point(1e4, N=100)
    # spectral convergence of the reference itself (C = 10: smooth base state)
    ten_fine = ec.spectral_threshold(ten["k"], 10.0, N=90)
    print(f"spectral: C=10 T_c={ten['T']:.3f} k_c={ten['k']:.3f} (N=90: {ten_fine:.3f}); "
          f"C=1e4 T_c={strong['T']:.3f} k_c={strong['k']:.3f}; {time.perf_counter() - t0:.1f} s")
    assert abs(ten_fine / ten["T"] - 1) < 1e-4
    assert abs(ten["T"] / ec.T_C_10 - 1) < 1e-3
    assert abs(strong["T"] / ec.T_C_INFINITE - 1) < 1e-3
    assert 5.0 < ten["k"] < 5.3 and 5.0 < strong["k"] < 5.3
    # the finite-C threshold lies above the space-charge-limited one
    assert ten["T"] > strong["T"]


def _fv_thresholds(grids, k=K_NEAR, C=C, nx=8):
    out = {}
    for ny in grids:
        t0 = time.perf_counter()
        r = ec.plate_threshold(ny, k, C, nx=nx, T_guess=160.0)
        out[ny] = (r["T"], time.perf_counter() - t0)
    return out


def _report(label, res, rich, ref):
    print(f"FV T_c({label}): " + ", ".join(f"{n}: {T:.3f} ({t:.1f} s)" for n, (T, t) in res.items())
          + f"; observed order {rich['order']:.2f}, extrapolated {rich['value']:.3f}; reference {ref:.3f}")


def test_finite_volume_threshold_converges_to_reference():
    """C = 10, k d = 5.14, 8 x 256/512/1024 cells: T_c rises monotonically towards the continuum value,
    observed order in (0.4, 1.3) (first-order upwind, pre-asymptotic), the Richardson value within 0.5 % of
    the Chebyshev reference and of the published 164.1, the finest grid within 0.5 % below it."""
    ref = ec.spectral_threshold(K_NEAR, C, N=60)
    res = _fv_thresholds((256, 512, 1024))
    Ts = [T for T, _ in res.values()]
    rich = ec.richardson(Ts)
    _report("k=5.14, C=10, nx=8", res, rich, ref)
    assert Ts[0] < Ts[1] < Ts[2] < ref
    assert 0.4 < rich["order"] < 1.3
    assert abs(rich["value"] / ref - 1) < 5e-3
    assert abs(rich["value"] / ec.T_C_10 - 1) < 5e-3
    assert 0 < 1 - Ts[2] / ref < 5e-3


def test_finite_volume_critical_wavenumber():
    """Parabola through T(k) at k d = 4.6, 5.14, 5.7 on 32 x 64 cells: k_c within 2 % and T_c within 1 %
    of the continuum minimum."""
    fv = ec.critical_point(64, C, nx=32)
    sp = ec.spectral_critical_point(C, N=60)
    print(f"FV 32 x 64: T_c={fv['T']:.3f} at k_c={fv['k']:.3f} (T(k)={np.round(fv['Ts'], 3)}); "
          f"spectral T_c={sp['T']:.3f} k_c={sp['k']:.3f}")
    assert abs(fv["k"] / sp["k"] - 1) < 0.02
    assert abs(fv["T"] / sp["T"] - 1) < 0.01


@pytest.fixture(scope="module")
def coarse():
    """16^2 cells, C = 10, k d = 5.14: the grid's own threshold and its base state."""
    r = ec.plate_threshold(16, K_NEAR, C, nx=16, T_guess=160.0)
    return r


def _leading(cell, x):
    J = ec.base_jacobian(cell, x)
    sig, _ = ec.leading_eigenvalues(J, cell.system.mass(), cell, shift=1.0 / cell.transit_time, k=6)
    return sig


def test_growth_rate_changes_sign_at_the_threshold(coarse):
    """sigma M y = -J y: the leading eigenvalue is real, < 0 at 0.9 T_c, > 0 at 1.1 T_c and |sigma| t_transit
    < 1e-6 at T_c (the two eigenproblems agree on the same grid)."""
    cell, x, Tc = coarse["cell"], coarse["x"], coarse["T"]
    rates = {}
    for f in (0.9, 1.0, 1.1):
        cell.set_rayleigh(f * Tc)
        sig = _leading(cell, x)
        rates[f] = sig[0] * cell.transit_time
        assert abs(sig[0].imag) < 1e-8 * abs(sig[0]) + 1e-12 / cell.transit_time
    cell.set_rayleigh(Tc)
    print("leading sigma t_transit at T/T_c = 0.9, 1, 1.1:", {f: f"{r.real:+.5f}" for f, r in rates.items()})
    assert rates[0.9].real < -1e-3 and rates[1.1].real > 1e-3
    assert abs(rates[1.0]) < 1e-6


@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_backward_euler_growth_matches_eigenvalue(coarse, factor):
    """A random charge perturbation (1e-6 eps V/d^2) under backward Euler (dt = t_transit/2, 16 steps):
    decays at 0.9 T_c, grows at 1.1 T_c, and its last-step amplification equals 1/(1 - sigma dt) of the
    leading eigenvalue within 1 % in sigma."""
    cell, x, Tc = coarse["cell"], coarse["x"], coarse["T"]
    cell.set_rayleigh(factor * Tc)
    sigma = _leading(cell, x)[0].real
    s = cell.system
    n = s.charge.n
    pert = np.zeros_like(x)
    pert[n:2 * n] = 1e-6 * s.charge.charge_scale(cell.voltage) * np.random.default_rng(7).standard_normal(n)
    dt = 0.5 * cell.transit_time
    t0 = time.perf_counter()
    amps, _ = ec.backward_euler_growth(cell, x, pert, dt, 16)
    cell.set_rayleigh(Tc)
    g = amps[-1] / amps[-2]
    measured = (1.0 - 1.0 / g) / dt
    print(f"T = {factor} T_c: amplification/step {g:.5f}, measured sigma t_tr {measured * cell.transit_time:+.5f}, "
          f"eigenvalue {sigma * cell.transit_time:+.5f} ({time.perf_counter() - t0:.1f} s)")
    assert (amps[-1] < amps[0]) == (factor < 1)
    assert abs(measured / sigma - 1) < 0.01


@pytest.mark.slow
def test_strong_injection_threshold():
    """C = 1e3 (within 0.02 % of the space-charge-limited continuum value), 8 x 512/1024/2048 cells: monotone,
    observed order in (0.4, 1.3), the Richardson value within 1 % of the published 160.75."""
    res = _fv_thresholds((512, 1024, 2048), C=1e3)
    Ts = [T for T, _ in res.values()]
    rich = ec.richardson(Ts)
    _report("k=5.14, C=1e3, nx=8", res, rich, ec.T_C_INFINITE)
    assert Ts[0] < Ts[1] < Ts[2]
    assert 0.4 < rich["order"] < 1.3
    assert abs(rich["value"] / ec.T_C_INFINITE - 1) < 0.01


@pytest.mark.slow
def test_horizontal_resolution_is_not_limiting():
    """C = 10, ny = 256: 8, 16 and 32 columns per wavelength agree within 0.1 % (x is second order)."""
    Ts = [ec.plate_threshold(256, K_NEAR, C, nx=nx, T_guess=160.0)["T"] for nx in (8, 16, 32)]
    print("T_c at ny=256, nx = 8, 16, 32:", np.round(Ts, 4))
    assert max(Ts) / min(Ts) - 1 < 1e-3
    assert abs(Ts[2] - Ts[1]) < abs(Ts[1] - Ts[0])


@pytest.mark.slow
def test_subcritical_branch():
    """C = 10 on 16 x 48 cells: rolls started at 1.3 T_c persist below T_c (subcritical bifurcation) and vanish
    at a finite-amplitude threshold 0.6 T_c < T_f < 0.95 T_c; along the branch the collector current exceeds the
    hydrostatic one and grows with T."""
    r = ec.finite_amplitude_threshold(48, C, nx=16)
    T, v, I = (np.array(c) for c in zip(*r["branch"]))
    print(f"T_c {r['T_c']:.3f}, T_f in [{r['T_f_lower']:.2f}, {r['T_f']:.2f}] (T_f/T_c {r['T_f'] / r['T_c']:.3f}); "
          f"I/I0 at T_f {I[0]:.4f}, at {T[-1] / r['T_c']:.2f} T_c {I[-1]:.4f}; {r['time_s']:.0f} s")
    assert 0.6 * r["T_c"] < r["T_f"] < 0.95 * r["T_c"]
    assert np.all(I > 1.0) and np.all(np.diff(I) > 0)
    assert v[0] > 0.5  # a finite amplitude at the fold: peak velocity in units of KV/d
