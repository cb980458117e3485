"""The Δp(Q) characteristic per voltage: one-way Stokes (exactly linear) and two-way coupled (prescribed flows).

Grids: the coarse 1.2 mm pair of tests/test_coupled.py (h_min 0.05 mm,
h_max 0.4 mm) for the coupled solve, which keeps one voltage of five states
to ~10 s; the one-way Stokes checks use the same grid.
"""

import csv
import json
import pickle

import numpy as np
import pytest

import ehdflow.pump.curve as curve
from ehdflow.cli.main import main
from ehdflow.config.case import load_case
from ehdflow.coupled.pair import CoupledPair, flow_fractions
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model
from ehdflow.pump.characteristic import Characteristic, operating_point
from ehdflow.pump.load import load_from_case
from ehdflow.pump.operating import pair_characteristic
from ehdflow.pump.pair import pair_pump_point

CASE = "cases/paper_pump_curve.toml"
COARSE = ["grid.h_min_mm=0.05", "grid.h_max_mm=0.4"]
ONE_WAY_STOKES = ["flow.coupling='one_way'", "flow.inertia=false"]
LOOP = ["load.model='channel'", "load.channel_length_mm=200", "load.channel_width_mm=8", "load.channel_height_mm=1",
        "load.minor_loss_K=2"]


def test_flow_fractions_keep_the_matched_load():
    assert flow_fractions(3) == {"loaded": 0.5}
    assert flow_fractions(5) == {"flow_0.75": 0.75, "loaded": 0.5, "flow_0.25": 0.25}
    fr = flow_fractions(4)                               # 1/3, 2/3 and the matched load
    assert list(fr.values()) == pytest.approx([2 / 3, 0.5, 1 / 3]) and "loaded" in fr
    assert len(flow_fractions(10)) == 9


def test_one_way_stokes_characteristic_is_the_line():
    """Stokes flow driven by a fixed force is linear in the load: every sample on Q = Q₀(1 − Δp/Δp₀)."""
    c = load_case(CASE, ["pump.voltage_max_kV=2", "pump.characteristic_points=7", *ONE_WAY_STOKES, *COARSE])
    rows = curve.pump_rows(c, curve.compute_levels(c, [0]))
    for r in rows:
        ch = r["characteristic"]
        assert len(ch) == 7
        q = np.array([s["flow_rate_per_pair_m2_s"] for s in ch])
        dp = np.array([s["pressure_rise_per_pair_Pa"] for s in ch])
        q0, dp0 = r["flow_rate_per_pair_m2_s"], r["pressure_per_pair_Pa"]
        assert q[0] == q0 and dp[0] == 0.0 and dp[-1] == dp0
        # the flow solve's tolerance is 1e-10 of the forcing
        np.testing.assert_allclose(q, q0 * (1 - dp / dp0), rtol=0, atol=1e-8 * q0)
        assert pair_characteristic(c, r).linear_deviation() < 1e-8


@pytest.fixture(scope="module")
def loop_curve(tmp_path_factory):
    """``ehdflow pump-curve`` of the one-way Stokes pump on a loop (1 and 2 kV): its output directory."""
    out = tmp_path_factory.mktemp("loop") / "pc"
    args = ["pump-curve", CASE, "--out", str(out), "--workers", "0", "--quiet", "--set", "pump.voltage_max_kV=2"]
    for s in [*ONE_WAY_STOKES, *COARSE, *LOOP]:
        args += ["--set", s]
    assert main(args) == 0
    return out


def test_pump_curve_writes_the_characteristic_table_and_plot(loop_curve):
    out = loop_curve
    rows = list(csv.DictReader(open(out / "pump_characteristic.csv")))
    assert len(rows) == 2 * 5
    for col in ("voltage_kV", "flow_rate_per_pair_mL_min", "pressure_rise_per_pair_Pa", "flow_rate_pump_mL_min",
                "pressure_rise_pump_Pa", "electrical_power_per_pair_W", "efficiency", "flow_state"):
        assert col in rows[0]
    # ideal staging: 10 pairs in series add pressure at the same flow
    for r in rows:
        assert float(r["pressure_rise_pump_Pa"]) == pytest.approx(10 * float(r["pressure_rise_per_pair_Pa"]),
                                                                  rel=1e-9, abs=1e-12)
        assert float(r["flow_rate_pump_mL_min"]) == pytest.approx(float(r["flow_rate_per_pair_mL_min"]), rel=1e-9,
                                                                  abs=1e-12)
    assert (out / "pump_characteristic.png").stat().st_size > 10_000
    s = json.loads((out / "pump_curve.json").read_text())
    ch = s["characteristic"]
    assert ch["side_walls"]["conductance_factor"] == pytest.approx(0.92122, abs=1e-5)
    assert len(ch["operating_points"]) == 2
    curve_rows = list(csv.DictReader(open(out / "pump_curve.csv")))
    assert "characteristic" not in curve_rows[0]
    for r in curve_rows:  # on the line, the closed form of a linear pump on this load (minor losses included)
        q, dp = float(r["operating_flow_rate_unfactored_mL_min"]), float(r["operating_pressure_unfactored_Pa"])
        assert 0 < q < float(r["flow_rate_unfactored_mL_min"]) and 0 < dp < float(r["pressure_unfactored_Pa"])
        line = float(r["pressure_unfactored_Pa"]) * (1 - q / float(r["flow_rate_unfactored_mL_min"]))
        assert dp == pytest.approx(line, rel=1e-7)


