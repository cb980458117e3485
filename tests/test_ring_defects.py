"""Defects of the ring commands found by using them as a designer would (issue 29, item 6).

Each test drives the command (or the function behind it) on a pump table
written here (``tests.test_rom_pump_coupling.write_pump_curve``), never a
coupled EHD solve, and checks the numbers the command reports.
"""

from __future__ import annotations

import csv
import json

import pytest

from ehdflow.cli.main import main
from ehdflow.config.units import KV, MM
from rom.params import PAPER_ROBOT, load_params
from rom.statics import static_lift
from tests.test_rom_pump_coupling import DP, write_pump_curve


def short_curve(tmp_path, volts=(1.0, 2.0, 3.0)):
    """A 10-pair pump curve (eq. 8's size per pair) whose rows stop at 3 kV."""
    return write_pump_curve(tmp_path / "pc", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e3, volts=volts)


def _csv_columns(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


# ---------------------------------------------------------------- 1. fill-sweep's lift panel


def test_fill_sweep_lift_panel_follows_the_curves_range(tmp_path):
    """A curve that stops at 3 kV: the sweep at 3 kV runs (it failed at the panel's fixed 3.2 kV), the panel spans
    0-3 kV and says so, and its last row is the static lift at 3 kV."""
    curve = short_curve(tmp_path)
    out = tmp_path / "fs"
    assert main(["ring", "fill-sweep", "--pump-table", str(curve), "--voltage-kV", "3", "--volumes-mL", "0.4", "1.4",
                 "2", "--out", str(out), "--quiet"]) == 0
    panel = json.loads((out / "fill_sweep.json").read_text())["summary"]["lift_vs_voltage"]
    assert panel["voltage_range_kV"] == [0.0, 3.0]
    assert "0-3 kV" in panel["range_from"] and "pump curve" in panel["range_from"]
    cols = _csv_columns(out / "fill_lift_vs_voltage.csv")
    assert cols["voltage_kV"][0] == 0.0 and cols["voltage_kV"][-1] == pytest.approx(3.0, rel=1e-12)
    params = load_params(PAPER_ROBOT, pump_table=curve)
    arc = params.with_volume(1.2e-6)
    from rom.studies import fill_configurations

    expected = static_lift(fill_configurations(arc)["arc"], 3.0 * KV).lift_height / MM
    assert cols["lift_arc_1.2mL_mm"][-1] == pytest.approx(expected, rel=1e-9)


def test_fill_sweep_lift_panel_keeps_fig7s_range_where_it_can(tmp_path):
    """eq. 8 (no range) keeps 0-5 kV; an extrapolated curve too; a sweep voltage above 5 kV widens the panel."""
    from rom.studies import lift_panel_range

    assert lift_panel_range(load_params(), 3.0 * KV)["voltage_range_kV"] == [0.0, 5.0]
    assert lift_panel_range(load_params(), 6.0 * KV)["voltage_range_kV"] == [0.0, 6.0]
    lin = load_params(PAPER_ROBOT, pump_table=short_curve(tmp_path), pump_options={"extrapolate": "linear"})
    r = lift_panel_range(lin, 3.0 * KV)
    assert r["voltage_range_kV"] == [0.0, 5.0] and r["voltages_V"][-1] == 5.0 * KV
