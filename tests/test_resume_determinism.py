"""A pump curve resumed after an interruption is bit-identical to an uninterrupted one.

Each voltage starts from its predecessor's converged state (continuation);
a resumed run reads that state from the point cache instead of starting
from scratch, so every point starts from the same state either way.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ehdflow.config.case import load_case
from ehdflow.pump.curve import compute_levels

CASE = Path(__file__).resolve().parents[1] / "cases" / "paper_pump_curve.toml"


def _rows(case, cache):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in compute_levels(case, [0], cache)[0]]


@pytest.mark.slow
def test_resumed_curve_is_bit_identical(tmp_path):
    sweep = ["pump.voltage_min_kV=1", "pump.voltage_step_kV=1"]
    full = load_case(CASE, sweep + ["pump.voltage_max_kV=3"])
    first_two = load_case(CASE, sweep + ["pump.voltage_max_kV=2"])  # the run that was interrupted
    uninterrupted = _rows(full, tmp_path / "a")
    _rows(first_two, tmp_path / "b")
    resumed = _rows(full, tmp_path / "b")
    assert resumed == uninterrupted  # exact: no tolerance
    # the same with the stored states lost: the cached points are recomputed, still identical
    for f in (tmp_path / "b").glob("*.state.npz"):
        f.unlink()
    assert _rows(full, tmp_path / "b") == uninterrupted
