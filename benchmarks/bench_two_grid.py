"""Cost of a finer charge grid: the two-grid coupling against the monolithic solve on the fine grid.

The coarse 1.2 mm pump (h_min 30 µm, 101 × 19) at 1 kV, blocked state (no stability check), the charge
resolved on the grid refined ``--refine`` times (default 1: 202 × 38):

- monolithic Newton (``coupled.pair``) with everything on the refined grid (``grid.refine``);
- two-grid coupling (``coupled.two_grid``): the charge on the refined grid (``grid.charge_refine``), the flow on
  the base grid.

Prints the medians of ``--repeat`` runs, their ratio and the two Δp₀ (they differ by the flow grid's part of the
grid error: the flow of a fixed force converges at order 1.3–1.9, docs/grid_convergence.md).

    python benchmarks/bench_two_grid.py [--refine 1] [--repeat 3]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import statistics
import time

from ehdflow.config.case import load_case
from ehdflow.config.files import shipped
from ehdflow.coupled.pair import CoupledPair
from ehdflow.coupled.two_grid import two_grid_coupling, two_grid_problems
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model

COARSE = ["grid.h_min_mm=0.03", "grid.h_max_mm=0.2", "flow.load_points=2", "pump.characteristic_points=3"]
VOLTAGE = 1000.0


def monolithic(refine: int) -> float:
    case = load_case(shipped("cases/paper_pump_curve.toml"), COARSE + [f"grid.refine={refine}"])
    pair = CoupledPair(build_problem(case), case, get_model(case.electric.model), stability=False, average=False)
    return pair.solve_state("blocked", VOLTAGE).pressure_rise


def two_grid(refine: int) -> float:
    case = load_case(shipped("cases/paper_pump_curve.toml"),
                     COARSE + ["flow.coupling=two_grid", f"grid.charge_refine={refine}", "flow.coupling_tol=1e-4"])
    solve = two_grid_coupling(two_grid_problems(case), case, VOLTAGE, get_model(case.electric.model),
                              branches=("blocked",))
    return solve.characteristic.blocked_pressure_rise


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--refine", type=int, default=1)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    times = {"monolithic": [], "two_grid": []}
    values = {}
    for _ in range(a.repeat):
        for name, fn in (("monolithic", monolithic), ("two_grid", two_grid)):
            t = time.perf_counter()
            values[name] = fn(a.refine)
            times[name].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    for k in med:
        print(f"{k:>10}: median {med[k]:.1f} s over {a.repeat} ({', '.join(f'{t:.1f}' for t in times[k])}), "
              f"blocked dp0 = {values[k]:.4f} Pa per pair")
    print(f"ratio monolithic / two_grid = {med['monolithic'] / med['two_grid']:.2f}")


if __name__ == "__main__":
    main()
