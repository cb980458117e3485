"""SuperLU against PARDISO (analysis reused) on the coupled pair's Jacobians, side by side in one process.

On the shipped 1.2 mm pair grid (``--coarse``: h_min 0.05 mm, h_max 0.4 mm), two-way with inertia, at
``--voltage-kV``; medians of ``--repeat`` runs and ratios SuperLU / PARDISO:

- one factorisation of the equilibrated Jacobian: SuperLU (COLAMD), PARDISO from scratch (analysis and
  numeric factorisation), PARDISO with the pattern's analysis reused (numeric factorisation only);
- one solve (PARDISO: its answer refined to a relative residual of 1e-13) and the residuals reached;
- a steady continuation point (free branch, 0.9 V → V, the Newton path of a pump curve);
- BDF2 steps (dt = transit time / 20) after four warm steps from the one-way state at V, each path on its
  own factors of the warm state: the Jacobian by sparse products + SuperLU (the path before the fixed
  pattern), fixed pattern + SuperLU, fixed pattern + PARDISO; run in turn, medians.

The pool of analysed PARDISO handles lives across the repeats, as it does across a pump curve's points.

Needs ``pypardiso`` (``pip install ehdflow[pardiso]``).

    python benchmarks/bench_pardiso.py [--coarse] [--repeat 3] [--voltage-kV 1] [--steps 10]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import sys

import numpy as np
import scipy.sparse as sp
from _pair_case import median_time as _median  # the benchmarks folder is on sys.path
from _pair_case import pair_case
from bench_jacobian_pattern import ProductsAssembly, alternate

from ehdflow.coupled.pair import CoupledPair
from ehdflow.numerics.solvers import sparse
from ehdflow.numerics.solvers.bdf import bdf2
from ehdflow.numerics.solvers.sparse import ReusedFactorisation


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coarse", action="store_true", help="h_min 0.05 mm, h_max 0.4 mm instead of the shipped grid")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--voltage-kV", type=float, default=1.0)
    ap.add_argument("--steps", type=int, default=10, help="BDF2 steps per timed repeat")
    a = ap.parse_args(argv)
    if not sparse.pardiso_available():
        print("pypardiso is not installed (pip install ehdflow[pardiso]): nothing to compare")
        return 1
    case, problem, model = pair_case(a.coarse)
    V = a.voltage_kV * 1e3
    print(f"grid {problem.grid.shape}, {a.voltage_kV:g} kV, two-way with inertia, repeat {a.repeat} (medians)")

    pair = CoupledPair(problem, case, model, solver="superlu", stability=False, average=False)
    pair.steady("free", 0.9 * V)
    memory = {b: list(m) for b, m in pair.memory.items()}
    sysm = pair.system
    x = memory["free"][-1][1]
    _, J = sysm.evaluate(x, 0.9 * V)
    r, c = 1.0 / sysm.scales(0.9 * V), sysm.unknown_scales(0.9 * V, x)
    As = (sp.diags(r) @ J @ sp.diags(c)).tocsc()
    b = np.random.default_rng(0).standard_normal(As.shape[0])
    print(f"Jacobian: {As.shape[0]} unknowns, {As.nnz} entries")

    t_slu, f_slu = _median(lambda: sparse.lu(As), a.repeat)

    def scratch():
        sparse._PARDISO_POOL.clear()          # no analysis to reuse
        return sparse.PardisoLU(As)

    sparse.PardisoLU(As)                       # load MKL outside the timings
    t_scratch, _ = _median(scratch, a.repeat)
    keep = sparse.PardisoLU(As)
    del keep                                   # its handle, analysed for the pattern, is free again

    def reused():
        f = sparse.PardisoLU(As)
        return f

    t_reuse, f_par = _median(reused, a.repeat)
    print(f"factorisation: SuperLU {t_slu:.3f} s, PARDISO from scratch {t_scratch:.3f} s "
          f"(ratio {t_slu / t_scratch:.2f}), PARDISO analysis reused {t_reuse:.3f} s (ratio {t_slu / t_reuse:.2f})")
    ts_slu, y_slu = _median(lambda: f_slu.solve(b), 5 * a.repeat)
    ts_par, y_par = _median(lambda: f_par.solve(b), 5 * a.repeat)
    res = lambda y: np.max(np.abs(As @ y - b)) / np.max(np.abs(b))  # noqa: E731
    print(f"solve: SuperLU {ts_slu * 1e3:.1f} ms (residual {res(y_slu):.1e}), PARDISO refined "
          f"{ts_par * 1e3:.1f} ms (residual {res(y_par):.1e}, fallbacks {sparse.PARDISO_STATS['fallbacks']}); "
          f"ratio {ts_slu / ts_par:.2f}")

    def steady_point(solver):
        pair.memory = {k: list(m) for k, m in memory.items()}
        pair._dv, pair._tangents = {}, {}
        pair.solver = solver
        lin = pair._linear["free"] = ReusedFactorisation(solver)
        xs, info = pair.steady("free", V)
        return xs, info, lin

    out = {}
    for solver in ("superlu", "pardiso"):
        t, (xs, info, lin) = _median(lambda s=solver: steady_point(s), a.repeat)
        out[solver] = (t, xs)
        print(f"steady continuation point 0.9 → 1 V ({solver}): {t:.2f} s, {info.iterations} Newton steps, "
              f"{lin.factorisations} factorisations ({lin.factor_time:.2f} s), {lin.krylov_iterations} GMRES")
    dx = np.max(np.abs(out["pardiso"][1] - out["superlu"][1]) / c) / np.max(np.abs(out["superlu"][1]) / c)
    print(f"ratio steady point SuperLU / PARDISO: {out['superlu'][0] / out['pardiso'][0]:.2f} "
          f"(states differ by {dx:.1e} of their largest scaled unknown)")

    # BDF2 steps: warm steps from the one-way state at V, then timed steps from there on each path's own
    # factors of the warm state (a time average factorises about once in 25 steps)
    sysm = pair.system_at(V)
    sysm.set_closure("gradient", 0.0)
    x0 = sysm.pack(model.solve(problem, case, V).state["x"])
    dt = sysm.time_scale(V) / 20
    warm = {}
    for solver in ("superlu", "pardiso"):
        lin = ReusedFactorisation(solver)
        xw, xw_prev, _ = bdf2(sysm, V, x0, dt, 4, lambda y: 0.0, linear=lin)
        warm[solver] = (xw, xw_prev, lin.lu)
    runs = {}

    def steps(system, solver, label):
        xw, xw_prev, factors = warm[solver]
        lin = ReusedFactorisation(solver)
        lin.lu = factors
        _, _, hist = bdf2(system, V, xw, dt, a.steps, lambda y: 0.0, x_prev=xw_prev, linear=lin)
        runs[label] = (sum(hist.iterations), lin.factorisations, lin.krylov_iterations)

    paths = {"products + SuperLU": (ProductsAssembly(sysm), "superlu"), "pattern + SuperLU": (sysm, "superlu"),
             "pattern + PARDISO": (sysm, "pardiso")}
    t = alternate({k: (lambda v=v, k=k: steps(v[0], v[1], k)) for k, v in paths.items()}, a.repeat)
    per = {k: v / a.steps for k, v in t.items()}
    print("BDF2 step (after 4 warm steps from the one-way state): " + ", ".join(
        f"{k} {v * 1e3:.0f} ms" for k, v in per.items()))
    for label, (its, fact, kry) in runs.items():
        print(f"  {label}: {a.steps} steps, {its} Newton iterations, {fact} factorisations, {kry} GMRES iterations")
    print(f"ratio BDF2 step: pattern + SuperLU / pattern + PARDISO "
          f"{per['pattern + SuperLU'] / per['pattern + PARDISO']:.2f}; products + SuperLU (the path before the fixed "
          f"pattern) / pattern + PARDISO {per['products + SuperLU'] / per['pattern + PARDISO']:.2f}")
    st = sparse.PARDISO_STATS
    print(f"PARDISO: {st['analyses']} analyses, {st['reused_analyses']} reused, {st['fallbacks']} answers handed "
          f"to SuperLU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
