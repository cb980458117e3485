"""Benchmark: the Jacobian written into its fixed sparsity pattern against the sparse-product assembly.

In one process, on the shipped 1.2 mm pair grid (``cases/paper_pump_curve.toml``,
169 × 33 cells; ``--coarse``: h_min 0.05 mm, h_max 0.4 mm), two-way coupling
with inertia, at a state of a switch-on transient (the electric solve at
``--voltage-kV``, then ``--warm-steps`` BDF2 steps of transit time / 20 from
rest, so the velocities are those of a real run). Old and new are timed
alternately, ``--repeat`` times each, and the medians and ratios printed:

1. the flow block alone: ``MACSystem.jacobian`` (fixed pattern, numba and the
   NumPy reference kernel) against ``assembled_jacobian`` (12 sparse
   products, ``bmat``);
2. ``CoupledSystem.evaluate`` with the Jacobian, ``assembly="pattern"``
   against ``"products"`` (and without the Jacobian, for scale);
3. BDF2 steps (chord Newton on reused LU factors, as ``coupled.pair`` runs
   them): ``--steps`` steps from the warm state, each repeat on a fresh
   ``ReusedFactorisation`` holding the warm state's factors, so both paths do
   the same factorisations and solves and differ only in the assembly.

Both paths give the same Jacobian to round-off (printed: max |ΔJ| / max |J|).

    PYTHONPATH=. python benchmarks/bench_jacobian_pattern.py [--coarse] [--repeat 7] [--steps 5]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import statistics
import time

import numpy as np
from _pair_case import pair_case  # the benchmarks folder is on sys.path

from ehdflow.coupled.pair import CoupledPair
from ehdflow.numerics.solvers.bdf import bdf2
from ehdflow.numerics.solvers.sparse import ReusedFactorisation


class ProductsAssembly:
    """The coupled system with its Jacobian assembled by sparse products and ``bmat`` (the old path)."""

    def __init__(self, system):
        self._system = system

    def __getattr__(self, name):
        return getattr(self._system, name)

    def evaluate(self, x, voltage, jacobian=True):
        return self._system.evaluate(x, voltage, jacobian, assembly="products")


def alternate(fns: dict, repeat: int) -> dict:
    """{label: median wall time [s]} of each function, run in turn ``repeat`` times (one warm-up call each)."""
    for fn in fns.values():
        fn()
    times = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def relative_difference(A, B) -> float:
    return float(abs(A - B).max() / abs(B).max())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coarse", action="store_true", help="h_min 0.05 mm, h_max 0.4 mm instead of the shipped grid")
    ap.add_argument("--repeat", type=int, default=7, help="timed repeats of each path (medians reported)")
    ap.add_argument("--voltage-kV", type=float, default=2.0)
    ap.add_argument("--warm-steps", type=int, default=4, help="BDF2 steps from rest to the timed state")
    ap.add_argument("--steps", type=int, default=5, help="BDF2 steps per timed repeat")
    a = ap.parse_args(argv)
    case, problem, model = pair_case(a.coarse)
    V = a.voltage_kV * 1e3
    pair = CoupledPair(problem, case, model, solver="superlu", stability=False, average=False)
    sysm = pair.system_at(V)
    sysm.set_closure("gradient", 0.0)
    x0 = sysm.pack(model.solve(problem, case, V).state["x"])
    dt = sysm.time_scale(V) / 20
    lin = ReusedFactorisation("superlu")
    x, x_prev, _ = bdf2(sysm, V, x0, dt, a.warm_steps, lambda y: 0.0, linear=lin)
    factors = lin.lu
    fl, xf = sysm.flow, x[sysm.sl_f]
    print(f"grid {problem.grid.shape}, {sysm.n} unknowns ({fl.n_unknowns} flow), {a.voltage_kV:g} kV, two-way "
          f"with inertia, state after {a.warm_steps} BDF2 steps of {dt:.3g} s from rest, max |u| "
          f"{np.max(np.abs(xf[:fl.n_u + fl.n_v])):.3g} m/s; medians of {a.repeat}")

    # 1. the flow block
    Jp, Jo = fl.jacobian(xf, sysm.rho, sysm.mu), fl.assembled_jacobian(xf, sysm.rho, sysm.mu)
    pattern = fl.jacobian_pattern(sysm.rho)
    numpy_flow = type(fl)(fl.grid, fl.solid, backend="numpy")
    t = alternate({"products": lambda: fl.assembled_jacobian(xf, sysm.rho, sysm.mu),
                   "pattern": lambda: fl.jacobian(xf, sysm.rho, sysm.mu),
                   "pattern, NumPy kernel": lambda: numpy_flow.jacobian(xf, sysm.rho, sysm.mu)}, a.repeat)
    print(f"flow Jacobian ({Jp.nnz} entries, {pattern.target.size} contributions): products + bmat "
          f"{t['products'] * 1e3:.2f} ms, fixed pattern {t['pattern'] * 1e3:.2f} ms (NumPy kernel "
          f"{t['pattern, NumPy kernel'] * 1e3:.2f} ms); ratio {t['products'] / t['pattern']:.1f}; "
          f"max |ΔJ|/max |J| {relative_difference(Jp, Jo):.1e}")

    # 2. the coupled evaluation
    _, Jp = sysm.evaluate(x, V)
    _, Jo = sysm.evaluate(x, V, assembly="products")
    t = alternate({"products": lambda: sysm.evaluate(x, V, assembly="products"),
                   "pattern": lambda: sysm.evaluate(x, V),
                   "residual": lambda: sysm.evaluate(x, V, jacobian=False)}, a.repeat)
    print(f"coupled evaluate with the Jacobian ({Jp.nnz} entries): products + bmat {t['products'] * 1e3:.2f} ms, "
          f"fixed pattern {t['pattern'] * 1e3:.2f} ms, ratio {t['products'] / t['pattern']:.2f} (residual alone "
          f"{t['residual'] * 1e3:.2f} ms); max |ΔJ|/max |J| {relative_difference(Jp, Jo):.1e}")

    # 3. BDF2 steps on the warm state's factors
    runs = {}

    def steps(system, label):
        lin = ReusedFactorisation("superlu")
        lin.lu = factors
        _, _, hist = bdf2(system, V, x, dt, a.steps, lambda y: 0.0, x_prev=x_prev, linear=lin)
        runs[label] = (sum(hist.iterations), lin.factorisations, lin.krylov_iterations)

    old = ProductsAssembly(sysm)
    t = alternate({"products": lambda: steps(old, "products"), "pattern": lambda: steps(sysm, "pattern")}, a.repeat)
    per = {k: v / a.steps for k, v in t.items()}
    print(f"BDF2 step: products + bmat {per['products'] * 1e3:.1f} ms, fixed pattern {per['pattern'] * 1e3:.1f} ms, "
          f"ratio {per['products'] / per['pattern']:.2f}")
    for label, (its, fact, kry) in runs.items():
        print(f"  {label}: {a.steps} steps, {its} Newton iterations, {fact} factorisations, {kry} GMRES iterations")


if __name__ == "__main__":
    main()
