"""Timing of the ring model (a script, not a test).

Targets: 10 s of robot motion in < 1 s of wall time; a 19-point duty sweep in
< 10 s. Prints the median over several repeats.

    PYTHONPATH=. python benchmarks/bench_rom.py
"""

from __future__ import annotations

import statistics
import tempfile
import time

from rom import RingModel, load_params, simulate
from rom.studies import duty_sweep


def timed(func, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times)


def main():
    p = load_params()
    model = RingModel.from_params(p)
    s = p.simulation

    def ten_seconds():
        simulate(model, 4.5e3, 5.0, 0.7, 10.0, rtol=s.rtol, atol=s.atol)

    med, lo, hi = timed(ten_seconds, 7)
    print(f"simulate 10 s of motion (4.5 kV, 5 Hz, 70 %): median {med:.3f} s "
          f"(min {lo:.3f}, max {hi:.3f}) target < 1 s")

    with tempfile.TemporaryDirectory() as out:
        med, lo, hi = timed(lambda: duty_sweep(p, out), 3)
    print(f"duty sweep, 19 points x 15 s of motion, CSV + PNG: median {med:.2f} s "
          f"(min {lo:.2f}, max {hi:.2f}) target < 10 s")


if __name__ == "__main__":
    main()
