"""Progress on long work (``ehdflow.io.progress``): an ETA from the measured cost of a state, ``ETA unknown`` before
one was measured, a heartbeat while a state runs, at most a line a minute on a non-terminal stream, and the
time averages' lines in the files' units with an estimate to the stated precision.

No solver runs: a fake clock (a number the test moves) and a fake stream (``io.StringIO``).
"""

from __future__ import annotations

import io
import time

import pytest

from ehdflow.config.units import ML_PER_MIN
from ehdflow.io.progress import (
    PLAIN_INTERVAL_S,
    AverageTracker,
    CurveMonitor,
    Heartbeat,
    StepProgress,
    eta_text,
    report_item,
)


class FakeClock:
    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        self.t += seconds


def lines(stream) -> list[str]:
    return stream.getvalue().splitlines()


def test_the_eta_is_the_median_cost_of_a_state_times_the_states_left():
    """Voltages of 5 states taking 100 s, 300 s, 200 s: 20, 60, 40 s a state, median 40 s; 2 voltages (10 states)
    left: 400 s. A cached voltage costs nothing and is not counted."""
    clock, out = FakeClock(), io.StringIO()
    p = StepProgress("curve", out, plain_interval=0.0, tty=False, clock=clock, states_per_item=5)
    assert p.eta(0, 5) is None and eta_text(p.eta(0, 5)) == "ETA unknown"
    clock.advance(0.01)
    p(1, 6, "voltages, 0.5 kV", measured=False)            # from the cache
    assert "ETA unknown" in lines(out)[-1]
    for dt, k in ((100, 2), (300, 3), (200, 4)):
        clock.advance(dt)
        p(k, 6, f"voltages, {k} kV")
    assert p.eta(4, 6) == pytest.approx(40.0 * 10)
    last = lines(out)[-1]
    assert last.startswith("curve: 4/6 voltages, 4 kV | 10:00 elapsed, ETA 06:40")
    assert "median 40 s a state, 15 measured" in last
    clock.advance(50)
    p(5, 6, "voltages, 5 kV")                                # 10 s a state: the median of 20 states stays 30-40
    assert p.eta(5, 6) == pytest.approx(5 * 30.0)
    clock.advance(50)
    p(6, 6, "voltages, 6 kV")
    assert lines(out)[-1].endswith("ETA 00:00")


def test_before_any_state_finished_the_eta_is_unknown_not_made_up():
    clock, out = FakeClock(), io.StringIO()
    p = StepProgress("curve", out, tty=False, clock=clock)
    assert "ETA unknown" in p.line(0, 3, "voltages")
    assert "--:--" not in p.line(0, 3, "voltages")


def test_a_non_terminal_stream_gets_at_most_a_line_a_minute():
    """Sixty items a second apart: the first, one a minute later, and the last."""
    assert PLAIN_INTERVAL_S == 60.0
    clock, out = FakeClock(), io.StringIO()
    p = StepProgress("job", out, tty=False, clock=clock)
    for k in range(1, 122):
        clock.advance(1.0)
        p(k, 121, f"item {k}")
    assert [ln.split(" |")[0] for ln in lines(out)] == ["job: 1/121 item 1", "job: 61/121 item 61",
                                                         "job: 121/121 item 121"]


def test_the_sweep_bar_prints_a_plain_line_a_minute_and_an_unknown_eta():
    from ehdflow.sweep.progress import Progress

    out = io.StringIO()
    bar = Progress(2, stream=out)
    assert bar.plain_interval == PLAIN_INTERVAL_S
    bar.update(running=1, force=True)
    assert "ETA unknown" in out.getvalue() and "--:--" not in out.getvalue()
    for _ in range(20):
        bar.update()                                        # a poll every few ms: throttled to the minute
    assert out.getvalue().count("\n") == 1


def test_a_terminal_keeps_the_redrawn_bar():
    out = io.StringIO()
    q = StepProgress("job", out, tty=True, clock=FakeClock())
    q(1, 2, "a")
    q(2, 2, "b")
    assert out.getvalue().startswith("\rjob: 1/2 a") and out.getvalue().endswith("\n")


def test_report_item_passes_measured_only_to_the_progress_that_takes_it():
    seen = []
    report_item(lambda d, t, s: seen.append((d, t, s)), 1, 2, "x", measured=False)
    report_item(None, 1, 2, "x")
    assert seen == [(1, 2, "x")]


def test_the_heartbeat_says_a_long_state_is_still_running():
    """Nothing printed for 60 s: a line naming the voltage and state with its time; another line printed resets
    the silence."""
    clock, out = FakeClock(), io.StringIO()
    hb = Heartbeat("curve", out, interval=60.0, clock=clock)
    assert hb.tick() is None                                 # nothing running
    hb.running("3 kV")
    hb.naming("blocked state")
    clock.advance(59.0)
    assert hb.tick() is None
    clock.advance(1.0)
    assert hb.tick() == "curve: still running 3 kV: blocked state | 01:00 in it, 01:00 elapsed"
    clock.advance(30.0)
    hb.printed()
    clock.advance(59.0)
    assert hb.tick() is None
    clock.advance(61.0)
    assert hb.tick() == "curve: still running 3 kV: blocked state | 03:30 in it, 03:30 elapsed"
    assert len(lines(out)) == 2


