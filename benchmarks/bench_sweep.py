"""Benchmark: sweep speed-up with 2 local workers over 1 (a script, not a test).

Two workloads, each run with ``workers=1`` and ``workers=2`` (fresh cache each
time, so everything is computed; pool start-up included), median of
``--repeats`` runs:

1. CPU-bound dummy tasks: ``--tasks`` pure-Python loops of about ``--seconds``
   each (:func:`ehdflow.sweep.testing.cpu_worker`, calibrated here);
2. the two shipped cases (``paper_pump_ohmic``, ``paper_pump_onsager``) at two
   voltages each, through :func:`ehdflow.jobs.sweep_cases.run_case_worker` (no VTU/PNG).

The target is a speed-up >= 1.7 on the CPU-bound tasks (2 free cores needed).

Usage:  PYTHONPATH=. python benchmarks/bench_sweep.py [--tasks 8] [--seconds 1.0] [--repeats 3] [--no-cases]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ehdflow.threads import limit_threads  # noqa: E402

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

from ehdflow.jobs.sweep_cases import run_case_worker  # noqa: E402
from ehdflow.sweep import Task, run_sweep, task_key  # noqa: E402
from ehdflow.sweep.testing import cpu_worker, spin  # noqa: E402

TARGET = 1.7


def calibrate(seconds: float) -> int:
    """Iterations of ``spin`` that take about ``seconds`` here."""
    n = 200_000
    while True:
        t0 = time.perf_counter()
        spin(n)
        dt = time.perf_counter() - t0
        if dt > 0.2:
            return int(n * seconds / dt)
        n *= 2


def cpu_tasks(n: int, iterations: int, salt: str) -> list[Task]:
    return [Task(task_key("bench-cpu", salt, i), f"cpu{i}", {"iterations": iterations}) for i in range(n)]


def case_tasks(tmp: Path) -> list[Task]:
    tasks = []
    for stem in ("paper_pump_ohmic", "paper_pump_onsager"):
        for kv in (6.0, 10.0):
            key = task_key("bench-case", stem, kv, str(tmp))
            tasks.append(Task(key, f"{stem}@{kv:g}kV", {
                "case": str(ROOT / "cases" / f"{stem}.toml"),
                "overrides": [f"electric.voltage_kV={kv}", "output.write_fields=false", "output.write_plots=false"],
                "out_dir": str(tmp / f"{stem}-{kv:g}kV")}))
    return tasks


def timed(make_tasks, worker, workers: int, repeats: int) -> list[float]:
    """Wall times of ``repeats`` fresh sweeps; prints the CPU the tasks got per wall second."""
    times, shares = [], []
    for r in range(repeats):
        with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
            tasks = make_tasks(Path(tmp), f"{workers}-{r}")
            t0 = time.perf_counter()
            res = run_sweep(tasks, worker, Path(tmp) / "cache", workers=workers, progress=False)
            times.append(time.perf_counter() - t0)
            if not res.ok:
                raise SystemExit(f"benchmark tasks failed: {res.failures}")
            cpu = [r.get("cpu_seconds") for r in res.results.values()]
            if all(c is not None for c in cpu):
                shares.append(sum(cpu) / times[-1])
    if shares:
        print(f"  ({workers} worker{'s' if workers > 1 else ''}: tasks got {statistics.median(shares):.2f} CPU-s per "
              f"wall-s; ideal {workers}; less means start-up or other load on the machine)")
    return times


def report(name: str, t1: list[float], t2: list[float]) -> float:
    m1, m2 = statistics.median(t1), statistics.median(t2)
    print(f"{name}")
    print(f"  1 worker : median {m1:7.2f} s   runs {', '.join(f'{t:.2f}' for t in t1)}")
    print(f"  2 workers: median {m2:7.2f} s   runs {', '.join(f'{t:.2f}' for t in t2)}")
    print(f"  speed-up : {m1 / m2:.2f}x")
    return m1 / m2


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=1.0, help="CPU time of one dummy task")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-cases", action="store_true", help="skip the shipped-case workload")
    args = ap.parse_args(argv)
    ncpu = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = f", load average before start {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else ""
    print(f"CPUs available: {ncpu}{load}")
    iters = calibrate(args.seconds)
    print(f"dummy task: spin({iters}) ~ {args.seconds:g} s; {args.tasks} tasks; median of {args.repeats}")
    mk = lambda tmp, salt: cpu_tasks(args.tasks, iters, salt)  # noqa: E731
    ratio = report(f"CPU-bound dummy tasks ({args.tasks} x ~{args.seconds:g} s)",
                   timed(mk, cpu_worker, 1, args.repeats), timed(mk, cpu_worker, 2, args.repeats))
    print(f"  target >= {TARGET}: {'met' if ratio >= TARGET else 'NOT met'}")
    if not args.no_cases:
        mk = lambda tmp, salt: case_tasks(tmp)  # noqa: E731
        report("shipped cases (ohmic, onsager) x (6, 10 kV), no VTU/PNG",
               timed(mk, run_case_worker, 1, args.repeats), timed(mk, run_case_worker, 2, args.repeats))
    return 0 if ratio >= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
