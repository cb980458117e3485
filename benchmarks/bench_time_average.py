"""Time average of an unsteady pump state: the adaptive BDF2 protocol against the constant-step one.

Runs in one process, side by side, on the shipped 1.2 mm pair grid (``--coarse``:
h_min 0.05 mm, h_max 0.4 mm): the blocked state at ``--voltage-kV`` (default 2 kV,
where it has a growing oscillatory mode) is continued up from rest, its leading
eigenvalues found, and then time-averaged from that state plus its unstable
eigenvector twice:

- ``adaptive``: what the pump curve does (``CoupledPair._average``): variable-step
  BDF2, the step from the local error and at most period/``STEPS_PER_PERIOD``;
- ``constant``: the previous protocol, a constant step min(period/25, t_transit/4).

Both use the same windows (2 periods or 4 transit times), burn-in and stopping
rule; the script prints each one's wall time, steps, factorisations, mean, RMS
and 95 % interval, and the ratios.

    python benchmarks/bench_time_average.py [--coarse] [--voltage-kV 2] [--repeat 1]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import statistics
import time

import numpy as np
from _pair_case import pair_case  # the benchmarks folder is on sys.path

from ehdflow.coupled.pair import STABILITY_SHIFTS, STEPS_PER_PERIOD, CoupledPair
from ehdflow.numerics.solvers.bdf import time_average
from ehdflow.numerics.solvers.eigen import leading_eigenvalues


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coarse", action="store_true", help="h_min 0.05 mm, h_max 0.4 mm instead of the shipped grid")
    ap.add_argument("--voltage-kV", type=float, default=2.0)
    ap.add_argument("--repeat", type=int, default=1, help="runs of each protocol (medians are printed)")
    a = ap.parse_args(argv)
    case, problem, model = pair_case(a.coarse)
    V = a.voltage_kV * 1e3
    pair = CoupledPair(problem, case, model, solver="superlu")
    t0 = time.perf_counter()
    x, _ = pair.steady("blocked", V)
    t_steady = time.perf_counter() - t0
    sysm = pair.system
    sysm.set_closure(*pair.closure("blocked", V))
    tt = sysm.charge.transit_time(V)
    _, J = sysm.evaluate(x, V)
    st = leading_eigenvalues(J, sysm.mass(), shifts=tuple(s / tt for s in STABILITY_SHIFTS), solver="superlu",
                             row_scale=1.0 / sysm.scales(V), col_scale=sysm.unknown_scales(V, x))
    print(f"{problem.grid.nx}×{problem.grid.ny} grid, {sysm.n} unknowns; blocked {a.voltage_kV:g} kV reached in "
          f"{t_steady:.1f} s; leading eigenvalue {st.eigenvalues[0]:.4g} s⁻¹ ({st.frequency_Hz:.3g} Hz)")
    if not st.growth_rate > 0 or st.frequency_Hz <= 0:
        print("this state is stable or not oscillatory here: pick another --voltage-kV")
        return
    period = 1.0 / st.frequency_Hz
    window = max(2.0 * period, 4.0 * tt)
    dt = min(period / 25.0, tt / 4.0)
    v = np.real(st.vector)
    x0 = x + 1e-2 * v / np.max(np.abs(v / sysm.unknown_scales(V, x)))
    x0[sysm.charge.n:sysm.ne] = np.maximum(x0[sysm.charge.n:sysm.ne], 0.0)
    obs = pair.observe("blocked")
    protocols = {"adaptive": {"dt_max": period / STEPS_PER_PERIOD},
                 "constant": {"dt_max": dt, "rtol_time": np.inf}}
    rows = {}
    for name, kw in protocols.items():
        times, avg = [], None
        for _ in range(a.repeat):
            t1 = time.perf_counter()
            avg, _, _ = time_average(sysm, V, x0, obs, dt, window, solver="superlu", **kw)
            times.append(time.perf_counter() - t1)
        rows[name] = (statistics.median(times), avg)
        print(f"{name:>9}: {rows[name][0]:7.1f} s  {avg.steps:4d} steps  {avg.factorisations:3d} LU  "
              f"Δp₀ = {avg.mean:.6g} ± {avg.ci95:.2g} Pa  RMS {avg.rms:.4g} Pa  window {avg.t_start:.3g}–"
              f"{avg.t_end:.3g} s  converged {avg.converged}")
    (ta, aa), (tc, ac) = rows["adaptive"], rows["constant"]
    print(f"ratio constant/adaptive: time {tc / ta:.2f}, steps {ac.steps / aa.steps:.2f}; "
          f"mean differs by {abs(aa.mean - ac.mean) / abs(ac.mean):.1e} (relative), RMS by "
          f"{(aa.rms - ac.rms) / ac.rms:+.1%}")


if __name__ == "__main__":
    main()
