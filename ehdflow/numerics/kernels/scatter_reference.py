"""NumPy reference of the kernel in ``scatter.py`` (same name, signature and results, to round-off)."""

from __future__ import annotations

import numpy as np


def scatter_values(target, source, coef, weights, out):
    """out[k] = Σ_{t: target[t] = k} coef[t] · weights[source[t]] (out overwritten; returned)."""
    out[:] = np.bincount(target, weights=coef * weights[source], minlength=out.size)
    return out
