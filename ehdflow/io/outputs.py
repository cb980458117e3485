"""Output directories: an exclusive lock per directory, and a manifest of the files one run wrote.

``output_lock(dir)`` holds ``dir/.ehdflow.lock`` with an exclusive
``flock`` for as long as the block runs; a second run into the same
directory fails at once with :class:`OutputLockedError` (naming the pid and
command that holds it). The lock is re-entrant within one process and is
released by the kernel when the process dies, so a killed run leaves no lock
behind. A directory the lock created is removed again if the run wrote
nothing into it.

``output_run(dir, tool)`` is the lock plus the manifest
``dir/.ehdflow-manifest.json``: every file written atomically by this process
under ``dir`` (``ehdflow.io.atomic``), and every file named by
``also_written`` (files written by worker processes, as the sweep records
report them), with its sha256. When the run finishes, files of the previous
manifest that this run did not write are *stale*: in a folder this run wrote
into, they are removed if unchanged since they were written (a rerun with
fields off leaves no old ``fields.vtu`` beside the new summary); elsewhere,
or if edited by hand, they are kept and listed under ``earlier_files``.
Hidden paths (``.cache/``, the lock, the manifest) are never listed. When the run starts, the temporary
files of atomic writes that a killed process left anywhere under ``dir`` are removed (older than a minute,
not in another run's locked sub-folder) and listed under ``temporary_files_removed``.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from pathlib import Path

from ehdflow.errors import CaseError, EhdflowError
from ehdflow.io.atomic import file_digest, read_json_strict, recording, stale_temp_files, write_json_atomic

LOCK_NAME = ".ehdflow.lock"
MANIFEST_NAME = ".ehdflow-manifest.json"

#: paths locked by this process: resolved dir -> [fd, depth]
_HELD: dict = {}


class OutputLockedError(EhdflowError):
    """Another run is writing into the output directory."""

    def __init__(self, directory, holder: str):
        self.directory, self.holder = str(directory), holder
        super().__init__(f"--out {directory} is in use by another ehdflow run ({holder}); wait for it to finish "
                         "or choose another --out")


def _holder_text(path: Path) -> str:
    try:
        info = json.loads(path.read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        return "holder unknown"
    return (f"pid {info.get('pid', '?')} on {info.get('host', '?')}, {info.get('command', '?')!s}, "
            f"since {info.get('since', '?')}")


def check_output_dir(directory, key: str = "--out") -> Path:
    """``directory`` as a Path, refused (CaseError naming ``key``) when it is empty (which would mean the working
    directory), the root of the file system or the home directory: an output folder gets a lock, a manifest
    and stale files removed, which must never happen to ``/`` or ``~`` by a slip of the command line."""
    text = str(directory)
    allowed = "a folder path of its own (not empty, not the file-system root, not the home directory), e.g. out/run"
    if not text.strip():
        raise CaseError(key, text, allowed, "an empty path would write into the working directory")
    d = Path(text)
    try:
        resolved = d.resolve()
    except (OSError, RuntimeError):
        return d
    if resolved == Path(resolved.anchor):
        raise CaseError(key, text, allowed, "that is the root of the file system")
    try:
        home = Path.home().resolve()
    except (KeyError, RuntimeError, OSError):
        home = None
    if home is not None and resolved == home:
        raise CaseError(key, text, allowed, "that is the home directory")
    return d


@contextlib.contextmanager
def output_lock(directory, command: str | None = None):
    """Hold an exclusive lock on ``directory`` (created if missing) while the block runs.

    Raises :class:`OutputLockedError` at once if another process holds it, and a CaseError for an empty path,
    the file-system root or the home directory (``check_output_dir``).
    ``directory=None`` locks nothing (for commands without ``--out``).
    """
    if directory is None:
        yield None
        return
    import fcntl

    d = check_output_dir(directory)
    created = not d.exists()
    d.mkdir(parents=True, exist_ok=True)
    key = str(d.resolve())
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield d
        finally:
            _HELD[key][1] -= 1
        return
    lock = d / LOCK_NAME
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputLockedError(directory, _holder_text(lock)) from None
        try:  # the file may have been unlinked by its last holder between our open and our flock
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    info = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": command or " ".join(Path(sys.argv[0]).name.split() + sys.argv[1:])[:300]}
    os.ftruncate(fd, 0)
    os.write(fd, json.dumps(info).encode())
    _HELD[key] = [fd, 1]
    try:
        yield d
    finally:
        del _HELD[key]
        try:
            os.unlink(lock)
        except OSError:
            pass
        os.close(fd)
        if created:
            try:
                d.rmdir()  # only if the run left it empty
            except OSError:
                pass


def locked_by_another(folder) -> bool:
    """True if ``folder`` holds an output lock (``LOCK_NAME``) that another process holds now."""
    import fcntl

    lock = Path(folder) / LOCK_NAME
    if not lock.is_file():
        return False
    try:
        if str(Path(folder).resolve()) in _HELD:
            return False
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)   # (closing releases a lock taken here)
    return False


def _listed(root: Path, path) -> str | None:
    """``path`` relative to ``root`` (POSIX), or None if outside it or hidden."""
    try:
        rel = Path(os.path.abspath(path)).relative_to(os.path.abspath(root))
    except ValueError:
        return None
    if not rel.parts or any(part.startswith(".") for part in rel.parts):
        return None
    return rel.as_posix()


def read_manifest(directory) -> dict:
    """The manifest of ``directory`` (empty if there is none or it cannot be read)."""
    try:
        data = read_json_strict(Path(directory) / MANIFEST_NAME)
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


class OutputRun:
    """The files of one run in an output directory (see the module docstring)."""

    def __init__(self, directory, tool: str):
        self.dir, self.tool = Path(directory), tool
        self.extra: set = set()
        self.removed: list = []
        self.temps_removed: list = []

    def remove_stale_temps(self) -> list:
        """Remove the temporary files that killed writes left under the directory (``ehdflow.io.atomic.
        stale_temp_files``), except inside a sub-folder another process holds the lock of; returns their
        paths relative to the directory."""
        for path in stale_temp_files(self.dir, skip=locked_by_another):
            try:
                path.unlink()
            except OSError:
                continue
            self.temps_removed.append(path.relative_to(self.dir).as_posix())
        return self.temps_removed

    def also_written(self, paths) -> None:
        """Files written for this run by other processes (absolute, or relative to the directory)."""
        for p in paths:
            p = Path(p)
            self.extra.add(str(p if p.is_absolute() else self.dir / p))

    def finish(self, written) -> dict:
        """Write the manifest; remove or list the stale files of the previous one."""
        old = read_manifest(self.dir)
        files = {}
        for p in sorted(set(written) | self.extra):
            rel = _listed(self.dir, p)
            if rel is None or not os.path.isfile(p):
                continue
            files[rel] = {"sha256": file_digest(p), "bytes": os.path.getsize(p)}
        folders = {str(Path(rel).parent) for rel in files}
        earlier = {}
        previous = dict(old.get("earlier_files") or {})
        previous.update(old.get("files") or {})
        for rel, info in previous.items():
            if rel in files or _listed(self.dir, self.dir / rel) != rel:
                continue
            path = self.dir / rel
            if not path.is_file():
                continue
            unchanged = isinstance(info, dict) and info.get("sha256") == file_digest(path)
            if unchanged and str(Path(rel).parent) in folders:
                path.unlink()
                self.removed.append(rel)
            else:
                earlier[rel] = info if unchanged else {**(info if isinstance(info, dict) else {}),
                                                       "note": "changed since it was written"}
        manifest = {"tool": self.tool, "pid": os.getpid(), "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    "files": files, "stale_removed": self.removed, "earlier_files": earlier,
                    "temporary_files_removed": self.temps_removed}
        write_json_atomic(self.dir / MANIFEST_NAME, manifest)
        return manifest


@contextlib.contextmanager
def output_run(directory, tool: str = "ehdflow"):
    """Lock ``directory``, record what this run writes there, and write its manifest when the block succeeds.

    Yields the :class:`OutputRun` (``None`` for ``directory=None``). If the
    block raises, no manifest is written and nothing is removed.
    """
    if directory is None:
        yield None
        return
    with output_lock(directory, tool), recording() as written:
        run = OutputRun(directory, tool)
        run.remove_stale_temps()   # under the lock, before anything is written: no write of ours is in progress
        yield run
        run.finish(written)
