"""Convection schemes of the momentum equation: the upwind correction of a central face flux.

A convective flux through a face, with advecting velocity U [m/s] and the
advected velocity φ on the nodes before (φ₋) and after (φ₊) it, is written as
the central flux minus a correction along the jump Δφ = φ₊ − φ₋::

    F = U φ_c − c(U) Δφ,        φ_c = w₋ φ₋ + w₊ φ₊   (linear interpolation, w₋ + w₊ = 1)

``central``: c = 0 (second order, unbounded once the cell Reynolds number
Re_Δ = |U|Δ/ν exceeds 2: the discrete operator loses its positive-coefficient
property and steep layers oscillate).

``upwind``: c = w₊ U⁺ + w₋ U⁻ (U⁺ = max(U, 0), U⁻ = max(−U, 0)), which makes
F = U φ_upwind exactly: first order, bounded for every Re_Δ (Courant, Isaacson
& Rees 1952).

``hybrid``: c = max(0, c_upwind − ν/Δ), Spalding's hybrid scheme (Spalding
1972; Patankar 1980, §5.2-5.4) in the form "the total diffusion of the face
is max(ν/Δ, c_upwind)": central where the face's cell Reynolds number is
below 2 (on a uniform grid), upwind without physical diffusion above. On a
grid fine enough that Re_Δ < 2 everywhere it is the central scheme (second
order); where it is not it is bounded.

``van_albada``: the TVD scheme with van Albada's smooth limiter (van Albada,
van Leer & Roberts 1982, the TVD form ψ(r) = (r² + r)/(r² + 1) for r > 0,
ψ = 0 for r ≤ 0; Sweby 1984 for the TVD region): the face value is the
upwind node plus ψ(r) times the central increment, r the ratio of the
upstream jump Δ_up to Δφ, so c = w₊ U⁺ (1 − ψ(r₋)) + w₋ U⁻ (1 − ψ(r₊)).
Second order where the field is smooth (ψ(1) = 1 and ψ'(1) = 1/2), first
order at extrema, bounded (ψ ≤ min(2r, 2)). The upstream jumps Δ₋ (before
the node before the face) and Δ₊ (after the node after it) are 0 beyond a
wall (upwind there).

All are piecewise smooth in (U, Δφ, Δ₋, Δ₊), so the Jacobian used by Newton
is exact except on the switching set (U = 0, c_upwind = ν/Δ, r = 0), where
the one-sided derivative is taken.
"""

from __future__ import annotations

import numpy as np

from ehdflow.config.flow import CONVECTION_SCHEMES as SCHEMES
from ehdflow.errors import CaseError

#: schemes whose correction needs the jumps one node further upstream (Δ₋, Δ₊)
WIDE = ("van_albada",)


def check_scheme(scheme: str) -> str:
    """``scheme`` if it is one of ``SCHEMES``, else a CaseError naming ``flow.convection_scheme``."""
    if scheme not in SCHEMES:
        raise CaseError("flow.convection_scheme", scheme, "one of " + ", ".join(repr(s) for s in SCHEMES))
    return scheme


def upwind_coefficient(U, w_below, w_above, nu_delta, scheme: str):
    """(c, dc/dU) of the flux correction F = U φ_c − c(U) Δφ at every face (arrays).

    ``w_below``/``w_above``: the interpolation weights of the nodes before and
    after the face; ``nu_delta`` = ν/Δ [m/s] with Δ the node distance across
    the face (used by ``hybrid`` only). ``central`` returns zeros.
    """
    U = np.asarray(U, float)
    if scheme == "central":
        z = np.zeros_like(U)
        return z, z
    pos = U > 0.0
    c = np.where(pos, w_above * U, -w_below * U)
    dc = np.where(pos, w_above, -w_below) * np.ones_like(U)
    if scheme == "hybrid":
        on = c > nu_delta
        c = np.where(on, c - nu_delta, 0.0)
        dc = np.where(on, dc, 0.0)
    elif scheme != "upwind":
        check_scheme(scheme)
    return c, dc


def _van_albada(a, b):
    """(g, ∂g/∂a, ∂g/∂b) of g = ψ(a/b)·b = b(a² + ab)/(a² + b²) where ab > 0, else 0 (the TVD van Albada limiter)."""
    on = a * b > 0.0
    D = np.where(on, a * a + b * b, 1.0)
    N = a * a * b + a * b * b
    g = np.where(on, N / D, 0.0)
    ga = np.where(on, ((2 * a * b + b * b) * D - N * 2 * a) / (D * D), 0.0)
    gb = np.where(on, ((a * a + 2 * a * b) * D - N * 2 * b) / (D * D), 0.0)
    return g, ga, gb


def flux_correction(U, d, d_minus, d_plus, w_below, w_above, nu_delta, scheme: str):
    """The correction K of F = U φ_c − K at every face, and its derivatives.

    ``d`` = φ₊ − φ₋ across the face, ``d_minus`` = φ₋ − φ₋₋ and ``d_plus`` =
    φ₊₊ − φ₊ the jumps one node further on either side (used by the wide
    schemes only). Returns (K, ∂K/∂U, ∂K/∂d, ∂K/∂d₋, ∂K/∂d₊) as arrays.
    """
    U, d = np.asarray(U, float), np.asarray(d, float)
    if scheme not in WIDE:
        c, dc = upwind_coefficient(U, w_below, w_above, nu_delta, scheme)
        z = np.zeros_like(U)
        return c * d, dc * d, c, z, z
    check_scheme(scheme)
    pos = U > 0.0
    up, un = np.where(pos, U, 0.0), np.where(pos, 0.0, -U)
    gm, gma, gmb = _van_albada(np.asarray(d_minus, float), d)
    gp, gpa, gpb = _van_albada(np.asarray(d_plus, float), d)
    K = w_above * up * (d - gm) + w_below * un * (d - gp)
    dK_dU = np.where(pos, w_above * (d - gm), -w_below * (d - gp))
    dK_dd = w_above * up * (1.0 - gmb) + w_below * un * (1.0 - gpb)
    return K, dK_dU, dK_dd, -w_above * up * gma, -w_below * un * gpa
