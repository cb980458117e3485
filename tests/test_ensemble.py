"""Time averages from several independent trajectories: the pooled estimate (``numerics.output_analysis.
pool_estimates``) and the ensemble run (``numerics.solvers.ensemble``) on the time average's one-unknown system."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from ehdflow.numerics.output_analysis import estimate_mean, pool_estimates
from ehdflow.numerics.solvers.bdf import time_average
from ehdflow.numerics.solvers.ensemble import EnsembleExecution, ensemble_average, perturbed_starts
from tests.test_output_analysis import ar1 as ar1_series


def ar1(seed, n=4000, phi=0.9, mu=10.0, sd=1.0, trend=0.0):
    """The output-analysis tests' AR(1) series, plus a linear ``trend`` over the run."""
    return ar1_series(seed, n, phi, mu, sd) + trend * np.arange(n) / n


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
    assert methods.count("pooled_batch_means") >= 95         # Welch's test at 1 %: few false alarms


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


def test_deterministic_bounds_pool_to_the_widest_plus_the_spread():
    pe = pool_estimates([10.0, 10.2], [0.15, 0.1], [0, 0], ["converged"] * 2, methods=["range"] * 2)
    assert pe.method == "range" and pe.mean == pytest.approx(10.1)
    assert pe.half_width == pytest.approx(0.15 + 0.1) and pe.status == "converged"


def test_trajectories_without_a_standard_error_fall_back_to_their_spread():
    pe = pool_estimates([10.0, 10.2, 9.9], [0.1, 0.1, 0.1], [0, 0, 0], ["converged", "too_short", "converged"],
                        methods=["range", "batch_means", "range"], rel_target=0.05)
    assert pe.method == "between_trajectories" and pe.dof == 2
    assert pe.mean == pytest.approx(np.mean([10.0, 10.2, 9.9]))
    assert pe.half_width == pytest.approx(4.302653 * np.std([10.0, 10.2, 9.9], ddof=1) / np.sqrt(3), rel=1e-5)
    with pytest.raises(ValueError, match="at least one"):
        pool_estimates([], [], [], [])


# ---- the ensemble run on a chaotic system: Lorenz (σ = 10, ρ = 28, β = 8/3), its z averaged ---------------


class Lorenz:
    """ẋ = f(x) of the Lorenz system in the solver protocol (M ẋ + R(x) = 0, R = −f, M = I)."""

    nonnegative = slice(2, 3)          # z > 0 on the attractor: the ensemble perturbs it

    def evaluate(self, x, voltage, jacobian=True):
        s, r, b = 10.0, 28.0, 8.0 / 3.0
        f = np.array([s * (x[1] - x[0]), x[0] * (r - x[2]) - x[1], x[0] * x[1] - b * x[2]])
        if not jacobian:
            return -f, None
        J = np.array([[-s, s, 0.0], [r - x[2], -1.0, -x[0]], [x[1], x[0], -b]])
        return -f, sp.csc_matrix(-J)

    def mass(self):
        return np.ones(3)

    def scales(self, voltage):
        return np.full(3, 100.0)

    def unknown_scales(self, voltage, x):
        return np.full(3, 10.0)


def lorenz_factory():
    return Lorenz(), (lambda y: float(y[2])), None


LORENZ_START = np.array([1.0, 1.0, 20.0])
LORENZ = dict(voltage=0.0, dt=0.01, window=1.0, dt_max=0.025, rtol_time=1e-3)


def _ensemble(n, rel_ci, workers=0, cache_dir=None, log=None):
    starts = perturbed_starts(LORENZ_START, n, np.full(3, 10.0), Lorenz.nonnegative, seed=1)
    return ensemble_average(lorenz_factory, {}, starts, rel_ci=rel_ci, key="lorenz", log=log,
                            execution=EnsembleExecution(workers=workers, cache_dir=cache_dir), **LORENZ)


