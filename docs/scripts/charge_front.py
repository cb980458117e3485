"""Regenerate docs/img/charge_front_orders.png and print the table of docs/charge_transport.md
("A sharp front in a vortex"): the L1 errors of the production charge fluxes on the manufactured front
of ``ehdflow.verification.charge_front`` (tests/test_charge_front_mms.py runs 32–128 cells).

    python docs/scripts/charge_front.py              # n = 32 64 128 256
    python docs/scripts/charge_front.py 32 64 128 256 512
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ehdflow.verification.charge_front import DELTA_SHARP, DELTA_SMOOTH, front_order_study

FRONTS = {"sharp (δ = 1e-6 UL)": DELTA_SHARP, "smooth (δ = 0.1 UL)": DELTA_SMOOTH}
SCHEMES = {"upwind": "upwind (exponential fitting at D = 0)", "tvd": "TVD"}


def main(grids):
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=False)
    print("| front | scheme | L1 / (q₀L²) | orders |\n|---|---|---|---|")
    for ax, (front, delta) in zip(axes, FRONTS.items()):
        for scheme, label in SCHEMES.items():
            r = front_order_study(scheme, grids, delta)
            print(f"| {front} | {scheme} | {', '.join(f'{e:.3g}' for e in r['l1'])} | "
                  f"{', '.join(f'{o:.2f}' for o in r['order'])} |", flush=True)
            ax.loglog(r["h"], r["l1"], "o-", label=f"{label}: order {r['order'][-1]:.2f}")
        h = r["h"]
        for order, style in ((0.5, ":"), (2 / 3, "-."), (1.0, "--"), (2.0, "-")):
            if (front.startswith("sharp") and order < 1) or (not front.startswith("sharp") and order >= 1):
                ax.loglog(h, [r["l1"][0] * (x / h[0]) ** order for x in h], "k" + style, lw=0.8,
                          label=f"slope {order:.2g}")
        ax.set_title(f"{front} front, vortex through-flow", fontsize=10)
        ax.set_xlabel("h / L")
        ax.set_ylabel("L1 error / (q₀ L²)")
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = ROOT / "docs" / "img" / "charge_front_orders.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [32, 64, 128, 256])
