"""The charge grid refined at a frozen two-way velocity (docs/grid_convergence.md, "Splitting the error").

    python docs/scripts/frozen_flow_study.py base --voltage-kV 1 --branch blocked     # the coupled state, cached
    python docs/scripts/frozen_flow_study.py point --voltage-kV 1 --branch blocked \\
        --injection-um 1 --band-um 1.5 [--band-y-um 120] [--scheme tvd] [--refine 1]

``base`` solves the steady two-way state of ``cases/paper_pump_curve.toml`` on its shipped grid (no
stability check) and stores its stream function in ``docs/img/frozen_flow/base_<branch>_<mV>.npz``;
``point`` re-solves the charge on the graded grid given (the injection layer's first cell, the plume-edge
band's cell height at its centre height, then ``refine`` nested halvings) in that velocity and prints
Δp₀ (blocked) or Q₀ (free) per pair, appending the row to ``docs/img/frozen_flow/points.jsonl``.
Each point takes minutes (the one-way flow characteristic on the fine grid dominates).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import ehdflow  # noqa: E402,F401  (its thread limit applies at run time whatever the order)
from ehdflow.config.case import load_case  # noqa: E402
from ehdflow.domain.problem import build_problem  # noqa: E402
from ehdflow.verification.frozen_flow import FrozenVelocity, coupled_velocity, frozen_flow_point  # noqa: E402

CASE = ROOT / "cases" / "paper_pump_curve.toml"
OUT = ROOT / "docs" / "img" / "frozen_flow"
#: the flow characteristic needs only its free and blocked ends here
FAST = ["flow.load_points=2", "pump.characteristic_points=3"]


def base_path(branch: str, voltage_kV: float) -> Path:
    return OUT / f"base_{branch}_{round(voltage_kV * 1000)}.npz"


def cmd_base(a) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    fz = coupled_velocity(load_case(CASE, FAST), a.voltage_kV * 1e3, a.branch)
    np.savez(base_path(a.branch, a.voltage_kV), xf=fz.xf, yf=fz.yf, psi=fz.psi, branch=fz.branch,
             voltage=fz.voltage, pressure_rise=fz.pressure_rise, flow_rate=fz.flow_rate)
    print(f"{a.branch} {a.voltage_kV:g} kV: dp0 = {fz.pressure_rise:.4f} Pa, Q0' = {fz.flow_rate:.5e} m^2/s "
          f"({time.perf_counter() - t:.0f} s)")


def cmd_point(a) -> None:
    d = np.load(base_path(a.branch, a.voltage_kV))
    fz = FrozenVelocity(d["xf"], d["yf"], d["psi"], str(d["branch"]), float(d["voltage"]),
                        float(d["pressure_rise"]), float(d["flow_rate"]))
    sets = FAST + [f"charge.transport_scheme={a.scheme}", "solver.max_nonlinear=400", f"grid.refine={a.refine}"]
    if a.injection_um > 0:
        sets.append(f"grid.injection_layer_cells={6.75 / a.injection_um}")   # x* = 6.75 µm for the 1.2 mm gap, C = 10
    if a.band_um > 0:
        sets += [f"grid.charge_layer_h_mm={a.band_um * 1e-3}", f"grid.charge_layer_y_mm={a.band_y_um * 1e-3}"]
    case = load_case(CASE, sets)
    problem = build_problem(case)
    t = time.perf_counter()
    r = frozen_flow_point(case, fz, problem=problem)
    depth = problem.geometry.depth
    row = {"branch": a.branch, "voltage_kV": a.voltage_kV, "scheme": a.scheme, "injection_um": a.injection_um,
           "band_um": a.band_um, "band_y_um": a.band_y_um, "refine": a.refine, "cells": list(r["shape"]),
           "dp0_Pa": r["pressure_rise_Pa"], "Q0_mL_min": r["flow_rate_m2_s"] * depth * 6e7,
           "force_N_m": r["force_N_m"], "seconds": time.perf_counter() - t}
    OUT.mkdir(parents=True, exist_ok=True)
    with open(OUT / "points.jsonl", "a", encoding="utf-8") as f:
        f.write(json.dumps(row) + "\n")
    print(json.dumps(row))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("base", "point"):
        s = sub.add_parser(name)
        s.add_argument("--voltage-kV", type=float, default=1.0)
        s.add_argument("--branch", choices=("blocked", "free"), default="blocked")
        if name == "point":
            s.add_argument("--injection-um", type=float, default=0.0)
            s.add_argument("--band-um", type=float, default=0.0)
            s.add_argument("--band-y-um", type=float, default=120.0)
            s.add_argument("--scheme", default="exponential_fitting")
            s.add_argument("--refine", type=int, default=0)
    a = p.parse_args(argv)
    (cmd_base if a.cmd == "base" else cmd_point)(a)


if __name__ == "__main__":
    main()
