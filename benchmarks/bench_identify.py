"""Timing of ``ehdflow ring identify`` and of the ring model it runs (a script, not a test).

Targets: 1 000 samples of the paper's identify file in <= 5 min on 2 cores;
10 s of robot motion in < 0.5 s. Prints medians.

    PYTHONPATH=. python benchmarks/bench_identify.py [--samples 1000] [--workers 2] [--out DIR]

With ``--out`` the search's results stay there (and a rerun resumes from its
cache, which then times the cache, not the search).
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from rom import RingModel, load_params, simulate
from rom.identify import load_spec, run_identify
from rom.params import PAPER_ROBOT


def timed(func, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    ns = ap.parse_args()

    p = load_params()
    model = RingModel.from_params(p)
    s = p.simulation
    for method in ("RK45", "fast"):
        med, lo, hi = timed(lambda: simulate(model, 4.5e3, 5.0, 0.7, 10.0, rtol=s.rtol, atol=s.atol,
                                             method=method), 7)
        print(f"simulate 10 s of motion (4.5 kV, 5 Hz, 70 %, {method}): median {med:.3f} s "
              f"(min {lo:.3f}, max {hi:.3f}) target < 0.5 s")

    spec = load_spec(PAPER_ROBOT.parent / "identify_paper.toml")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(ns.out) if ns.out else Path(tmp)
        t0 = time.perf_counter()
        summary = run_identify(spec, out, samples=ns.samples, workers=ns.workers, progress=True)
        wall = time.perf_counter() - t0
        import json

        records = [json.loads(f.read_text()) for f in (out / ".cache").glob("*.json")]
        per = [r["wall_time_s"] for r in records if r.get("wall_time_s") is not None]
    print(f"ring identify, {ns.samples} samples on {ns.workers} workers: {wall:.1f} s "
          f"({summary['computed']} computed, {summary['cached']} cached) target <= 300 s")
    if per:
        print(f"  per sample: median {statistics.median(per):.3f} s (min {min(per):.3f}, max {max(per):.3f})")
    print("  feasible fraction:", {k: round(v, 4) for k, v in summary["feasible_fraction"].items()},
          "joint:", summary["joint_fraction"])


if __name__ == "__main__":
    main()
