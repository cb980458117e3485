"""Hydraulic loads (SI): rectangular-duct Poiseuille conductance, minor losses, a load curve Δp_load(Q).

Fully developed laminar flow in a rectangular duct of width w and height h
(h ≤ w, aspect ratio α = h/w) carries

    Q = w h³ Δp / (12 μ L) · F(α),
    F(α) = 1 − (192 α / π⁵) Σ_{n = 1, 3, 5, …} tanh(n π / (2 α)) / n⁵

(the exact series solution: Shah & London, *Laminar Flow Forced Convection in
Ducts*, Academic Press 1978, ch. VII; White, *Viscous Fluid Flow*, eq. 3-48).
F → 1 for a wide slot (α → 0: the plane Poiseuille 1/12 law) and
F(1) = 0.4217 for a square duct, whose Poiseuille number (Darcy friction
factor times the Reynolds number on the hydraulic diameter 2wh/(w + h)) is
f_D·Re = 96 / ((1 + α)² F) = 56.91 (Shah & London: Fanning f·Re = 14.227).

The same factor F(h/depth) is the conductance the side walls of the pump's
2D section cost: the 2D solve assumes an infinitely deep channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ehdflow.config.units import ML_PER_MIN, MM
from ehdflow.errors import CaseError

#: odd terms n = 1 … 2N − 1 of the duct series: the tail Σ_{n > 2N} 1/n⁵ ≈ 1/(4 (2N)⁴) times 192α/π⁵ stays below
#: 1e-16 for N = 4000
_SERIES_TERMS = 4000


def duct_conductance_factor(width: float, height: float) -> float:
    """F(α) of a w × h rectangular duct (α = min/max ≤ 1): its conductance over the 1/12 plane law's."""
    if not (width > 0 and height > 0):
        raise CaseError("duct", [width, height], "width > 0 and height > 0")
    a = min(width, height) / max(width, height)
    n = np.arange(1, 2 * _SERIES_TERMS, 2, dtype=float)
    return float(1.0 - 192.0 * a / math.pi ** 5 * np.sum(np.tanh(n * math.pi / (2.0 * a)) / n ** 5))


def duct_poiseuille_number(width: float, height: float) -> float:
    """Darcy friction factor × Reynolds number (hydraulic diameter) of the duct: 96/((1 + α)² F(α))."""
    a = min(width, height) / max(width, height)
    return 96.0 / ((1.0 + a) ** 2 * duct_conductance_factor(width, height))


def duct_resistance(length: float, width: float, height: float, viscosity: float) -> float:
    """Hydraulic resistance Δp/Q [Pa·s/m³] of a rectangular duct [m] for a liquid of ``viscosity`` [Pa·s]."""
    w, h = max(width, height), min(width, height)
    return 12.0 * viscosity * length / (w * h ** 3 * duct_conductance_factor(w, h))


@dataclass(frozen=True)
class HydraulicLoad:
    """Δp_load(Q) = R Q + K ρ Q|Q| / (2 A²): a linear resistance R [Pa·s/m³] and minor losses K on area A [m²]."""

    resistance: float
    minor_loss_K: float = 0.0
    area: float = 0.0
    density: float = 0.0
    description: str = ""
    parts: tuple = ()

    def pressure_drop(self, flow_rate):
        """Δp_load [Pa] at the flow rate [m³/s] (array or scalar)."""
        q = np.asarray(flow_rate, dtype=float)
        quad = 0.5 * self.minor_loss_K * self.density / self.area ** 2 if self.minor_loss_K > 0 else 0.0
        return self.resistance * q + quad * q * np.abs(q)

    def describe(self) -> dict:
        """The load's parameters in SI and file units, for outputs."""
        return {"description": self.description, "resistance_Pa_s_m3": self.resistance,
                "resistance_Pa_min_per_mL": self.resistance * ML_PER_MIN, "minor_loss_K": self.minor_loss_K,
                "area_m2": self.area, "parts": [dict(p) for p in self.parts]}


def load_from_case(case) -> HydraulicLoad | None:
    """The case's ``[load]`` as a HydraulicLoad in SI (None for ``model = "none"``)."""
    ld = case.load
    if ld.model == "none":
        return None
    r_fit = ld.resistance_Pa_min_per_mL / ML_PER_MIN
    parts = []
    if ld.model == "resistance":
        parts.append({"part": "resistance", "resistance_Pa_s_m3": r_fit})
        return HydraulicLoad(r_fit, description=ld.description, parts=tuple(parts))
    L, w, h = ld.channel_length_mm * MM, ld.channel_width_mm * MM, ld.channel_height_mm * MM
    mu = case.liquid.viscosity_Pa_s
    r_ch = duct_resistance(L, w, h, mu)
    parts.append({"part": "channel", "length_m": L, "width_m": w, "height_m": h,
                  "conductance_factor": duct_conductance_factor(w, h),
                  "poiseuille_number_fRe": duct_poiseuille_number(w, h), "resistance_Pa_s_m3": r_ch})
    if r_fit > 0:
        parts.append({"part": "resistance in series", "resistance_Pa_s_m3": r_fit})
    if ld.minor_loss_K > 0:
        parts.append({"part": "minor losses", "K": ld.minor_loss_K, "area_m2": w * h})
    return HydraulicLoad(r_ch + r_fit, ld.minor_loss_K, w * h, case.liquid.density_kg_m3, ld.description,
                         tuple(parts))


def side_wall_factor(case) -> dict:
    """The conductance the side walls of the 2D pump section cost: F(h/depth) with its inputs (reported)."""
    h, d = case.geometry.channel_height_mm * MM, case.geometry.depth_mm * MM
    f = duct_conductance_factor(d, h)
    return {"channel_height_m": h, "depth_m": d, "depth_over_height": d / h, "conductance_factor": f,
            "note": "the 2D section assumes an infinitely deep channel; a closed duct of this depth/height carries "
                    f"F = {f:.4f} of the plane-Poiseuille flow at the same pressure gradient (Shah & London 1978). "
                    "Reported, not applied: the flow rates in the outputs are the 2D result times the depth"}
