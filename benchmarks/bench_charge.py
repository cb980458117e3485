"""Benchmark: unipolar injection on the shipped electrode-pair grid (a script, not a test).

Prints the wall time of one steady cold solve at 10 kV, of an 11-voltage sweep
1-11 kV with voltage continuation, of the same sweep from cold starts, and the
ratio continuation / cold (medians over repeats). Targets: solve <= 5 s,
continuation sweep <= 30 s.

    PYTHONPATH=. python benchmarks/bench_charge.py [--repeats 3] [--case cases/paper_pump_injection.toml]
"""

from __future__ import annotations

from ehdflow.threads import limit_threads

limit_threads()  # ehdflow first, before NumPy loads: one BLAS/OpenMP thread (ehdflow.threads)

import argparse
import statistics
import time
from pathlib import Path

from ehdflow.config.case import load_case
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model

ROOT = Path(__file__).resolve().parents[1]


def sweep(model, problem, case, voltages, continuation: bool):
    state, iters = None, []
    t0 = time.perf_counter()
    for V in voltages:
        r = model.solve(problem, case, V, state=state if continuation else None)
        state = r.state
        iters.append(r.diagnostics["newton_iterations"])
    return time.perf_counter() - t0, iters


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "cases/paper_pump_injection.toml"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plot", action="store_true", help="also write docs/img/charge_plates_convergence.png")
    args = ap.parse_args(argv)
    case = load_case(args.case)
    problem = build_problem(case)
    model = get_model(case.electric.model)
    model.solve(problem, case, 1e3)                      # JIT warm-up and system build
    voltages = [1e3 * k for k in range(1, 12)]
    single, warm, cold = [], [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        r = model.solve(problem, case, 10e3)
        single.append(time.perf_counter() - t0)
        tw, iw = sweep(model, problem, case, voltages, True)
        tc, ic = sweep(model, problem, case, voltages, False)
        warm.append(tw)
        cold.append(tc)
    nx, ny = problem.grid.shape
    print(f"case {args.case}: model {case.electric.model}, grid {nx} x {ny} = {nx * ny} cells")
    print(f"steady solve at 10 kV (cold start): {statistics.median(single):.3f} s "
          f"({r.diagnostics['newton_iterations']} Newton iterations)  [target <= 5 s]")
    print(f"11-voltage sweep 1-11 kV with continuation: {statistics.median(warm):.3f} s, "
          f"Newton iterations {iw}  [target <= 30 s]")
    print(f"11-voltage sweep from cold starts:          {statistics.median(cold):.3f} s, Newton iterations {ic}")
    print(f"continuation / cold: {statistics.median(warm) / statistics.median(cold):.3f}")
    print(f"electric pressure rise of one pair at 10 kV: {r.scalars['electric_pressure_rise_Pa']:.4g} Pa")
    if args.plot:
        convergence_plot(ROOT / "docs/img/charge_plates_convergence.png")


def convergence_plot(path, grids=(100, 200, 400, 800, 1600, 3200)):
    """Errors of the space-charge-limited plate solution against 1/N, with fitted orders (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from scipy.constants import epsilon_0

    from ehdflow.config.case import case_from_dict
    from ehdflow.verification.exact import PlateInjection
    from ehdflow.verification.plates import plate_problem

    C, d, V = 1e4, 1e-3, 1000.0
    case = case_from_dict({"charge": {"diffusion": False, "injection_strength_C": C},
                           "solver": {"max_nonlinear": 200}})
    ex = PlateInjection(C, d, V, case.liquid.permittivity_rel * epsilon_0, case.liquid.mobility_m2_Vs)
    m = get_model("unipolar_injection")
    errs = {"current density J": [], "pressure rise": [], "max |phi - exact| / V": []}
    for n in grids:
        p = plate_problem(n, d)
        r = m.solve(p, case, V)
        w = p.grid.length
        errs["current density J"].append(abs(r.currents["collector"] / w / ex.current_density - 1))
        errs["pressure rise"].append(abs(r.scalars["force_y_N_m"] / w / ex.pressure_rise - 1))
        errs["max |phi - exact| / V"].append(float(np.max(np.abs(r.phi - ex.potential(p.grid.yc)))) / V)
    h = 1.0 / np.array(grids)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for label, e in errs.items():
        order = np.polyfit(np.log(h[-4:]), np.log(e[-4:]), 1)[0]
        ax.loglog(h, e, "o-", label=f"{label} (order {order:.2f})")
        print(f"plates SCL {label}: " + ", ".join(f"{x:.3e}" for x in e) + f"; order (last 4) {order:.2f}")
    ax.loglog(h, 0.5 * h / h[0] * errs["current density J"][0], "k:", label="first order")
    ax.axhline(5e-3, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("h / d")
    ax.set_ylabel("relative error")
    ax.set_title("SCL unipolar injection between plates (C = 1e4, D = 0)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
