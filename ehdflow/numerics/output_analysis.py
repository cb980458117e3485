"""The mean of a simulated time series and its confidence interval: burn-in, batch means, status.

Plain NumPy/SciPy on an equally weighted series y₁ … y_n (the time average passes the means of equal
time bins); no solver. ``estimate_mean`` does, in this order:

1. **Burn-in by MSER** (Marginal Standard Error Rule, White 1997; MSER-5 with ``mser_batch`` = 5): the
   series is cut into batches of ``mser_batch`` observations z₁ … z_k, and the number d of leading
   batches dropped minimises  MSER(d) = Σ_{j>d} (z_j − z̄_d)² / (k − d)²  over d ≤ k/2 (the rule is not
   trusted past half the data). A minimum on that edge means the transient may not be over: the second half
   is kept and the trend test below decides. At least ``min_truncation`` observations are dropped anyway.
2. **Units**: what is left is cut into whole units of ``unit`` observations (a unit is a window of the time
   average, whose length spans whole periods of the leading mode, so a unit mean cancels that oscillation),
   the incomplete unit at the start dropped too.
3. **Batch size**: at most ``max_batches`` batches (Schmeiser 1982: 10–30 batches), and at least
   1 + ⌈3 (τ̂ − 1)⌉ units a batch (one for uncorrelated units), τ̂ the integrated autocorrelation time of the
   unit means (Geyer's initial positive sequence on the detrended unit means, corrected for the bias of
   autocorrelations about the sample mean, and raised by one standard error; fewer than ``MIN_UNITS`` = 20
   unit means, or a series whose correlation reaches past a quarter of its length, is ``too_short``). While
   the lag-1 autocorrelation r₁ of the (detrended) batch means exceeds z₀.₉₅/√b (one-sided 5 % test of
   independence), the batch size doubles. Fewer than ``min_batches`` batches: ``too_short``.
4. **Interval**: mean ± t_{(1+c)/2, b−1} s_b/√b (Student t, s_b the standard deviation of the b batch
   means, c the confidence). ``effective_samples`` = b s_y²/s_b² (at most n), the number of independent
   observations with the same standard error (n for an uncorrelated series; for the time average, bins).
5. **Drift**: the ordinary least-squares slope of the batch means against their index, two-sided t test
   with b − 2 degrees of freedom: ``drifting`` when it is significant at the stated confidence *and* the
   fitted change over the analysed span exceeds the target half-width ``rel_target``·|mean| (a drift that
   moves the mean by less than the precision asked for is not one that matters; a deterministic limit cycle's
   round-off drift is significant but tiny).
6. **A deterministic bound**: a series the batch means cannot use (too few batches, or correlated over its
   whole length: a limit cycle's window means approaching their limit, a decaying transient's tail) whose unit
   means all lie within ½ ``rel_target``·|mean| of their mean, with a fitted linear change over the span
   below that too, is ``converged`` with ``method`` = "range" and half-width max |uᵢ − ū| + |change| (a
   bound, not a confidence interval; a stochastic series whose every window mean lies that close is already
   precise).

The status is ``converged`` (half-width ≤ ``rel_target``·|mean|), ``imprecise`` (a valid interval, wider
than the target), ``drifting`` or ``too_short``; only ``converged`` is converged.

References: K. P. White Jr., "An effective truncation heuristic for bias reduction in simulation output",
Simulation 69 (1997) 323–334; B. Schmeiser, "Batch size effects in the analysis of simulation output",
Operations Research 30 (1982) 556–568; A. M. Law and W. D. Kelton, Simulation Modeling and Analysis
(batch means, ch. 9); C. J. Geyer, "Practical Markov chain Monte Carlo", Statistical Science 7 (1992) 473–483.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

#: statuses of one estimate; "inconsistent" only of a pooled one (``pool_estimates``)
STATUSES = ("converged", "imprecise", "drifting", "too_short", "inconsistent")
MIN_BATCHES = 10        # Schmeiser (1982): 10-30 batches
MAX_BATCHES = 30
TAU_FACTOR = 3.0        # a batch of 1 + 3 (τ − 1) units, τ the integrated autocorrelation time of the unit means
RANGE_FRACTION = 0.5    # of the target half-width: every unit mean within it gives a bound (method "range")
MIN_UNITS = 20         # unit means an integrated autocorrelation time is estimated from, at the least
LAG1_LEVEL = 0.05       # one-sided level of the lag-1 independence test of the batch means
CONSISTENCY_LEVEL = 0.01  # level of Welch's test that pooled trajectories share one mean


@dataclass(frozen=True)
class MeanEstimate:
    """The mean of a series after its burn-in, the half-width of its interval at ``confidence`` and the status.

    ``truncated``: observations dropped as burn-in; ``batches``, ``batch_size`` (observations a batch);
    ``half_width_95``: the 95 % half-width from the same batch means (whatever ``confidence``);
    ``lag1``: lag-1 autocorrelation of the batch means; ``trend_p``: p-value of their slope; ``method``:
    "batch_means", or "range" (a deterministic bound, no confidence level: step 6 of the module docstring)."""

    mean: float
    half_width: float
    confidence: float
    status: str
    truncated: int
    used: int
    batches: int
    batch_size: int
    effective_samples: float
    half_width_95: float
    lag1: float = float("nan")
    trend_p: float = float("nan")
    mser_edge: bool = False
    method: str = "batch_means"

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def relative_half_width(self) -> float:
        return abs(self.half_width / self.mean) if self.mean else float("inf")


def mser_truncation(y, batch: int = 5) -> tuple:
    """(d, edge): the observations to drop as burn-in by MSER-``batch`` (White 1997), a multiple of ``batch``,
    searched over the first half of the batches; ``edge`` True when the minimum is on that half's edge (the
    transient may last longer)."""
    y = np.asarray(y, float)
    k = y.size // batch
    if k < 4:
        return 0, False
    z = y[:k * batch].reshape(k, batch).mean(axis=1)
    d_max = k // 2
    tail = z[::-1]                                    # running sums from the end: the batches after d
    m = np.arange(1, k + 1)
    s1, s2 = np.cumsum(tail), np.cumsum(tail * tail)
    ss = s2 - s1 * s1 / m                              # Σ (z − z̄)² of the last m batches
    mser = (ss / (m * m))[::-1]                        # index d: the batches d … k−1, k − d of them
    d = int(np.argmin(mser[:d_max + 1]))
    return d * batch, bool(d == d_max and mser[d_max] < mser[0])


def integrated_time(x, upper: bool = False) -> float:
    """Integrated autocorrelation time τ = 1 + 2 Σ ρ_k of ``x`` (Geyer's initial positive sequence: the
    sums ρ_{2j} + ρ_{2j+1} up to the first non-positive one), corrected for the bias of autocorrelations about
    the sample mean (each low by about τ/n): τ̂/(1 − 2W/n) for the last lag W summed, infinite when 2W ≥ n/2
    (the series is too short to tell); 1 for fewer than 4 values or no variance. ``upper``: the excess τ − 1
    raised by one standard error of τ̂, √(2 (2W + 1)/n) relative (Sokal 1997), a conservative batch size."""
    x = np.asarray(x, float)
    n = x.size
    if n < 4:
        return 1.0
    x = x - x.mean()
    c0 = float(x @ x) / n
    if c0 <= 0.0:
        return 1.0
    f = np.fft.rfft(x, 2 * n)
    acov = np.fft.irfft(f * np.conj(f))[:n] / n
    rho = acov / c0
    tau, lag = -1.0, 0                                  # 1 + 2 Σ_{k≥1} ρ_k = −1 + 2 Σ_{j} (ρ_2j + ρ_2j+1)
    for j in range(n // 2):
        g = rho[2 * j] + rho[2 * j + 1]
        if g <= 0.0:
            break
        tau, lag = tau + 2.0 * g, 2 * j + 1
    if 4 * lag >= n:
        return float("inf")
    tau = max(tau / (1.0 - 2.0 * lag / n), 1.0)
    if upper:                                           # one standard error of τ̂ on its excess over 1
        tau = 1.0 + (tau - 1.0) * (1.0 + math.sqrt(2.0 * (2 * lag + 1) / n))
    return tau


def _lag1(z) -> float:
    z = np.asarray(z, float) - np.mean(z)
    den = float(z @ z)
    return float(z[:-1] @ z[1:]) / den if den > 0.0 else 0.0


def _detrend(z) -> tuple:
    """(residuals, slope per value) of the least-squares line through ``z`` (exact zeros for a constant)."""
    i = np.arange(z.size) - (z.size - 1) / 2.0
    c = z - z.mean()
    slope = float(i @ c) / float(i @ i)
    return c - slope * i, slope


def _trend(z) -> tuple:
    """(slope per batch, two-sided p-value) of the least-squares line through ``z``."""
    b = z.size
    i = np.arange(b) - (b - 1) / 2.0
    resid, slope = _detrend(z)
    sxx = float(i @ i)
    s2 = float(resid @ resid) / (b - 2)
    if s2 <= 0.0:
        return slope, 0.0 if slope != 0.0 else 1.0
    t = slope / math.sqrt(s2 / sxx)
    return slope, float(2.0 * stats.t.sf(abs(t), b - 2))


def _range_bound(units, rel_target):
    """max |uᵢ − ū| + |fitted linear change over the span| of the unit means (the change too, so that the
    bound of a monotone approach reaches past its last value towards its limit) when each of the two lies within
    ``RANGE_FRACTION`` of the target half-width ``rel_target``·|ū| of their mean ū; else None."""
    mean = float(units.mean())
    dev = float(np.max(np.abs(units - mean)))
    _, slope = _detrend(units)
    change = abs(slope) * (units.size - 1)
    limit = RANGE_FRACTION * rel_target * abs(mean)
    return dev + change if dev <= limit and change <= limit else None


def _unit_means(y, unit):
    n = (y.size // unit) * unit
    start = y.size - n                                  # the incomplete unit at the start is dropped
    return y[start:].reshape(-1, unit).mean(axis=1), start


def estimate_mean(y, confidence: float = 0.95, rel_target: float = 0.05, unit: int = 1, mser_batch: int = 5,
                  min_truncation: int = 0, min_batches: int = MIN_BATCHES,
                  max_batches: int = MAX_BATCHES) -> MeanEstimate:
    """The mean of the equally weighted series ``y`` after its MSER burn-in, its interval at ``confidence``
    from batch means of whole ``unit``s, and its status (module docstring)."""
    y = np.asarray(y, float)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence {confidence!r}: must lie in (0, 1)")
    d, edge = mser_truncation(y, mser_batch)
    d = max(d, int(min_truncation))
    units, start = _unit_means(y[d:], unit)
    d += start
    nan = float("nan")

    def short(mean=nan):
        if units.size >= min_batches:                   # a deterministic signal may still be bounded
            bound = _range_bound(units, rel_target)
            if bound is not None:
                return MeanEstimate(float(units.mean()), bound, confidence, "converged", d, y.size - d, 0, unit,
                                    float("nan"), bound, mser_edge=edge, method="range")
        return MeanEstimate(mean, float("inf"), confidence, "too_short", d, y.size - d, 0, 0, 0.0,
                            float("inf"), mser_edge=edge)

    if units.size < max(min_batches, MIN_UNITS):
        return short(float(np.mean(y[d:])) if y.size > d else nan)
    detr, _ = _detrend(units)
    tau = 1.0
    if np.std(detr) > 1e-12 * np.max(np.abs(units)):                    # not round-off
        tau = integrated_time(detr, upper=True)
        # MSER can cut a slow excursion of a short, correlated series as if it were a transient, and the rest
        # then looks less correlated than the process is: a series (burn-in included) correlated over more
        # than a quarter of its length is too short to tell the two apart
        if not np.isfinite(integrated_time(_detrend(_unit_means(y, unit)[0])[0])):
            tau = float("inf")
    if not np.isfinite(tau):
        return short(float(units.mean()))
    m = max(math.ceil(units.size / max_batches), 1 + math.ceil(TAU_FACTOR * (tau - 1.0)))
    while True:
        b = units.size // m
        if b < min_batches:
            return short(float(units.mean()))
        z = units[units.size - b * m:].reshape(b, m).mean(axis=1)   # the oldest incomplete batch dropped
        zd = _detrend(z)[0]                              # a drift is the trend test's, below
        if _lag1(zd) <= stats.norm.ppf(1.0 - LAG1_LEVEL) / math.sqrt(b):
            break
        m *= 2
    d = y.size - b * m * unit
    used = y[d:]
    mean = float(z.mean())
    s_b = float(np.std(z, ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, b - 1) * s_b / math.sqrt(b))
    half95 = float(stats.t.ppf(0.975, b - 1) * s_b / math.sqrt(b))
    var_y = float(np.var(used, ddof=1))
    n_eff = float(b * var_y / s_b ** 2) if s_b > 0.0 else float(used.size)
    slope, p = _trend(z)
    target = rel_target * abs(mean)
    if p < 1.0 - confidence and abs(slope) * (b - 1) > target:
        status = "drifting"
    elif half <= target:
        status = "converged"
    else:
        status = "imprecise"
    return MeanEstimate(mean, half, confidence, status, d, used.size, b, m * unit, min(n_eff, float(used.size)),
                        half95, _lag1(zd), p, edge)


@dataclass(frozen=True)
class PooledEstimate:
    """The mean of independent trajectories' estimates of one mean (``pool_estimates``).

    ``method``: "pooled_batch_means" (length weights, the trajectories' batch-means standard errors,
    Student t with Welch–Satterthwaite's degrees of freedom) or "between_trajectories" (the spread of the
    trajectory means, Student t with N − 1: when the trajectories disagree beyond their own intervals or one
    has no interval) or "range" (deterministic bounds); ``consistency_p``: p-value of Welch's test
    (``welch_consistency``) that the trajectories estimate the same mean."""

    mean: float
    half_width: float
    half_width_95: float
    confidence: float
    status: str
    trajectories: int
    consistency_p: float
    method: str
    dof: float

    @property
    def converged(self) -> bool:
        return self.status == "converged"


def welch_consistency(means, standard_errors, dofs) -> float:
    """p-value of Welch's (1951) heteroscedastic test that independent estimates ``means`` with estimated
    ``standard_errors`` (of ``dofs`` degrees of freedom each) share one mean: F = A/B with
    A = Σ wᵢ (mᵢ − m̂)²/(k − 1), wᵢ = 1/sᵢ², m̂ = Σ wᵢ mᵢ/Σ wᵢ, Λ = Σ (1 − wᵢ/Σ w)²/νᵢ,
    B = 1 + 2 (k − 2) Λ/(k² − 1), against F(k − 1, (k² − 1)/(3 Λ)). With 10 batch means a trajectory it
    rejected 0.6, 1.7 and 2.7 % of consistent sets of 4, 16 and 64 at the 1 % level (Cochran's Q against
    χ²_{k−1}, which treats the sᵢ as exact: 3, 9 and 24 %). nan for fewer than two estimates."""
    m = np.asarray(means, float)
    se = np.asarray(standard_errors, float)
    nu = np.asarray(dofs, float)
    k = m.size
    if k < 2:
        return float("nan")
    w = 1.0 / se ** 2
    W = float(np.sum(w))
    mw = float(np.sum(w * m) / W)
    A = float(np.sum(w * (m - mw) ** 2)) / (k - 1)
    lam = float(np.sum((1.0 - w / W) ** 2 / nu))
    if lam <= 0.0:
        return float(stats.chi2.sf(A * (k - 1), k - 1))
    F = A / (1.0 + 2.0 * (k - 2) * lam / (k * k - 1))
    return float(stats.f.sf(F, k - 1, (k * k - 1) / (3.0 * lam)))


#: degrees of freedom given a deterministic ("range") bound when it is treated as a half-width
RANGE_DOF = 1e6


def pool_estimates(means, half_widths, batches, statuses, confidence: float = 0.95, rel_target: float = 0.05,
                   methods=None, lengths=None) -> PooledEstimate:
    """Pool the estimates (mean, half-width at ``confidence``, batches, status, method) of N independent
    trajectories of one stationary process into one mean and interval at ``confidence``.

    The pooled mean weighs each trajectory by its share wᵢ of ``lengths`` (the duration or observations it
    averaged; equal without): m = Σ wᵢ mᵢ. A batch-means trajectory's standard error is
    sᵢ = hᵢ / t_{(1+c)/2, bᵢ−1} with bᵢ − 1 degrees of freedom, a "range" bound's hᵢ / z_{(1+c)/2} (treated
    as exact). The pooled standard error is (Σ wᵢ² sᵢ²)^½ with Welch–Satterthwaite's degrees of freedom.
    (Weights 1/sᵢ² from estimated sᵢ favour the trajectories whose spread happened to come out small: the
    interval covered 90 of 100 AR(1) seeds at 95 % with them, 92–94 with these.)

    Consistency: Welch's test (``welch_consistency``) that the trajectories share one mean; below
    ``CONSISTENCY_LEVEL`` (1 %) they do not (two attractors, or a run not yet stationary): status
    ``inconsistent`` and the interval the larger of the pooled one and the spread of the trajectory means,
    t_{N−1} sd(mᵢ) (Σ wᵢ²)^½. When every trajectory has a "range" bound (steady or periodic runs) the pool's
    bound is the widest plus the largest distance of a trajectory mean from the pooled one (method
    "range"), inconsistent if two bounds do not overlap. A trajectory with no interval at all (too short)
    leaves only the spread (N ≥ 3; else ``too_short``). The status is ``drifting`` if one trajectory drifts,
    else ``inconsistent``, ``too_short``, ``converged`` (half-width ≤ ``rel_target``·|mean|) or
    ``imprecise``."""
    m = np.asarray(means, float)
    h = np.asarray(half_widths, float)
    b = np.asarray(batches, float)
    statuses = list(statuses)
    methods = list(methods) if methods is not None else ["batch_means"] * m.size
    n = m.size
    if n == 0:
        raise ValueError("pool_estimates needs at least one trajectory")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence {confidence!r}: must lie in (0, 1)")
    q_t = lambda c, dof: float(stats.t.ppf(0.5 + c / 2.0, dof))  # noqa: E731
    wl = np.ones(n) if lengths is None else np.asarray(lengths, float)
    wl = wl / np.sum(wl)
    mean = float(np.sum(wl * m))
    ranged = np.array([mt == "range" for mt in methods])
    has_se = np.isfinite(h) & (h >= 0) & (ranged | (b >= 2))
    p, dof, method = float("nan"), float("nan"), "pooled_batch_means"
    half = half95 = float("inf")
    inconsistent = False
    if has_se.all():
        nu = np.where(ranged, RANGE_DOF, b - 1)
        se_i = np.array([h[i] / (q_t(confidence, nu[i])) for i in range(n)])
        se_i = np.maximum(se_i, 1e-12 * max(np.max(np.abs(m)), 1e-300))   # an exact steady bound of 0
        v = (wl * se_i) ** 2
        se = float(np.sqrt(np.sum(v)))
        dof = float(np.sum(v) ** 2 / np.sum(v ** 2 / nu))                  # Welch–Satterthwaite
        half, half95 = q_t(confidence, dof) * se, q_t(0.95, dof) * se
        if ranged.all():
            half = half95 = float(np.max(h) + np.max(np.abs(m - mean)))
            method = "range"
            inconsistent = bool(np.any(np.abs(m[:, None] - m[None, :]) > h[:, None] + h[None, :]))
        elif n >= 2:
            p = welch_consistency(m, se_i, nu)
            inconsistent = bool(p < CONSISTENCY_LEVEL)
    spread_ok = n >= 3 or (n == 2 and has_se.all())
    if method != "range" and spread_ok and (inconsistent or not has_se.all()):
        sd = float(np.std(m, ddof=1)) * float(np.sqrt(np.sum(wl ** 2)))
        hb, hb95 = q_t(confidence, n - 1) * sd, q_t(0.95, n - 1) * sd
        if not has_se.all() or hb > half:
            half, half95, dof, method = hb, hb95, float(n - 1), "between_trajectories"
    target = rel_target * abs(mean)
    if "drifting" in statuses:
        status = "drifting"
    elif inconsistent:
        status = "inconsistent"
    elif not np.isfinite(half):
        status = "too_short"
    else:
        status = "converged" if half <= target else "imprecise"
    return PooledEstimate(mean, float(half), float(half95), confidence, status, n, p, method, dof)


def naive_interval(y, confidence: float = 0.95) -> float:
    """Half-width of the mean of ``y`` as if its values were independent (t s/√n): the interval that
    ``estimate_mean`` corrects; too narrow by about √τ on a correlated series."""
    y = np.asarray(y, float)
    return float(stats.t.ppf(0.5 + confidence / 2.0, y.size - 1) * np.std(y, ddof=1) / math.sqrt(y.size))
