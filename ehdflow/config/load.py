"""The ``[load]`` case section: the hydraulic circuit the pump drives (docs/pump_characteristic.md).

A load is a pressure drop Δp_load(Q) that rises with the flow rate Q. Two models:

- ``resistance``: Δp_load = R Q, with R given in Pa per (mL/min)
  (1 Pa·min/mL = 6·10⁷ Pa·s/m³);
- ``channel``: a straight rectangular channel (length, width, height) in
  fully developed laminar flow, Δp = 12 μ L Q / (w h³ F(h/w)) with the exact
  series conductance factor F of the rectangular duct (Shah & London 1978),
  plus minor losses Σ K · ρ U²/2 (U = Q / (w h)) and, in series, the
  ``resistance`` of fittings if one is given.

``none`` (the default) gives no operating point. Values are in file units
(mm, Pa per mL/min); the pump layer converts them to SI.
"""

from __future__ import annotations

from dataclasses import dataclass

from ehdflow.config.schema import meta
from ehdflow.errors import CaseError


@dataclass(frozen=True)
class LoadSection:
    """Hydraulic load on the pump: a resistance or a rectangular channel with minor losses (operating point)."""

    model: str = meta("none", choices=("none", "resistance", "channel"),
                      doc="none: no operating point; resistance: Δp = R Q; channel: rectangular-duct Poiseuille "
                          "(exact series correction) + minor losses + resistance in series")
    description: str = meta("", doc="what the load stands for, and what about it is assumed")
    resistance_Pa_min_per_mL: float = meta(0.0, "Pa/(mL/min)", "linear hydraulic resistance R = Δp/Q "
                                           "(1 Pa/(mL/min) = 6e7 Pa·s/m³); with model 'channel' it is added "
                                           "in series (fittings)", lo=0.0, hi=1e12)
    channel_length_mm: float = meta(0.0, "mm", "channel length L (model 'channel')", lo=0.0, hi=1e6)
    channel_width_mm: float = meta(0.0, "mm", "channel width w (model 'channel')", lo=0.0, hi=1e4)
    channel_height_mm: float = meta(0.0, "mm", "channel height h (model 'channel'; w and h may be swapped)",
                                    lo=0.0, hi=1e4)
    minor_loss_K: float = meta(0.0, "", "sum of the minor-loss coefficients (inlet, outlet, bends), each "
                               "Δp = K ρ U²/2 with U the channel's mean velocity (model 'channel')",
                               lo=0.0, hi=1e4)

    def __post_init__(self):
        if self.model == "resistance":
            if self.resistance_Pa_min_per_mL <= 0:
                raise CaseError("load.resistance_Pa_min_per_mL", self.resistance_Pa_min_per_mL,
                                "> 0 with load.model = 'resistance'")
            if self.minor_loss_K > 0:
                raise CaseError("load.minor_loss_K", self.minor_loss_K, "0 with load.model = 'resistance'",
                                "minor losses need a channel cross-section: use load.model = 'channel'")
        if self.model == "channel":
            for key in ("channel_length_mm", "channel_width_mm", "channel_height_mm"):
                if getattr(self, key) <= 0:
                    raise CaseError(f"load.{key}", getattr(self, key), "> 0 mm with load.model = 'channel'")
