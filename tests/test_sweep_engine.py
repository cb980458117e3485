"""Sweep engine: cache and resume after a killed worker or process, failure isolation, atomic records."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ehdflow.sweep import PointCache, Task, read_record, run_sweep, task_key
from ehdflow.sweep.progress import Progress
from ehdflow.sweep.testing import counting_worker, points_worker

ROOT = Path(__file__).resolve().parents[1]


def make_tasks(tmp_path, n=6, extra=None):
    """n cheap tasks; ``extra`` maps a task index to additional payload keys."""
    counters = tmp_path / "counters"
    counters.mkdir(exist_ok=True)
    tasks = []
    for i in range(n):
        payload = {"name": f"t{i}", "n": i, "counter_dir": str(counters), "spin": 2000}
        payload.update((extra or {}).get(i, {}))
        tasks.append(Task(task_key("test-task", i), f"t{i}", payload))
    return tasks


def counts(tmp_path, n=6):
    d = tmp_path / "counters"
    return [len((d / f"t{i}.count").read_text().splitlines()) if (d / f"t{i}.count").exists() else 0
            for i in range(n)]


def expected_value(i):
    from ehdflow.sweep.testing import spin

    return spin(2000) + i * i


def assert_clean(cache):
    """No temporary or marker files remain and every record parses."""
    leftovers = [p.name for p in Path(cache).rglob("*") if p.name.endswith(".tmp") or p.name.startswith(".")]
    assert leftovers == []
    for p in Path(cache).glob("*.json"):
        rec = json.loads(p.read_text())
        assert rec["status"] in ("ok", "failed") and rec["key"] == p.stem


def test_task_key_is_canonical():
    assert task_key({"a": 1, "b": [1, 2]}) == task_key({"b": [1, 2], "a": 1})
    assert task_key("x", 1) != task_key("x", 2)
    assert len(task_key("x")) == 64
    with pytest.raises(ValueError):
        Task("../evil", "bad", {})


def test_killed_worker_is_recorded_and_resumed(tmp_path):
    """Task 3 SIGKILLs its worker: it alone is failed, the others finish; a rerun computes only it."""
    kill = tmp_path / "KILL"
    kill.write_text("")
    tasks = make_tasks(tmp_path, 6, {3: {"kill_if": str(kill), "sleep": 0.2}})
    cache = tmp_path / "cache"
    first = run_sweep(tasks, counting_worker, cache, workers=2, progress=False)
    bad = tasks[3].key
    assert set(first.failures) == {bad}
    assert "worker process running this task died" in first.failures[bad]["message"]
    assert first.failures[bad]["type"] == "BrokenProcessPool"
    assert read_record(cache, bad)["status"] == "failed"
    # every other task finished; the one the second worker had in flight when the pool broke may have run
    # to its end without its result being delivered (the pool terminates that worker too), so it reruns:
    # at most workers - 1 = 1 extra execution, never a lost task
    c1 = counts(tmp_path)
    assert len(first.results) == 5 and c1[3] == 0 and min(c1[:3] + c1[4:]) == 1 and sum(c1) <= 5 + 1
    assert_clean(cache)

    kill.unlink()
    second = run_sweep(tasks, counting_worker, cache, workers=2, progress=False)
    assert second.ok and second.computed == {bad}
    assert second.cached == {t.key for t in tasks} - {bad}
    assert counts(tmp_path) == c1[:3] + [1] + c1[4:]   # the rerun computed only the failed task
    assert [second.results[t.key]["value"] for t in tasks] == [expected_value(i) for i in range(6)]
    assert_clean(cache)

    third = run_sweep(tasks, counting_worker, cache, workers=2, progress=False)
    assert third.computed == set() and len(third.cached) == 6 and counts(tmp_path) == c1[:3] + [1] + c1[4:]


def test_interrupted_after_k_tasks_resumes_without_recomputing(tmp_path):
    """One worker, task k+1 kills its process the first time: k done stay done, nothing lost."""
    k = 2
    tasks = make_tasks(tmp_path, 5, {k: {"kill_once": str(tmp_path / "killed-once")}})
    cache = tmp_path / "cache"
    first = run_sweep(tasks, counting_worker, cache, workers=1, progress=False)
    assert set(first.failures) == {tasks[k].key}
    assert counts(tmp_path, 5) == [1, 1, 0, 1, 1]
    second = run_sweep(tasks, counting_worker, cache, workers=1, progress=False)
    assert second.ok and second.computed == {tasks[k].key}
    assert counts(tmp_path, 5) == [1] * 5


def test_failure_is_isolated_and_retried(tmp_path):
    flag = tmp_path / "FAIL"
    flag.write_text("")
    tasks = make_tasks(tmp_path, 4, {1: {"fail_if": str(flag)}})
    cache = tmp_path / "cache"
    first = run_sweep(tasks, counting_worker, cache, workers=2, progress=False)
    err = first.failures[tasks[1].key]
    assert not first.ok and set(first.failures) == {tasks[1].key}
    assert err["type"] == "ValueError" and err["message"] == "task t1 fails on purpose"
    assert "Traceback" in err["traceback"] and "counting_worker" in err["traceback"]
    assert len(first.results) == 3
    flag.unlink()
    second = run_sweep(tasks, counting_worker, cache, workers=0, progress=False)
    assert second.ok and second.computed == {tasks[1].key} and counts(tmp_path, 4) == [1] * 4


def test_inprocess_catches_exceptions(tmp_path):
    flag = tmp_path / "FAIL"
    flag.write_text("")
    tasks = make_tasks(tmp_path, 3, {0: {"fail_if": str(flag)}})
    res = run_sweep(tasks, counting_worker, tmp_path / "cache", workers=0, progress=False)
    assert set(res.failures) == {tasks[0].key} and len(res.results) == 2


def test_killed_parent_process_resumes(tmp_path):
    """SIGKILL the whole sweep (parent and workers) mid-run: every record written is reused, none lost."""
    tasks = make_tasks(tmp_path, 6, {i: {"sleep": 0.4} for i in range(6)})
    cache = tmp_path / "cache"
    script = tmp_path / "run.py"
    script.write_text(
        "import json, signal, sys\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from ehdflow.sweep import Task, run_sweep\n"
        "from ehdflow.sweep.testing import counting_worker\n"
        "if __name__ == '__main__':\n"
        "    tasks = [Task(**t) for t in json.load(open(sys.argv[1]))]\n"
        "    run_sweep(tasks, counting_worker, sys.argv[2], workers=1, progress=False)\n")
    spec = tmp_path / "tasks.json"
    spec.write_text(json.dumps([{"key": t.key, "label": t.label, "payload": t.payload} for t in tasks]))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, str(script), str(spec), str(cache)], env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(list(cache.glob("*.json"))) < 2:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    written = {p.stem for p in cache.glob("*.json")}
    assert 2 <= len(written) < 6
    for t in tasks:  # whatever was written is complete and parses
        if t.key in written:
            assert read_record(cache, t.key)["status"] == "ok"
    res = run_sweep(tasks, counting_worker, cache, workers=0, progress=False)
    assert res.ok and res.cached == written and res.computed == {t.key for t in tasks} - written
    c = counts(tmp_path)
    for i, t in enumerate(tasks):
        assert c[i] >= 1
        if t.key in written:
            assert c[i] == 1  # finished before the kill: not recomputed
    assert_clean(cache)


def test_point_cache_resumes_inside_a_task(tmp_path):
    """A task killed at its 3rd point recomputes only the points it had not finished."""
    counters = tmp_path / "counters"
    counters.mkdir()
    task = Task(task_key("curve"), "curve", {"name": "curve", "points": [1, 2, 3, 4], "kill_at": 3,
                                             "kill_once": str(tmp_path / "once"), "counter_dir": str(counters)})
    cache = tmp_path / "cache"
    first = run_sweep([task], points_worker, cache, workers=1, progress=False)
    assert not first.ok
    second = run_sweep([task], points_worker, cache, workers=1, progress=False)
    assert second.ok and [p["square"] for p in second.results[task.key]["points"]] == [1, 4, 9, 16]
    assert sorted(p.name for p in counters.iterdir()) == [f"curve-{p}.count" for p in (1, 2, 3, 4)]
    assert all(p.read_text() == "1\n" for p in counters.iterdir())
    pc = PointCache(cache / "points")
    assert pc.get(task_key("curve", 2)) == {"p": 2, "square": 4} and pc.get(task_key("curve", 9)) is None


def test_duplicate_tasks_are_merged_with_a_note(tmp_path):
    t = make_tasks(tmp_path, 1)[0]
    twin = Task(t.key, "twin", t.payload)
    res = run_sweep([t, twin], counting_worker, tmp_path / "c", workers=0, progress=False)
    assert res.ok and list(res.results) == [t.key] and counts(tmp_path, 1) == [1]
    assert res.duplicates == {"twin": "t0"} and "computed once" in res.notes[0]


def test_non_json_result_is_a_failure(tmp_path):
    res = run_sweep([Task(task_key("bad"), "bad", {})], _returns_set, tmp_path / "c", workers=0, progress=False)
    assert len(res.failures) == 1
    assert next(iter(res.failures.values()))["type"] == "TypeError"


def _returns_set(payload, cache_dir):
    return {"x": {1, 2}}


class _Stream:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_line_and_eta():
    s = _Stream(tty=True)
    bar = Progress(10, cached=2, workers=2, stream=s)
    bar.update(running=2, force=True)
    for t in (1.0, 3.0, 2.0):
        bar.task_finished(t)
    bar.task_finished(None, failed=True)
    line = bar.line()
    assert "6/10 done" in line and "1 failed" in line and "2 cached" in line
    assert bar.eta() == pytest.approx(2.0 * 4 / 2)
    bar.close()
    assert s.text.startswith("\r") and s.text.endswith("\n")
    plain = _Stream(tty=False)
    bar = Progress(3, stream=plain, plain_interval=100)
    bar.update(force=True)
    bar.task_finished(1.0)
    bar.update()  # throttled: nothing printed
    assert plain.text.count("\n") == 1
    bar.close()  # the final state is always printed, once
    assert plain.text.count("\n") == 2 and "1/3 done" in plain.text and "\r" not in plain.text
    bar.close()
    assert plain.text.count("\n") == 2


def test_progress_goes_to_stream(tmp_path):
    s = _Stream(tty=False)
    run_sweep(make_tasks(tmp_path, 2), counting_worker, tmp_path / "c", workers=0, stream=s)
    assert "2/2 done" in s.text and "ETA" in s.text


def test_ctrl_c_keeps_records_and_reraises(tmp_path):
    """SIGINT to the process group (as a terminal sends it): exit 130 quickly, records kept, resumable.

    The script restores Python's SIGINT handler: a test run started in the background of a
    non-interactive shell inherits SIGINT ignored, and the sweep would then finish (exit 0)."""
    tasks = make_tasks(tmp_path, 8, {i: {"sleep": 0.3} for i in range(8)})
    cache = tmp_path / "cache"
    script = tmp_path / "run.py"
    script.write_text(
        "import json, signal, sys\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from ehdflow.sweep import Task, run_sweep\n"
        "from ehdflow.sweep.testing import counting_worker\n"
        "if __name__ == '__main__':\n"
        "    tasks = [Task(**t) for t in json.load(open(sys.argv[1]))]\n"
        "    try:\n"
        "        run_sweep(tasks, counting_worker, sys.argv[2], workers=2, progress=False)\n"
        "    except KeyboardInterrupt:\n"
        "        sys.exit(130)\n")
    spec = tmp_path / "tasks.json"
    spec.write_text(json.dumps([{"key": t.key, "label": t.label, "payload": t.payload} for t in tasks]))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, str(script), str(spec), str(cache)], env=env,
                            start_new_session=True, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(list(cache.glob("*.json"))) < 2:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        rc = proc.wait(timeout=20)
        assert time.monotonic() - t0 < 10
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert rc == 130, proc.stderr.read().decode()[-2000:]
    written = {p.stem for p in cache.glob("*.json")}
    assert 2 <= len(written) < 8
    res = run_sweep(tasks, counting_worker, cache, workers=0, progress=False)
    assert res.ok and res.cached == written
    assert all(c[0] == 1 for c in zip(counts(tmp_path, 8), tasks) if c[1].key in written)
