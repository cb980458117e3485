"""One BLAS/OpenMP thread per process, whatever the import order.

ehdflow's hot paths are sparse and serial; on two shared cores OpenBLAS's
threaded dense kernels were measured 16–100× slower than single-threaded
ones, and parallel sweep workers multiply the oversubscription (measured: a
norm of a 27 k-vector took 27–32 ms instead of 5 µs when NumPy was imported
before ehdflow).

Two mechanisms, both keyed on the usual environment variables
(``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``, ``OMP_NUM_THREADS``):

- :func:`set_thread_env` sets each to ``"1"`` unless already set
  (``setdefault``: a value you set yourself wins). A BLAS or OpenMP library
  loaded afterwards reads it when it starts.
- :func:`limit_threads` applies the same numbers at run time, through
  threadpoolctl, to the libraries already loaded (NumPy imported before
  ehdflow). The facade calls it at import when NumPy is already loaded; the
  CLI, the Python API and the sweep workers call it on entry.

This module is layer 0: it imports no NumPy, and threadpoolctl only inside
:func:`limit_threads`.
"""

from __future__ import annotations

import os

#: the environment variables ehdflow sets (to "1" unless set)
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

#: threadpoolctl internal_api -> the variable whose value limits it (the rest follow OMP_NUM_THREADS)
_VAR_OF_API = {"openblas": "OPENBLAS_NUM_THREADS", "mkl": "MKL_NUM_THREADS"}


def set_thread_env() -> None:
    """Set each of :data:`THREAD_VARS` to ``"1"`` unless it is set already."""
    for var in THREAD_VARS:
        os.environ.setdefault(var, "1")


def _count(var: str) -> int | None:
    """The positive thread count in environment variable ``var`` (``"1"`` when unset), or None if not a count."""
    try:
        n = int(os.environ.get(var, "1"))
    except ValueError:
        return None
    return n if n >= 1 else None


def thread_limit(internal_api: str) -> int | None:
    """The thread count for a library of threadpoolctl's ``internal_api`` (``"openblas"``, ``"mkl"``,
    ``"openmp"``, …): its environment variable, ``OMP_NUM_THREADS`` for the others; None leaves it alone."""
    return _count(_VAR_OF_API.get(internal_api, "OMP_NUM_THREADS"))


def limit_threads() -> list[dict]:
    """Limit every loaded BLAS/OpenMP thread pool to :func:`thread_limit` threads (run time, threadpoolctl).

    Sets the environment first (:func:`set_thread_env`), so libraries loaded
    later start with the same limit. Returns threadpoolctl's description of
    each library limited (``filepath``, ``internal_api``, ``num_threads`` as
    set). Costs about 1 ms (a scan of the loaded shared libraries).
    """
    set_thread_env()
    from threadpoolctl import ThreadpoolController

    controller = ThreadpoolController()
    limits = []
    for info in controller.info():
        n = thread_limit(info["internal_api"])
        if n is not None:
            limits.append({"filepath": info["filepath"], "prefix": info["prefix"], "num_threads": n})
    if limits:
        controller.limit(limits=limits)
    return limits
