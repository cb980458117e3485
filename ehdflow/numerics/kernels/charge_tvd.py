"""Numba kernels of the limited second-order (TVD) charge transport (see ``charge_tvd_reference``).

Each function has a NumPy twin of the same name and signature in
``charge_tvd_reference.py``; the tests compare the two to round-off.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _limiter(a, b, e4):
    P = a * b
    if P <= 0.0:
        return 0.0, 0.0, 0.0
    S = a * a + b * b
    T = S * S + e4
    N = 2.0 * P * P * (a + b)
    g = N / T
    ga = (4.0 * P * b * (a + b) + 2.0 * P * P) / T - 4.0 * a * S * N / (T * T)
    gb = (4.0 * P * a * (a + b) + 2.0 * P * P) / T - 4.0 * b * S * N / (T * T)
    return g, ga, gb


@njit(cache=True)
def _one_sided(q, s, d):
    if q <= 0.0:
        sg = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        return q * (1.0 + sg), 1.0 + sg, 0.0
    den = q + d * abs(s)
    return q + d * s * q / den, 1.0 + d * s * d * abs(s) / (den * den), d * q * q / (den * den)


@njit(cache=True)
def _reconstruct(qU, qD, qUU, hUD, hUU, dU, bU, bD, e4):
    """(value, d/dq_U, d/dq_D, d/dq_UU) of the face value from the upwind side."""
    if bU != 0:
        return qU, 1.0, 0.0, 0.0
    if hUU > 0.0:
        a = (qU - qUU) / hUU
        if bD == 0:
            g, ga, gb = _limiter(a, (qD - qU) / hUD, e4)
            return qU + dU * g, 1.0 + dU * (ga / hUU - gb / hUD), dU * gb / hUD, -dU * ga / hUU
        v, vq, vs = _one_sided(qU, a, dU)
        return v, vq + vs / hUU, 0.0, -vs / hUU
    if bD == 0:
        v, vq, vs = _one_sided(qU, (qD - qU) / hUD, dU)
        return v, vq - vs / hUD, vs / hUD, 0.0
    return qU, 1.0, 0.0, 0.0


@njit(cache=True)
def limiter(a, b, e4):
    """g(a, b), ga, gb elementwise (1-D arrays in, new arrays out; ``e4``: ε⁴ per element)."""
    g, ga, gb = np.empty(a.size), np.empty(a.size), np.empty(a.size)
    for k in range(a.size):
        g[k], ga[k], gb[k] = _limiter(a[k], b[k], e4[k])
    return g, ga, gb


@njit(cache=True)
def one_sided(q, s, d):
    """The one-sided value and its derivatives elementwise (1-D arrays in, new arrays out)."""
    v, vq, vs = np.empty(q.size), np.empty(q.size), np.empty(q.size)
    for k in range(q.size):
        v[k], vq[k], vs[k] = _one_sided(q[k], s[k], d[k])
    return v, vq, vs


@njit(cache=True)
def tvd_fluxes(w, D, h, dl, dr, area, qL, qR, qLL, qRR, hLL, hRR, bL, bR, e4, F, dqL, dqR, dqLL, dqRR, dw):
    for f in range(w.size):
        fl, fl_L, fl_R, fl_LL = _reconstruct(qL[f], qR[f], qLL[f], h[f], hLL[f], dl[f], bL[f], bR[f], e4[f])
        fr, fr_R, fr_L, fr_RR = _reconstruct(qR[f], qL[f], qRR[f], h[f], hRR[f], dr[f], bR[f], bL[f], e4[f])
        wf = w[f]
        s = 2.0 * D / h[f]
        wabs = math.sqrt(wf * wf + s * s)
        wp = 0.5 * (wf + wabs)
        wm = 0.5 * (wf - wabs)
        a = area[f]
        g = a * D / h[f]
        F[f] = a * (wp * fl + wm * fr) + g * (qL[f] - qR[f])
        dqL[f] = a * (wp * fl_L + wm * fr_L) + g
        dqR[f] = a * (wp * fl_R + wm * fr_R) - g
        dqLL[f] = a * wp * fl_LL
        dqRR[f] = a * wm * fr_RR
        if D > 0.0:
            c = wf / wabs
            dw[f] = a * (0.5 * (1.0 + c) * fl + 0.5 * (1.0 - c) * fr)
        elif wf > 0.0:
            dw[f] = a * fl
        elif wf < 0.0:
            dw[f] = a * fr
        else:
            dw[f] = 0.5 * a * (fl + fr)


@njit(cache=True)
def tvd_triplets(left, right, cL, cR, cLL, cRR, dqL, dqR, dqLL, dqRR, dFdw, dwdphi, q_off, phi_off,
                 rows, cols, vals):
    # same entry order as the NumPy reference: by (row side, column kind), faces ascending
    n = 0
    for side in range(2):
        sgn = 1.0 if side == 0 else -1.0
        for kind in range(6):
            for f in range(left.size):
                r = left[f] if side == 0 else right[f]
                if r < 0:
                    continue
                if kind == 0:
                    c, v, off = cL[f], dqL[f], q_off
                elif kind == 1:
                    c, v, off = cR[f], dqR[f], q_off
                elif kind == 2:
                    c, v, off = cLL[f], dqLL[f], q_off
                elif kind == 3:
                    c, v, off = cRR[f], dqRR[f], q_off
                elif kind == 4:
                    c, v, off = left[f], dFdw[f] * dwdphi[f], phi_off
                else:
                    c, v, off = right[f], -dFdw[f] * dwdphi[f], phi_off
                if c < 0:
                    continue
                rows[n] = q_off + r
                cols[n] = off + c
                vals[n] = sgn * v
                n += 1
    return n
