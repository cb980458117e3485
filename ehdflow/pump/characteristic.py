"""The pump's Δp(Q) characteristic at one voltage and its operating point on a load (SI).

A characteristic is sampled per pair: flow rates Q_k [m³/s] (the 2D flow
times the depth) from 0 (blocked) to Q₀ (free), the pressure rise
Δp_k [Pa] across one pair at each, and the electrical power P_k [W] of each
state. ``staged`` turns it into the pump's: N pairs in series add pressure at
the same flow, Δp_pump(Q) = N Δp_pair(Q) (ideal staging: no interaction
between pairs, no inlet/outlet loss); in parallel they add flow at the same
pressure, Q_pump = N Q_pair.

Between samples Δp(Q) is linear, as pump_characteristic.png draws it:
nothing was computed between two states, so nothing (no dip, no hump) is
invented there; a straight line is reproduced exactly. The electrical power
is interpolated linearly too.

The operating point on a load Δp_load(Q) (``ehdflow.pump.load``) is a root
of Δp_pump(Q) = Δp_load(Q) on [0, Q₀]: the pump's pressure falls and the
load's rises with Q, so a monotone characteristic has exactly one. A
characteristic that is not monotone can cut a load more than once: every
intersection is found (``OperatingPoint.intersections``), each with its
stability (stable where the pump's pressure falls faster with Q than the
load's rises, d(Δp_pump − Δp_load)/dQ < 0), and the one of largest flow is
the reported point. Its hydraulic power is Q_op Δp_op and its efficiency
Q_op Δp_op / P(Q_op).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq


@dataclass(frozen=True)
class Characteristic:
    """Sampled Δp(Q): ``flow_rate`` [m³/s] ascending from 0, ``pressure_rise`` [Pa], ``electrical_power`` [W]."""

    flow_rate: np.ndarray
    pressure_rise: np.ndarray
    electrical_power: np.ndarray
    flow_state: tuple = ()
    voltage: float = float("nan")

    @classmethod
    def from_samples(cls, flow_rate, pressure_rise, electrical_power, flow_state=(), voltage=float("nan")):
        """Samples in any order, sorted by flow rate (two samples at one flow rate are refused)."""
        q = np.asarray(flow_rate, dtype=float)
        order = np.argsort(q, kind="stable")
        q = q[order]
        if q.size < 2 or np.any(np.diff(q) <= 0):
            raise ValueError(f"a characteristic needs >= 2 distinct flow rates, got {q.tolist()}")
        states = tuple(np.asarray(flow_state, dtype=object)[order]) if len(flow_state) else ()
        return cls(q, np.asarray(pressure_rise, float)[order], np.asarray(electrical_power, float)[order],
                   states, voltage)

    @property
    def free_flow_rate(self) -> float:
        return float(self.flow_rate[-1])

    @property
    def blocked_pressure_rise(self) -> float:
        return float(self.pressure_rise[0])

    @property
    def monotone(self) -> bool:
        """True when Δp does not rise with Q anywhere (a pump's characteristic)."""
        return bool(np.all(np.diff(self.pressure_rise) <= 0))

    def linear_deviation(self) -> float:
        """max |Δp_k − Δp₀ (1 − Q_k/Q₀)| / Δp₀: 0 for a straight characteristic."""
        line = self.blocked_pressure_rise * (1.0 - self.flow_rate / self.free_flow_rate)
        return float(np.max(np.abs(self.pressure_rise - line)) / abs(self.blocked_pressure_rise))

    def pressure(self, q):
        """Δp [Pa] at flow rate ``q`` [m³/s]: linear between the samples (q within [0, Q₀])."""
        return np.interp(q, self.flow_rate, self.pressure_rise)

    def power(self, q):
        """Electrical power [W] at ``q`` (linear between samples)."""
        return np.interp(q, self.flow_rate, self.electrical_power)

    def staged(self, pairs: int, arrangement: str = "series") -> "Characteristic":
        """The pump of ``pairs`` ideal pairs: series N·Δp at the same Q, parallel N·Q at the same Δp."""
        n_p, n_q = (pairs, 1) if arrangement == "series" else (1, pairs)
        return Characteristic(self.flow_rate * n_q, self.pressure_rise * n_p, self.electrical_power * pairs,
                              self.flow_state, self.voltage)

    def factored(self, c_p: float, c_q: float) -> "Characteristic":
        """Δp and Q multiplied by ``c_p`` and ``c_q`` (the empirical factors as the pump scaling applies them)."""
        return Characteristic(self.flow_rate * c_q, self.pressure_rise * c_p, self.electrical_power,
                              self.flow_state, self.voltage)


@dataclass(frozen=True)
class OperatingPoint:
    """The intersection of a characteristic with a load (SI): Q_op [m³/s], Δp_op [Pa], powers [W]."""

    flow_rate: float
    pressure_rise: float
    hydraulic_power: float
    electrical_power: float
    efficiency: float
    roots: tuple = ()
    notes: list = field(default_factory=list)
    #: every intersection with the load, ascending in Q: ``Intersection`` (one for a monotone characteristic)
    intersections: tuple = ()


@dataclass(frozen=True)
class Intersection:
    """One crossing of a characteristic with a load: Q [m³/s], Δp [Pa], and whether it is stable (the pump's
    pressure falls faster with Q than the load's rises there)."""

    flow_rate: float
    pressure_rise: float
    stable: bool


def operating_point(ch: Characteristic, load) -> OperatingPoint:
    """Roots of Δp_pump(Q) = Δp_load(Q) on [0, Q₀] (``load.pressure_drop(Q)`` [Pa] of Q [m³/s]).

    Every sign change of the difference on the straight segments between the samples is bracketed and solved
    (Brent); a non-monotone characteristic can cross a load more than once: then every crossing is in
    ``intersections`` (and ``roots``), the point reported is the one of largest flow and ``notes`` says so.
    """
    q0 = ch.free_flow_rate
    notes = []
    if ch.blocked_pressure_rise <= 0 or q0 <= 0:
        return OperatingPoint(0.0, 0.0, 0.0, float(ch.power(0.0)), 0.0, (), ["the pump does not pump (Δp₀ or Q₀ <= 0)"])

    def f(q):
        return float(ch.pressure(q)) - float(load.pressure_drop(q))

    grid = np.unique(np.concatenate([ch.flow_rate, np.linspace(0.0, q0, 513)]))
    vals = np.array([f(q) for q in grid])
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if fa == 0.0:
            roots.append(float(a))
        elif fa * fb < 0:
            roots.append(float(brentq(f, a, b, xtol=1e-15 * q0, rtol=1e-14)))
    if vals[-1] == 0.0:
        roots.append(float(grid[-1]))
    roots = sorted(set(roots))
    if not roots:  # a load that takes no pressure at Q₀ (R = 0): the free flow
        roots = [q0]
    crossings = tuple(Intersection(r, float(ch.pressure(r)), _stable(f, r, q0)) for r in roots)
    if len(roots) > 1:
        notes.append(f"the characteristic crosses the load {len(roots)} times, at "
                     + ", ".join(f"{r:.4g}" for r in roots) + " m³/s (not monotone): the largest flow is reported")
    if not ch.monotone:
        notes.append("the characteristic is not monotone (Δp rises with Q somewhere)")
    q = roots[-1]
    dp = float(ch.pressure(q))
    p_el = float(ch.power(q))
    p_h = q * dp
    return OperatingPoint(q, dp, p_h, p_el, p_h / p_el if p_el > 0 else float("nan"), tuple(roots), notes,
                          crossings)


def _stable(f, q, q0) -> bool:
    """True when Δp_pump − Δp_load falls through its root ``q`` (one-sided differences at the ends of [0, Q₀])."""
    h = 1e-6 * q0
    lo, hi = max(q - h, 0.0), min(q + h, q0)
    return bool(f(hi) - f(lo) < 0) if hi > lo else True
