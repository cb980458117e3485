"""The ring driven by an ehdflow pump-curve file: reader, range, flow-limited pump (rom.pump, rom.dynamics)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from ehdflow.config.units import KV, ML_PER_MIN
from ehdflow.errors import CaseError
from rom.dynamics import PumpFlowWarning, RingModel, simulate
from rom.params import PAPER_ROBOT, load_params
from rom.pump import load_pump_file

VOLTS_KV = (1.0, 2.0, 3.0, 4.0, 5.0)
#: per-pair pressure 0.2152 V² Pa after C_p = 15 (eq. 8's quadratic term over 10 pairs)
DP = 15 * 0.2152 / 12


def write_pump_curve(folder, pairs=7, cp=3.0, cq=2.0, mode="divide", q_scale=1.0, dp_scale=1.0,
                     characteristic=None, volts=VOLTS_KV):
    """A pump_curve.json as ``ehdflow pump-curve`` writes it: per-pair unfactored values and the scaling.

    Per pair: dp0 = 12 V² Pa, Q0 = 40 V mL/min (V in kV), times the scales.
    """
    folder.mkdir(parents=True, exist_ok=True)
    f = {"divide": (1 / cp, 1 / cq), "multiply": (cp, cq), "none": (1.0, 1.0)}[mode]
    points = []
    for v in volts:
        dp, q = 12.0 * v * v * dp_scale, 40.0 * v * q_scale
        pt = {"voltage_kV": v, "pressure_per_pair_Pa": dp, "flow_rate_per_pair_mL_min": q,
              "pressure_Pa": dp * pairs * f[0], "flow_rate_mL_min": q * f[1]}
        if characteristic:
            qs = np.linspace(0.0, q, 5)
            pt["characteristic"] = [{"flow_rate_per_pair_mL_min": float(x),
                                     "pressure_rise_per_pair_Pa": float(characteristic(dp, q, x))} for x in qs]
        points.append(pt)
    data = {"scaling": {"pairs": pairs, "arrangement": "series", "Cp": cp, "Cq": cq, "factor_mode": mode},
            "points": points}
    (folder / "pump_curve.json").write_text(json.dumps(data))
    return folder / "pump_curve.json"


def test_reader_takes_pairs_calibration_and_range_from_the_file(tmp_path):
    path = write_pump_curve(tmp_path / "a", pairs=7, cp=3.0, cq=2.0)
    c = load_pump_file(path)
    assert c.pairs == 7
    assert c.voltage_range == (1.0 * KV, 5.0 * KV)
    assert c.scaling["Cp"] == 3.0 and c.scaling["Cq"] == 2.0
    # per pair: the file's per-pair value with the file's factor (not C_p = 15, not the robot's 10 pairs)
    assert c.pressure_per_pair(2.0 * KV) == pytest.approx(12.0 * 4 / 3.0, rel=1e-12)
    assert c.pressure(2.0 * KV) == pytest.approx(7 * 12.0 * 4 / 3.0, rel=1e-12)
    assert c.flow_rate(2.0 * KV) == pytest.approx(40.0 * 2 / 2.0 * ML_PER_MIN, rel=1e-12)
    # multiply mode
    m = load_pump_file(write_pump_curve(tmp_path / "b", cp=3.0, cq=2.0, mode="multiply"))
    assert m.pressure_per_pair(2.0 * KV) == pytest.approx(12.0 * 4 * 3.0, rel=1e-12)
    # the robot file's curve_pairs = 10 does not replace the file's 7 pairs (CLI --pump-table)
    p = load_params(PAPER_ROBOT, pump_table=tmp_path / "a")
    assert p.pump.curve.pairs == 7
    # the folder and the CSV beside the JSON are read the same way
    (tmp_path / "a" / "pump_curve.csv").write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\n1,1,1\n")
    assert load_pump_file(tmp_path / "a" / "pump_curve.csv").pairs == 7


def test_reader_refuses_inconsistent_or_unlabelled_files(tmp_path):
    path = write_pump_curve(tmp_path / "a")
    d = json.loads(path.read_text())
    d["points"][1]["pressure_Pa"] *= 15 / 3   # written with another C_p than its scaling says
    path.write_text(json.dumps(d))
    with pytest.raises(CaseError, match="calibration"):
        load_pump_file(path)
    plain = tmp_path / "plain.csv"
    plain.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\n1,10,0.1\n2,40,0.2\n")
    with pytest.raises(CaseError, match="curve_pairs"):
        load_pump_file(plain)
    c = load_pump_file(plain, curve_pairs=2.5)   # continuous: any positive number of pairs
    assert c.pressure_per_pair(2 * KV) == pytest.approx(40 / 2.5)


def test_drive_outside_the_table_raises_unless_extrapolation_is_asked_for(tmp_path):
    path = write_pump_curve(tmp_path / "a", volts=(1.0, 2.0, 3.0))
    p = load_params(PAPER_ROBOT, pump_table=path)
    m = RingModel.from_params(p)
    with pytest.raises(CaseError) as exc:
        simulate(m, 4.5 * KV, 5.0, 0.7, 0.5)
    assert "4.5 kV" in str(exc.value) and "0-3 kV" in str(exc.value)
    with pytest.raises(CaseError, match="3.5 kV"):
        p.pump.curve.flow_rate(3.5 * KV)
    assert p.pump.curve.pressure(0.0) == 0.0       # the pump off is always allowed ...
    # ... and below the first row the curve runs linearly to it
    assert p.pump.curve.pressure(0.5 * KV) == pytest.approx(0.5 * 12 * 7 / 3.0, rel=1e-12)
    const = load_params(PAPER_ROBOT, pump_table=path, pump_options={"extrapolate": "constant"}).pump.curve
    lin = load_params(PAPER_ROBOT, pump_table=path, pump_options={"extrapolate": "linear"}).pump.curve
    f = 1 / 3.0 * 7
    assert const.pressure(4.5 * KV) == pytest.approx(12 * 9 * f, rel=1e-12)
    assert lin.pressure(4.5 * KV) == pytest.approx(12 * (9 + 5 * 1.5) * f, rel=1e-12)
    simulate(RingModel.from_params(load_params(PAPER_ROBOT, pump_table=path,
                                               pump_options={"extrapolate": "constant"})), 4.5 * KV, 5.0, 0.7, 0.3)


def _run(params, duration=3.0, voltage=4.0 * KV):
    m = RingModel.from_params(params)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PumpFlowWarning)
        return simulate(m, voltage, 5.0, 0.7, duration, rtol=1e-10, atol=1e-13, output_rate=200.0)


def test_flow_limited_pump_tends_to_the_pressure_source(tmp_path):
    """Internal resistance r = Δp0/Q0 → 0 (Q0 × 10 per step): the ring angle's deviation from the ideal source
    falls linearly in r (×0.1 per decade, ±15 %), and is below 1e-4 of the ideal run's travel at the smallest r."""
    ideal_path = write_pump_curve(tmp_path / "ideal", pairs=10, cp=15.0, cq=11.0, dp_scale=DP)
    ideal = _run(_ideal(tmp_path, ideal_path))
    dev = []
    for k, qs in enumerate((1e3, 1e4, 1e5, 1e6)):
        path = write_pump_curve(tmp_path / f"q{k}", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=qs)
        r = _run(load_params(PAPER_ROBOT, pump_table=path))
        assert r.t.shape == ideal.t.shape
        dev.append(np.max(np.abs(r.theta - ideal.theta)))
    travel = np.max(np.abs(ideal.theta))
    assert travel > 0.1        # the ring does roll here
    ratios = np.array(dev[1:]) / np.array(dev[:-1])
    np.testing.assert_allclose(ratios, 0.1, rtol=0.15)
    assert dev[-1] < 1e-4 * travel


