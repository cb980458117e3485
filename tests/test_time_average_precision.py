"""The time average's loop runs to the precision it is given (``numerics.solvers.bdf.time_average``), on a
one-unknown system whose observed quantity is a sampled synthetic signal: no coupled solve."""

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp

from ehdflow.numerics.solvers.bdf import time_average, window_bins

STEPS = 16                     # steps a window (the step is window/16 from the start)


class Decay:
    """ẋ = −x: a system of the solver protocol whose state the signal below ignores."""

    nonnegative = slice(0, 0)

    def evaluate(self, x, voltage, jacobian=True):
        return x.copy(), (sp.csc_matrix(np.eye(1)) if jacobian else None)

    def mass(self):
        return np.ones(1)

    def scales(self, voltage):
        return np.ones(1)

    def unknown_scales(self, voltage, x):
        return np.ones(1)


def signal(seed=0, phi=0.5, mu=10.0, sd=1.0, trend=0.0, transient=0.0, n=20000):
    """observe(x) giving, step after step, μ + an AR(1) value (+ ``trend`` a window, + ``transient`` decaying
    over 3 windows)."""
    rng = np.random.default_rng(seed)
    e = rng.normal(0.0, sd * np.sqrt(1 - phi ** 2), n)
    y = np.empty(n)
    y[0] = rng.normal(0.0, sd)
    for i in range(1, n):
        y[i] = phi * y[i - 1] + e[i]
    k = np.arange(n)
    y += mu + trend * k / STEPS + transient * np.exp(-k / (3.0 * STEPS))
    it = iter(y)
    return lambda x: next(it)


def average(obs, rel_ci, confidence=0.95, log=None):
    return time_average(Decay(), 0.0, np.ones(1), obs, dt=1.0 / STEPS, window=1.0, rel_ci=rel_ci,
                        confidence=confidence, rtol_time=1e3, log=log)[0]


def test_the_loop_stops_at_the_second_window_in_a_row_that_reaches_the_stated_precision():
    lines = []
    avg = average(signal(1), 0.05, log=lines.append)
    assert avg.status == "converged" and avg.converged
    assert avg.ci <= 0.05 * abs(avg.mean)
    assert avg.t_end < 42.0                              # before the window limit
    hits = [", converged," in s for s in lines]
    assert hits[-2:] == [True, True] and not any(a and b for a, b in zip(hits[:-2], hits[1:-1]))
    assert abs(avg.mean - 10.0) <= 3 * avg.ci95
    assert avg.effective_samples > 0 and avg.batches >= 10


def test_a_tighter_target_runs_longer_and_is_reported_imprecise_at_the_limit():
    loose, tight = average(signal(1), 0.05), average(signal(1), 0.002)
    assert tight.t_end > loose.t_end
    assert tight.t_end == pytest.approx(42.0)           # 2 + 40 windows
    assert tight.status == "imprecise" and not tight.converged
    assert tight.ci > 0.002 * abs(tight.mean)


def test_a_drifting_signal_runs_to_the_limit_and_is_refused():
    avg = average(signal(2, trend=0.05), 0.05)          # +2 over the 40 windows, beside a target of 0.5
    assert avg.status == "drifting" and not avg.converged
    assert avg.t_end == pytest.approx(42.0)


def test_the_burn_in_is_found_in_the_data():
    avg = average(signal(3, transient=20.0), 0.05)      # 20 σ decaying over 3 windows
    assert avg.burn_in_s >= 6.0                          # beyond the 2 fixed windows
    assert avg.converged and abs(avg.mean - 10.0) <= 3 * avg.ci95


def test_the_interval_at_another_confidence_is_named_as_such():
    avg = average(signal(4), 0.05, confidence=0.8)
    assert avg.confidence == 0.8 and avg.ci < avg.ci95
    d = avg.as_dict("q")
    assert d["average_confidence"] == 0.8 and d["q_ci"] == avg.ci and d["q_ci95"] == avg.ci95
    assert d["average_status"] == avg.status and d["average_burn_in_s"] == avg.burn_in_s


