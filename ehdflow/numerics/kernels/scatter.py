"""Numba kernel: the values of a sparse matrix with a fixed pattern, written through an index map.

A matrix whose sparsity pattern never changes (a Jacobian on one grid) is
the sum of contributions ``coef[t] * weights[source[t]]`` into the entry
``target[t]`` of its data array (``numerics.sparse_pattern``). The NumPy
twin of the same name and semantics is in ``scatter_reference.py``.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def scatter_values(target, source, coef, weights, out):
    """out[k] = Σ_{t: target[t] = k} coef[t] · weights[source[t]] (out overwritten; returned)."""
    out[:] = 0.0
    for t in range(target.size):
        out[target[t]] += coef[t] * weights[source[t]]
    return out
