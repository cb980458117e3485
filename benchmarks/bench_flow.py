"""Benchmark: steady lid-driven cavity, 128x128, Re = 100 (a script, not a test).

Reference (quoted, not measured here: OpenFOAM is not installed on this machine):
OpenFOAM v1912 icoFoam needs about 90 s on this machine to bring the 128x128
Re=100 cavity to a velocity residual of 1e-8.

Measured: ehdflow's steady Newton solver (median of >= 3 runs) to a relative
residual of 1e-10 (infinity norm, relative to the forcing), its deviation from
Ghia et al. (1982), and, as a second baseline, the implicit BDF2 transient
solver run from rest until max|du|/(dt max|u|) <= 1e-8 (one run).

Usage:  PYTHONPATH=. python benchmarks/bench_flow.py [--n 128] [--repeats 3] [--dt 0.1] [--no-transient]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

from ehdflow.flow import solve_steady_flow, solve_transient_flow  # noqa: E402
from ehdflow.numerics.grid import StructuredGrid  # noqa: E402

ICOFOAM_SECONDS = 90.0  # quoted reference, see module docstring


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=128)
    ap.add_argument("--re", type=float, default=100.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dt", type=float, default=0.1, help="transient step (lid-speed/cavity-size units)")
    ap.add_argument("--no-transient", action="store_true")
    ap.add_argument("--plot", default=None,
                    help="write the centreline-vs-Ghia PNG here (e.g. docs/img/cavity_re100.png)")
    args = ap.parse_args(argv)

    from data.ghia1982 import U, V, X, Y

    grid = StructuredGrid.uniform(args.n, args.n)
    times, sol = [], None
    for _ in range(max(3, args.repeats)):
        t0 = time.perf_counter()
        sol = solve_steady_flow(grid, args.re, 1.0, lid_velocity=1.0, tol=1e-10)
        times.append(time.perf_counter() - t0)
    t_med = statistics.median(times)
    print(f"cavity {args.n}x{args.n}, Re = {args.re:g}")
    print(f"reference: OpenFOAM v1912 icoFoam ~{ICOFOAM_SECONDS:.0f} s to velocity residual 1e-8 "
          f"(quoted figure, OpenFOAM not installed here)")
    print(f"steady Newton: runs {', '.join(f'{t:.2f}' for t in times)} s; median {t_med:.2f} s; "
          f"{sol.iterations} Newton steps; final relative residual {sol.residual_history[-1]:.1e}")
    print(f"speed-up vs icoFoam reference: {ICOFOAM_SECONDS / t_med:.1f}x")
    re = int(round(args.re))
    if re in U:
        du = np.max(np.abs(sol.centreline_u(0.5, Y) - U[re]))
        dv = np.max(np.abs(sol.centreline_v(0.5, X) - V[re]))
        print(f"Ghia deviation: max |u - u_Ghia| = {du:.4f}, max |v - v_Ghia| = {dv:.4f} (lid speed 1)")
    if args.plot and re in U:
        plot_centrelines(args.plot, sol, re, U, V, X, Y, args.n)
    if not args.no_transient:
        t0 = time.perf_counter()
        tr = solve_transient_flow(grid, args.re, 1.0, dt=args.dt, t_end=1000.0, lid_velocity=1.0,
                                  steady_tol=1e-8)
        t_tr = time.perf_counter() - t0
        diff = np.max(np.abs(tr.final.u_faces - sol.u_faces))
        print(f"transient BDF2 (dt = {args.dt:g}, CFL ~ {args.dt * args.n:.0f}): {t_tr:.1f} s, {tr.steps} steps, "
              f"{tr.factorisations} LU factorisations, steady reached: {tr.steady} at t = {tr.times[-1]:.1f}; "
              f"max |u_transient - u_steady| = {diff:.1e}")
        print(f"transient / steady time: {t_tr / t_med:.1f}x; icoFoam reference / transient: "
              f"{ICOFOAM_SECONDS / t_tr:.1f}x")


def plot_centrelines(path, sol, re, U, V, X, Y, n):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ehdflow.io.atomic import atomic_path

    s = np.linspace(0, 1, 401)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.5))
    a.plot(sol.centreline_u(0.5, s), s, "-", label=f"ehdflow {n}x{n}")
    a.plot(U[re], Y, "o", mfc="none", label="Ghia et al. 1982")
    a.set(xlabel="u at x = 0.5", ylabel="y")
    a.legend()
    a.grid(alpha=0.3)
    b.plot(s, sol.centreline_v(0.5, s), "-", label=f"ehdflow {n}x{n}")
    b.plot(X, V[re], "o", mfc="none", label="Ghia et al. 1982")
    b.set(xlabel="x", ylabel="v at y = 0.5")
    b.legend()
    b.grid(alpha=0.3)
    fig.suptitle(f"Lid-driven cavity, Re = {re}: centreline velocities")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
