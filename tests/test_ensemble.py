"""Time averages from several independent trajectories: the pooled estimate (``numerics.output_analysis.
pool_estimates``) and the ensemble run (``numerics.solvers.ensemble``) on the time average's one-unknown system."""

from __future__ import annotations

import numpy as np
import pytest

from ehdflow.numerics.output_analysis import estimate_mean, pool_estimates


def ar1(seed, n=4000, phi=0.9, mu=10.0, sd=1.0, trend=0.0):
    rng = np.random.default_rng(seed)
    e = rng.normal(0.0, sd * np.sqrt(1 - phi ** 2), n)
    y = np.empty(n)
    y[0] = rng.normal(0.0, sd)
    for i in range(1, n):
        y[i] = phi * y[i - 1] + e[i]
    return mu + y + trend * np.arange(n) / n


def pooled(series, confidence=0.95, rel_target=0.05):
    est = [estimate_mean(y, confidence=confidence, rel_target=rel_target) for y in series]
    return pool_estimates([e.mean for e in est], [e.half_width for e in est], [e.batches for e in est],
                          [e.status for e in est], confidence, rel_target, [e.method for e in est]), est


def test_the_pooled_interval_covers_the_true_mean_at_its_stated_rate():
    """AR(1), φ = 0.9 (τ = 19 samples), four trajectories of 4000 samples: at 95 % the pooled interval covers
    μ = 10 in at least 90 of 100 seeds, and is about half as wide as one trajectory's."""
    covered, ratios, methods = 0, [], []
    for seed in range(100):
        pe, est = pooled([ar1(1000 * seed + k) for k in range(4)])
        assert pe.trajectories == 4
        methods.append(pe.method)
        covered += abs(pe.mean - 10.0) <= pe.half_width
        ratios.append(pe.half_width / np.median([e.half_width for e in est]))
    assert covered >= 90
    assert 0.35 <= np.median(ratios) <= 0.65                 # 1/√4 = 0.5
    assert methods.count("pooled_batch_means") >= 95         # Cochran's Q at 1 %: few false alarms


def test_one_trajectory_pools_to_itself():
    y = ar1(3)
    e = estimate_mean(y)
    pe = pool_estimates([e.mean], [e.half_width], [e.batches], [e.status])
    assert pe.mean == pytest.approx(e.mean, rel=1e-12)
    assert pe.half_width == pytest.approx(e.half_width, rel=1e-12)
    assert pe.status == e.status


def test_trajectories_on_two_attractors_are_inconsistent_and_the_interval_spans_their_spread():
    series = [ar1(1), ar1(2), ar1(3, mu=12.0), ar1(4, mu=12.0)]
    pe, _ = pooled(series)
    assert pe.status == "inconsistent" and not pe.converged
    assert pe.consistency_p < 0.05
    assert pe.method == "between_trajectories" and pe.half_width > 1.0     # the 10/12 split, not ± 0.2


def test_a_drifting_trajectory_makes_the_pool_drifting():
    pe, est = pooled([ar1(1), ar1(2), ar1(3, trend=5.0)])
    assert "drifting" in [e.status for e in est]
    assert pe.status == "drifting"


def test_trajectories_without_a_standard_error_fall_back_to_their_spread():
    pe = pool_estimates([10.0, 10.2, 9.9], [0.1, 0.1, 0.1], [0, 0, 0], ["converged"] * 3,
                        methods=["range"] * 3, rel_target=0.05)
    assert pe.method == "between_trajectories" and pe.dof == 2
    assert pe.mean == pytest.approx(np.mean([10.0, 10.2, 9.9]))
    assert pe.half_width == pytest.approx(4.302653 * np.std([10.0, 10.2, 9.9], ddof=1) / np.sqrt(3), rel=1e-5)
    with pytest.raises(ValueError, match="at least one"):
        pool_estimates([], [], [], [])