def test_an_ensemble_of_chaotic_trajectories_agrees_with_one_long_run_within_the_intervals(tmp_path):
    """Four trajectories of Lorenz's z pooled against one trajectory run to the same precision: the means agree
    within the combined half-widths, the trajectories are consistent (Welch's test), both are converged, and
    the pool is the length-weighted mean of its parts."""
    long_run, _, _ = time_average(Lorenz(), 0.0, LORENZ_START, lambda y: float(y[2]), LORENZ["dt"],
                                  LORENZ["window"], rel_ci=0.03, dt_max=LORENZ["dt_max"], rtol_time=1e-3)
    lines = []
    pooled, parts, x_end = _ensemble(4, 0.03, cache_dir=tmp_path / "traj", log=lines.append)
    assert len(parts) == 4 and pooled.trajectories == 4 and len(pooled.trajectory_means) == 4
    assert len({round(p.mean, 9) for p in parts}) == 4                  # independent trajectories
    assert long_run.converged and pooled.converged, (long_run.status, pooled.status)
    assert abs(pooled.mean - long_run.mean) <= pooled.ci + long_run.ci
    assert 20.0 < pooled.mean < 27.0                                     # Lorenz's <z> ≈ 23.5
    assert pooled.consistency_p >= 0.01
    w = np.array([p.t_end - p.t_start for p in parts])
    assert pooled.mean == pytest.approx(np.sum(w * [p.mean for p in parts]) / w.sum(), rel=1e-12)
    assert pooled.steps == sum(p.steps for p in parts) and x_end.shape == (3,)
    assert any("pooled over 4 trajectories" in line for line in lines)
    # resumed: every trajectory comes from the cache, the same numbers
    lines = []
    again, _, _ = _ensemble(4, 0.03, cache_dir=tmp_path / "traj", log=lines.append)
    assert again.mean == pooled.mean and again.ci == pooled.ci
    assert sum("(cached)" in line for line in lines) == 4


def test_trajectories_run_on_local_processes_give_the_numbers_of_one_process(tmp_path):
    here, _, _ = _ensemble(2, 0.03, workers=0, cache_dir=tmp_path / "a")
    there, _, _ = _ensemble(2, 0.03, workers=2, cache_dir=tmp_path / "b")
    assert there.mean == pytest.approx(here.mean, rel=1e-12)
    assert there.trajectory_means == pytest.approx(here.trajectory_means, rel=1e-12)


def test_perturbed_starts_keep_the_first_and_perturb_the_others_reproducibly():
    x0 = np.array([1.0, 2.0, 3.0, 4.0])
    nonneg = np.array([False, False, True, True])
    mode = np.array([1.0 + 1.0j, 0.0, 0.0, 0.5j])
    a = perturbed_starts(x0, 3, np.ones(4), nonneg, [mode], seed=5)
    b = perturbed_starts(x0, 3, np.ones(4), nonneg, [mode], seed=5)
    assert np.array_equal(a[0], x0) and all(np.array_equal(u, v) for u, v in zip(a, b))
    for x in a[1:]:
        d = np.abs(x - x0)
        assert 0 < d.max() <= 0.05 and np.all(x[nonneg] >= 0) and d[1] == 0.0
    assert not np.array_equal(a[1], a[2])


def test_the_pair_pools_its_trajectories_and_a_stable_state_averages_to_its_steady_value():
    """``[pump] average_trajectories = 2`` on the coarse 1.2 mm pair: the blocked state at 1 kV is stable, so
    both trajectories (the second from a 1 % charge perturbation) return to it: the pooled mean is the steady
    Δp₀ within its bound; the sample row and the point hash carry the trajectories."""
    from ehdflow.config.case import load_case
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model
    from ehdflow.pump.curve import point_inputs_hash
    from ehdflow.pump.pair import _sample
    from tests.test_coupled import CASE, COARSE

    case = load_case(CASE, COARSE + ["pump.average_trajectories=2"])
    pair = CoupledPair(build_problem(case), case, get_model(case.electric.model), stability=False)
    x, _ = pair.steady("blocked", 1e3)
    dp = pair.observe("blocked")(x)
    avg, x_end = pair._average("blocked", 1e3, x, None, 0.0)
    assert avg.trajectories == 2 and len(avg.trajectory_means) == 2
    assert avg.converged and avg.interval_method == "range"
    assert abs(avg.mean - dp) <= max(avg.ci, 1e-6 * abs(dp))
    assert abs(avg.mean - dp) <= 1e-3 * abs(dp)
    row = _sample("blocked", 0.0, avg.mean, 1e-4, 1e-7, "time_averaged", avg)
    assert row["average_trajectories"] == 2 and len(row["average_trajectory_means"]) == 2
    one = load_case(CASE, COARSE)
    assert point_inputs_hash(one) == point_inputs_hash(load_case(CASE, COARSE + ["pump.average_trajectories=1"]))
    assert point_inputs_hash(one) != point_inputs_hash(case)
    assert point_inputs_hash(case) == point_inputs_hash(load_case(CASE, COARSE + ["pump.average_trajectories=2",
                                                                                  "pump.average_workers=2"]))


