"""Cost of a voltage's Δp(Q) characteristic against its free and blocked points (two-way, inertial).

Both runs continue from the same states one voltage step lower (``--from-kV``)
and solve the voltage ``--voltage-kV`` with the stability check on, as the
pump-curve job does:

- free and blocked only, each continued in voltage from its own last state
  (the cost of a curve without a characteristic);
- the characteristic of ``--points`` states (default 10: free, 8 prescribed
  flows, blocked), each prescribed-flow and the blocked state continued in Q
  from its neighbour at the same voltage (``coupled.pair``).

Prints the medians and their ratio (target: ≤ 4 for 8 loads).

    python benchmarks/bench_characteristic.py [--shipped] [--voltage-kV 2] [--from-kV 1] [--points 10] [--repeat 3]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import copy
import statistics
import time

from _pair_case import pair_case  # the benchmarks folder is on sys.path

from ehdflow.coupled.pair import CoupledPair


def _fresh(problem, case, model, memory, dv, q0, branches=None):
    pair = CoupledPair(problem, case, model, solver="superlu", stability=True, average=True)
    keep = memory if branches is None else {b: memory[b] for b in branches}
    pair.memory = copy.deepcopy(keep)
    pair._dv, pair._q0 = dict(dv), q0
    return pair


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shipped", action="store_true", help="the shipped grid instead of h_min 0.05 / h_max 0.4 mm")
    ap.add_argument("--voltage-kV", type=float, default=2.0)
    ap.add_argument("--from-kV", type=float, default=1.0)
    ap.add_argument("--points", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    case, problem, model = pair_case(not a.shipped, [f"pump.characteristic_points={a.points}"])
    V0, V = a.from_kV * 1e3, a.voltage_kV * 1e3
    base = CoupledPair(problem, case, model, solver="superlu", stability=False, average=False)
    for branch in base.branches:                      # every state at the lower voltage, continued in Q
        base.steady(branch, V0)
        if branch == "free":
            base._q0 = base.system.flow_rate(base.memory["free"][-1][1])
    memory, dv, q0 = base.memory, base.__dict__.get("_dv", {}), base._q0
    print(f"grid {problem.grid.shape}, {a.from_kV:g} → {a.voltage_kV:g} kV, {a.points} states, "
          f"repeat {a.repeat} (medians)")

    def two_points():
        pair = _fresh(problem, case, model, memory, dv, q0, ("free", "blocked"))
        return {b: pair.solve_state(b, V) for b in ("free", "blocked")}

    def characteristic():
        pair = _fresh(problem, case, model, memory, dv, q0)
        return pair.point(V)

    times = {}
    for label, fn in (("free and blocked", two_points), ("characteristic", characteristic)):
        ts, out = [], None
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            out = fn()
            ts.append(time.perf_counter() - t0)
        times[label] = statistics.median(ts)
        states = ", ".join(f"{b} {s.flow_state}" for b, s in out.items())
        print(f"{label}: {times[label]:.2f} s ({states})")
    ratio = times["characteristic"] / times["free and blocked"]
    print(f"ratio characteristic ({a.points - 2} loads) / free and blocked: {ratio:.2f} (target ≤ 4)")


if __name__ == "__main__":
    main()