def test_the_heartbeat_thread_prints_during_a_silent_solve():
    out = io.StringIO()
    with Heartbeat("curve", out, interval=0.05, poll=0.01) as hb:
        hb.running("1 kV")
        time.sleep(0.3)
    assert "curve: still running 1 kV" in out.getvalue()
    n = len(lines(out))
    time.sleep(0.1)
    assert len(lines(out)) == n                              # stopped with the context


#: what the coupled solve prints for a time average (``ehdflow.coupled.pair`` around ``time_average``)
FREE = ("    free 3 kV, time average of Q [m²/s]: t = {t} s: mean 1.25e-05 ± {hw} (95 %, {status}, burn-in 2 windows, "
        "{steps} steps)")
BLOCKED = ("    blocked 3 kV, time average of Δp per pair [Pa]: t = {t} s: mean 43.8 ± {hw} (95 %, {status}, "
           "burn-in 2 windows, {steps} steps)")


def tracker(clock) -> AverageTracker:
    depth = 8e-3
    return AverageTracker(depth / ML_PER_MIN, 0.05, burn_in=2, limit=42, clock=clock)


def test_time_average_lines_are_per_pair_in_the_files_units():
    """Q: 1.25e-5 m²/s × 8 mm = 1e-7 m³/s = 6 mL/min per pair, its ± 2e-7 m²/s 0.096 mL/min; Δp in Pa."""
    clock = FakeClock()
    tr = tracker(clock)
    text = tr.line(FREE.format(t=0.5, hw="2e-07", status="imprecise", steps=100))
    assert text.startswith("free 3 kV time average: Q per pair 6 ± 0.096 mL/min (95 %, imprecise; 3 windows done, "
                           "1 averaged, t = 0.5 s)")
    assert "m²/s" not in text
    assert tr.line(BLOCKED.format(t=0.5, hw="1.2", status="converged", steps=100)).startswith(
        "blocked 3 kV time average: Δp per pair 43.8 ± 1.2 Pa (95 %, converged; 3 windows done")
    assert tr.line("    blocked 3 kV: leading eigenvalues [1+2j] 1/s") is None


def test_a_run_too_short_for_an_interval_prints_n_a_not_inf():
    tr = tracker(FakeClock())
    text = tr.line(BLOCKED.format(t=0.3, hw="inf", status="too_short", steps=40))
    assert "± n/a" in text and "inf" not in text and "to ±5 %: n/a" in text


def test_the_estimate_to_the_stated_precision_from_the_measured_windows():
    """Δp 43.8 ± 4.38 Pa after 3 averaged windows (burn-in 2 of 5): the target 5 % is 2.19 Pa, half the
    half-width, so 4 × 3 = 12 windows, 9 more; windows 30 s apart: 4:30. Then the target reached."""
    clock = FakeClock()
    tr = tracker(clock)
    for k, hw in enumerate(("9", "6", "4.38")):
        clock.advance(30.0)
        text = tr.line(BLOCKED.format(t=0.1 * k, hw=hw, status="imprecise", steps=10 * k))
    assert "5 windows done, 3 averaged" in text
    assert text.endswith("to ±5 %: ~9 windows more, ~04:30")
    clock.advance(30.0)
    assert tr.line(BLOCKED.format(t=0.4, hw="2", status="converged", steps=50)).endswith("to ±5 %: reached "
                                                                                         "(confirmed at the next "
                                                                                         "window)")


def test_an_estimate_beyond_the_window_limit_says_it_will_stop_imprecise():
    clock = FakeClock()
    tr = tracker(clock)
    for hw in ("40", "30"):
        clock.advance(10.0)
        text = tr.line(BLOCKED.format(t=0.1, hw=hw, status="imprecise", steps=10))
    assert "beyond the 42-window limit: it will stop imprecise" in text


def test_the_first_window_of_a_state_has_no_time_estimate_yet():
    tr = tracker(FakeClock())
    text = tr.line(BLOCKED.format(t=0.1, hw="4.38", status="imprecise", steps=10))
    assert "windows more, time n/a (one window measured)" in text


