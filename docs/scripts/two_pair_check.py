"""One-pair against two-pair cell of the shipped 1.2 mm pump at one voltage (docs/pump_curves.md).

    python docs/scripts/two_pair_check.py 2        # kV; writes docs/img/two_pair_check_2kV.json

Three states a voltage (free, Q₀/2, blocked), each cell from its own cold start, with the
stability check and time averages of the pump curve. About 18 minutes at 2 kV on two cores.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ehdflow.config.case import load_case
from ehdflow.io.atomic import write_json_atomic
from ehdflow.pump.multipair import compare_pair_cells

ROOT = Path(__file__).resolve().parents[2]


def record(c, kv: float, seconds: float) -> dict:
    """The comparison ``c`` as the JSON the docs cite."""
    return {"voltage_kV": kv, "pairs_per_cell": c.pairs_per_cell, "one_pair": c.one_pair, "two_pairs": c.n_pairs,
            "relative_differences": c.differences, "flow_states": {k: list(v) for k, v in c.flow_states.items()},
            "pair_asymmetry": c.asymmetry, "wall_time_s": round(seconds, 1)}


def main(kv: float) -> dict:
    case = load_case(ROOT / "cases/paper_pump_curve.toml", ["pump.characteristic_points=3"])
    t0 = time.perf_counter()
    c = compare_pair_cells(case, kv * 1e3, 2, log=lambda m: print(time.strftime("%H:%M:%S"), m, flush=True))
    out = record(c, kv, time.perf_counter() - t0)
    write_json_atomic(ROOT / f"docs/img/two_pair_check_{kv:g}kV.json", out)
    return out


if __name__ == "__main__":
    print(json.dumps(main(float(sys.argv[1]) if len(sys.argv) > 1 else 2.0), indent=1))
