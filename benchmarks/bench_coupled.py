"""Coupled (two-way, inertial) pump point: the monolithic Newton solve against the Picard path.

Runs in one process, side by side, on the shipped 1.2 mm pair grid (``--coarse``:
h_min 0.05 mm, h_max 0.4 mm) and prints medians and ratios:

- a steady coupled state from a continuation start (the state at 0.9 V and
  its LU factors): GMRES on the reused factors against a new LU every step,
  with Newton steps, factorisations and GMRES iterations;
- the curve's next voltage (V → V + ``--step-kV``) on the free branch;
- the Picard path (alternating charge and flow solves, relaxation 0.5) at the
  same settings, which on HFE-7300 usually does not converge: its time to
  ``flow.max_coupling`` iterations is reported with its last change;
- one sparse factorisation of the monolithic Jacobian: SuperLU (COLAMD)
  against PARDISO when ``pypardiso`` is installed;
- one BDF2 step (chord Newton) and one stability check (shift-invert Arnoldi).

    python benchmarks/bench_coupled.py [--coarse] [--repeat 3] [--voltage-kV 1]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse

import numpy as np
from _pair_case import median_time as _median  # the benchmarks folder is on sys.path
from _pair_case import pair_case

from ehdflow.coupled.pair import CoupledPair
from ehdflow.errors import ConvergenceError
from ehdflow.numerics.solvers.bdf import bdf2
from ehdflow.numerics.solvers.eigen import leading_eigenvalues
from ehdflow.numerics.solvers.sparse import ReusedFactorisation, factorize, pardiso_available
from ehdflow.pump.pair import pair_pump_point


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coarse", action="store_true", help="h_min 0.05 mm, h_max 0.4 mm instead of the shipped grid")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--voltage-kV", type=float, default=1.0)
    ap.add_argument("--picard-iterations", type=int, default=20)
    ap.add_argument("--step-kV", type=float, default=1.0, help="voltage step of the 'next voltage' timing")
    a = ap.parse_args(argv)
    case, problem, model = pair_case(a.coarse)
    V = a.voltage_kV * 1e3
    print(f"grid {problem.grid.shape}, {a.voltage_kV:g} kV, two-way with inertia, repeat {a.repeat} (medians)")

    pair = CoupledPair(problem, case, model, solver="superlu", stability=False, average=False)
    for branch in ("free", "blocked"):
        pair.steady(branch, 0.9 * V)
    memory = {b: list(m) for b, m in pair.memory.items()}
    factors = pair.linear("free").lu          # the LU of the last Newton step at 0.9 V

    def steady_point(max_krylov):
        pair.memory = {b: list(m) for b, m in memory.items()}
        pair._dv, pair._tangents = {}, {}          # no step or tangent carried over from a repeat
        lin = pair._linear["free"] = ReusedFactorisation("superlu", max_krylov=max_krylov)
        lin.lu = factors
        x, info = pair.steady("free", V)
        return info, lin

    results = {}
    for label, mk in (("GMRES on reused LU factors", ReusedFactorisation().max_krylov), ("a new LU every step", 0)):
        t, (info, lin) = _median(lambda mk=mk: steady_point(mk), a.repeat)
        results[label] = t
        print(f"monolithic steady free state from a 0.9 V start, {label}: {t:.2f} s, {info.iterations} Newton "
              f"steps, {lin.factorisations} factorisations ({lin.factor_time:.2f} s), "
              f"{lin.krylov_iterations} GMRES iterations")
    t_newton = results["GMRES on reused LU factors"]
    print(f"ratio new-LU-every-step / reused factors: {results['a new LU every step'] / t_newton:.2f}")

    def next_voltage():
        pair.memory = {b: list(m) for b, m in memory.items()}
        pair._dv, pair._tangents = {}, {}
        pair._linear["free"] = ReusedFactorisation("superlu")
        pair.steady("free", V)
        return pair.steady("free", V + a.step_kV * 1e3)

    t_next, (_, info) = _median(next_voltage, a.repeat)
    print(f"the curve's next voltage, {a.voltage_kV:g} → {a.voltage_kV + a.step_kV:g} kV on the free branch "
          f"(adaptive sub-steps, the 0.9 V → V step included): {t_next:.2f} s")

    cp = pair_case(a.coarse, ["flow.coupling='picard'", f"flow.max_coupling={a.picard_iterations}"])[0]

    def picard():
        try:
            pt = pair_pump_point(problem, cp, V, model)
            return pt.coupling_history[-1], True
        except ConvergenceError as exc:
            return exc.history[-1], False

    t_picard, (change, ok) = _median(picard, 1)
    print(f"Picard point (free + blocked): {t_picard:.2f} s, {'converged' if ok else 'NOT converged'}, "
          f"last relative change {change:.2e}")
    print(f"ratio Picard / monolithic steady state: {t_picard / t_newton:.1f}")

    sysm = pair.system
    sysm.set_closure("gradient", 0.0)
    x = pair.memory["free"][-1][1]
    _, J = sysm.evaluate(x, V)
    t_slu, _ = _median(lambda: factorize(J, "superlu"), a.repeat)
    line = f"factorisation ({sysm.n} unknowns): SuperLU {t_slu:.3f} s"
    if pardiso_available():
        t_par, _ = _median(lambda: factorize(J, "pardiso"), a.repeat)
        line += f", PARDISO {t_par:.3f} s (ratio {t_slu / t_par:.2f})"
    print(line)
    tt = sysm.charge.transit_time(V)
    t_bdf, _ = _median(lambda: bdf2(sysm, V, x, tt / 20, 5, lambda y: 0.0, solver="superlu"), 1)
    print(f"BDF2: {t_bdf / 5:.3f} s per step (dt = transit time / 20)")
    t_eig, st = _median(lambda: leading_eigenvalues(J, sysm.mass()), 1)
    print(f"stability check: {t_eig:.2f} s, leading eigenvalue {np.round(st.eigenvalues[0], 3)} 1/s")


if __name__ == "__main__":
    main()
