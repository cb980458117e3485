"""ehdflow: finite-volume EHD pump solver (front door of the public API).

The names below are loaded lazily, so ``import ehdflow.config`` (reading a
case file) loads no numba and no solver. See ``docs/architecture.md`` for
the layers and what each may import.

Importing ehdflow limits BLAS/OpenMP thread pools to one thread, whatever
the import order (``ehdflow.threads``): it sets ``OPENBLAS_NUM_THREADS``,
``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` (``setdefault``: a value you set
yourself wins) for libraries loaded later and, if NumPy is already loaded,
applies the same limits at run time through threadpoolctl. ehdflow's hot
paths are sparse and serial; on two shared cores OpenBLAS's threaded dense
kernels were measured 16–100× slower than single-threaded ones, and
parallel sweep workers multiply the oversubscription.
"""

import importlib as _importlib
import sys as _sys

from ehdflow import threads as _threads

_threads.set_thread_env()  # before NumPy loads, if it has not yet
if "numpy" in _sys.modules:  # too late for the environment: limit the loaded pools now
    _threads.limit_threads()

from ehdflow._version import __version__  # noqa: E402
from ehdflow.errors import CaseError, ConvergenceError, EhdflowError  # noqa: E402

#: public name -> defining module (imported on first use)
_LAZY = {
    "Case": "ehdflow.config.case",
    "case_from_dict": "ehdflow.config.case",
    "load_case": "ehdflow.config.case",
    "GeometrySection": "ehdflow.config.geometry",
    "PairGeometry": "ehdflow.domain.geometry",
    "build_pair_geometry": "ehdflow.domain.geometry",
    "PairProblem": "ehdflow.domain.problem",
    "build_problem": "ehdflow.domain.problem",
    "StructuredGrid": "ehdflow.numerics.grid",
    "graded_faces": "ehdflow.numerics.grid",
    "DirichletData": "ehdflow.numerics.diffusion",
    "assemble_diffusion": "ehdflow.numerics.diffusion",
    "onsager_F": "ehdflow.electric.onsager",
    "onsager_factor": "ehdflow.electric.onsager",
    "onsager_w": "ehdflow.electric.onsager",
    "ElectricResult": "ehdflow.electric.result",
    "solve_potential": "ehdflow.electric.potential",
    "get_model": "ehdflow.electric.registry",
    # the user's jobs (docs/api.md)
    "run_case": "ehdflow.api",
    "pump_curve": "ehdflow.api",
    "breakdown_study": "ehdflow.api",
    "parametric_sweep": "ehdflow.api",
    "calibrate": "ehdflow.api",
    "RunResult": "ehdflow.api",
    "PumpCurveResult": "ehdflow.api",
    "BreakdownResult": "ehdflow.api",
    "SweepResult": "ehdflow.api",
    "CalibrationResult": "ehdflow.api",
}

__all__ = ["__version__", "CaseError", "ConvergenceError", "EhdflowError", *_LAZY]


def __getattr__(name):
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'ehdflow' has no attribute {name!r}") from None
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
