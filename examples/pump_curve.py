"""A short pump curve P(V), Q(V) of the paper's pump, with the fitted aV² + bV.

For each voltage V (2.5, 5, 7.5, 10 kV) one periodic electrode-pair cell is
solved as in examples/injection_pump_point.py (SI units, per unit depth):

    −∇·(ε∇φ) = q,  ∇·(qKE − D∇q) = 0,  q = C εV/G² on the emitter (C = 10),
    f = qE,   0 = −∇p + μ∇²u + f + Γ e_x,  ∇·u = 0     (Stokes, one-way)

giving the blocked pressure rise Δp₀ [Pa] and the free flow Q₀' [m²/s] of a
pair; voltages run in order, each starting from the last solution. The pair
values are scaled to the pump (cases/paper_pump_curve.toml: N = 10 pairs in
series, Q₀ = Q₀'·depth, depth 8 mm, the paper's factors divided out):

    P = N Δp₀ / C_p   [Pa],      Q = Q₀ / C_q   [mL/min],   C_p = 15, C_q = 11

and fitted, like the paper's eqs. 8-9 (V in kV), by least squares:

    P = a_P V² + b_P V,    Q = a_Q V² + b_Q V
    paper: P = 2.152 V² − 2.031 V [Pa],  Q = 0.0076 V² + 0.0167 V [mL/min]

With C fixed and no diffusion the problem is homogeneous (φ, q ∝ V), so
f ∝ V² and P, Q ∝ V² exactly (b = 0); diffusion (on by default) adds a small
correction. The Stokes free flow has Re ≫ 1 and no external load, so Q is far
above the paper's measured loop flow (docs/pump_curves.md). The shipped case
itself is solved two-way with inertia (docs/coupled.md); this example overrides
it with the one-way Stokes approximation, whose similarity law it shows, and
every row says it is outside that approximation's validity.

Run:  python examples/pump_curve.py          (about 5 s; add --plot for pump_curve.png)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ehdflow.config.case import load_case
from ehdflow.config.paper import PAPER_EQ8, PAPER_EQ9
from ehdflow.pump.curve import pump_curve
from ehdflow.pump.fit import fit_quadratic
from ehdflow.pump.scaling import PumpScaling

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper_pump_curve.toml"
#: the approximation this example shows (the shipped case is two-way and inertial): its rows carry
#: validity warnings, since Re_E and Re are far above their limits here
ONE_WAY_STOKES = ("flow.coupling='one_way'", "flow.inertia=false")


def main(v_min_kV: float = 2.5, v_max_kV: float = 10.0, step_kV: float = 2.5, diffusion: bool = True,
         overrides=()) -> dict:
    """Pump P(V) [Pa] and Q(V) [mL/min], per-pair values and the aV² + bV fits (V in kV)."""
    case = load_case(CASE, [*ONE_WAY_STOKES, f"pump.voltage_min_kV={v_min_kV}", f"pump.voltage_max_kV={v_max_kV}",
                            f"pump.voltage_step_kV={step_kV}", f"charge.diffusion={str(diffusion).lower()}",
                            *overrides])
    # the pipeline of `ehdflow pump-curve`: one row per voltage, scaled to the pump; here no files,
    # no cache and no breakdown check
    rows = pump_curve(case).rows
    V = np.array([r["voltage_kV"] for r in rows])
    P = np.array([r["pressure_Pa"] for r in rows])
    Q = np.array([r["flow_rate_mL_min"] for r in rows])
    fp, fq = fit_quadratic(V, P), fit_quadratic(V, Q)
    s = PumpScaling.from_case(case)
    return {
        "voltage_kV": V.tolist(),
        "pressure_Pa": P.tolist(),
        "flow_rate_mL_min": Q.tolist(),
        "pressure_per_pair_Pa": [r["pressure_per_pair_Pa"] for r in rows],
        "flow_rate_per_pair_mL_min": [r["flow_rate_per_pair_mL_min"] for r in rows],
        "current_uA": [r["current_uA"] for r in rows],
        "electric_reynolds": [r["electric_reynolds"] for r in rows],
        "pressure_fit_a_Pa_kV2": fp.a, "pressure_fit_b_Pa_kV": fp.b, "pressure_fit_r_squared": fp.r_squared,
        "flow_fit_a_mL_min_kV2": fq.a, "flow_fit_b_mL_min_kV": fq.b, "flow_fit_r_squared": fq.r_squared,
        "paper_pressure_a_b": PAPER_EQ8, "paper_flow_a_b": PAPER_EQ9,
        "pairs": s.pairs, "arrangement": s.arrangement, "Cp": s.Cp, "Cq": s.Cq, "factor_mode": s.factor_mode,
        "diffusion": diffusion,
    }


def plot(numbers: dict, path="pump_curve.png"):
    """P(V) and Q(V) with the fits and the paper's eqs. 8-9 (not called by the tests)."""
    import matplotlib.pyplot as plt

    V = np.array(numbers["voltage_kV"])
    Vf = np.linspace(0, V.max(), 100)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5), constrained_layout=True)
    for ax, key, fit, paper, label in (
            (axes[0], "pressure_Pa", ("pressure_fit_a_Pa_kV2", "pressure_fit_b_Pa_kV"), PAPER_EQ8, "P [Pa]"),
            (axes[1], "flow_rate_mL_min", ("flow_fit_a_mL_min_kV2", "flow_fit_b_mL_min_kV"), PAPER_EQ9,
             "Q [mL/min]")):
        a, b = numbers[fit[0]], numbers[fit[1]]
        ax.plot(V, numbers[key], "o", label="ehdflow")
        ax.plot(Vf, a * Vf ** 2 + b * Vf, "-", label=f"fit {a:.4g} V² {b:+.3g} V")
        ax.plot(Vf, paper[0] * Vf ** 2 + paper[1] * Vf, "k--", label="paper")
        ax.set(xlabel="V [kV]", ylabel=label)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


if __name__ == "__main__":
    numbers = main()
    for key, value in numbers.items():
        if isinstance(value, float):
            print(f"{key:28s} {value:.6g}")
        elif isinstance(value, (list, tuple)):
            print(f"{key:28s} " + ", ".join(f"{v:.5g}" for v in value))
        else:
            print(f"{key:28s} {value}")
    if "--plot" in sys.argv:
        print("wrote", plot(numbers))
