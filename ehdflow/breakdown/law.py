"""Power-law fits y = A·Gⁿ to breakdown observations, with censored points.

Used twice: for the breakdown voltage V_bd(G) and for the breakdown field
E_bd(G) on the converged peak field. The constants keep their conventional
units: G in mm and A in ``unit``/mmⁿ (kV/mmⁿ for the voltage law, V/m/mmⁿ for
the field law), and ``summary()`` (breakdown.json) states them so. Everything
that goes in or out is SI: ``fit_power_law`` takes gaps in m and values in
V or V/m, and a ``PowerLawFit`` is called with gaps in m and returns V or V/m.
The fit is linear regression of ln y on ln G:

* ``method="failures"`` (default): weighted least squares on the points that
  broke down; each censored point ("withstood y") is then checked against
  the fit (it should lie at or below the fitted curve).
* ``method="censored"``: maximum likelihood with the censored points as
  lower bounds (Tobit: a failure contributes the normal density of its
  log-residual, a withstood point the probability that breakdown lies above
  it).

Uncertainties: with a per-point standard uncertainty u_i the log-space
standard deviation is s_i = u_i / y_i and the parameter covariance is
(JᵀWJ)⁻¹ (normal quantiles). Without uncertainties the scatter is estimated
from the residuals of the failures (needs ≥ 3; Student-t quantiles with
N − 2 degrees of freedom).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

from ehdflow.config.breakdown import FIT_METHODS
from ehdflow.config.units import KV, MM
from ehdflow.errors import CaseError

#: Units a law's A may be stated in, with their size in SI (V or V/m per unit).
LAW_UNITS = {"kV": KV, "V/m": 1.0}
#: The law's G is in mm: metres per unit of G.
GAP_UNIT = MM


@dataclass(frozen=True)
class PowerLawFit:
    """y = A·Gⁿ with G in mm and A in ``unit``/mmⁿ; ``cov`` is the covariance of (ln A, n).

    The interface is SI: ``x`` are the observed gaps [m], ``y`` the observed
    values [V or V/m]; ``law(gap)``, ``band(gap)``, ``inverse(value)`` and
    ``in_range(gap)`` take gaps in m and values in V or V/m. ``censored_checks``
    are records for breakdown.json (``gap_mm`` in mm, the values in ``unit``).
    """

    A: float
    n: float
    cov: tuple
    method: str
    confidence: float
    quantile: float
    sigma_known: bool
    dof: int
    chi2: float
    unit: str
    x: tuple
    y: tuple
    censored: tuple
    censored_checks: tuple = field(default_factory=tuple)

    @property
    def scale(self) -> float:
        """Size of one ``unit`` in SI (1e3 for kV)."""
        return LAW_UNITS[self.unit]

    @property
    def ln_A(self) -> float:
        return math.log(self.A)

    @property
    def n_stderr(self) -> float:
        return math.sqrt(self.cov[1][1])

    @property
    def lnA_stderr(self) -> float:
        return math.sqrt(self.cov[0][0])

    @property
    def n_interval(self) -> tuple[float, float]:
        return (self.n - self.quantile * self.n_stderr, self.n + self.quantile * self.n_stderr)

    @property
    def A_interval(self) -> tuple[float, float]:
        return (math.exp(self.ln_A - self.quantile * self.lnA_stderr),
                math.exp(self.ln_A + self.quantile * self.lnA_stderr))

    def __call__(self, gap):
        """Fitted y [V or V/m] at ``gap`` [m] (array-like)."""
        return self.A * (np.asarray(gap, float) / GAP_UNIT) ** self.n * self.scale

    def band(self, gap):
        """(lower, upper) confidence band [V or V/m] of the fitted curve at ``gap`` [m]."""
        lg = np.log(np.asarray(gap, float) / GAP_UNIT)
        c = np.asarray(self.cov)
        s = np.sqrt(c[0, 0] + 2 * lg * c[0, 1] + lg * lg * c[1, 1])
        mid = self.ln_A + self.n * lg
        return np.exp(mid - self.quantile * s) * self.scale, np.exp(mid + self.quantile * s) * self.scale

    def inverse(self, value):
        """The gap [m] at which the fitted curve reaches ``value`` [V or V/m]."""
        return (np.asarray(value, float) / self.scale / self.A) ** (1.0 / self.n) * GAP_UNIT

    def in_range(self, gap) -> bool:
        """True if ``gap`` [m] lies within the observed gaps."""
        return min(self.x) <= gap <= max(self.x)

    def summary(self) -> dict:
        """The fit for breakdown.json: A in ``unit``/mmⁿ, points in mm and ``unit``."""
        lo, hi = self.n_interval
        alo, ahi = self.A_interval
        return {"A": self.A, "A_interval": [alo, ahi], "n": self.n, "n_stderr": self.n_stderr,
                "n_interval": [lo, hi], "cov_lnA_n": [list(r) for r in self.cov], "unit": self.unit,
                "method": self.method, "confidence": self.confidence, "quantile": self.quantile,
                "sigma": "from the stated uncertainties" if self.sigma_known else
                         "estimated from the residual scatter",
                "dof": self.dof, "chi2": self.chi2,
                "points": [{"gap_mm": g / GAP_UNIT, "value": v / self.scale, "censored": c}
                           for g, v, c in zip(self.x, self.y, self.censored)],
                "censored_checks": list(self.censored_checks)}


def fit_power_law(gap, values, censored=None, uncertainty=None, method: str = "failures",
                  confidence: float = 0.95, unit: str = "kV", key: str = "breakdown data") -> PowerLawFit:
    """Fit y = A·Gⁿ to ``values`` [V or V/m] at ``gap`` [m]; A is stated in ``unit``/mmⁿ.

    ``uncertainty`` per point [same SI unit as ``values``; None/NaN = unknown];
    ``unit`` is a key of ``LAW_UNITS`` ("kV" for voltages, "V/m" for fields).
    """
    if method not in FIT_METHODS:
        raise CaseError("fit method", method, "one of " + ", ".join(FIT_METHODS))
    if not 0.0 < confidence < 1.0:
        raise CaseError("confidence", confidence, "a number in (0, 1)")
    if unit not in LAW_UNITS:
        raise CaseError("law unit", unit, "one of " + ", ".join(LAW_UNITS))
    scale = LAW_UNITS[unit]
    gap_si = np.asarray(gap, float)
    values_si = np.asarray(values, float)
    g = gap_si / GAP_UNIT  # the law's own units from here on: mm and ``unit``
    y = values_si / scale
    cen = np.zeros(g.shape, bool) if censored is None else np.asarray(censored, bool)
    if uncertainty is None:
        u = np.full(g.shape, np.nan)
    else:
        u = np.array([np.nan if v is None else float(v) / scale for v in uncertainty])
    if np.any(g <= 0) or np.any(y <= 0) or not (g.shape == y.shape == cen.shape == u.shape):
        raise CaseError(key, "gaps/values", "positive numbers, one per observation")
    fail = ~cen
    nf = int(np.count_nonzero(fail))
    if nf < 2 or np.unique(g[fail]).size < 2:
        raise CaseError(key, f"{nf} failure(s)", "at least two breakdown failures at different gaps")
    known = bool(np.all(np.isfinite(u)))
    if not known and nf < 3:
        raise CaseError(key, f"{nf} failures without uncertainty_kV",
                        "at least three failures, or an uncertainty for every point")
    X, Y = np.log(g), np.log(y)
    s = u / y if known else np.ones_like(y)
    M = np.column_stack([np.ones(nf), X[fail]])
    W = 1.0 / s[fail] ** 2
    normal = M.T @ (M * W[:, None])
    beta = np.linalg.solve(normal, M.T @ (W * Y[fail]))
    resid = Y[fail] - M @ beta
    chi2 = float(np.sum(W * resid ** 2))
    dof = nf - 2
    if known:
        cov = np.linalg.inv(normal)
        q = float(stats.norm.ppf(0.5 + confidence / 2))
    else:
        s2 = chi2 / dof
        cov = np.linalg.inv(normal) * s2
        s = np.full_like(y, math.sqrt(max(s2, 1e-300)))
        q = float(stats.t.ppf(0.5 + confidence / 2, dof))
    if method == "censored" and np.any(cen):
        beta, cov = _censored_ml(X, Y, s, cen, beta)
    checks = []
    for gi, yi in zip(g[cen], y[cen]):
        pred = float(np.exp(beta[0] + beta[1] * math.log(gi)))
        sd = float(math.sqrt(cov[0, 0] + 2 * math.log(gi) * cov[0, 1] + math.log(gi) ** 2 * cov[1, 1]))
        upper = pred * math.exp(q * sd)
        verdict = ("consistent" if pred >= yi else
                   "consistent within the confidence band" if upper >= yi else "inconsistent")
        checks.append({"gap_mm": float(gi), "withstood": float(yi), "fitted": pred,
                       "upper_bound": upper, "check": verdict})
    return PowerLawFit(float(math.exp(beta[0])), float(beta[1]), tuple(map(tuple, cov.tolist())), method,
                       confidence, q, known, dof, chi2, unit, tuple(gap_si.tolist()), tuple(values_si.tolist()),
                       tuple(bool(c) for c in cen), tuple(checks))


def _censored_ml(X, Y, s, cen, beta0):
    """Tobit maximum likelihood in log space with fixed per-point σ; covariance from the Hessian."""
    fail = ~cen

    def nll(b):
        r = (Y - b[0] - b[1] * X) / s
        return 0.5 * np.sum(r[fail] ** 2) - np.sum(stats.norm.logcdf(-r[cen]))

    res = optimize.minimize(nll, beta0, method="BFGS", options={"gtol": 1e-12})
    b = res.x
    h = 1e-4
    H = np.empty((2, 2))
    for i in range(2):
        for j in range(2):
            ei, ej = np.eye(2)[i] * h, np.eye(2)[j] * h
            H[i, j] = (nll(b + ei + ej) - nll(b + ei - ej) - nll(b - ei + ej) + nll(b - ei - ej)) / (4 * h * h)
    return b, np.linalg.inv(H)


def fit_breakdown_law(points, method: str = "failures", confidence: float = 0.95) -> PowerLawFit:
    """V_bd(G) = A·Gⁿ (A in kV/mmⁿ) from BreakdownPoint observations; ``law(gap [m])`` is in V."""
    pts = list(points)
    return fit_power_law([p.gap for p in pts], [p.voltage for p in pts],
                         [p.censored for p in pts], [p.uncertainty for p in pts],
                         method, confidence, unit="kV", key="breakdown data")
