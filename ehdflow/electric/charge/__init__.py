"""Charge transport numerics of the space-charge models (the models themselves: ``ehdflow.electric.space_charge``).

``ChargeSystem``, ``Species``: the coupled potential–charge system;
``make_law``: the injection laws. (The parallel-plate problems and their
exact solutions are verification problems: ``ehdflow.verification``.)
"""

from ehdflow.electric.charge.injection import make_law, schottky_coefficient
from ehdflow.electric.charge.system import ChargeSystem, Species

__all__ = ["make_law", "schottky_coefficient", "ChargeSystem", "Species"]
