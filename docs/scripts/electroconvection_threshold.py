"""Regenerate docs/img/electroconvection_threshold.png and the tables of docs/electroconvection.md.

The same computations as tests/test_electroconvection.py on more grids: the marginal electric
Rayleigh number T_c of the hydrostatic state between injecting plates (finite volumes, the
generalised eigenproblem of the monolithic Jacobian) on 8 x ny cells per wavelength, Richardson
extrapolation of consecutive triples, and the marginal curve T(k) against the Chebyshev reference:

    python docs/scripts/electroconvection_threshold.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ehdflow.io.atomic import atomic_path  # noqa: E402
from ehdflow.verification import electroconvection as ec  # noqa: E402

K = 5.14
GRIDS = (128, 256, 512, 1024, 2048)
NX = 8


def grid_table(C: float) -> dict:
    rows = []
    for ny in GRIDS:
        t0 = time.perf_counter()
        r = ec.plate_threshold(ny, K, C, nx=NX, T_guess=160.0)
        rows.append((ny, r["T"], time.perf_counter() - t0))
    Ts = [T for _, T, _ in rows]
    rich = []
    for i in range(len(Ts) - 2):
        try:
            rich.append(ec.richardson(Ts[i:i + 3]))
        except ValueError:
            rich.append(None)
    return {"rows": rows, "rich": rich}


def main():
    ref10 = ec.spectral_threshold(K, 10.0, N=60)
    ref_inf = ec.spectral_threshold(K, 1e4, N=120)
    tables = {10.0: grid_table(10.0), 1e3: grid_table(1e3)}
    print(f"Chebyshev reference at k d = {K}: C=10 {ref10:.3f}; C=1e4 (N=120) {ref_inf:.3f}\n")
    for C, tab in tables.items():
        print(f"C = {C:g}, {NX} columns per wavelength, k d = {K}\n")
        print("| ny | T_c | time [s] | order (this and the two coarser) | Richardson T_c |")
        print("|---:|---:|---:|---:|---:|")
        for i, (ny, T, t) in enumerate(tab["rows"]):
            r = tab["rich"][i - 2] if i >= 2 else None
            extra = f"{r['order']:.2f} | {r['value']:.3f}" if r else " | "
            print(f"| {ny} | {T:.3f} | {t:.1f} | {extra} |")
        print()
    nx_check = [(nx, ec.plate_threshold(256, K, 10.0, nx=nx, T_guess=160.0)["T"]) for nx in (8, 16, 32)]
    print("C = 10, ny = 256, nx = 8, 16, 32:", ", ".join(f"{nx}: {T:.4f}" for nx, T in nx_check))

    ks = np.linspace(3.5, 7.5, 17)
    spec = [ec.spectral_threshold(k, 10.0, N=60) for k in ks]
    kf = np.array([4.0, 4.6, 5.14, 5.7, 6.5])
    fv = [ec.plate_threshold(64, k, 10.0, nx=32, T_guess=160.0)["T"] for k in kf]
    crit = ec.spectral_critical_point(10.0)
    print(f"spectral minimum C = 10: T_c = {crit['T']:.3f} at k_c d = {crit['k']:.3f}")

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for C, tab, ref, mk in ((10.0, tables[10.0], ec.T_C_10, "o"), (1e3, tables[1e3], ec.T_C_INFINITE, "s")):
        ny = np.array([r[0] for r in tab["rows"]])
        T = np.array([r[1] for r in tab["rows"]])
        a.semilogx(1.0 / ny, T, mk + "-", label=f"finite volumes, C = {C:g}")
        last = tab["rich"][-1]
        if last:
            a.axhline(last["value"], ls=":", color=a.lines[-1].get_color(),
                      label=f"Richardson, C = {C:g}: {last['value']:.2f}")
        a.axhline(ref, ls="--", color="k", lw=0.8)
    a.set_xlabel("1 / ny  (8 columns per wavelength, k d = 5.14)")
    a.set_ylabel("marginal T = εV/(Kμ)")
    a.set_title("dashed: published 164.1 (C = 10), 160.75 (C → ∞)", fontsize=9)
    a.legend(fontsize=8)
    b.plot(ks, spec, "-", label="Chebyshev reference, C = 10")
    b.plot(kf, fv, "o", label="finite volumes 32 × 64, C = 10")
    b.axvline(crit["k"], ls=":", color="k", lw=0.8)
    b.set_xlabel("k d")
    b.set_ylabel("marginal T")
    b.legend(fontsize=8)
    fig.tight_layout()
    out = ROOT / "docs" / "img" / "electroconvection_threshold.png"
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    print("wrote", out.relative_to(ROOT))


if __name__ == "__main__":
    main()
