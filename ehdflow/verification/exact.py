"""Exact hydrostatic solutions of unipolar injection between parallel plates.

Emitter (injector) at z = 0 held at V, collector at z = d grounded, no
diffusion, no flow. With E = −dφ/dz, Gauss q = ε dE/dz and a constant
current J = K q E give ε K E dE/dz = J, so E² is linear in z:

    E(z)² = E₀² + 2 J z / (ε K),        E₀ = J / (K q₀)   (injector: q = q₀)

and ∫₀^d E dz = V fixes J. In units E = (V/d) e, J = j εKV²/d³,
q₀ = C εV/d²: e₀ = j/C, e² = e₀² + 2jζ and

    3 j = (e₀² + 2j)^{3/2} − e₀³.

C → ∞ (space-charge-limited): j = 9/8, φ = V(1 − (z/d)^{3/2}). The static
pressure rise ∫ qE dz = ε(E_d² − E₀²)/2 = J d / K = j εV²/d².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq


def current_factor(C: float) -> float:
    """j(C) = J d³/(εKV²) of injection strength C (9/8 for C = ∞)."""
    if np.isinf(C):
        return 9.0 / 8.0

    def g(j):
        e0 = j / C
        return (e0 * e0 + 2.0 * j) ** 1.5 - e0 ** 3 - 3.0 * j

    # g < 0 for j -> 0 ((2j)^{3/2} < 3j) and g > 0 at j = C and at j = 9/8: one root below both
    return float(brentq(g, 1e-14 * min(C, 1.0), min(C, 9.0 / 8.0), xtol=1e-16, rtol=1e-15, maxiter=500))


@dataclass(frozen=True)
class PlateInjection:
    """The exact plate solution for injection strength C, gap d [m], voltage V [V], ε [F/m], K."""

    C: float
    d: float
    V: float
    eps: float
    K: float

    @property
    def j(self) -> float:
        return current_factor(self.C)

    @property
    def current_density(self) -> float:
        """J [A/m²]."""
        return self.j * self.eps * self.K * self.V ** 2 / self.d ** 3

    @property
    def pressure_rise(self) -> float:
        """∫ qE dz [Pa]."""
        return self.j * self.eps * self.V ** 2 / self.d ** 2

    def _e2(self, z):
        j, C = self.j, self.C
        e0 = 0.0 if np.isinf(C) else j / C
        return e0 * e0 + 2.0 * j * np.asarray(z, dtype=float) / self.d, e0

    def field(self, z):
        e2, _ = self._e2(z)
        return self.V / self.d * np.sqrt(e2)

    def charge(self, z):
        """q = J/(K E) [C/m³]."""
        return self.current_density / (self.K * self.field(z))

    def potential(self, z):
        e2, e0 = self._e2(z)
        return self.V * (1.0 - (e2 ** 1.5 - e0 ** 3) / (3.0 * self.j))