def test_the_curve_monitor_rewrites_the_solver_lines_and_feeds_the_heartbeat():
    clock, out = FakeClock(), io.StringIO()
    mon = CurveMonitor("pc", ["1 kV", "2 kV"], tracker(clock), states_per_item=5, stream=out, clock=clock,
                       heartbeat_s=60.0)
    clock.advance(61.0)
    assert mon.heartbeat.tick() == "pc: still running 1 kV | 01:01 in it, 01:01 elapsed"
    mon.detail("    blocked 1 kV: leading eigenvalues [1+2j] 1/s")
    clock.advance(30.0)
    mon.detail(BLOCKED.format(t=0.5, hw="inf", status="too_short", steps=10))
    clock.advance(59.0)
    assert mon.heartbeat.tick() is None                      # a line 59 s ago
    clock.advance(1.0)
    assert mon.heartbeat.tick().startswith("pc: still running 1 kV: blocked state | 02:31 in it")
    mon(1, 2, "voltages, 1 kV")
    assert "ETA 02:31" in lines(out)[-1]                     # 151 s a voltage, one left
    clock.advance(60.0)
    assert mon.heartbeat.tick() == "pc: still running 2 kV | 01:00 in it, 03:31 elapsed"
    mon(2, 2, "voltages, 2 kV")
    clock.advance(600.0)
    assert mon.heartbeat.tick() is None                      # the curve is done: no heartbeat while it writes
    got = lines(out)
    assert got[1] == "pc: blocked 1 kV: leading eigenvalues [1+2j] 1/s"
    assert got[2].startswith("pc: blocked 3 kV time average: Δp per pair 43.8 ± n/a (95 %, too_short; 3 windows")


def test_a_state_that_prints_nothing_is_named_by_its_start_line():
    """The pair announces every state ("blocked 2 kV: solving"): a continuation that prints nothing for
    minutes is named by the heartbeat, not the state before it (which it was: "flow_0.25 state" for 7 minutes
    of the blocked state's continuation at 4.5 kV)."""
    from types import SimpleNamespace

    from ehdflow.coupled.pair import CoupledPair

    clock, out = FakeClock(), io.StringIO()
    mon = CurveMonitor("pc", ["2 kV"], tracker(clock), states_per_item=2, stream=out, clock=clock, heartbeat_s=60.0)
    seen = []
    pair = CoupledPair(None, SimpleNamespace(solver=SimpleNamespace(direct_solver="auto", nonlinear_tol=1e-8,
                                                                     max_nonlinear=60)), None, log=mon.detail)
    pair.solve_state = lambda branch, voltage: seen.append(branch) or SimpleNamespace(flow_rate=1.0)
    pair.point(2e3)
    assert seen == list(pair.branches)
    clock.advance(61.0)
    assert mon.heartbeat.tick().startswith(f"pc: still running 2 kV: {pair.branches[-1]} state")
    assert f"pc: {pair.branches[0]} 2 kV: solving" in lines(out)


def test_the_pump_curve_job_builds_its_monitor_from_the_case():
    """The job's monitor: one item per voltage, a voltage's states, the flow per pair in mL/min (× depth)."""
    from ehdflow.config.case import load_case
    from ehdflow.jobs.pump_curve import curve_monitor

    case = load_case("cases/paper_pump_curve.toml", ["pump.voltage_max_kV=3", "pump.characteristic_points=5"])
    out = io.StringIO()
    mon = curve_monitor(case, "pc", stream=out)
    assert mon.items == ["1 kV", "2 kV", "3 kV"] and mon.step.states_per_item == 5
    assert mon.average.flow_factor == pytest.approx(case.geometry.depth_mm * 1e-3 / ML_PER_MIN, rel=1e-12)
    assert mon.average.rel_target == case.pump.average_rel_interval and mon.average.limit == 42


def test_the_real_time_average_lines_are_read_and_counted():
    """``time_average`` on a one-unknown system (tests/test_time_average_precision.py's) logs through the
    coupled pair's prefix; every line is recognised, its windows counted as the loop counts them (2 fixed
    burn-in windows, then one line a window) and the last one (converged) says so."""
    import numpy as np

    from ehdflow.numerics.solvers.bdf import time_average
    from tests.test_time_average_precision import Decay

    rng = np.random.default_rng(1)
    values = iter(10.0 + rng.normal(0.0, 1.0, 20000))
    raw = []
    avg = time_average(Decay(), 0.0, np.ones(1), lambda x: next(values), dt=1.0 / 16, window=1.0, rel_ci=0.05,
                       rtol_time=1e3, log=lambda m: raw.append(f"    blocked 2 kV, time average of Δp per pair [Pa]: "
                                                               f"{m.strip()}"))[0]
    tr = tracker(FakeClock())
    out = [tr.line(r) for r in raw]
    windows = round(avg.t_end)                       # 1 s windows: burn-in + averaged
    assert all(out) and len(out) == windows - 2
    assert f"{windows} windows done, {avg.windows} averaged" in out[-1]
    assert "converged" in out[-1] and out[-1].endswith("reached (confirmed at the next window)")


def test_a_curve_opens_with_an_unknown_eta_and_its_states():
    clock, out = FakeClock(), io.StringIO()
    mon = CurveMonitor("pc", ["1 kV", "2 kV", "3 kV"], None, states_per_item=5, stream=out, clock=clock,
                       heartbeat_s=3600.0)
    with mon:
        clock.advance(1.0)
    assert lines(out) == ["pc: 0/3 voltages (5 states each) | 00:00 elapsed, ETA unknown"]
