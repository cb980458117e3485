"""Least-squares fit of the paper's pump-curve form y = a V² + b V (no intercept)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class QuadraticFit:
    """y = a V² + b V: coefficients, standard errors, 95 % intervals, R² (V in the caller's unit).

    With fewer than three points (parameters + 1) there is no degree of
    freedom left: the standard errors and intervals are None, not zero.
    """

    a: float
    b: float
    stderr_a: float | None
    stderr_b: float | None
    ci95_a: tuple | None
    ci95_b: tuple | None
    r_squared: float
    n: int

    @property
    def degenerate(self) -> bool:
        """True when the fit has no degree of freedom (no intervals)."""
        return self.ci95_a is None

    def __call__(self, V):
        V = np.asarray(V, dtype=float)
        return self.a * V ** 2 + self.b * V

    def as_dict(self) -> dict:
        out = {"a": self.a, "b": self.b, "stderr_a": self.stderr_a, "stderr_b": self.stderr_b,
               "ci95_a": None if self.ci95_a is None else list(self.ci95_a),
               "ci95_b": None if self.ci95_b is None else list(self.ci95_b), "r_squared": self.r_squared,
               "n_points": self.n, "form": "a*V^2 + b*V"}
        if self.degenerate:
            out["interval_note"] = (f"not estimated: {self.n} point(s) for 2 parameters leave no degree of "
                                    "freedom (at least 3 are needed)")
        return out


def fit_quadratic(V, y, weights=None) -> QuadraticFit:
    """Fit y = aV² + bV by (weighted) linear least squares; covariance s²(XᵀWX)⁻¹."""
    V = np.asarray(V, dtype=float)
    y = np.asarray(y, dtype=float)
    w = np.ones_like(V) if weights is None else np.asarray(weights, dtype=float)
    X = np.column_stack([V ** 2, V])
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)
    resid = y - X @ coef
    n, k = V.size, 2
    sst = float(np.sum(w * (y - np.average(y, weights=w)) ** 2))
    r2 = 1.0 - float(np.sum(w * resid ** 2)) / sst if sst > 0 else 1.0
    a, b = float(coef[0]), float(coef[1])
    if n < k + 1:  # no degree of freedom: the residual variance, and so every interval, is undefined
        return QuadraticFit(a, b, None, None, None, None, r2, n)
    dof = n - k
    s2 = float(np.sum(w * resid ** 2) / dof)
    cov = s2 * np.linalg.inv((X * w[:, None]).T @ X)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    t = stats.t.ppf(0.975, dof)
    return QuadraticFit(a, b, float(se[0]), float(se[1]), (a - t * se[0], a + t * se[0]),
                        (b - t * se[1], b + t * se[1]), r2, n)


#: why a pump curve of fewer than two voltages carries no fit (pump_curve.json's ``fits``, the CLI, the plot)
NO_FIT_NOTE = "not fitted: {n} voltage, and a V^2 + b V needs at least 2 (one operating point, no curve)"


def fit_summary(V, y) -> dict:
    """``fit_quadratic(V, y).as_dict()`` (V in kV), or with fewer than two points no fit: ``a``, ``b`` and their
    intervals None, ``fitted`` false and a ``note`` saying why (one operating point is not a curve)."""
    V = np.asarray(V, dtype=float)
    if V.size >= 2:
        return {**fit_quadratic(V, y).as_dict(), "fitted": True}
    return {"a": None, "b": None, "stderr_a": None, "stderr_b": None, "ci95_a": None, "ci95_b": None,
            "r_squared": None, "n_points": int(V.size), "form": "a*V^2 + b*V", "fitted": False,
            "note": NO_FIT_NOTE.format(n=V.size)}