def _ideal(tmp_path, path):
    from ehdflow.config.files import read_toml
    from rom.params import params_from_dict

    raw = read_toml(PAPER_ROBOT, "params")
    raw["pump"] = {**raw["pump"], "characteristic": "ideal"}
    return params_from_dict(raw, base_dir=PAPER_ROBOT.parent, pump_table=path)


def test_linear_characteristic_table_equals_the_q0_line(tmp_path):
    """A per-voltage Δp(Q) table on the line through (0, Δp0) and (Q0, 0) gives the linear pump's run."""
    line = write_pump_curve(tmp_path / "line", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e3)
    table = write_pump_curve(tmp_path / "table", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e3,
                             characteristic=lambda dp, q, x: dp * (1 - x / q))
    a, b = _run(load_params(PAPER_ROBOT, pump_table=line)), _run(load_params(PAPER_ROBOT, pump_table=table))
    assert load_pump_file(table).characteristics
    np.testing.assert_allclose(b.theta, a.theta, rtol=1e-7, atol=1e-10)
    # a concave characteristic (less pressure at every Q > 0) rolls less far
    conc = write_pump_curve(tmp_path / "conc", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e3,
                            characteristic=lambda dp, q, x: dp * (1 - (x / q) ** 0.5))
    c = _run(load_params(PAPER_ROBOT, pump_table=conc))
    assert c.theta[-1] < a.theta[-1]


