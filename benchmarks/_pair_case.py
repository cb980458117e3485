"""The 1.2 mm pair cell the coupled benchmarks run on: the shipped case, on its grid or a coarse one."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from ehdflow.config.case import load_case
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model

CASE = Path(__file__).resolve().parents[1] / "cases" / "paper_pump_curve.toml"
#: the coarse grid of the benchmarks and tests: h_min 0.05 mm, h_max 0.4 mm (78 × 13 cells)
COARSE = ("grid.h_min_mm=0.05", "grid.h_max_mm=0.4")


def pair_case(coarse: bool, overrides=()):
    """(case, problem, model) of the shipped 1.2 mm pump case (``coarse``: on the coarse grid)."""
    case = load_case(CASE, [*(COARSE if coarse else ()), *overrides])
    return case, build_problem(case), get_model(case.electric.model)


def median_time(fn, repeat):
    """(median wall time [s] of ``repeat`` calls of ``fn``, the last call's result)."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out
