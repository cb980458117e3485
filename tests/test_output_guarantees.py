"""No lost or mixed results: verified caches, output locks, manifests, duplicate merging, write errors.

Fast tests on the generic sweep engine and the output helpers (cheap
workers, ``workers=0``); the command-level checks live in
tests/test_command_guarantees.py.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ehdflow.errors import CaseError
from ehdflow.io.atomic import write_text_atomic
from ehdflow.io.outputs import MANIFEST_NAME, OutputLockedError, output_lock, output_run, read_manifest
from ehdflow.sweep import PointCache, Task, distinct_stems, run_sweep, task_key
from ehdflow.sweep import engine as engine_module
from ehdflow.sweep.engine import SweepAborted
from ehdflow.sweep.testing import writing_worker

ROOT = Path(__file__).resolve().parents[1]


def writing_tasks(out: Path, n: int = 4) -> list[Task]:
    counters = out.parent / "counters"
    counters.mkdir(parents=True, exist_ok=True)
    return [Task(task_key("write", i), f"t{i}", {"name": f"t{i}", "n": i, "counter_dir": str(counters),
                                                 "out": str(out / f"case{i}")}) for i in range(n)]


def runs(out: Path, i: int) -> int:
    f = out.parent / "counters" / f"t{i}.count"
    return len(f.read_text().splitlines()) if f.exists() else 0


def sweep(out: Path, tasks, **kw):
    return run_sweep(tasks, writing_worker, out / ".cache", workers=0, progress=False, **kw)


def test_records_vouch_for_their_outputs(tmp_path):
    out = tmp_path / "run" / "out"
    tasks = writing_tasks(out)
    first = sweep(out, tasks)
    rec = first.records[tasks[0].key]
    assert list(rec["outputs"]) == ["case0/t0.txt"] and len(rec["checksum"]) == 64  # relative to the output root
    assert sweep(out, tasks).cached == {t.key for t in tasks}
    # a deleted output, a truncated output, an edited record, a NaN in a record: each is recomputed
    (out / "case0" / "t0.txt").unlink()
    (out / "case1" / "t1.txt").write_text("")
    path2 = out / ".cache" / f"{tasks[2].key}.json"
    rec2 = json.loads(path2.read_text())
    rec2["result"]["value"] = 12345
    path2.write_text(json.dumps(rec2))
    path3 = out / ".cache" / f"{tasks[3].key}.json"
    path3.write_text(path3.read_text().replace('"n": 3', '"n": NaN'))
    again = sweep(out, tasks)
    assert again.cached == set() and again.computed == {t.key for t in tasks}
    assert "missing" in again.recomputed[tasks[0].key] and "differs" in again.recomputed[tasks[1].key]
    assert "checksum" in again.recomputed[tasks[2].key]
    assert again.results[tasks[2].key]["value"] != 12345
    assert [runs(out, i) for i in range(4)] == [2, 2, 2, 2]
    assert (out / "case0" / "t0.txt").exists()


def test_a_moved_output_directory_resumes(tmp_path):
    out = tmp_path / "a" / "out"
    tasks = writing_tasks(out, 2)
    sweep(out, tasks)
    moved = tmp_path / "b" / "elsewhere"
    moved.parent.mkdir()
    shutil.move(str(out), str(moved))
    res = sweep(moved, writing_tasks(moved, 2))
    assert res.cached == {t.key for t in tasks} and res.computed == set()


def test_point_cache_refuses_edited_or_nan_entries(tmp_path):
    pc = PointCache(tmp_path)
    pc.put("k1", {"x": 1.0})
    pc.put("k2", {"x": float("nan")})
    assert pc.get("k1") == {"x": 1.0}
    assert pc.get("k2")["x"] is None  # stored as strict JSON
    entry = json.loads((tmp_path / "k1.json").read_text())
    entry["data"]["x"] = 2.0
    (tmp_path / "k1.json").write_text(json.dumps(entry))
    assert pc.get("k1") is None
    (tmp_path / "k3.json").write_text('{"checksum": "x", "data": {"x": NaN}}')
    assert pc.get("k3") is None


def test_write_error_mid_sweep_records_the_finished_and_resumes(tmp_path, monkeypatch):
    out = tmp_path / "out"
    tasks = writing_tasks(out, 5)
    real = engine_module.write_record
    calls = []

    def full_disk(cache_dir, record):
        calls.append(record["key"])
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device", str(Path(cache_dir) / "x.json"))
        return real(cache_dir, record)

    monkeypatch.setattr(engine_module, "write_record", full_disk)
    res = sweep(out, tasks)
    assert res.write_error is not None and not res.ok
    assert set(res.results) == {tasks[0].key, tasks[1].key}
    assert res.not_run == {t.key for t in tasks[2:]}
    with pytest.raises(SweepAborted, match="No space left on device.*rerun the same command to resume"):
        res.raise_if_aborted()
    monkeypatch.setattr(engine_module, "write_record", real)
    again = sweep(out, tasks)
    assert again.ok and again.cached == {tasks[0].key, tasks[1].key}
    assert [runs(out, i) for i in range(5)] == [1, 1, 2, 1, 1]  # only the unrecorded task ran twice


@pytest.mark.parametrize("workers", [-1, 10 ** 6, 1.5, True])
def test_worker_count_is_bounded(tmp_path, workers):
    with pytest.raises(CaseError) as exc:
        run_sweep(writing_tasks(tmp_path / "o", 1), writing_worker, tmp_path / "c", workers=workers,
                  progress=False)
    assert exc.value.key == "--workers"


def test_distinct_stems_for_cases_in_different_folders():
    labels = distinct_stems(["a/case.toml", "b/case.toml", "a/case.toml", "c/other.toml"])
    assert labels == {"a/case.toml": "a_case", "b/case.toml": "b_case", "c/other.toml": "other"}


def _holder(directory: Path) -> subprocess.Popen:
    code = ("import sys, time\nfrom ehdflow.io.outputs import output_lock\n"
            "with output_lock(sys.argv[1], 'test holder'):\n    print('held', flush=True)\n    time.sleep(60)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", code, str(directory)], stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_run_into_a_locked_directory_fails_at_once(tmp_path):
    out = tmp_path / "out"
    proc = _holder(out)
    try:
        t0 = time.monotonic()
        with pytest.raises(OutputLockedError) as exc:
            with output_lock(out):
                pass
        assert time.monotonic() - t0 < 1.0
        assert f"pid {proc.pid}" in str(exc.value) and "test holder" in str(exc.value)
    finally:
        proc.kill()
        proc.wait()
    with output_lock(out):  # the kernel released the dead holder's lock
        with output_lock(out):  # and it is re-entrant within one process
            pass


def test_a_failed_command_leaves_no_directory(tmp_path):
    out = tmp_path / "new"
    with pytest.raises(RuntimeError):
        with output_run(out, "test"):
            raise RuntimeError("bad input")
    assert not out.exists()


def test_manifest_removes_stale_files_of_the_previous_run(tmp_path):
    out = tmp_path / "out"
    with output_run(out, "first"):
        write_text_atomic(out / "summary.json", "{}\n")
        write_text_atomic(out / "fields.vtu", "old fields\n")
        write_text_atomic(out / "edited.txt", "v1\n")
        write_text_atomic(out / "other" / "keep.txt", "elsewhere\n")
    assert set(read_manifest(out)["files"]) == {"summary.json", "fields.vtu", "edited.txt", "other/keep.txt"}
    (out / "edited.txt").write_text("edited by hand\n")
    with output_run(out, "second"):
        write_text_atomic(out / "summary.json", "{}\n")  # fields off: no fields.vtu this time
    m = read_manifest(out)
    assert not (out / "fields.vtu").exists() and m["stale_removed"] == ["fields.vtu"]
    assert (out / "edited.txt").exists() and "changed" in m["earlier_files"]["edited.txt"]["note"]
    assert (out / "other" / "keep.txt").exists() and "other/keep.txt" in m["earlier_files"]
    assert set(m["files"]) == {"summary.json"} and (out / MANIFEST_NAME).exists()


def test_point_cache_keeps_solver_states_intact(tmp_path):
    import numpy as np

    pc = PointCache(tmp_path)
    state = {"phi": np.linspace(0.0, 1.0, 7) / 3.0, "iterations": 4}
    pc.put_state("k", state, 1e3)
    found, back = pc.get_state("k", 1e3)
    assert found and back["iterations"] == 4 and back["phi"].tobytes() == state["phi"].tobytes()
    raw = pc.state_path("k").read_bytes()
    pc.state_path("k").write_bytes(raw[:-3] + b"xyz")  # damaged: not used, and said so
    with pytest.warns(RuntimeWarning, match="refused"):
        assert pc.get_state("k", 1e3) == (False, None)
    assert pc.get_state("missing", 1e3) == (False, None)
