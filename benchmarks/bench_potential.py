"""Potential-solve benchmark: ehdflow multigrid-CG against scipy spsolve and pyamg.

Same discretisation, same right-hand side, same stopping rule (relative
residual 1e-10 for the iterative solvers); the setup of each solver is
included in its time. Prints medians over repeats and the ratios.

    python benchmarks/bench_potential.py [--n 1024] [--repeats 3] [--skip-spsolve]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import statistics
import time

import numpy as np

from ehdflow.config.case import load_case
from ehdflow.domain.problem import build_problem
from ehdflow.numerics.diffusion import DirichletData, assemble_diffusion
from ehdflow.numerics.grid import StructuredGrid
from ehdflow.numerics.linear_solvers import solve_five_point


def poisson_operator(n: int):
    g = StructuredGrid.uniform(n, n)
    X, Y = g.centres()
    k = 1.0 + 0.5 * np.sin(3 * X) * np.cos(2 * Y)
    bc = DirichletData.insulated(g, bottom=np.zeros(n), top=np.ones(n))
    op = assemble_diffusion(g, k, bc)
    return op, op.rhs_bc + g.cell_area * np.cos(5 * X)


def pair_operator(refine: int):
    case = load_case("cases/paper_pump_ohmic.toml")
    p = build_problem(case, refine)
    op = assemble_diffusion(p.grid, case.liquid.conductivity_S_m, p.electrode_bc(1e4))
    return op, op.rhs_bc


def time_method(op, b, method, repeats, backend="numba"):
    times, x = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        x, info = solve_five_point(op.cx, op.cy, op.diag, b, op.periodic, method, backend, tol=1e-10, maxiter=500)
        times.append(time.perf_counter() - t)
    return statistics.median(times), x, info


def run(label, op, b, repeats, skip_spsolve):
    print(f"\n{label}: {op.diag.shape[0]} x {op.diag.shape[1]} = {op.diag.size} cells")
    time_method(op, b, "multigrid", 1)  # JIT warm-up (cached after the first run)
    rows = []
    t_mg, x_mg, info = time_method(op, b, "multigrid", repeats)
    rows.append(("ehdflow multigrid-CG (numba)", t_mg, info.iterations))
    if op.diag.size <= 300_000:
        t_np, _, info_np = time_method(op, b, "multigrid", 1, backend="numpy")
        rows.append(("ehdflow multigrid-CG (NumPy reference)", t_np, info_np.iterations))
    try:
        import pyamg  # noqa: F401

        t_amg, x_amg, info_amg = time_method(op, b, "pyamg", repeats)
        rows.append(("pyamg Ruge-Stuben + CG", t_amg, info_amg.iterations))
        print(f"  max |x_mg - x_pyamg| / max|x| = {np.max(np.abs(x_mg - x_amg)) / np.max(np.abs(x_mg)):.2e}")
    except ImportError:
        print("  pyamg not installed (pip install pyamg): skipped")
    if not skip_spsolve:
        t_sp, x_sp, _ = time_method(op, b, "spsolve", 1)
        rows.append(("scipy spsolve (1 run)", t_sp, 1))
        print(f"  max |x_mg - x_spsolve| / max|x| = {np.max(np.abs(x_mg - x_sp)) / np.max(np.abs(x_mg)):.2e}")
    for name, t, its in rows:
        print(f"  {name:42s} {t:8.3f} s  ({its} it)   ratio to ehdflow: {t / t_mg:7.1f}x")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-spsolve", action="store_true")
    a = ap.parse_args()
    run(f"variable-coefficient Poisson {a.n}^2", *poisson_operator(a.n), a.repeats, a.skip_spsolve)
    run("shipped electrode-pair grid (paper pump, refine 0)", *pair_operator(0), max(a.repeats, 5), False)
    run("electrode-pair grid, refine 2", *pair_operator(2), a.repeats, False)


if __name__ == "__main__":
    main()
