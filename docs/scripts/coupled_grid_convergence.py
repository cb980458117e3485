"""Grid convergence of the coupled 1.2 mm pump at 1 kV: regenerate docs/img/coupled_grid_convergence.png,
its data (docs/img/coupled_grid_convergence.json) and the tables of docs/grid_convergence.md.

Each grid solves the free state (Q₀) and the blocked state (Δp₀) of the shipped case
(cases/paper_pump_curve.toml: two-way, inertial, unipolar injection C = 10) at 1 kV by the pump
curve's own continuation (`CoupledPair.steady`), without the stability check. Results are
appended to the JSON after every grid, so an interrupted run resumes where it stopped:

    python docs/scripts/coupled_grid_convergence.py            # every grid below (about three hours on 2 cores)
    python docs/scripts/coupled_grid_convergence.py --plot     # only the figure and tables from the JSON
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from ehdflow.config.case import load_case
from ehdflow.coupled.pair import CoupledPair
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model
from ehdflow.numerics.gci import grid_convergence

CASE = ROOT / "cases" / "paper_pump_curve.toml"
OUT = ROOT / "docs" / "img" / "coupled_grid_convergence.json"
VOLTAGE = 1e3                      # V
#: the finer grid of docs/grid_convergence.md (wall layer resolved; not grid-converged)
FINER = ["grid.h_min_mm=0.005", "grid.h_max_mm=0.1", "grid.h_min_y_mm=0.000625"]
M3S_TO_ML_MIN = 6e7                # m³/s → mL/min

#: (family, [overrides], refine levels); lengths in mm
FAMILIES = [
    ("nested from 0.04 / 0.4 mm", ["grid.h_min_mm=0.04", "grid.h_max_mm=0.4"], (0, 1, 2)),
    ("nested from 0.02 / 0.4 mm", ["grid.h_min_mm=0.02", "grid.h_max_mm=0.4"], (0, 1)),
    ("shipped 0.01 / 0.1 mm, nested", [], (0, 1)),
    *[("h_min in x and y (h_max 0.4 mm)", [f"grid.h_min_mm={h}", "grid.h_max_mm=0.4"], (0,))
      for h in (0.04, 0.02, 0.01, 0.005, 0.0025, 0.00125)],
    *[("y alone (h_min 10 µm)", ["grid.h_min_mm=0.01", "grid.h_max_mm=0.4", f"grid.h_min_y_mm={h}"], (0,))
      for h in (0.01, 0.005, 0.0025, 0.00125, 0.000625)],
    ("x alone (h_min_y 10 µm)", ["grid.h_min_mm=0.0025", "grid.h_max_mm=0.4", "grid.h_min_y_mm=0.01"], (0,)),
    *[("x at h_min_y 0.625 µm", [f"grid.h_min_mm={h}", "grid.h_max_mm=0.4", "grid.h_min_y_mm=0.000625"], (0,))
      for h in (0.01, 0.005, 0.0025)],
    *[("h_max (h_min 2.5 µm)", ["grid.h_min_mm=0.0025", f"grid.h_max_mm={h}"], (0,)) for h in (0.4, 0.2, 0.1)],
    *[("growth 1.3 (h_max 0.2 mm)", [f"grid.h_min_mm={h}", "grid.h_max_mm=0.2", "grid.growth=1.3"], (0,))
      for h in (0.0025, 0.00125)],
    *[("no ionic diffusion", [f"grid.h_min_mm={h}", "grid.h_max_mm=0.4", "charge.diffusion=false"], (0,))
      for h in (0.01, 0.005)],
    ("momentum convection van_albada", ["grid.h_min_mm=0.04", "grid.h_max_mm=0.4",
                                        "flow.convection_scheme=van_albada"], (0, 1, 2)),
    ("finer grid, nested", FINER, (0, 1)),
    ("finer grid, h_max 0.05 mm", [*FINER[:1], "grid.h_max_mm=0.05", *FINER[2:]], (0,)),
    *[("finer grid, growth", [*FINER, f"grid.growth={g}"], (0,)) for g in (1.11, 1.08)],
]


def key(overrides, level):
    return " ".join(overrides) + f" +{level}"


def solve(overrides, level):
    case = load_case(CASE, overrides)
    problem = build_problem(case, level)
    pair = CoupledPair(problem, case, get_model(case.electric.model), solver="superlu",
                       stability=False, average=False)
    t0 = time.perf_counter()
    q0, dp0 = pair.steady_free_and_blocked(VOLTAGE)
    g = problem.grid
    h_min = float(min(np.diff(g.xf).min(), np.diff(g.yf).min()))
    return {"nx": g.nx, "ny": g.ny, "h_min_um": h_min * 1e6,
            "Q0_per_pair_mL_min": q0 * case.geometry.depth_mm * 1e-3 * M3S_TO_ML_MIN,
            "dp0_per_pair_Pa": dp0, "seconds": round(time.perf_counter() - t0, 1)}


def load():
    return json.loads(OUT.read_text()) if OUT.exists() else {}


def save(data):
    tmp = OUT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    os.replace(tmp, OUT)


def run():
    data = load()
    for family, overrides, levels in FAMILIES:
        for level in levels:
            k = key(overrides, level)
            if k in data:
                continue
            print(f"{family}: {k} ...", file=sys.stderr, flush=True)
            try:
                data[k] = solve(overrides, level)
            except Exception as exc:               # a failed grid is recorded, the others go on
                data[k] = {"error": str(exc)[:300]}
            save(data)
            print(f"    {data[k]}", file=sys.stderr, flush=True)
    return data


def rows(data, family):
    """The solved grids of ``family``, coarse to fine."""
    out = [data[key(o, lev)] for f, o, levels in FAMILIES if f == family for lev in levels
           if key(o, lev) in data and "error" not in data[key(o, lev)]]
    return sorted(out, key=lambda r: r["nx"] * r["ny"])


def report(data):
    fams = list(dict.fromkeys(f for f, _, _ in FAMILIES))
    print("| family | cells | h_min [µm] | Q₀ per pair [mL/min] | Δp₀ per pair [Pa] | time [s] |")
    print("|---|---|---|---|---|---|")
    for fam in fams:
        for r in rows(data, fam):
            print(f"| {fam} | {r['nx']} × {r['ny']} | {r['h_min_um']:.2f} | {r['Q0_per_pair_mL_min']:.4f} | "
                  f"{r['dp0_per_pair_Pa']:.4f} | {r['seconds']:.0f} |")
    for fam in fams:
        rs = rows(data, fam)
        if (fam.startswith("nested") or fam.startswith("y alone")) and len(rs) >= 3:
            for name in ("Q0_per_pair_mL_min", "dp0_per_pair_Pa"):
                f3, f2, f1 = (r[name] for r in rs[-3:])        # coarse → fine
                gc = grid_convergence(f1, f2, f3, 2.0, order_cap=1.0)
                print(f"{fam}, {name}: observed order {gc.order:.2f}, Richardson {gc.extrapolated:.4g}, "
                      f"GCI {100 * gc.gci_fine:.1f} %, monotone {gc.monotone}")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    names = ("Q0_per_pair_mL_min", "dp0_per_pair_Pa")
    styles = {"nested from 0.04 / 0.4 mm": "o-", "nested from 0.02 / 0.4 mm": "s-",
              "shipped 0.01 / 0.1 mm, nested": "D-", "h_min in x and y (h_max 0.4 mm)": "^-",
              "y alone (h_min 10 µm)": "v-", "x at h_min_y 0.625 µm": "<-", "finer grid, growth": "P-"}
    for fam, style in styles.items():
        rs = rows(data, fam)
        if rs:
            n = [r["nx"] * r["ny"] for r in rs]
            for ax, name in zip(axes, names):
                ax.semilogx(n, [r[name] for r in rs], style, ms=4, label=fam)
    marks = (("shipped 0.01 / 0.1 mm, nested", 0, "k*", "shipped grid"),
             ("finer grid, nested", 0, "r*", "finer grid (h_min_y 0.625 µm)"))
    for fam, i, style, label in marks:
        rs = rows(data, fam)
        if len(rs) > i:
            for ax, name in zip(axes, names):
                ax.semilogx([rs[i]["nx"] * rs[i]["ny"]], [rs[i][name]], style, ms=13, label=label)
    ys = rows(data, "y alone (h_min 10 µm)")
    if len(ys) >= 3:
        for ax, name in zip(axes, names):
            gc = grid_convergence(*(r[name] for r in ys[-1:-4:-1]), 2.0)
            if gc.monotone:
                ax.axhline(gc.extrapolated, color="0.4", ls="--", lw=0.8,
                           label="Richardson value of the y-alone family (growth 1.15)")
    for ax, label in zip(axes, ("free flow Q₀ per pair [mL/min]", "blocked pressure Δp₀ per pair [Pa]")):
        ax.set_xlabel("cells")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.suptitle("Coupled 1.2 mm pump at 1 kV: free flow and blocked pressure against the grid")
    fig.tight_layout()
    fig.savefig(OUT.with_suffix(".png"), dpi=120)


if __name__ == "__main__":
    report(load() if "--plot" in sys.argv else run())
