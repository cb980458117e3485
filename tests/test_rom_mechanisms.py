"""Optional mechanisms of the ring model: off by default, unchanged model when off, and each one when on.

* unchanged when off: three runs (rolling; arc layout with stiction; near the
  threshold, with stick, forward and backward modes) end in the final states
  the model gave before the mechanisms existed (recorded at commit 7b67fec;
  1e-12 relative, far below the integrator's 1e-6, so any change to the
  right-hand side or the step sequence shows), and switched-off mechanisms
  with non-default parameters give bit-identical results;
* pump decay: under DC the pump's health follows h = f + (1 - f) exp(-t/tau_d)
  and recovers as 1 - (1 - h0) exp(-t/tau_r) with the pump off;
* electrode-arc positions: moving an arc by c moves its wetted-pair curve by c;
* normal force: the accelerations solve the theta row with the rolling
  resistance k1 R1 N, N = (m1 + m2) g + m2 d^2/dt^2(-r cos psi).
"""

import math
from dataclasses import fields, replace

import numpy as np
import pytest

from ehdflow.config.ring import ClassifierSection, MechanismsSection
from ehdflow.config.schema import build_section
from rom import RingModel, load_params, params_from_dict, simulate
from rom.params import Classifier, Mechanisms, _classifier, _mechanisms
from rom.statics import static_lift

P = load_params()

#: final states (theta, phi, theta', phi', p) before the mechanisms were added
GOLDEN = {
    "uniform_70": ([0.7575919197846064, 0.8093598261913589, 0.44372173867250186, -0.009117408644457176,
                    1.3395122851885815], 1),
    "arc_50_stiction": ([2.0295033827786972, 2.0625718165108102, 1.0032713577706227, 0.31085856671300877,
                         0.2904586397000385], 1),
    "near_threshold": ([0.028298057536020348, 0.056009612409823675, 0.019071143518044658,
                        -0.39552101486058217, 0.36569741074260786], 30),
}


def golden_runs(params):
    arc = replace(params, electrodes=replace(params.electrodes, layout="arc"),
                  ring=replace(params.ring, static_resistance_ratio=1.5))
    return {"uniform_70": (params, 4.5e3, 0.7), "arc_50_stiction": (arc, 5.0e3, 0.5),
            "near_threshold": (params, 3.6e3, 0.6)}


def run(params, voltage, duty, duration=3.0):
    m = RingModel.from_params(params)
    return simulate(m, voltage, 5.0, duty, duration, rtol=params.simulation.rtol, atol=params.simulation.atol)


def test_defaults_are_off_and_match_the_case_file_sections():
    assert Mechanisms() == _mechanisms(build_section(MechanismsSection, "mechanisms", {}))
    assert Classifier() == _classifier(build_section(ClassifierSection, "classifier", {}))
    assert not P.mechanisms.any_on and P.pump.internal_resistance == 0.0
    m = RingModel.from_params(P)
    assert m.plain and m.state_size == 5


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_model_unchanged_when_off(name):
    params, v, d = golden_runs(P)[name]
    res = run(params, v, d)
    state, switches = GOLDEN[name]
    assert res.switches == switches
    # the recorded state is reproduced to round-off of the event location and the library build (1.5e-11
    # seen between numpy builds on the same code); a change of the model moves it by the integrator's
    # own error (rtol 1e-7) or more, so 1e-9 still catches any change
    np.testing.assert_allclose(res.final_state, state, rtol=1e-9, atol=1e-13)
    assert res.pump_health is None


