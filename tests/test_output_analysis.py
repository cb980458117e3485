"""The mean of a correlated series and its interval (ehdflow.numerics.output_analysis), on synthetic signals.

AR(1) signals y_t = μ + φ (y_{t−1} − μ) + e_t with φ = 0.9 (integrated autocorrelation time
(1 + φ)/(1 − φ) = 19 samples), started in their stationary distribution, have a known mean μ."""

import numpy as np
import pytest
from scipy.signal import lfilter

from ehdflow.numerics.output_analysis import (
    STATUSES,
    estimate_mean,
    integrated_time,
    mser_truncation,
    naive_interval,
)

MU, PHI, SD = 10.0, 0.9, 1.0


def ar1(seed, n, phi=PHI, mu=MU, sd=SD):
    """An AR(1) series of stationary standard deviation ``sd`` about ``mu``."""
    rng = np.random.default_rng(seed)
    e = rng.normal(0.0, sd * np.sqrt(1.0 - phi ** 2), n)
    return mu + lfilter([1.0], [1.0, -phi], e, zi=[phi * rng.normal(0.0, sd)])[0]


def test_the_interval_covers_the_mean_of_a_correlated_signal_at_its_stated_rate():
    """100 seeds, 4000 samples (≈ 210 correlation times): measured 92 of 100 intervals cover μ (943 of 1000
    seeds; 928 of 1000 at 1000 samples, 946 at 8000), 98 runs converged (the other two called drifting: the
    trend test refuses about 5 % of stationary runs)."""
    res = [estimate_mean(ar1(s, 4000), confidence=0.95, rel_target=0.05) for s in range(100)]
    covered = sum(abs(r.mean - MU) <= r.half_width for r in res)
    assert covered >= 90
    assert sum(r.converged for r in res) >= 90
    assert all(r.status in STATUSES for r in res)
    assert all(10 <= r.batches <= 30 for r in res)
    taus = [r.used / r.effective_samples for r in res]
    assert np.median(taus) == pytest.approx((1 + PHI) / (1 - PHI), rel=0.25)   # the batch-means estimate of τ


def test_the_naive_iid_interval_covers_far_less_on_the_same_signal():
    """t s/√n ignores the correlation: too narrow by √19 ≈ 4.4, so it covers μ about P(|Z| < 0.45) ≈ 35 %
    of the time (measured 38 of 100), which is why the batch means are needed."""
    covered = sum(abs(ar1(s, 4000).mean() - MU) <= naive_interval(ar1(s, 4000)) for s in range(100))
    assert covered < 60


def test_a_higher_confidence_gives_a_wider_interval_and_the_95_percent_one_beside_it():
    y = ar1(7, 4000)
    r95, r99 = estimate_mean(y, 0.95), estimate_mean(y, 0.99)
    assert r99.half_width > r95.half_width
    assert r99.half_width_95 == pytest.approx(r95.half_width)
    assert r99.confidence == 0.99


def test_a_planted_initial_transient_is_cut_off_and_the_coverage_holds():
    """y + 10 σ exp(−t/100): the transient is worth 10 σ · 100 / 4000 = 0.25 σ on the whole-run mean, 3.6
    standard errors. MSER drops at least 130 samples on every seed (1.3 decay times, median 336); measured
    94 of 100 intervals cover μ."""
    t = np.arange(4000)
    res = [estimate_mean(ar1(s, 4000) + 10.0 * SD * np.exp(-t / 100.0)) for s in range(100)]
    assert min(r.truncated for r in res) >= 100
    assert sum(abs(r.mean - MU) <= r.half_width for r in res) >= 90
    bias = 10.0 * SD * np.exp(-t / 100.0).mean()      # of the whole-run mean, without a burn-in
    assert bias > 1.5 * np.median([r.half_width for r in res])


def test_mser_finds_the_end_of_a_level_shift():
    y = np.r_[np.full(200, 5.0), np.full(800, 1.0)] + np.random.default_rng(0).normal(0.0, 0.1, 1000)
    d, edge = mser_truncation(y, 5)
    assert 200 <= d < 300 and not edge                 # never inside the shift; MSER may cut a little more


def test_a_drifting_signal_is_refused():
    """A linear trend of 2 σ over the run (beside the 5 % target of μ = 10, 0.5): drifting on every seed."""
    t = np.arange(4000)
    res = [estimate_mean(ar1(s, 4000) + 2.0 * SD * t / t.size) for s in range(50)]
    assert all(r.status == "drifting" for r in res)
    assert not any(r.converged for r in res)


def test_a_short_run_is_too_short_and_never_converged():
    """150 samples, about 8 correlation times: fewer than 10 batches of 3 τ."""
    res = [estimate_mean(ar1(s, 150)) for s in range(100)]
    assert all(r.status == "too_short" for r in res)
    assert all(r.half_width == float("inf") and not r.converged for r in res)


def test_the_5_kV_window_means_are_too_short():
    """The eight window means of the 5 kV state at Q₀/2 (docs/coupled.md) cannot give an interval."""
    r = estimate_mean([18.7, 26.1, 26.4, 24.3, 22.9, 23.9, 23.1, 26.2], mser_batch=1)
    assert r.status == "too_short"


def test_an_imprecise_stationary_run_is_not_converged():
    r = estimate_mean(ar1(3, 4000), rel_target=1e-3)
    assert r.status == "imprecise" and not r.converged and np.isfinite(r.half_width)


def test_a_constant_signal_converges_with_a_zero_interval():
    r = estimate_mean(np.full(500, 3.0))
    assert r.converged and r.mean == 3.0 and r.half_width == 0.0


def test_a_deterministic_approach_to_a_limit_is_bounded_by_its_range():
    """Window means approaching their limit smoothly (no noise: a limit cycle settling) are correlated over
    the whole run, so batch means cannot give an interval; every one within half the target gives a bound."""
    t = np.arange(60)
    r = estimate_mean(MU + 1e-4 * np.exp(-t / 20.0), mser_batch=1)
    assert r.converged and r.method == "range" and r.half_width < 1e-4
    r = estimate_mean(MU + 1.0 * np.exp(-t / 20.0), mser_batch=1)   # 0.12 above its limit: the bound reaches it
    assert r.converged and abs(r.mean - MU) <= r.half_width <= 0.05 * MU
    assert estimate_mean(MU + 3.0 * np.exp(-t / 20.0), mser_batch=1).status == "too_short"


def test_whole_units_make_the_batches():
    """Batches are made of whole units (windows), so a sine of period ``unit`` averages out in each."""
    n, unit = 6000, 20
    t = np.arange(n)
    y = MU + 5.0 * np.sin(2 * np.pi * t / unit) + np.random.default_rng(1).normal(0.0, 0.1, n)
    r = estimate_mean(y, unit=unit, mser_batch=unit)
    assert r.batch_size % unit == 0 and r.used % unit == 0
    assert r.converged and abs(r.mean - MU) <= r.half_width < 0.01


def test_integrated_time_of_white_noise_and_ar1():
    assert integrated_time(np.random.default_rng(0).normal(size=20000)) == pytest.approx(1.0, abs=0.1)
    assert integrated_time(ar1(0, 100000)) == pytest.approx(19.0, rel=0.1)


def test_a_confidence_outside_0_1_is_refused():
    with pytest.raises(ValueError, match="confidence"):
        estimate_mean(np.ones(100), confidence=1.0)
