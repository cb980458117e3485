"""Timing of the ring model (a script, not a test).

Targets: 10 s of robot motion in < 1 s of wall time; a 19-point duty sweep in
< 10 s. Prints the median over several repeats. Also: a stiff flow-limited
pump (a pump-curve file with 1e-4 of a strong pump's flow) integrated by
``method="auto"`` (LSODA there) against the explicit ``"fast"``, as a ratio.

    PYTHONPATH=. python benchmarks/bench_rom.py
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import json
import statistics
import tempfile
import time
from pathlib import Path

from rom import RingModel, load_params, simulate
from rom.params import PAPER_ROBOT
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

    with tempfile.TemporaryDirectory() as out:
        weak = RingModel.from_params(load_params(PAPER_ROBOT, pump_table=_weak_pump_file(Path(out))))
        t_auto, _, _ = timed(lambda: simulate(weak, 4.0e3, 5.0, 0.7, 3.0, method="auto"), 3)
        t_fast, _, _ = timed(lambda: simulate(weak, 4.0e3, 5.0, 0.7, 3.0, method="fast"), 1)
    print(f"stiff flow-limited pump, 3 s of motion: auto (LSODA) {t_auto:.3f} s, fast {t_fast:.2f} s, "
          f"ratio fast/auto {t_fast / t_auto:.0f}")


def _weak_pump_file(folder: Path) -> Path:
    """A pump_curve.json (10 pairs, C_p 15, C_q 11): per pair Δp0 = 3.228 V² Pa, Q0 = 0.004 V mL/min (V in kV)."""
    points = [{"voltage_kV": v, "pressure_per_pair_Pa": 3.228 * v * v, "flow_rate_per_pair_mL_min": 4e-3 * v,
               "pressure_Pa": 10 * 3.228 * v * v / 15.0, "flow_rate_mL_min": 4e-3 * v / 11.0}
              for v in (1.0, 2.0, 3.0, 4.0, 5.0)]
    data = {"scaling": {"pairs": 10, "arrangement": "series", "Cp": 15.0, "Cq": 11.0, "factor_mode": "divide"},
            "points": points}
    path = folder / "pump_curve.json"
    path.write_text(json.dumps(data))
    return path


if __name__ == "__main__":
    main()
