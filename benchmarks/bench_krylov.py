"""GMRES on reused LU factors: ehdflow's flexible GMRES against ``scipy.sparse.linalg.gmres``.

Every Newton and BDF2 linear system of the coupled solver is solved by GMRES
preconditioned with the LU factors of an earlier Jacobian
(``numerics.solvers.sparse.ReusedFactorisation``), and a solve with those factors is
the unit of cost. ``scipy.sparse.linalg.gmres`` applies the preconditioner to
b and to the initial residual in every call besides once per iteration;
``numerics.solvers.sparse.fgmres`` (right-preconditioned, the preconditioned directions
kept) applies it once per iteration only.

Runs in one process, side by side, on the shipped 1.2 mm pair grid (``--coarse``:
h_min 0.05 mm, h_max 0.4 mm): the blocked state at ``--voltage-kV`` (default 2 kV,
where it has a growing oscillatory mode) plus 1 % of that mode, integrated by the
pump curve's adaptive BDF2 for ``--periods`` periods, once with each GMRES (the
baseline: the same reused factors and the same acceptance test, scipy's GMRES). Prints
the medians of wall time, LU solves (factorisations, GMRES iterations), the
ratio, and how far the two end states differ.

    python benchmarks/bench_krylov.py [--coarse] [--voltage-kV 2] [--periods 2] [--repeat 3]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import statistics
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from _pair_case import pair_case  # the benchmarks folder is on sys.path

from ehdflow.coupled.pair import STABILITY_SHIFTS, STEPS_PER_PERIOD, CoupledPair
from ehdflow.numerics.solvers import sparse as linear
from ehdflow.numerics.solvers.bdf import AdaptiveBDF2, TimeHistory
from ehdflow.numerics.solvers.eigen import leading_eigenvalues


def scipy_krylov(self, A, b, rtol):
    """The baseline: ``ReusedFactorisation._krylov`` on scipy's GMRES, as it was before ``fgmres``."""
    f = self.lu
    r, c = f.r, f.c
    bs = r * b
    bnorm = float(np.max(np.abs(bs)))
    if bnorm == 0.0:
        return np.zeros_like(b)
    A = sp.csr_matrix(A)
    n = b.size
    op = spla.LinearOperator((n, n), matvec=lambda y: r * (A @ (c * y)), dtype=float)
    pre = spla.LinearOperator((n, n), matvec=f.lu.solve, dtype=float)
    count = [0]

    def cb(_):
        count[0] += 1

    y, _ = spla.gmres(op, bs, x0=f.lu.solve(bs), rtol=rtol * 0.5, atol=0.0, restart=self.max_krylov,
                      maxiter=1, M=pre, callback=cb, callback_type="pr_norm")
    self.krylov_iterations += count[0]
    res = float(np.max(np.abs(op.matvec(y) - bs)))
    return c * y if np.isfinite(res) and res <= rtol * bnorm else None


class _CountingLU:
    """An LU whose ``solve`` calls are counted (the unit of cost)."""

    def __init__(self, lu, counter):
        self.lu, self.counter = lu, counter

    def solve(self, b):
        self.counter[0] += 1
        return self.lu.solve(b)


def run(sysm, V, x0, dt_max, t_end, krylov):
    original_krylov, original_init = linear.ReusedFactorisation._krylov, linear._Equilibrated.__init__
    counter = [0]

    def counted_init(self, *args, **kw):
        original_init(self, *args, **kw)
        self.lu = _CountingLU(self.lu, counter)

    linear.ReusedFactorisation._krylov = krylov or original_krylov
    linear._Equilibrated.__init__ = counted_init
    try:
        stepper = AdaptiveBDF2(sysm, V, x0, dt_max / 2, dt_max, solver="superlu")
        hist = TimeHistory()
        t0 = time.perf_counter()
        stepper.advance(t_end, lambda y: 0.0, hist)
        return time.perf_counter() - t0, stepper, len(hist.times), counter[0]
    finally:
        linear.ReusedFactorisation._krylov, linear._Equilibrated.__init__ = original_krylov, original_init


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coarse", action="store_true", help="h_min 0.05 mm, h_max 0.4 mm instead of the shipped grid")
    ap.add_argument("--voltage-kV", type=float, default=2.0)
    ap.add_argument("--periods", type=float, default=2.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    case, problem, model = pair_case(a.coarse)
    V = a.voltage_kV * 1e3
    pair = CoupledPair(problem, case, model, solver="superlu")
    x, _ = pair.steady("blocked", V)
    sysm = pair.system
    sysm.set_closure(*pair.closure("blocked", V))
    tt = sysm.charge.transit_time(V)
    _, J = sysm.evaluate(x, V)
    st = leading_eigenvalues(J, sysm.mass(), shifts=tuple(s / tt for s in STABILITY_SHIFTS),
                             row_scale=1.0 / sysm.scales(V), col_scale=sysm.unknown_scales(V, x))
    lead = st.eigenvalues[0]
    oscillates = abs(lead.imag) > 1e-6 * abs(lead)
    freq = st.frequency_Hz if oscillates else 1.0 / (4.0 * tt)   # a real mode: 'periods' of 4 transit times
    v = np.real(st.vector)
    x0 = x + 1e-2 * v / np.max(np.abs(v / sysm.unknown_scales(V, x)))
    x0[sysm.charge.n:sysm.ne] = np.maximum(x0[sysm.charge.n:sysm.ne], 0.0)
    dt_max, t_end = 1.0 / (STEPS_PER_PERIOD * freq), a.periods / freq
    print(f"{problem.grid.nx}×{problem.grid.ny} grid, {sysm.n} unknowns; blocked {a.voltage_kV:g} kV, leading "
          f"eigenvalue {st.eigenvalues[0]:.4g} s⁻¹; BDF2 over {a.periods:g} periods ({t_end:.3g} s), "
          f"repeat {a.repeat} (medians)")
    rows = {}
    for _ in range(a.repeat):                    # alternate, so that a change of load hits both alike
        for name, krylov in (("fgmres", None), ("scipy gmres", scipy_krylov)):
            rows.setdefault(name, []).append(run(sysm, V, x0, dt_max, t_end, krylov))
    out = {}
    for name, rs in rows.items():
        t = statistics.median(r[0] for r in rs)
        _, stepper, steps, solves = rs[-1]
        out[name] = (t, stepper.x, solves)
        print(f"{name:>12}: {t:7.2f} s  {steps} steps  {solves} LU solves  {stepper.lin.factorisations} "
              f"factorisations  {stepper.lin.krylov_iterations} GMRES iterations  {stepper.rejected} rejected")
    (tf, xf, sf), (ts, xs, ss) = out["fgmres"], out["scipy gmres"]
    diff = float(np.max(np.abs(xf - xs) / sysm.unknown_scales(V, xs)))
    print(f"ratio scipy gmres / fgmres: time {ts / tf:.2f}, LU solves {ss / sf:.2f}; end states differ by "
          f"{diff:.1e} of the unknown scales (the local error target is 1e-3)")


if __name__ == "__main__":
    main()
