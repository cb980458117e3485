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

Both are piecewise linear in U, so the Jacobian used by Newton is exact
except on the switching set (U = 0, or c_upwind = ν/Δ), where the one-sided
derivative is taken.
"""

from __future__ import annotations

import numpy as np

from ehdflow.errors import CaseError

#: the convection schemes of the momentum equation (``[flow] convection_scheme``)
SCHEMES = ("central", "upwind", "hybrid")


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
