"""ehdflow: finite-volume EHD pump solver (front door of the public API).

Importing ehdflow before NumPy limits BLAS/OpenMP thread pools to one thread
(``setdefault``: a value you set yourself wins). ehdflow's hot paths are
sparse and serial; on two shared cores OpenBLAS's threaded dense kernels
were measured 16–100× slower than single-threaded ones, and parallel sweep
workers multiply the oversubscription.
"""

import os as _os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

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