def test_window_bins_are_exact_integrals_of_the_held_samples():
    t = np.array([0.0, 0.1, 0.35, 0.5, 1.0])
    v = np.array([1.0, 2.0, 3.0, 4.0])
    b = window_bins(t, v, 4)
    assert b == pytest.approx([(0.1 * 1 + 0.15 * 2) / 0.25, (0.1 * 2 + 0.15 * 3) / 0.25, 4.0, 4.0])
    assert b.mean() == pytest.approx(np.average(v, weights=np.diff(t)))


def test_the_pair_runs_its_time_average_to_the_case_precision(monkeypatch):
    """``CoupledPair._average`` passes ``[pump] average_rel_interval`` and ``average_confidence`` on."""
    import ehdflow.coupled.pair as pair_mod
    from ehdflow.config.case import case_from_dict

    case = case_from_dict({"pump": {"average_rel_interval": 0.03, "average_confidence": 0.9}})
    seen = {}

    def fake(system, voltage, x0, observe, dt, window, **kw):
        seen.update(kw)
        return "avg", x0, None

    monkeypatch.setattr(pair_mod, "time_average", fake)
    pair = pair_mod.CoupledPair(SimpleNamespace(pair_length=1e-3), case, model=None)
    pair.system = SimpleNamespace(charge=SimpleNamespace(transit_time=lambda v: 1e-2), nonnegative=slice(0, 0),
                                  unknown_scales=lambda v, x: np.ones_like(x), ig=0, flow_rate=lambda x: 0.0)
    pair._average("blocked", 1e3, np.ones(3), None, 10.0)
    assert seen["rel_ci"] == 0.03 and seen["confidence"] == 0.9
    assert pair_mod.CoupledPair(None, case, None, rel_ci=0.1).precision == (0.1, 0.9)
    assert pair_mod.CoupledPair(None, case_from_dict({}), None).precision == (0.05, 0.95)


def test_a_time_averaged_sample_carries_its_status_and_its_interval_at_the_stated_confidence():
    from ehdflow.numerics.solvers.bdf import TimeAverage
    from ehdflow.pump.curve import _average_columns, interval_columns
    from ehdflow.pump.pair import _sample

    avg = TimeAverage(mean=50.0, rms=3.0, ci95=0.4, t_start=1.0, t_end=3.0, windows=20, converged=False,
                      steps=100, factorisations=2, ci=0.3, confidence=0.9, status="imprecise", burn_in_s=0.5,
                      effective_samples=40.0, batches=12, rel_target=0.005)
    c = _average_columns(_sample("blocked", 0.0, 50.0, 1e-4, 1e-7, "time_averaged", avg), 8e-3)
    assert c["pressure_rise_per_pair_Pa_ci95"] == 0.4 and c["pressure_rise_per_pair_Pa_ci"] == 0.3
    assert c["average_confidence"] == 0.9 and c["average_status"] == "imprecise" and c["average_burn_in_s"] == 0.5
    short = TimeAverage(mean=2e-5, rms=3e-6, ci95=float("inf"), t_start=1.0, t_end=3.0, windows=8, converged=False,
                        steps=100, factorisations=2, ci=float("inf"), confidence=0.9, status="too_short")
    free = {"branch": "free", **_average_columns(_sample("free", 2e-5, 0.0, 1e-4, 1e-7, "time_averaged", short),
                                                 8e-3)}
    rec = {"characteristic": [free, {"branch": "blocked", **c}], "pressure_per_pair_Pa": 50.0,
           "flow_rate_per_pair_mL_min": 9.6}
    cols = interval_columns(rec, {"pressure_Pa": 500.0, "flow_rate_mL_min": 9.6})
    assert cols["dp0_ci95_Pa"] == pytest.approx(4.0) and cols["dp0_ci_Pa"] == pytest.approx(3.0)
    assert cols["average_confidence"] == 0.9 and cols["dp0_average_status"] == "imprecise"
    assert cols["Q0_ci95_mL_min"] is None and cols["Q0_ci_mL_min"] is None       # too short: no interval
    assert cols["Q0_average_status"] == "too_short"
