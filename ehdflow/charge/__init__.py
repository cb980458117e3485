"""Space-charge models (unipolar injection, bipolar conduction): registered on import.

Public API
----------
``UnipolarInjection``, ``BipolarConduction``: the registered models
(``ehdflow.models.get_model("unipolar_injection")``);
``ChargeSystem``, ``Species``: the coupled potential–charge system;
``plate_problem``, ``PlateInjection``, ``current_factor``: parallel-plate
problems and their exact solutions; ``LAWS``: the injection-law registry.
"""

from .exact import PlateInjection, current_factor
from .injection import LAWS, make_law, schottky_coefficient
from .models import BipolarConduction, UnipolarInjection, equilibrium_density
from .plates import PlateGeometry, plate_problem
from .section import INJECTION_LAWS, ChargeSection
from .system import ChargeSystem, Species

__all__ = ["PlateInjection", "current_factor", "LAWS", "make_law", "schottky_coefficient",
           "BipolarConduction", "UnipolarInjection", "equilibrium_density", "PlateGeometry", "plate_problem",
           "INJECTION_LAWS", "ChargeSection", "ChargeSystem", "Species"]
