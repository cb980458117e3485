"""Continuation in a parameter: the one home of tangent predictors and parameter ramps.

``parameter_tangent`` solves J t = −∂R/∂p for the tangent dx/dp of a steady
branch through a solution (the Euler–Newton predictor x₁ + t Δp);
``secant`` extrapolates from two solutions; ``geometric_ramp`` is the
sequence of parameter values by which a cold start reaches its target.
"""

from __future__ import annotations

import numpy as np


def parameter_tangent(system, x, p, linear, rtol=1e-6, dR_dq=None):
    """dx/dq [unknown per parameter unit] of the steady branch of ``system`` through ``x`` at ``p``:
    J t = −∂R/∂q.

    By default q is the system's parameter p and ∂R/∂p a forward difference of relative size 1e-6
    (the coupled pair's R is linear in its voltage through the electrode potentials and the
    injection law); ``dR_dq`` gives ∂R/∂q of another parameter instead (e.g. a closure target).
    The solve reuses ``linear``'s factors (a ``sparse.ReusedFactorisation``)."""
    R0, J = system.evaluate(x, p)
    if dR_dq is None:
        dp = 1e-6 * abs(p) if p else 1e-3
        R1, _ = system.evaluate(x, p + dp, jacobian=False)
        rhs = -(R1 - R0) / dp
    else:
        rhs = 0.0 - np.asarray(dR_dq, float)     # −∂R/∂q (0.0 − keeps the zeros positive)
    scales = system.scales(p)
    return linear.solve(J, rhs, 1.0 / scales, system.unknown_scales(p, x), rtol=rtol)


def secant(p0, x0, p1, x1, p):
    """The secant predictor x₁ + (x₁ − x₀)(p − p₁)/(p₁ − p₀) at ``p``."""
    return x1 + (x1 - x0) * (p - p1) / (p1 - p0)


def geometric_ramp(start: float, target: float, factor: float):
    """Parameter values after ``start`` up to and including ``target``: start·factor, start·factor², …"""
    if not factor > 1.0:
        raise ValueError(f"a geometric ramp needs a factor > 1, not {factor!r}")
    p = start
    while p < target:
        p = min(target, p * factor)
        yield p


def clipped(x, nonnegative):
    """``x`` with the entries ``nonnegative`` clipped at zero, in place (and returned)."""
    x[nonnegative] = np.maximum(x[nonnegative], 0.0)
    return x
