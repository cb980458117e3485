"""Atomic file output: write to a temporary file beside the target, then rename.

A temporary file is hidden and marked (``TMP_MARK``); one left by a killed process is found by
``stale_temp_files`` (an output run removes them when it starts, ``ehdflow.io.outputs.output_run``).

JSON is strict (``allow_nan=False``): a non-finite number (NaN, ±inf) is
never written as the invalid tokens ``NaN``/``Infinity``. With
``nonfinite="null"`` (the default) it becomes ``null`` and the top-level
object gets a ``non_finite_values`` list naming each such quantity and what it
was; with ``nonfinite="error"`` it is a :class:`NonFiniteError` naming the
quantity, and nothing is written.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import json
import math
import os
import re
import tempfile
from pathlib import Path

from ehdflow.errors import EhdflowError, value_text

#: the top-level key that lists the non-finite numbers written as null
NON_FINITE_KEY = "non_finite_values"


class NonFiniteError(EhdflowError, ValueError):
    """A quantity to be written as JSON is not a finite number."""

    def __init__(self, where: str, value, target: str = ""):
        self.where, self.value = where, value
        to = f" to {target}" if target else ""
        super().__init__(f"{where} = {value_text(value)} is not a finite number and cannot be written{to} "
                         "(JSON has no NaN or infinity)")


#: every temporary file of this module ends in this (before the target's suffix, which writers need):
#: ``.summary.json.k3j9x_2a.ehdflow-tmp``, ``.fields.8fj2kq0z.ehdflow-tmp.vtu``
TMP_MARK = ".ehdflow-tmp"
_TEMP = re.compile(r"^\..+\.[a-z0-9_]{8}" + re.escape(TMP_MARK) + r"(\.[A-Za-z0-9]+)?$")
#: the temporary names of earlier versions (``.summary.json.k3j9x_2a.tmp``, ``.fields.8fj2kq0z.vtu``), recognised
#: for the suffixes ehdflow writes
_LEGACY_TEMP = re.compile(r"^\..+\.[a-z0-9_]{8}\.(tmp|vtu|png|svg|pdf|json|csv|md|html|txt|pickle|npz)$")


def is_temp_name(name: str) -> bool:
    """True for the name of a temporary file of this module (or of an earlier version of it)."""
    return bool(_TEMP.match(name) or _LEGACY_TEMP.match(name))


def stale_temp_files(directory, min_age_s: float = 60.0, skip=lambda folder: False) -> list[Path]:
    """The temporary files of this module under ``directory`` left by a killed write: named by
    ``is_temp_name`` and unchanged for ``min_age_s`` [s] (an atomic write in progress is younger). Folders for
    which ``skip(folder)`` is true (another run's locked output folder) are not entered."""
    import time

    now = time.time()
    found = []
    for root, dirs, files in os.walk(directory):
        dirs[:] = [d for d in dirs if not skip(Path(root) / d)]
        for name in files:
            if not is_temp_name(name):
                continue
            path = Path(root) / name
            try:
                if now - path.lstat().st_mtime >= min_age_s and path.is_file() and not path.is_symlink():
                    found.append(path)
            except OSError:
                pass
    return sorted(found)


def _walk(obj, path: str, found: list):
    """``obj`` with non-finite floats replaced by None; each one appended to ``found`` as (path, value)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        found.append((path or "(value)", obj))
        return None
    if isinstance(obj, dict):
        return {k: _walk(v, f"{path}.{k}" if path else str(k), found) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_walk(v, f"{path}[{i}]", found) for i, v in enumerate(obj)]
    return obj


def finite_json(data, nonfinite: str = "null", target: str = ""):
    """``data`` as plain JSON types with no non-finite number (see the module docstring).

    Returns the cleaned data (a copy); ``nonfinite`` is "null" or "error".
    """
    if nonfinite not in ("null", "error"):
        raise ValueError(f"nonfinite = {nonfinite!r}: 'null' or 'error'")
    plain = json.loads(json.dumps(data, default=jsonable, allow_nan=True))
    found: list = []
    clean = _walk(plain, "", found)
    if not found:
        return clean
    if nonfinite == "error" or not isinstance(clean, dict):
        where, value = found[0]
        raise NonFiniteError(where, value, target)
    notes = list(clean.get(NON_FINITE_KEY) or [])
    notes += [{"key": where, "value": repr(value), "written_as": None,
               "note": "not a finite number (JSON has no NaN or infinity)"} for where, value in found]
    clean[NON_FINITE_KEY] = notes
    return clean


def json_text(data, nonfinite: str = "null", target: str = "") -> str:
    """Strict, indented JSON text of ``data`` (``allow_nan=False``, see :func:`finite_json`)."""
    clean = finite_json(data, nonfinite, target)
    return json.dumps(clean, indent=2, sort_keys=False, allow_nan=False) + "\n"


def _reject_constant(name: str):
    raise ValueError(f"{name} is not valid JSON")


def read_json_strict(path):
    """The parsed JSON of ``path``, refusing ``NaN``/``Infinity`` (ValueError) as well as broken JSON."""
    with open(path, encoding="utf-8") as fh:
        return json.load(fh, parse_constant=_reject_constant)


#: the recorders active in this thread (see :func:`recording`)
_RECORDERS: contextvars.ContextVar = contextvars.ContextVar("ehdflow_atomic_recorders", default=())


@contextlib.contextmanager
def recording():
    """Collect the files written atomically (by this module) while the block runs, in this thread.

    Yields a dict whose keys are the absolute paths written (values None);
    recorders nest, each sees every write made inside it.
    """
    rec: dict = {}
    token = _RECORDERS.set(_RECORDERS.get() + (rec,))
    try:
        yield rec
    finally:
        _RECORDERS.reset(token)


def _written(path: Path) -> None:
    recs = _RECORDERS.get()
    if recs:
        full = str(Path(os.path.abspath(path)))
        for rec in recs:
            rec[full] = None


def note_written(paths) -> None:
    """Tell the active recorders about files written for this run elsewhere (e.g. by worker processes)."""
    for p in paths:
        _written(Path(p))


def file_digest(path) -> str:
    """sha256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def named_error(exc: OSError, path) -> OSError:
    """``exc`` with the file being written, ``path``, as its filename when it names none or only the temporary
    file (a full disk fails in ``write`` or ``fsync``, which name no file): the message then says which file."""
    name = getattr(exc, "filename", None)
    if name is not None and not is_temp_name(Path(str(name)).name):
        return exc
    new = type(exc)(exc.errno, exc.strerror or str(exc), str(path)) if exc.errno else OSError(f"{exc}: {path}")
    new.__cause__ = exc
    return new


def _raise_named(exc: OSError, path):
    new = named_error(exc, path)
    if new is exc:
        raise exc
    raise new from exc


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (readers never see a partial file). An ``OSError`` names ``path``."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_MARK, dir=path.parent)
    except OSError as exc:
        _raise_named(exc, path)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            _raise_named(exc, path)
        raise
    _written(path)
    return path


def write_bytes_atomic(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (readers never see a partial file)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return path


def write_json_atomic(path, data, nonfinite: str = "null") -> Path:
    """Write ``data`` as strict, indented JSON to ``path`` atomically.

    ``nonfinite``: "null" writes a NaN or infinity as null and names it under
    ``non_finite_values``; "error" raises :class:`NonFiniteError` instead.
    """
    return write_text_atomic(path, json_text(data, nonfinite, str(path)))


def atomic_path(path):
    """Context manager yielding a temporary path that replaces ``path`` on success.

    For writers (matplotlib, meshio) that want a file name rather than text.
    The temporary name keeps the suffix so writers pick the right format.
    """
    @contextlib.contextmanager
    def _cm():
        p = Path(path)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=TMP_MARK + p.suffix, dir=p.parent)
            os.close(fd)
        except OSError as exc:
            _raise_named(exc, p)
        try:
            yield Path(tmp)
            os.chmod(tmp, _umask_mode())
            os.replace(tmp, p)
            _written(p)
        except OSError as exc:   # the writer's or the rename's error names the file being written
            _raise_named(exc, p)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    return _cm()


def jsonable(obj):
    """``json.dumps(default=…)`` hook: NumPy scalars and arrays, and paths."""
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
