"""ehdflow: finite-volume EHD pump solver (front door of the public API)."""

from ._version import __version__
from .case import Case, case_from_dict, load_case
from .errors import CaseError, ConvergenceError, EhdflowError
from .geometry import GeometrySection, PairGeometry, build_pair_geometry
from .grid import StructuredGrid, graded_faces
from .onsager import onsager_F, onsager_factor, onsager_w
from .operators import DirichletData, assemble_diffusion
from .potential import PotentialSolution, SolverControls, solve_potential
from .problem import PairProblem, build_problem

__all__ = [
    "__version__", "Case", "case_from_dict", "load_case", "CaseError", "ConvergenceError",
    "EhdflowError", "GeometrySection", "PairGeometry", "build_pair_geometry", "StructuredGrid",
    "graded_faces", "onsager_F", "onsager_factor", "onsager_w", "DirichletData",
    "assemble_diffusion", "PotentialSolution", "SolverControls", "solve_potential", "PairProblem",
    "build_problem",
]
