"""NumPy reference of the limited second-order (TVD) charge-transport kernels in ``charge_tvd.py``.

Same names, signatures and results (to round-off); vectorised, no numba.
The scheme (derivation, bounds and verification: docs/charge_transport.md):

Face flux of a species with face-normal drift ``w`` (left → right) and
diffusivity ``D`` across a face of length ``area`` and centre distance ``h``:

    F = area (w⁺ q_f⁻ + w⁻ q_f⁺) + area D (q_L − q_R) / h,     w± = (w ± |w|ₛ)/2,  |w|ₛ = √(w² + (2D/h)²),

with q_f⁻ the face value reconstructed from the left (upwind for w > 0) and
q_f⁺ from the right. From the upwind cell U (downwind D, the one beyond U
UU), with slopes a = (q_U − q_UU)/h_UU and b = (q_D − q_U)/h_UD taken in the
flow direction and δ the distance from U's centre to the face,

    q_f = q_U + δ g(a, b),      g(a, b) = 2 (ab)₊² (a + b) / (a² + b²)²,

i.e. g = b ψ(a/b) with ψ(r) = 2r²(1 + r)/(1 + r²)², the product of the two van Albada
limiters r(1 + r)/(1 + r²) and 2r/(1 + r²). ψ(1) = 1 (second order on smooth data),
0 ≤ ψ ≤ min(2r, 1.07): TVD, and q_f lies between q_U and q_D. Unlike minmod or van Albada
alone, g is C¹ across ab = 0 (g and ∇g vanish there), so Newton's Jacobian is exact
everywhere except at a = b = 0 (g = 0 and its Jacobian is taken as 0).

Where only one slope s exists (an outflow face on an electrode: s = a; an upwind cell
against an insulating wall: s = b), the positivity-preserving one-sided value

    q_f = q_U + δ s q_U / (q_U + δ|s|)             (= q_U + δ s + O(δ² s²/q_U); ≥ 0; C¹)

is used. An inflow face on an electrode carries the boundary density itself. The
smoothed |w|ₛ makes F smooth in w across w = 0 (the upwind switch) where D > 0; it
differs from |w| only where the cell Péclet number |w| h/D is O(2), and there it
weighs the two reconstructions, which agree to O(h²) on smooth data. For D = 0 it is
the plain upwind split (a kink at w = 0, where ∂F/∂w is the mean of the two sides).

Per face the kernel takes the four stencil values q_L, q_R (cell or boundary values), q_LL
(beyond L) and q_RR (beyond R) with their distances h_LL, h_RR (≤ 0: no such value, e.g. an
insulating wall), and the flags bL, bR (1 where that side is an electrode boundary value).
"""

from __future__ import annotations

import numpy as np