def switched_off_with_parameters(params):
    """Every switch off, every parameter of the mechanisms away from its default."""
    mech = replace(params.mechanisms, pump_decay_time=0.05, pump_recovery_time=0.3, pump_decay_floor=0.1,
                   arc_centres=(1.0, -2.0))
    return replace(params, mechanisms=mech)


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_switched_off_parameters_do_nothing(name):
    params, v, d = golden_runs(P)[name]
    a = run(params, v, d)
    b = run(switched_off_with_parameters(params), v, d)
    for f in ("t", "theta", "phi", "omega", "phi_rate", "pressure", "mode"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


@pytest.mark.parametrize("switch, effect", [("pump_decay", 1e-2), ("electrode_arc_positions", 1e-2),
                                           ("normal_force_acceleration", 3e-6)])
def test_each_switch_on_changes_the_motion(switch, effect):
    """Guard: each switch reaches the dynamics (else the off-tests would prove nothing).

    The normal force's effect on the shipped robot is real but tiny (1.4e-5 rad of ring angle after 5 s at
    5 kV, 50 %; the integrator's noise at rtol 1e-10 is ~1e-9 rad).
    """
    params = replace(P, electrodes=replace(P.electrodes, layout="arc"))
    mech = replace(params.mechanisms, **{switch: True}, pump_decay_time=0.5, arc_centres=(0.5, -0.5))
    on = simulate(RingModel.from_params(replace(params, mechanisms=mech)), 5e3, 5.0, 0.5, 5.0, rtol=1e-10,
                  atol=1e-13)
    off = simulate(RingModel.from_params(params), 5e3, 5.0, 0.5, 5.0, rtol=1e-10, atol=1e-13)
    assert np.max(np.abs(on.theta - off.theta)) > effect


def test_mechanisms_from_the_case_file():
    from ehdflow.config.files import read_toml
    from rom.params import PAPER_ROBOT

    raw = read_toml(PAPER_ROBOT, "params")
    raw["mechanisms"] = {"pump_decay": True, "pump_decay_time_s": 2.0, "pump_recovery_time_s": 0.5,
                         "pump_decay_floor": 0.3, "electrode_arc_positions": True, "outer_arc_centre_deg": 90.0,
                         "inner_arc_centre_deg": -45.0, "normal_force_acceleration": True}
    raw["pump"]["internal_resistance_Pa_s_m3"] = 1e6
    p = params_from_dict(raw, base_dir=PAPER_ROBOT.parent)
    m = RingModel.from_params(p)
    assert m.decay == (2.0, 0.5, 0.3) and m.normal_force and m.pump_resistance == 1e6
    assert m.arc_centres == pytest.approx((math.pi / 2, -math.pi / 4))
    assert not m.plain and m.state_size == 6


# ------------------------------------------------------------------ pump decay (a hypothesis)
def test_pump_decay_and_recovery_follow_their_time_constants():
    tau_d, tau_r, floor = 0.4, 0.25, 0.3
    p = replace(P, mechanisms=replace(P.mechanisms, pump_decay=True, pump_decay_time=tau_d,
                                      pump_recovery_time=tau_r, pump_decay_floor=floor))
    m = RingModel.from_params(p)
    dc = simulate(m, 4.5e3, 5.0, 1.0, 2.0, rtol=1e-9, atol=1e-12)
    expected = floor + (1 - floor) * np.exp(-dc.t / tau_d)
    assert np.max(np.abs(dc.pump_health - expected)) < 1e-6
    # then switched off: recovery from where DC left it
    h0 = dc.final_state[5]
    off = simulate(m, 0.0, 5.0, 1.0, 1.0, y0=dc.final_state, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(off.pump_health - (1 - (1 - h0) * np.exp(-off.t / tau_r)))) < 1e-6
    # the pump pressure is the decayed target through the first-order lag tau_p
    p0, tp = p.pump.curve.pressure_per_pair(4.5e3) * m.wetted_pairs(0.0), m.pump_time
    t = dc.t
    lagged = p0 * (floor * (1 - np.exp(-t / tp))
                   + (1 - floor) * tau_d / (tau_d - tp) * (np.exp(-t / tau_d) - np.exp(-t / tp)))
    assert np.max(np.abs(dc.pressure - lagged)) < 1e-6 * p0


# ------------------------------------------------------------------ electrode-arc positions
def test_arc_positions_shift_the_wetted_pairs():
    arc = replace(P, electrodes=replace(P.electrodes, layout="arc"))
    at_mark = RingModel.from_params(arc)
    c = (0.7, -1.1)
    moved = RingModel.from_params(replace(arc, mechanisms=replace(arc.mechanisms, electrode_arc_positions=True,
                                                                   arc_centres=c)))
    outer_only = replace(at_mark, pairs=(10, 0))
    moved_outer = replace(moved, pairs=(10, 0))
    for phi in np.linspace(-3, 3, 13):
        assert moved_outer.wetted_pairs(phi + c[0]) == pytest.approx(outer_only.wetted_pairs(phi), abs=1e-12)
    assert moved.wetted_pairs(0.0) < at_mark.wetted_pairs(0.0)
    # statics sees the positions too: arcs away from the bottom lift the slug less at 5 kV
    on = replace(arc, mechanisms=moved_params_mech(arc, (math.pi, math.pi)))
    assert static_lift(on, 5e3).wetted_pairs < static_lift(arc, 5e3).wetted_pairs


def moved_params_mech(params, centres):
    return replace(params.mechanisms, electrode_arc_positions=True, arc_centres=centres)


# ------------------------------------------------------------------ normal force with the slug's acceleration
@pytest.mark.parametrize("mode", [1, -1])
def test_normal_force_accelerations_solve_the_theta_row(mode):
    p = replace(P, mechanisms=replace(P.mechanisms, normal_force_acceleration=True))
    m = RingModel.from_params(p)
    rng = np.random.default_rng(3)
    lever = m.rolling_torque / (m.total_mass * m.gravity)
    for _ in range(20):
        th, ph = rng.uniform(-1, 1, 2)
        w1, w2 = rng.uniform(-3, 3, 2)
        press = rng.uniform(0, 30)
        y = [th, ph, w1, w2, press]
        _, _, thdd, phdd, _ = m.rhs_factory(mode, 0.0)(0.0, y)
        psi, psid, psidd = ph - th, w2 - w1, phdd - thdd
        normal = m.total_mass * m.gravity + m.slug_mass * m.com_radius * (
            math.sin(psi) * psidd + math.cos(psi) * psid**2)
        mm = m.mass_matrix(psi)
        grav = m.slug_mass * m.gravity * m.com_radius * math.sin(psi)
        f_th = m.a * math.sin(psi) * psid**2 + grav - mode * lever * normal - m.ring_viscous * w1
        f_ph = press * m.area * m.channel_radius - m.channel_damping * w2 - grav
        res = mm @ [thdd, phdd] - [f_th, f_ph]
        assert np.max(np.abs(res)) < 1e-12 * (abs(f_th) + abs(f_ph) + 1e-9)
    # and off, the resistance is the weight's: the plain right-hand side
    plain = RingModel.from_params(P)
    y = [0.1, 0.5, 1.0, -2.0, 10.0]
    a = plain.rhs_factory(mode, 0.0)(0.0, y)
    b = replace(m, normal_force=False).rhs_factory(mode, 0.0)(0.0, y)
    assert a == b and a != m.rhs_factory(mode, 0.0)(0.0, y)


def test_normal_force_scales_the_breakaway_torque():
    p = replace(P, mechanisms=replace(P.mechanisms, normal_force_acceleration=True))
    m = RingModel.from_params(p)
    y = [0.0, 0.4, 0.0, 2.0, 5.0]
    phidd = m.rhs_factory(0, 0.0)(0.0, y)[3]
    psi = y[1]
    n = m.total_mass * m.gravity + m.slug_mass * m.com_radius * (math.sin(psi) * phidd + math.cos(psi) * 4.0)
    assert m.breakaway_at(y, 5.0) == pytest.approx(m.breakaway_torque * n / (m.total_mass * m.gravity),
                                                   rel=1e-12)
    assert RingModel.from_params(P).breakaway_at(y, 5.0) == RingModel.from_params(P).breakaway_torque


def test_every_mechanism_field_is_documented_as_a_case_key():
    keys = {f.name for f in fields(MechanismsSection)}
    assert {"pump_decay", "electrode_arc_positions", "normal_force_acceleration"} <= keys
    assert all(f.default is False for f in fields(MechanismsSection) if f.type in (bool, "bool"))