def test_calibration_fits_the_operating_point_not_the_free_flow(loop_curve, tmp_path):
    """Measured flows 1/7 of the model's operating flows and pressures 1/3 of its blocked pressures: C_q = 7 and
    C_p = 3 (to the CSV's 10 digits); against the free flow C_q would absorb Q₀/Q_op as well."""
    from ehdflow.jobs.calibrate import calibrate_curve

    rows = list(csv.DictReader(open(loop_curve / "pump_curve.csv")))
    measured = tmp_path / "measured.csv"
    measured.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\n" + "".join(
        f"{r['voltage_kV']},{float(r['pressure_unfactored_Pa']) / 3!r},"
        f"{float(r['operating_flow_rate_unfactored_mL_min']) / 7!r}\n" for r in rows))
    cal = calibrate_curve(loop_curve / "pump_curve.csv", measured, tmp_path / "cal")
    assert cal.Cp.value == pytest.approx(3.0, rel=1e-9) and cal.Cq.value == pytest.approx(7.0, rel=1e-9)
    out = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert out["fitted_against"] == "operating (pressure blocked)" and out["load"]["resistance_Pa_s_m3"] > 0
    free = calibrate_curve(loop_curve / "pump_curve.csv", measured, tmp_path / "cal_free", against="free")
    ratio = [float(r["flow_rate_unfactored_mL_min"]) / float(r["operating_flow_rate_unfactored_mL_min"]) for r in rows]
    assert min(ratio) > 1.2 and free.Cq.value > 7.0 * min(ratio) * (1 - 1e-9)


@pytest.fixture(scope="module")
def coupled():
    case = load_case(CASE, [*COARSE, "pump.characteristic_points=5", *LOOP])
    problem = build_problem(case)
    model = get_model(case.electric.model)
    return case, problem, model, pair_pump_point(problem, case, 1000.0, model)


def test_two_way_characteristic_passes_through_free_and_blocked(coupled):
    case, _, _, pt = coupled
    samples = pt.characteristic_samples
    assert [s["branch"] for s in samples] == ["free", "flow_0.75", "loaded", "flow_0.25", "blocked"]
    free, blocked = pt.states["free"], pt.states["blocked"]
    assert samples[0]["flow_rate_m2_s"] == free.flow_rate and samples[0]["pressure_rise_Pa"] == 0.0
    assert samples[-1]["flow_rate_m2_s"] == 0.0 and samples[-1]["pressure_rise_Pa"] == blocked.pressure_rise
    assert pt.scalars["free_flow_rate_m2_s"] == free.flow_rate
    assert pt.scalars["blocked_pressure_rise_Pa"] == blocked.pressure_rise
    for s, f in zip(samples[1:-1], (0.75, 0.5, 0.25)):      # the prescribed flows, to round-off
        assert s["flow_rate_m2_s"] == pytest.approx(f * free.flow_rate, rel=1e-10)
    # the matched-load scalars are those of the Q₀/2 state
    loaded = pt.states["loaded"]
    assert pt.scalars["loaded_pressure_rise_Pa"] == loaded.pressure_rise
    assert pt.scalars["efficiency_matched"] == pytest.approx(
        loaded.flow_rate * loaded.pressure_rise / loaded.power["electric_power_W_m"], rel=1e-12)


