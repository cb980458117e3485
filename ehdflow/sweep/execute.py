"""The worker-side wrapper: run one task, time it, turn any exception into a failure outcome.

:func:`execute` runs inside the worker process (local pool or Dask worker). It
never raises an ``Exception`` (KeyboardInterrupt and SystemExit still pass),
and it round-trips the result through JSON so a freshly computed result is
identical to one loaded from the cache later (strict JSON: a non-finite number
becomes ``null`` and is named under ``non_finite_values``). With ``mark=True`` it leaves a
``<cache_dir>/.running/<key>`` marker for as long as the task runs: after a
worker process dies, the markers left behind tell the parent which tasks had
started.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
import warnings
from pathlib import Path

from ehdflow.errors import show_warning
from ehdflow.io.atomic import file_digest, finite_json, recording
from ehdflow.threads import limit_threads

RUNNING_DIR = ".running"


def error_info(exc: BaseException) -> dict:
    """``{"type", "message", "traceback"}`` of an exception."""
    return {"type": type(exc).__name__, "message": str(exc),
            "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))}


def marker_path(cache_dir, key: str) -> Path:
    """The "task is running" marker of ``key``."""
    return Path(cache_dir) / RUNNING_DIR / key


def _outputs(written: dict, cache_dir) -> dict:
    """{absolute path: sha256} of the files a task wrote, leaving out the cache's own files."""
    cache = os.path.abspath(cache_dir)
    out = {}
    for path in sorted(written):
        if path == cache or path.startswith(cache + os.sep):
            continue
        try:
            out[path] = file_digest(path)
        except OSError:  # written, then removed again by the task
            pass
    return out


def execute(worker, payload: dict, cache_dir: str, key: str, mark: bool = True) -> dict:
    """Run ``worker(payload, cache_dir)``; return ``{"status", "result"|"error", "outputs", "wall_time_s",
    "host", "pid"}``.

    ``outputs`` maps every file the worker wrote through ``ehdflow.io.atomic``
    (outside ``cache_dir``) to its sha256: the files the cached record vouches for.
    """
    marker = marker_path(cache_dir, key) if mark else None
    if marker is not None:   # a worker process: its warnings as the command line shows them, one line each
        warnings.showwarning = show_warning
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text(f"{os.getpid()}\n")
    limit_threads()  # a worker process (local or Dask) may have loaded NumPy before ehdflow
    t0 = time.perf_counter()
    out = {"host": socket.gethostname(), "pid": os.getpid()}
    try:
        with recording() as written:
            result = worker(dict(payload), str(cache_dir))
        if not isinstance(result, dict):
            raise TypeError(f"sweep worker {getattr(worker, '__name__', worker)!r} returned "
                            f"{type(result).__name__}, not a dict")
        result = finite_json(result)  # strict JSON: a NaN becomes null, named under non_finite_values
        out.update(status="ok", result=result, outputs=_outputs(written, cache_dir))
    except Exception as exc:  # noqa: BLE001 - a failing task must never stop the sweep
        out.update(status="failed", error=error_info(exc))
    finally:
        if marker is not None:
            try:
                marker.unlink()
            except OSError:
                pass
    out["wall_time_s"] = time.perf_counter() - t0
    return out