def limiter(a, b, e4=0.0):
    """g(a, b) = 2 (ab)₊² (a + b) / ((a² + b²)² + ε⁴) and its partial derivatives (ga, gb), with
    ``e4`` = ε⁴ (ε: a slope below which the reconstruction fades out smoothly; 0: none).

    >>> g, ga, gb = limiter(np.array([1.0, 2.0, -1.0, 1.0]), np.array([1.0, 2.0, -1.0, -1.0]))
    >>> [float(v) for v in g]               # equal slopes: the slope itself; opposite signs: 0
    [1.0, 2.0, -1.0, 0.0]
    >>> [float(v) for v in ga], [float(v) for v in gb]      # at a = b: ψ'(1) = 1/2 each
    ([0.5, 0.5, 0.5, 0.0], [0.5, 0.5, 0.5, 0.0])
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    P = a * b
    S = a * a + b * b
    on = P > 0.0
    T = np.where(on, S * S + e4, 1.0)
    Pp = np.where(on, P, 0.0)
    N = 2.0 * Pp * Pp * (a + b)
    g = N / T
    ga = (4.0 * Pp * b * (a + b) + 2.0 * Pp * Pp) / T - 4.0 * a * S * N / (T * T)
    gb = (4.0 * Pp * a * (a + b) + 2.0 * Pp * Pp) / T - 4.0 * b * S * N / (T * T)
    return g, ga, gb


def one_sided(q, s, d):
    """q + d s q/(q + d|s|) and its derivatives in q and s; for q ≤ 0 its linear extension q (1 + sign s),
    whose derivative is the limit from q > 0 (a density clipped at 0 sits exactly there).

    >>> v, vq, vs = one_sided(np.array([1.0, 1.0, 0.0]), np.array([-1e6, 2.0, 5.0]), np.array([0.5, 0.5, 0.5]))
    >>> bool(v[0] > 0), float(v[1]), float(v[2])    # a steep drop stays positive; q = 0 stays 0
    (True, 1.5, 0.0)
    """
    q = np.asarray(q, dtype=float)
    s = np.asarray(s, dtype=float)
    on = q > 0.0
    den = np.where(on, q + d * np.abs(s), 1.0)
    val = np.where(on, q + d * s * q / den, q * (1.0 + np.sign(s)))
    vq = np.where(on, 1.0 + d * s * d * np.abs(s) / (den * den), 1.0 + np.sign(s))
    vs = np.where(on, d * q * q / (den * den), 0.0)
    return val, vq, vs


def _reconstruct(qU, qD, qUU, hUD, hUU, dU, bU, bD, e4):
    """Face value from the upwind side and its derivatives in (q_U, q_D, q_UU)."""
    nf = qU.size
    val = qU.copy()
    dU_, dD_, dUU_ = np.ones(nf), np.zeros(nf), np.zeros(nf)
    has_uu = hUU > 0.0
    huu = np.where(has_uu, hUU, 1.0)
    a = (qU - qUU) / huu
    b = (qD - qU) / hUD
    # both slopes: the limiter
    m = (bU == 0) & (bD == 0) & has_uu
    g, ga, gb = limiter(a[m], b[m], e4[m])
    val[m] = qU[m] + dU[m] * g
    dU_[m] = 1.0 + dU[m] * (ga / huu[m] - gb / hUD[m])
    dD_[m] = dU[m] * gb / hUD[m]
    dUU_[m] = -dU[m] * ga / huu[m]
    # outflow onto an electrode: the upwind slope alone
    m = (bU == 0) & (bD != 0) & has_uu
    v, vq, vs = one_sided(qU[m], a[m], dU[m])
    val[m] = v
    dU_[m] = vq + vs / huu[m]
    dUU_[m] = -vs / huu[m]
    # upwind cell against an insulating wall: the downwind slope alone
    m = (bU == 0) & (bD == 0) & ~has_uu
    v, vq, vs = one_sided(qU[m], b[m], dU[m])
    val[m] = v
    dU_[m] = vq - vs / hUD[m]
    dD_[m] = vs / hUD[m]
    # an inflow boundary value (bU), or a cell between a wall and an electrode: the upwind value
    return val, dU_, dD_, dUU_


def tvd_fluxes(w, D, h, dl, dr, area, qL, qR, qLL, qRR, hLL, hRR, bL, bR, e4, F, dqL, dqR, dqLL, dqRR, dw):
    """Fill the face fluxes F and their derivatives in q_L, q_R, q_LL, q_RR and w, in place
    (``e4``: ε⁴ of the limiter per face)."""
    fl, fl_L, fl_R, fl_LL = _reconstruct(qL, qR, qLL, h, hLL, dl, bL, bR, e4)
    fr, fr_R, fr_L, fr_RR = _reconstruct(qR, qL, qRR, h, hRR, dr, bR, bL, e4)
    wabs = np.sqrt(w * w + (2.0 * D / h) ** 2)   # |w| smoothed on the diffusive scale (= |w| for D = 0)
    wp = 0.5 * (w + wabs)
    wm = 0.5 * (w - wabs)
    g = area * D / h
    F[:] = area * (wp * fl + wm * fr) + g * (qL - qR)
    dqL[:] = area * (wp * fl_L + wm * fr_L) + g
    dqR[:] = area * (wp * fl_R + wm * fr_R) - g
    dqLL[:] = area * wp * fl_LL
    dqRR[:] = area * wm * fr_RR
    if D > 0.0:
        c = w / wabs
        dw[:] = area * (0.5 * (1.0 + c) * fl + 0.5 * (1.0 - c) * fr)
    else:
        # without diffusion the upwind switch at w = 0 is a kink: the mean of the one-sided derivatives
        dw[:] = area * np.where(w > 0.0, fl, np.where(w < 0.0, fr, 0.5 * (fl + fr)))


def tvd_triplets(left, right, cL, cR, cLL, cRR, dqL, dqR, dqLL, dqRR, dFdw, dwdphi, q_off, phi_off,
                 rows, cols, vals):
    """Jacobian entries of the TVD face fluxes of one species in COO form.

    Rows: the cells ``left`` (+F) and ``right`` (−F) of each face (−1: none). Columns: the
    density of the stencil cells ``cL``, ``cR``, ``cLL``, ``cRR`` (−1: a boundary value or
    nothing; its dependence on the field is added by the caller), and the potentials of
    ``left`` and ``right`` through w (∂w/∂φ_L = ``dwdphi`` = −∂w/∂φ_R). Writes from position 0
    and returns the number of entries.
    """
    n = 0
    gphi = dFdw * dwdphi
    for row_cell, sgn in ((left, 1.0), (right, -1.0)):
        has_row = row_cell >= 0
        for col_cell, value, offset in ((cL, dqL, q_off), (cR, dqR, q_off), (cLL, dqLL, q_off),
                                        (cRR, dqRR, q_off), (left, gphi, phi_off), (right, -gphi, phi_off)):
            m = has_row & (col_cell >= 0)
            k = int(np.count_nonzero(m))
            rows[n:n + k] = q_off + row_cell[m]
            cols[n:n + k] = offset + col_cell[m]
            vals[n:n + k] = sgn * value[m]
            n += k
    return n
