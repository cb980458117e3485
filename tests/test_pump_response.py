"""The pump's response law: the fit (ehdflow.jobs.pump_response) and the ring's use of it (rom.pump, rom.dynamics)."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from ehdflow.config.units import KV
from ehdflow.jobs.pump_response import fit_step, step_law
from rom.dynamics import PumpFlowWarning, RingModel, simulate
from rom.params import PAPER_ROBOT, load_params
from rom.pump import load_response

sys.path.insert(0, str(Path(__file__).parent))
from test_rom_pump_coupling import DP, write_pump_curve  # noqa: E402


@pytest.mark.parametrize("tau, delay, p0, p1", [(0.03, 0.0, 0.0, 26.0), (0.0457, 0.006, 0.0, 6.2),
                                                (0.01, 0.002, 26.0, -0.3)])
def test_fit_recovers_a_first_order_lag_with_dead_time(tau, delay, p0, p1):
    t = np.linspace(0.002, 0.4, 200)
    f = fit_step(t, step_law(t, p0, p1, tau, delay), p0)
    assert f.tau_s == pytest.approx(tau, rel=1e-6)
    assert f.delay_s == pytest.approx(delay, abs=1e-8)
    assert f.p_end_Pa == pytest.approx(p1, rel=1e-8, abs=1e-9)
    assert f.rms_residual < 1e-8 and f.resolved


def test_fit_with_noise_and_its_residual():
    rng = np.random.default_rng(3)
    t = np.linspace(0.002, 0.4, 200)
    noise = 0.01 * rng.standard_normal(t.size)
    f = fit_step(t, step_law(t, 0.0, 10.0, 0.05, 0.004) + 10.0 * noise, 0.0)
    assert f.tau_s == pytest.approx(0.05, rel=0.05)
    assert f.rms_residual == pytest.approx(0.01, rel=0.2)     # the residual is the noise, reported
    # a second-order (critically damped) signal is not first order: the fit reports a larger residual
    s = 1 - (1 + t / 0.02) * np.exp(-t / 0.02)
    g = fit_step(t, 10.0 * s, 0.0)
    assert g.rms_residual > 0.01


def test_an_instant_drop_is_not_resolved():
    t = np.linspace(0.001, 0.2, 100)
    f = fit_step(t, np.full(t.size, -0.2), 26.0)
    assert not f.resolved and f.tau_s < t[0]


def _response_file(path, tau_on, tau_off, d_on=0.0, d_off=0.0, volts=(1.0, 5.0)):
    rows = [{"voltage_kV": v, "tau_on_s": tau_on, "delay_on_s": d_on, "tau_off_s": tau_off, "delay_off_s": d_off}
            for v in volts]
    path.write_text(json.dumps({"voltages": rows}))
    return path


def _sim(params, v=4.0 * KV, duration=2.0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PumpFlowWarning)
        return simulate(RingModel.from_params(params), v, 5.0, 0.7, duration, rtol=1e-10, atol=1e-13)


def test_ring_uses_the_response_file_and_the_fallback_only_without_it(tmp_path):
    curve = write_pump_curve(tmp_path / "pc", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e3)
    fallback = load_params(PAPER_ROBOT, pump_table=curve)          # no response file: response_time_ms
    assert fallback.pump.curve.response is None
    _response_file(tmp_path / "pc" / "pump_response.json", fallback.pump.response_time,
                   fallback.pump.response_time)
    same = load_params(PAPER_ROBOT, pump_table=curve)               # found beside the curve
    assert same.pump.curve.response is not None
    a, b = _sim(fallback), _sim(same)
    np.testing.assert_allclose(b.theta, a.theta, rtol=1e-12, atol=1e-15)
    # tau * V is interpolated: tau = c/V rows give c/V in between
    r = load_response(_write_rows(tmp_path / "r.json", [(1.0, 0.08), (4.0, 0.02)]))
    assert r.at(2.0 * KV)[0] == pytest.approx(0.04, rel=1e-12)
    # separate on and off times: the pressure follows the closed forms of the piecewise lag
    resp = _response_file(tmp_path / "two.json", 0.03, 0.005)
    p = load_params(PAPER_ROBOT, pump_table=curve, pump_options={"response": str(resp)})
    r = _sim(load_params(PAPER_ROBOT, pump_table=curve, pump_options={"response": str(resp)}), duration=0.2)
    m = RingModel.from_params(p)
    target = p.pump.curve.pressure_per_pair(4.0 * KV) * m.wetted_pairs(0.0)
    on = r.t <= 0.14
    np.testing.assert_allclose(r.pressure[on], target * (1 - np.exp(-r.t[on] / 0.03)), rtol=1e-6, atol=1e-9)
    off = r.t > 0.14
    p_off = target * (1 - np.exp(-0.14 / 0.03))
    np.testing.assert_allclose(r.pressure[off], p_off * np.exp(-(r.t[off] - 0.14) / 0.005), rtol=1e-5, atol=1e-9)


def test_dead_time_delays_the_pump(tmp_path):
    curve = write_pump_curve(tmp_path / "pc", pairs=10, cp=15.0, cq=11.0, dp_scale=DP, q_scale=1e3)
    resp = _response_file(tmp_path / "d.json", 0.02, 0.0, d_on=0.01)
    r = _sim(load_params(PAPER_ROBOT, pump_table=curve, pump_options={"response": str(resp)}), duration=0.1)
    assert np.all(r.pressure[r.t < 0.01 - 1e-9] == 0.0)
    late = r.t > 0.012
    assert np.all(r.pressure[late] > 0)


def _write_rows(path, rows):
    path.write_text(json.dumps({"voltages": [{"voltage_kV": v, "tau_on_s": t, "delay_on_s": 0.0, "tau_off_s": t,
                                              "delay_off_s": 0.0} for v, t in rows]}))
    return path


@pytest.mark.slow
def test_pump_response_job_on_a_coarse_blocked_cell(tmp_path):
    """The job on the paper pump (injection C = 10, two-way, Stokes, coarse grid) at 1 kV: a resolved τ_on of
    the order of the transit time, an unresolved (instant) drop after switch-off, the fits' residuals reported,
    and a JSON the ring reads."""
    from ehdflow.config.files import shipped
    from ehdflow.jobs.pump_response import pump_response

    ov = ["flow.coupling=two_way", "flow.inertia=false", "grid.h_min_mm=0.03", "grid.h_max_mm=0.2",
          "grid.growth=1.3"]
    d = pump_response(shipped("cases/paper_pump_injection.toml"), [1.0], tmp_path, ov)
    r = d["voltages"][0]
    assert 0.1 * r["transit_time_s"] < r["tau_on_s"] < 3 * r["transit_time_s"]
    assert r["on_fit"]["rms_residual"] < 0.1
    assert r["steady_pressure_per_pair_Pa"] > 0
    assert r["tau_off_s"] < r["tau_on_s"]
    assert load_response(tmp_path / "pump_response.json").rows[0][1] == pytest.approx(r["tau_on_s"])
    assert (tmp_path / "pump_response.csv").is_file()
