"""``calibrate`` fits on the overlap of the measured and simulated voltages and says which it used.

Synthetic curves: the simulation is exactly C_p × and C_q × the measurement (factor mode divide), so the
factors are known; the measurement reaches beyond the simulated range, as the paper's eqs. 8-9 (1-11 kV) do
beyond a 1-3 kV run.
"""

import json

import numpy as np
import pytest

from ehdflow.cli.main import main
from ehdflow.errors import CaseError
from ehdflow.pump.calibrate import calibrate_factors

CP, CQ = 15.0, 11.0


def _measured(V):
    V = np.asarray(V, dtype=float)
    return 2.152 * V ** 2 - 2.031 * V + 1.0, 0.0076 * V ** 2 + 0.0167 * V


def _write_simulated(path, V):
    P, Q = _measured(V)
    lines = ["voltage_kV,pressure_Pa,flow_rate_mL_min,pressure_unfactored_Pa,flow_rate_unfactored_mL_min"]
    lines += [f"{v:g},{p:.12g},{q:.12g},{CP * p:.12g},{CQ * q:.12g}" for v, p, q in zip(V, P, Q)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _write_measured(path, V):
    P, Q = _measured(V)
    path.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\n"
                    + "".join(f"{v:g},{p:.12g},{q:.12g}\n" for v, p, q in zip(V, P, Q)))
    return path


def test_calibrate_uses_the_overlap_and_reports_it(tmp_path, capsys):
    sim = _write_simulated(tmp_path / "pump_curve.csv", [1.0, 2.0, 3.0])
    meas = _write_measured(tmp_path / "measured.csv", np.arange(1.0, 12.0))
    assert main(["calibrate", str(sim), "--measured", str(meas), "--out", str(tmp_path / "cal")]) == 0
    printed = capsys.readouterr().out
    assert "measured voltages used: 1, 2, 3 kV" in printed
    assert "measured 1-11 kV" in printed and "simulated 1-3 kV" in printed and "left out: 4, 5" in printed
    c = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert c["voltages_used_kV"] == [1.0, 2.0, 3.0]
    assert c["voltages"]["left_out_kV"] == [float(v) for v in range(4, 12)]
    assert c["voltages"]["measured_range_kV"] == [1.0, 11.0] and c["voltages"]["simulated_range_kV"] == [1.0, 3.0]
    assert c["Cp"]["value"] == pytest.approx(CP, rel=1e-9) and c["Cq"]["value"] == pytest.approx(CQ, rel=1e-9)
    assert c["Cp"]["n_points"] == 3 and "1, 2, 3 kV" in c["voltages_note"]


def test_no_overlap_is_an_error_naming_both_ranges(tmp_path, capsys):
    sim = _write_simulated(tmp_path / "pump_curve.csv", [1.0, 2.0, 3.0])
    meas = _write_measured(tmp_path / "measured.csv", [5.0, 6.0, 8.0])
    assert main(["calibrate", str(sim), "--measured", str(meas), "--out", str(tmp_path / "cal")]) == 2
    err = capsys.readouterr().err
    assert "5-8 kV" in err and "1-3 kV" in err and "0 of the 3 measured voltages" in err
    assert not (tmp_path / "cal" / "calibration.json").exists()


def test_one_simulated_operating_point_calibrates_at_its_voltage(tmp_path):
    V_sim = np.array([2.0])
    P, Q = _measured(V_sim)
    cal = calibrate_factors(V_sim, CP * P, CQ * Q, np.arange(1.0, 12.0), *_measured(np.arange(1.0, 12.0)))
    assert cal.voltages.used_kV == (2.0,) and cal.Cp.value == pytest.approx(CP) and cal.Cp.ci95 is None
    with pytest.raises(CaseError, match="2 kV"):
        calibrate_factors(V_sim, CP * P, CQ * Q, np.array([1.0, 3.0]), *_measured([1.0, 3.0]))
    # through the job: calibration.json carries no fit of a one-voltage curve, and says so
    sim = _write_simulated(tmp_path / "pump_curve.csv", [2.0])
    meas = _write_measured(tmp_path / "measured.csv", [1.0, 2.0, 3.0])
    assert main(["calibrate", str(sim), "--measured", str(meas), "--out", str(tmp_path / "cal"), "--quiet"]) == 0
    c = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert c["voltages_used_kV"] == [2.0] and c["fits_after_calibration"]["pressure_Pa"]["fitted"] is False
