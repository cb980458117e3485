"""Injection laws q₀(E) at the emitter, selected by ``[charge] injection_law``.

E is the normal field at the emitter surface pointing into the liquid [V/m]
(only its positive part injects); q₀ is the injected charge density [C/m³].
Each law returns (q₀, dq₀/dE) so Newton's Jacobian includes it.

``constant``       q₀ = C ε V / d²  (or ``q0_C_m3`` when that is > 0)
``schottky``       q₀ = q_ref [exp(b(√E − √E_ref)) − exp(b(√E_on − √E_ref))]⁺,
                   b = √(e³/(4πε)) / (k_B T)  [(V/m)^−½]  — the Schottky
                   barrier lowering of thermionic injection, shifted so q₀ is
                   continuous and zero at the onset field E_on
``linear_onset``   q₀ = q_ref (E − E_on)⁺ / E_ref
"""

from __future__ import annotations

import numpy as np
from scipy.constants import e as E_CHARGE
from scipy.constants import k as K_B


def schottky_coefficient(permittivity: float, temperature: float) -> float:
    """b = √(e³/(4πε)) / (k_B T) [(V/m)^−½]."""
    return float(np.sqrt(E_CHARGE ** 3 / (4.0 * np.pi * permittivity)) / (K_B * temperature))


class _FieldLaw:
    """A law q₀(E) that depends on the applied voltage only through the emitter field E."""

    def at(self, E, voltage: float):
        """(q₀, dq₀/dE) at the applied ``voltage`` [V]."""
        return self(E)


class ConstantInjection(_FieldLaw):
    """q₀ fixed [C/m³], or, with ``per_volt`` [C/(m³·V)], q₀ = ``per_volt`` |V| at the applied voltage.

    The second form (C ε/d² per volt) makes the residual's voltage dependence explicit: a system
    configured at one voltage and evaluated at another injects the density of the voltage it is
    evaluated at, so the continuation tangent ∂R/∂V includes dq₀/dV."""

    name = "constant"

    def __init__(self, q0: float, per_volt: float | None = None):
        self.q0, self.per_volt = float(q0), per_volt

    def __call__(self, E):
        E = np.asarray(E, dtype=float)
        return np.full(E.shape, self.q0), np.zeros(E.shape)

    def at(self, E, voltage: float):
        if self.per_volt is None:
            return self(E)
        E = np.asarray(E, dtype=float)
        return np.full(E.shape, self.per_volt * abs(voltage)), np.zeros(E.shape)


class SchottkyInjection(_FieldLaw):
    name = "schottky"

    def __init__(self, q_ref: float, E_ref: float, E_onset: float, b: float):
        self.q_ref, self.E_ref, self.E_onset, self.b = q_ref, E_ref, E_onset, b

    def __call__(self, E):
        E = np.maximum(np.asarray(E, dtype=float), 0.0)
        on = E > self.E_onset
        base = np.exp(self.b * (np.sqrt(self.E_onset) - np.sqrt(self.E_ref)))
        g = np.exp(self.b * (np.sqrt(E) - np.sqrt(self.E_ref)))
        q = np.where(on, self.q_ref * (g - base), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            dq = np.where(on, self.q_ref * g * self.b / (2.0 * np.sqrt(np.maximum(E, 1e-300))), 0.0)
        return q, dq


class LinearOnsetInjection(_FieldLaw):
    name = "linear_onset"

    def __init__(self, q_ref: float, E_ref: float, E_onset: float):
        self.q_ref, self.E_ref, self.E_onset = q_ref, E_ref, E_onset

    def __call__(self, E):
        E = np.asarray(E, dtype=float)
        on = E > self.E_onset
        return (np.where(on, self.q_ref * (E - self.E_onset) / self.E_ref, 0.0),
                np.where(on, self.q_ref / self.E_ref, 0.0))


def make_law(section, permittivity: float, temperature: float, voltage: float, gap: float):
    """The injection law of a ``[charge]`` section at ``voltage`` [V] for gap ``gap`` [m]."""
    name = section.injection_law
    if name == "constant":
        if section.q0_C_m3 > 0:
            return ConstantInjection(section.q0_C_m3)
        per_volt = section.injection_strength_C * permittivity / gap ** 2
        return ConstantInjection(per_volt * abs(voltage), per_volt=per_volt)
    if name == "schottky":
        return SchottkyInjection(section.injection_q_ref_C_m3, section.injection_E_ref_V_m,
                                 section.injection_onset_V_m, schottky_coefficient(permittivity, temperature))
    return LinearOnsetInjection(section.injection_q_ref_C_m3, section.injection_E_ref_V_m,
                                section.injection_onset_V_m)