@pytest.mark.parametrize("k", [4, 16, 64])
def test_the_consistency_test_keeps_its_level_with_few_batches_per_trajectory(k):
    """k consistent trajectories of 10 batch means each (their standard errors estimated from those 10):
    Welch's test rejects at most 3 % of 2000 sets at its 1 % level (measured 0.6, 1.7, 2.7 %; Cochran's Q
    against χ² rejected 3, 9 and 24 %), and finds one trajectory 2.5 σ of a sample (7.9 standard errors) away
    in at least 3 of 4 sets."""
    from ehdflow.numerics.output_analysis import CONSISTENCY_LEVEL, welch_consistency

    rng = np.random.default_rng(k)
    z = rng.standard_normal((2000, k, 10))
    m, se = z.mean(axis=2), z.std(axis=2, ddof=1) / np.sqrt(10)
    rejected = np.mean([welch_consistency(m[i], se[i], np.full(k, 9.0)) < CONSISTENCY_LEVEL for i in range(2000)])
    assert rejected <= 0.03
    shifted = m.copy()
    shifted[:, 0] += 2.5
    power = np.mean([welch_consistency(shifted[i], se[i], np.full(k, 9.0)) < CONSISTENCY_LEVEL
                     for i in range(200)])
    assert power >= 0.75


def test_mixed_bounds_and_batch_means_pool_to_an_interval_no_narrower_than_the_parts_allow():
    """A settled ("range") and a fluctuating trajectory: the interval combines both (not the spread of three
    means that happen to lie close), and two that disagree are inconsistent."""
    pe = pool_estimates([10.0, 10.01, 10.02], [0.01, 0.2, 0.2], [0, 20, 20], ["converged"] * 3,
                        methods=["range", "batch_means", "batch_means"])
    # equal weights: (Σ wᵢ² hᵢ²)^½ = √(0.01² + 2·0.2²)/3 ≈ 0.094, not t sd(m)/√3 = 0.025 of three close means
    assert pe.half_width >= 0.9 * np.sqrt(0.01 ** 2 + 2 * 0.2 ** 2) / 3 and pe.method == "pooled_batch_means"
    two = pool_estimates([10.0, 10.1], [0.01, 0.2], [0, 20], ["converged"] * 2, methods=["range", "batch_means"])
    assert np.isfinite(two.half_width) and two.status in ("converged", "imprecise")
    far = pool_estimates([10.0, 12.0], [0.01, 0.2], [0, 20], ["converged"] * 2, methods=["range", "batch_means"])
    assert far.status == "inconsistent"
    bounds = pool_estimates([10.0, 10.5], [0.1, 0.1], [0, 0], ["converged"] * 2, methods=["range"] * 2)
    assert bounds.status == "inconsistent"


def test_the_spread_interval_belongs_to_the_weighted_mean():
    """Trajectories without intervals, lengths 1, 1, 1, 10: the spread's standard error is sd (Σ wᵢ²)^½."""
    m = np.array([9.0, 10.0, 11.0, 10.5])
    w = np.array([1.0, 1, 1, 10]) / 13
    pe = pool_estimates(m, [np.inf] * 4, [0] * 4, ["too_short"] * 4, lengths=[1, 1, 1, 10])
    assert pe.mean == pytest.approx(np.sum(w * m))
    assert pe.half_width == pytest.approx(3.182446 * np.std(m, ddof=1) * np.sqrt(np.sum(w ** 2)), rel=1e-5)


def test_a_pump_curve_caches_its_trajectories_beside_its_points(monkeypatch, tmp_path):
    """``compute_levels`` hands every point an execution whose cache lies under the curve's cache (resume per
    trajectory) and whose workers are ``[pump] average_workers``."""
    import ehdflow.pump.curve as curve
    from ehdflow.config.case import load_case
    from tests.test_coupled import CASE, COARSE

    seen = []

    class Stop(Exception):
        pass

    def fake(problem, case, V, model, state=None, log=None, execution=None):
        seen.append(execution)
        raise Stop

    monkeypatch.setattr(curve, "pair_pump_point", fake)
    case = load_case(CASE, COARSE + ["pump.average_workers=2", "pump.voltage_max_kV=1"])
    with pytest.raises(Stop):
        curve.compute_levels(case, [0], cache_dir=tmp_path / "points")
    assert seen[0].workers == 2 and seen[0].cache_dir == str(tmp_path / "points" / "trajectories")
