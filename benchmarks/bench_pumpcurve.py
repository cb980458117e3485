"""Pump-curve family benchmark: 4 gaps × 11 voltages (blocked + open), 1 worker against 2.

    python benchmarks/bench_pumpcurve.py [--repeats 1]

Targets: whole family ≤ 10 min on 2 cores; ≥ 1.7× faster with 2 workers.
Each run starts from an empty cache. Prints medians and the speed-up.
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import glob
import statistics
import tempfile
import time
from pathlib import Path

from ehdflow.config.case import load_case
from ehdflow.jobs.pump_curve import curve_worker
from ehdflow.sweep import Task, run_sweep, task_key

ROOT = Path(__file__).resolve().parents[1]


def family_tasks(out: Path):
    tasks = []
    for path in sorted(glob.glob(str(ROOT / "cases/gap_family/*.toml"))):
        case = load_case(path)
        tasks.append(Task(task_key(case.input_hash(), "pump-curve"), Path(path).stem,
                          {"case": path, "overrides": [], "out": str(out / Path(path).stem)}))
    return tasks


def timed(workers: int) -> float:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d)
        t = time.perf_counter()
        res = run_sweep(family_tasks(out), curve_worker, out / ".cache", workers=workers, progress=False)
        dt = time.perf_counter() - t
        assert res.ok, res.failures
        return dt


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=1)
    a = ap.parse_args()
    one = statistics.median(timed(1) for _ in range(a.repeats))
    two = statistics.median(timed(2) for _ in range(a.repeats))
    print(f"gap family (4 cases x 11 voltages): 1 worker {one:.1f} s, 2 workers {two:.1f} s, "
          f"speed-up {one / two:.2f}x (target >= 1.7x); within 10 min: {max(one, two) <= 600}")


if __name__ == "__main__":
    main()
