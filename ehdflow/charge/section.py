"""The ``[charge]`` case section: parameters of the space-charge models."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import meta


@dataclass(frozen=True)
class ChargeSection:
    """Space-charge model parameters (used by unipolar_injection and bipolar_conduction)."""

    diffusion: bool = meta(True, doc="include ionic diffusion D = K k_B T / e (Einstein)")