def test_relative_flow_never_exceeds_the_pumps_free_flow(tmp_path):
    """A pump whose free flow is far below what the slug would take: |Q_rel| <= Q0(V) at every sample, no warning;
    the ideal source with the same curve exceeds Q0 and warns (so the check can fail)."""
    path = write_pump_curve(tmp_path / "weak", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e-2)
    p = load_params(PAPER_ROBOT, pump_table=path)
    m = RingModel.from_params(p)
    v = 4.0 * KV
    q0 = p.pump.curve.flow_rate(v)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PumpFlowWarning)
        r = simulate(m, v, 5.0, 0.7, 3.0, rtol=1e-9, atol=1e-13)
    q = np.abs(m.area * m.channel_radius * r.phi_rate)
    assert q.max() <= q0 * (1 + 1e-6)
    assert q.max() > 0.5 * q0          # and the pump does drive the slug
    assert r.flow_ratio <= 1 + 1e-6
    ideal = RingModel.from_params(_ideal(tmp_path, path))
    with pytest.warns(PumpFlowWarning, match="free flow"):
        ri = simulate(ideal, v, 5.0, 0.7, 3.0)
    assert ri.flow_ratio > 10


def test_continuous_pressure_scaling_and_eq9_units(tmp_path):
    from ehdflow.config.files import read_toml
    from rom.params import params_from_dict

    raw = read_toml(PAPER_ROBOT, "params")
    base = params_from_dict(raw).pump.curve
    v = 4.5 * KV
    for key, value, want in (("pressure_scale", 2.37, 2.37 * base.pressure_per_pair(v)),
                             ("curve_pairs", 3.3, base.pressure(v) / 3.3),
                             ("pressure_per_pair_Pa", 1.234, 1.234)):
        r = {**raw, "pump": {**raw["pump"], key: value}}
        assert params_from_dict(r).pump.curve.pressure_per_pair(v) == pytest.approx(want, rel=1e-12)
    r = {**raw, "pump": {**raw["pump"], "flow_coefficients_unit": "uL/min"}}
    assert params_from_dict(r).pump.curve.flow_rate(v) == pytest.approx(1e-3 * base.flow_rate(v), rel=1e-12)
    r = {**raw, "pump": {**raw["pump"], "pressure_scale": 2.0, "pressure_per_pair_Pa": 1.0}}
    with pytest.raises(CaseError, match="pressure_scale"):
        params_from_dict(r)
    r = {**raw, "pump": {k: x for k, x in raw["pump"].items() if k != "response_time_ms"}}
    with pytest.raises(CaseError, match="response_time_ms"):
        params_from_dict(r)


def test_cli_pump_table_range_and_extrapolation(tmp_path, capsys):
    from ehdflow.cli.main import main

    folder = tmp_path / "pc"
    write_pump_curve(folder, pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e3, volts=(1.0, 2.0, 3.0))
    args = ["ring", "simulate", "--pump-table", str(folder), "--duration-s", "0.5", "--out", str(tmp_path / "o")]
    assert main(args + ["--voltage-kV", "4.5"]) == 2
    err = capsys.readouterr().err
    assert "4.5 kV" in err and "0-3 kV" in err
    assert main(args + ["--voltage-kV", "4.5", "--extrapolate", "linear", "--quiet"]) == 0
    assert "extrapolated (linear)" in capsys.readouterr().err
    summary = json.loads((tmp_path / "o" / "time_response.json").read_text())["summary"]
    assert summary["pump_flow_limited"] is True and summary["pump_flow_exceeded"] is False


def test_auto_integrator_takes_lsoda_only_for_a_stiff_flow_limited_pump(tmp_path):
    """A pump with 1e-4 of the test pump's flow damps the slug in < 1e-5 s (stiff): 'auto' integrates it with
    LSODA and gets the explicit integrator's motion; a strong pump stays on 'fast' (identical result)."""
    import rom.dynamics as dyn

    v = 4.0 * KV
    strong = RingModel.from_params(load_params(PAPER_ROBOT, pump_table=write_pump_curve(
        tmp_path / "s", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1.0)))
    assert strong.at_voltage(v, v)[0].flow_relaxation_time() > dyn.STIFF_TIME
    a, b = simulate(strong, v, 5.0, 0.7, 1.0, method="auto"), simulate(strong, v, 5.0, 0.7, 1.0, method="fast")
    assert np.array_equal(a.theta, b.theta)
    weak = RingModel.from_params(load_params(PAPER_ROBOT, pump_table=write_pump_curve(
        tmp_path / "w", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e-4)))
    assert weak.at_voltage(v, v)[0].flow_relaxation_time() < dyn.STIFF_TIME
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PumpFlowWarning)
        r = simulate(weak, v, 5.0, 0.7, 0.3, method="auto")
        e = simulate(weak, v, 5.0, 0.7, 0.3, method="fast")
    np.testing.assert_allclose(r.theta, e.theta, atol=1e-9)
    np.testing.assert_allclose(r.phi, e.phi, rtol=1e-5, atol=1e-9)
