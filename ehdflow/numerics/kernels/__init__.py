"""Numerical kernels on plain arrays, and the one backend selector ``get_backend``.

``stencil`` holds the numba-compiled kernels of the 5-point cell-centred
operator; ``reference`` holds a plain NumPy implementation of each with the
same signature and semantics. Tests compare the two to round-off, and
``get_backend("numpy")`` lets any solver run on the reference path.

Operator storage (shared by every kernel): for a grid of (nx, ny) cells,
``cx`` (nx+1, ny) are the couplings across x-faces (``cx[i]`` is the west
face of cell i), ``cy`` (nx, ny+1) across y-faces, ``diag`` (nx, ny) the
diagonal. The operator is

    (A x)[i,j] = diag x[i,j] - cx[i] x[i-1] - cx[i+1] x[i+1]
                 - cy[j] x[j-1] - cy[j+1] x[j+1],

with wall faces holding zero coupling and, when ``periodic`` is true,
``cx[0] == cx[nx]`` coupling cell 0 to cell nx-1.
"""

from __future__ import annotations

from types import ModuleType

from ehdflow.config.sections import BACKENDS

__all__ = ["BACKENDS", "FAMILIES", "get_backend"]
#: kernel family -> (numba module, NumPy reference module), by module name
FAMILIES = {"stencil": ("stencil", "reference"), "charge": ("charge_transport", "charge_reference"),
            "charge_tvd": ("charge_tvd", "charge_tvd_reference"),
            "scatter": ("scatter", "scatter_reference")}


def get_backend(name: str = "numba", family: str = "stencil") -> ModuleType:
    """The kernel module of ``family`` ("stencil": 5-point operator; "charge": Scharfetter-Gummel charge
    transport; "charge_tvd": limited second-order charge transport; "scatter": the values of a fixed sparsity
    pattern through an index map, ``numerics.sparse_pattern``) for
    backend ``name`` ("numba" or its NumPy twin "numpy"). Any other name is a ValueError naming it and
    ``BACKENDS``, never a silent fallback (the model layer names the case key, ``[solver] backend``)."""
    import importlib

    if name not in BACKENDS:
        raise ValueError(f"unknown kernel backend {name!r}: allowed {' or '.join(repr(b) for b in BACKENDS)}")
    fast, reference = FAMILIES[family]
    return importlib.import_module(f"ehdflow.numerics.kernels.{fast if name == 'numba' else reference}")
