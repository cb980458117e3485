"""Pool workers die with their parent: after kill -9 of a sweep, no worker keeps running (or writing)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ehdflow.sweep import Task, task_key

ROOT = Path(__file__).resolve().parents[1]


def alive(pid: int) -> bool:
    """True for a running process (a zombie waiting to be reaped counts as dead)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        try:
            os.kill(pid, 0)
        except OSError:
            return False
        return True
    return state not in ("Z", "X")


def test_workers_die_when_the_parent_is_killed(tmp_path):
    counters = tmp_path / "counters"
    counters.mkdir()
    tasks = [Task(task_key("orphan", i), f"t{i}", {"name": f"t{i}", "n": i, "counter_dir": str(counters),
                                                   "sleep": 60}) for i in range(2)]
    spec = tmp_path / "tasks.json"
    spec.write_text(json.dumps([{"key": t.key, "label": t.label, "payload": t.payload} for t in tasks]))
    script = tmp_path / "run.py"
    script.write_text(
        "import json, sys\n"
        "from ehdflow.sweep import Task, run_sweep\n"
        "from ehdflow.sweep.testing import counting_worker\n"
        "if __name__ == '__main__':\n"
        "    tasks = [Task(**t) for t in json.load(open(sys.argv[1]))]\n"
        "    run_sweep(tasks, counting_worker, sys.argv[2], workers=2, progress=False)\n")
    cache = tmp_path / "cache"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    parent = subprocess.Popen([sys.executable, str(script), str(spec), str(cache)], env=env)
    workers: set = set()
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(workers) < 2:  # each running task's marker holds its pid
            for m in (cache / ".running").glob("*") if (cache / ".running").is_dir() else ():
                try:
                    workers.add(int(m.read_text().strip()))
                except (OSError, ValueError):
                    pass
            time.sleep(0.05)
        assert len(workers) == 2, "the workers did not start"
        assert all(alive(p) for p in workers)
        os.kill(parent.pid, signal.SIGKILL)  # the parent only, not its process group
        parent.wait()
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(alive(p) for p in workers):
            time.sleep(0.05)
        survivors = [p for p in workers if alive(p)]
        assert not survivors, f"workers {survivors} outlived their parent"
    finally:
        for p in workers:
            try:
                os.kill(p, signal.SIGKILL)
            except OSError:
                pass
        if parent.poll() is None:
            parent.kill()


def test_the_watchdog_alone_ends_an_orphan(tmp_path):
    """Without the Linux parent-death signal (other platforms), the pid watchdog still ends the worker."""
    child_code = ("import os, sys\nfrom ehdflow.sweep.local import _watch_parent\n"
                  "ppid = os.getppid()\n"   # before the pid reaches the test, which then kills the parent
                  "print(os.getpid(), flush=True)\n_watch_parent(ppid, 0.05)\n")
    parent_code = ("import subprocess, sys, time\n"
                   "c = subprocess.Popen([sys.executable, '-c', sys.argv[1]], stdout=sys.stdout)\n"
                   "time.sleep(60)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    parent = subprocess.Popen([sys.executable, "-c", parent_code, child_code], stdout=subprocess.PIPE, text=True,
                              env=env)
    child = int(parent.stdout.readline())
    try:
        assert alive(child)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and alive(child):
            time.sleep(0.05)
        assert not alive(child)
    finally:
        try:
            os.kill(child, signal.SIGKILL)
        except OSError:
            pass