def test_two_way_characteristic_is_monotone_and_below_unit_efficiency(coupled):
    case, _, _, pt = coupled
    dp = np.array([s["pressure_rise_Pa"] for s in pt.characteristic_samples])
    assert np.all(np.diff(dp) > 0)                        # Δp rises as the flow falls: a pump
    for st in pt.states.values():
        p = st.power
        assert p["energy_identity_residual"] < 1e-8
        assert 0 <= st.flow_rate * st.pressure_rise < p["coulomb_work_W_m"] + 1e-30 <= p["electric_power_W_m"]
    rec = curve.point_record(case, pt_problem(coupled), pt, 1000.0)
    ch = pair_characteristic(case, rec)
    assert ch.monotone
    op = operating_point(ch.staged(10), load_from_case(case))
    assert 0 < op.flow_rate < ch.free_flow_rate and 0 < op.pressure_rise < 10 * ch.blocked_pressure_rise
    assert 0 < op.efficiency < 1
    assert op.pressure_rise == pytest.approx(float(load_from_case(case).pressure_drop(op.flow_rate)), rel=1e-9)


def pt_problem(coupled):
    return coupled[1]


def test_a_stored_three_state_memory_continues_with_more_states(coupled):
    """A continuation state pickled before the characteristic had more points (free/loaded/blocked only) resumes."""
    case, problem, model, pt = coupled
    old = pickle.loads(pickle.dumps(pt.state))
    old.memory = {k: v for k, v in old.memory.items() if k in ("free", "loaded", "blocked")}
    old.attach(problem, case, model)
    assert old.branches == ("free", "flow_0.75", "loaded", "flow_0.25", "blocked")
    assert old._mem("flow_0.75") == [] and old._q_neighbour("flow_0.75", 1000.0) is not None
    assert isinstance(old, CoupledPair) and old.points == 5


def test_characteristic_needs_distinct_flows():
    with pytest.raises(ValueError):
        Characteristic.from_samples([1.0, 1.0], [0.0, 1.0], [1.0, 1.0])


def test_time_averaged_samples_carry_their_interval_in_output_units():
    """A time-averaged state's RMS and 95 % half-width reach the curve record in the unit of its averaged
    quantity: the free state's Q per pair [mL/min] (m²/s × depth), the others' Δp per pair [Pa]."""
    from ehdflow.config.units import ML_PER_MIN
    from ehdflow.numerics.solvers.bdf import TimeAverage
    from ehdflow.pump.curve import _average_columns
    from ehdflow.pump.pair import _sample

    avg = TimeAverage(mean=2e-5, rms=3e-6, ci95=4e-7, t_start=1.0, t_end=3.0, windows=5, converged=True,
                      steps=100, factorisations=2)
    depth = 8e-3
    free = _average_columns(_sample("free", 2e-5, 0.0, 1e-4, 1e-7, "time_averaged", avg), depth)
    assert free["flow_rate_per_pair_mL_min_rms"] == pytest.approx(3e-6 * depth / ML_PER_MIN, rel=1e-12)
    assert free["flow_rate_per_pair_mL_min_ci95"] == pytest.approx(4e-7 * depth / ML_PER_MIN, rel=1e-12)
    assert free["average_window_s"] == [1.0, 3.0] and free["average_converged"] is True
    blocked = _average_columns(_sample("blocked", 0.0, 50.0, 1e-4, 1e-7, "time_averaged", avg), depth)
    assert blocked["pressure_rise_per_pair_Pa_ci95"] == pytest.approx(4e-7, rel=1e-12)
    assert _average_columns(_sample("blocked", 0.0, 50.0, 1e-4, 1e-7, "steady_stable"), depth) == {}


def test_states_continued_in_q_equal_the_states_continued_in_voltage():
    """At 1 kV on the coarse grid, where the states are unique, the prescribed-flow and blocked states
    continued in Q from their neighbour at the same voltage (Q tangent, then Newton) are the states
    each branch reaches by its own voltage ramp from a cold start (G to 1e-6)."""
    case = load_case(CASE, COARSE)
    problem = build_problem(case)
    model = get_model(case.electric.model)
    chained = CoupledPair(problem, case, model, solver="superlu", stability=False, average=False)
    states = chained.point(1000.0)
    for branch in ("loaded", "blocked"):
        alone = CoupledPair(problem, case, model, solver="superlu", stability=False, average=False)
        alone._q0 = states["free"].flow_rate
        x, _ = alone.steady(branch, 1000.0)           # no neighbour solved: a ramp of this branch alone
        assert len(alone.memory["free"]) == 0
        G_alone, G_chain = float(x[alone.system.ig]), float(states[branch].x[chained.system.ig])
        assert G_chain == pytest.approx(G_alone, rel=1e-6), branch
