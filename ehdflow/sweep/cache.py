"""The on-disk cache of a sweep: one atomically written, verified JSON record per task.

``<cache_dir>/<key>.json`` holds ``{"status": "ok"|"failed", "key", "label",
"result" | "error", "outputs", "checksum", "wall_time_s", "version"}``.
``outputs`` maps every file the task wrote (path relative to the output
root, the cache directory's parent by default, so a moved directory still
resumes) to its sha256; ``checksum`` is the sha256 of the record's content
(status, key, result or error, outputs).

Only verified ``ok`` records count as cached (:func:`cached_result`): the
record must parse as strict JSON (no NaN), its checksum must match (a
hand-edited record is recomputed), and every output it vouches for must exist
with the same sha256 (a deleted ``fields.vtu`` or a truncated
``summary.json`` is recomputed). A failed record is kept for inspection and
replaced when the task is retried. Files are written with
:func:`ehdflow.io.atomic.write_json_atomic`, so a reader (or a resumed
sweep) never sees a partial record.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from ehdflow._version import __version__
from ehdflow.io.atomic import file_digest, read_json_strict, write_json_atomic
from ehdflow.sweep.task import check_key

#: the record fields the checksum covers
CHECKED = ("status", "key", "result", "error", "outputs")


def record_path(cache_dir, key: str) -> Path:
    """Path of the record of task ``key``."""
    return Path(cache_dir) / f"{check_key(key)}.json"


def content_checksum(data) -> str:
    """sha256 of ``data`` as canonical strict JSON."""
    blob = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def record_checksum(record: dict) -> str:
    """The checksum of a task record (see the module docstring)."""
    return content_checksum({k: record.get(k) for k in CHECKED})


def read_record(cache_dir, key: str) -> dict | None:
    """The record of ``key``, or None when missing or unreadable (NaN tokens count as unreadable)."""
    try:
        rec = read_json_strict(record_path(cache_dir, key))
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def output_root(cache_dir, root=None) -> Path:
    """The directory that record output paths are relative to (default: the cache directory's parent)."""
    return Path(root) if root is not None else Path(cache_dir).resolve().parent


def relative_outputs(outputs: dict, root) -> dict:
    """``{absolute path: sha256}`` → ``{path relative to root (POSIX) or absolute: sha256}``, sorted."""
    out = {}
    for path, digest in outputs.items():
        try:
            rel = Path(os.path.abspath(path)).relative_to(os.path.abspath(root)).as_posix()
        except ValueError:
            rel = str(path)
        out[rel] = digest
    return dict(sorted(out.items()))


def absolute_outputs(record: dict, root) -> list[Path]:
    """The output files a record vouches for, as absolute paths."""
    return [Path(p) if Path(p).is_absolute() else Path(root) / p for p in (record.get("outputs") or {})]


def copy_outputs(rec: dict, root: Path, folders, target) -> list[Path]:
    """Copy the files a sweep record vouches for (``rec["outputs"]``, relative to ``root``) from the one of
    ``folders`` that holds them into ``target``, keeping their paths inside it (atomically, so this run's
    manifest lists them); returns the files written. For tasks with the same inputs under different names
    (``pump-curve``, ``sweep``): the sweep computes one, and each gets its own copy of the outputs."""
    from ehdflow.io.atomic import write_bytes_atomic

    files = absolute_outputs(rec, root)
    target = Path(target).resolve()
    for folder in (Path(f).resolve() for f in folders):
        if folder == target or not files or not all(f.resolve().is_relative_to(folder) for f in files):
            continue
        return [write_bytes_atomic(target / f.resolve().relative_to(folder), f.read_bytes()) for f in files]
    return []


def verify_record(rec: dict | None, key: str, root) -> str | None:
    """Why ``rec`` cannot be used as the cached result of ``key`` (None: it can)."""
    if rec is None:
        return "no record"
    if rec.get("status") != "ok" or rec.get("key") != key or "result" not in rec:
        return "not a finished ok record"
    try:
        if rec.get("checksum") != record_checksum(rec):
            return "record checksum differs (edited or damaged)"
    except ValueError:
        return "record holds a non-finite number"
    for rel, digest in (rec.get("outputs") or {}).items():
        path = Path(rel) if Path(rel).is_absolute() else Path(root) / rel
        try:
            if file_digest(path) != digest:
                return f"output {rel} differs from the one recorded"
        except OSError:
            return f"output {rel} is missing"
    return None


def cached_result(cache_dir, key: str, root=None) -> dict | None:
    """The record of ``key`` if it finished ok and verifies (see the module docstring), else None."""
    rec = read_record(cache_dir, key)
    return rec if verify_record(rec, key, output_root(cache_dir, root)) is None else None


def write_record(cache_dir, record: dict) -> Path:
    """Write a task record atomically (the version and the checksum are added)."""
    record.setdefault("version", __version__)
    record["checksum"] = record_checksum(record)
    return write_json_atomic(record_path(cache_dir, record["key"]), record, nonfinite="error")


class PointCache:
    """A directory of small JSON sub-results, for workers that compute several points per task.

    A pump-curve worker, say, stores each voltage under ``task_key(case_hash,
    voltage)``: a killed and resumed task then skips the voltages it had already
    finished. ``put`` is atomic and stores a checksum beside the data; ``get``
    returns None for a missing, unreadable or edited entry (checksum
    mismatch, NaN), which the worker then recomputes.
    """

    def __init__(self, cache_dir):
        self.dir = Path(cache_dir)

    def path(self, key: str) -> Path:
        """File of entry ``key``."""
        return self.dir / f"{check_key(key)}.json"

    def get(self, key: str) -> dict | None:
        """The stored dictionary, or None."""
        try:
            entry = read_json_strict(self.path(key))
        except (OSError, ValueError):
            return None
        if not isinstance(entry, dict) or not isinstance(entry.get("data"), dict):
            return None
        try:
            if entry.get("checksum") != content_checksum(entry["data"]):
                return None
        except ValueError:
            return None
        return entry["data"]

    def put(self, key: str, data: dict) -> Path:
        """Store ``data`` (JSON-able dict) atomically under ``key``; a non-finite number becomes null."""
        from ehdflow.io.atomic import finite_json

        if not isinstance(data, dict):
            raise TypeError(f"PointCache.put wants a dict, got {type(data).__name__}")
        data = finite_json(data)
        return write_json_atomic(self.path(key), {"checksum": content_checksum(data), "data": data})

    def __contains__(self, key: str) -> bool:
        return self.get(key) is not None

    def state_path(self, key: str) -> Path:
        """File of the solver state stored beside entry ``key`` (NumPy ``.npz``, no pickle)."""
        return self.dir / f"{check_key(key)}.state.npz"

    def put_state(self, key: str, state, voltage: float) -> Path | None:
        """Store a solver state beside entry ``key``, for ``voltage`` [V], as ``.npz`` (``state_npz_bytes``).

        The state lets a resumed run start the next point from exactly the
        state an uninterrupted run would have, so it gives bit-identical results.
        ``state`` is a tree of dicts, lists, tuples, NumPy arrays and plain scalars (see ``state_npz_bytes``);
        anything else is not stored (None: that point is then recomputed on resume). Its digest covers the
        key and the voltage, so a state stored for another point is never taken for this one.
        """
        from ehdflow.io.atomic import write_bytes_atomic

        try:
            blob = state_npz_bytes(state, key, voltage)
        except (TypeError, ValueError):  # a state outside the tree types just cannot be resumed from
            return None
        return write_bytes_atomic(self.state_path(key), blob)

    def get_state(self, key: str, voltage: float):
        """``(True, state)`` stored by ``put_state`` for this ``key`` and ``voltage`` if present and intact,
        else ``(False, None)`` (missing, damaged, edited, or stored for another key or voltage: recompute). A
        state file that is present but refused is named in a ``RuntimeWarning`` with the reason."""
        import warnings

        path = self.state_path(key)
        try:
            raw = path.read_bytes()
        except OSError:
            return False, None
        state, why = _read_state(raw, key, voltage)
        if why is not None:
            warnings.warn(f"stored solver state {path} refused ({why}): the point at {float(voltage) / 1e3:g} kV "
                          "is recomputed", RuntimeWarning, stacklevel=2)
            return False, None
        return True, state


#: the format tag inside every stored state's digest
STATE_FORMAT = "ehdflow-solver-state-1"


def _encode(obj, arrays: list):
    """``obj`` as JSON-able structure; its arrays appended to ``arrays`` and referred to by index."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if type(obj).__module__ == "numpy":
        import numpy as np

        a = np.asarray(obj)
        if a.dtype.hasobject:
            raise TypeError("a state array of Python objects cannot be stored")
        arrays.append(np.ascontiguousarray(a))
        return {"array": len(arrays) - 1}
    if isinstance(obj, int):
        return {"int": int(obj)}
    if isinstance(obj, float):
        return {"float": float(obj).hex()}
    if isinstance(obj, complex):
        return {"complex": [obj.real.hex(), obj.imag.hex()]}
    if type(obj) is tuple:
        return {"tuple": [_encode(v, arrays) for v in obj]}
    if type(obj) is list:
        return {"list": [_encode(v, arrays) for v in obj]}
    if type(obj) is dict:
        return {"dict": [[_encode(k, arrays), _encode(v, arrays)] for k, v in obj.items()]}
    raise TypeError(f"a solver state cannot hold a {type(obj).__name__}")


def _decode(node, arrays: list):
    if node is None or isinstance(node, (bool, str)):
        return node
    (tag, value), = node.items()
    if tag == "array":
        a = arrays[value]
        return a[()] if a.ndim == 0 else a
    if tag == "int":
        return int(value)
    if tag == "float":
        return float.fromhex(value)
    if tag == "complex":
        return complex(float.fromhex(value[0]), float.fromhex(value[1]))
    if tag == "tuple":
        return tuple(_decode(v, arrays) for v in value)
    if tag == "list":
        return [_decode(v, arrays) for v in value]
    if tag == "dict":
        return {_decode(k, arrays): _decode(v, arrays) for k, v in value}
    raise ValueError(f"unknown node {tag!r} in a stored state")


def _state_digest(key: str, voltage: float, structure: str, arrays) -> str:
    """sha256 of the format, the key, the voltage, the structure and every array (dtype, shape, bytes)."""
    h = hashlib.sha256()
    for part in (STATE_FORMAT, str(key), float(voltage).hex(), structure):
        h.update(part.encode("utf-8") + b"\0")
    for a in arrays:
        h.update(f"{a.dtype.str}{a.shape}".encode("ascii") + b"\0")
        h.update(a.tobytes())
    return h.hexdigest()


def state_npz_bytes(state, key: str, voltage: float) -> bytes:
    """``state`` (dicts, lists, tuples, NumPy arrays and scalars, int, float, complex, bool, str, None) as the
    bytes of an ``.npz``: its arrays ``a0, a1, …`` and ``meta`` (JSON: key, voltage [V], structure, digest).
    The digest covers the key and the voltage with the content (``_state_digest``). TypeError for another
    type."""
    import io

    import numpy as np

    arrays: list = []
    structure = json.dumps(_encode(state, arrays), sort_keys=True, separators=(",", ":"))
    meta = {"format": STATE_FORMAT, "key": str(key), "voltage_V": float(voltage).hex(), "structure": structure,
            "digest": _state_digest(key, voltage, structure, arrays)}
    buf = io.BytesIO()
    np.savez(buf, meta=np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8),
             **{f"a{i}": a for i, a in enumerate(arrays)})
    return buf.getvalue()


def _read_state(raw: bytes, key: str, voltage: float):
    """``(state, None)`` from ``state_npz_bytes`` output stored for ``key`` and ``voltage`` with a matching digest,
    else ``(None, why)``. Read without pickle (``allow_pickle=False``)."""
    import io

    import numpy as np

    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode("utf-8"))
            if meta.get("format") != STATE_FORMAT:
                return None, f"format {meta.get('format')!r}, not {STATE_FORMAT!r}"
            if meta.get("key") != str(key):
                return None, "stored for another point: its key differs"
            if meta.get("voltage_V") != float(voltage).hex():
                return None, "stored for another voltage"
            names = [n for n in z.files if n != "meta"]
            arrays = [z[f"a{i}"] for i in range(len(names))]
        if _state_digest(key, voltage, meta["structure"], arrays) != meta.get("digest"):
            return None, "its digest does not match its content: edited or damaged"
        return _decode(json.loads(meta["structure"]), arrays), None
    except Exception as exc:  # noqa: BLE001 - truncated, not an npz, a pickled object, edited: recompute
        return None, f"unreadable: {type(exc).__name__}"


def state_from_npz_bytes(raw: bytes, key: str, voltage: float):
    """``(True, state)`` from ``state_npz_bytes`` output if it was stored for ``key`` and ``voltage`` and its
    digest matches, else ``(False, None)``. Read without pickle (``allow_pickle=False``)."""
    state, why = _read_state(raw, key, voltage)
    return (True, state) if why is None else (False, None)
