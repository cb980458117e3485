"""One operating point: ``ehdflow pump-point`` and a one-voltage ``pump-curve``.

A one-voltage curve writes the same files as a curve, with one row equal to that voltage's row of a longer
run; what needs two voltages (the a V² + b V fit) is left out and says so.
"""

import csv
import json

import pytest

from ehdflow.cli.main import main
from ehdflow.errors import CaseError
from ehdflow.jobs.pump_curve import point_overrides

CASE = "cases/paper_pump_curve.toml"
#: one-way Stokes on a coarse grid: seconds per voltage (as tests/test_pumpcurve_run.py's workflow tests)
FAST = [a for c in ("flow.coupling='one_way'", "flow.inertia=false", "grid.h_min_mm=0.05", "grid.h_max_mm=0.2")
        for a in ("--set", c)]
COLUMNS = ("voltage_kV", "pressure_Pa", "flow_rate_mL_min", "current_uA", "pressure_per_pair_Pa",
           "flow_rate_per_pair_mL_min", "efficiency", "peak_field_V_m")


def _rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_one_voltage_writes_the_row_of_a_two_voltage_run(tmp_path, capsys):
    assert main(["pump-curve", CASE, "--out", str(tmp_path / "two"), "--workers", "0", "--quiet",
                 "--set", "pump.voltage_min_kV=1", "--set", "pump.voltage_max_kV=2", *FAST]) == 0
    assert main(["pump-point", CASE, "--voltage-kV", "2", "--out", str(tmp_path / "point"), "--workers", "0",
                 *FAST]) == 0
    printed = capsys.readouterr().out
    assert "one operating point at 2 kV" in printed and "not fitted" in printed
    assert main(["pump-curve", CASE, "--voltage-kV", "2", "--out", str(tmp_path / "curve1"), "--workers", "0",
                 "--quiet", *FAST]) == 0
    two = _rows(tmp_path / "two" / "pump_curve.csv")
    assert [float(r["voltage_kV"]) for r in two] == [1.0, 2.0]
    for name in ("point", "curve1"):
        d = tmp_path / name
        one = _rows(d / "pump_curve.csv")
        assert len(one) == 1 and list(one[0]) == list(two[1])   # the same columns, one row
        for col in COLUMNS:   # the 2 kV row, computed from rest instead of continued from 1 kV
            assert float(one[0][col]) == pytest.approx(float(two[1][col]), rel=1e-6), col
        s = json.loads((d / "pump_curve.json").read_text())
        assert len(s["points"]) == 1
        for q in ("pressure_Pa", "flow_rate_mL_min"):
            fit = s["fits"][q]
            assert fit["fitted"] is False and fit["a"] is None and fit["b"] is None and fit["n_points"] == 1
            assert "at least 2" in fit["note"]
        for f in ("pump_curve.png", "pump_characteristic.csv", "pump_characteristic.png"):
            assert (d / f).stat().st_size > 0, f
    s2 = json.loads((tmp_path / "two" / "pump_curve.json").read_text())
    assert s2["fits"]["pressure_Pa"]["fitted"] is True and s2["fits"]["pressure_Pa"]["a"] is not None


@pytest.mark.parametrize("bad", [0.0, -1.0, 101.0, float("nan"), float("inf")])
def test_point_voltage_outside_its_range_names_the_option(bad):
    with pytest.raises(CaseError, match="--voltage-kV"):
        point_overrides(bad)


def test_pump_point_without_a_voltage_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["pump-point", CASE])
    assert e.value.code == 2 and "--voltage-kV" in capsys.readouterr().err
