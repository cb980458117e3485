"""Numerics raise plain errors (ValueError, ImportError, ConvergenceError) naming the value and what is
allowed; the model layer turns them into the CaseError naming the case key, with the message unchanged."""

import sys

import numpy as np
import pytest

from ehdflow.config.case import load_case
from ehdflow.config.sections import SolverSection
from ehdflow.domain.problem import build_problem
from ehdflow.electric.potential import solve_potential
from ehdflow.errors import CaseError
from ehdflow.numerics.diffusion import assemble_diffusion
from ehdflow.numerics.grid import graded_faces
from ehdflow.numerics.kernels import get_backend
from ehdflow.numerics.linear_solvers import solve_linear

CASE = "cases/paper_pump_ohmic.toml"


@pytest.fixture(scope="module")
def problem():
    return build_problem(load_case(CASE, ["grid.h_min_mm=0.1", "grid.h_max_mm=0.4",
                                          "output.peak_field_distance_mm=0.1"]))


def _plain(exc_info):
    assert not isinstance(exc_info.value, CaseError), f"numerics raised a CaseError: {exc_info.value}"
    return str(exc_info.value)


def test_get_backend_raises_a_plain_value_error():
    with pytest.raises(ValueError) as exc:
        get_backend("fortran")
    assert _plain(exc) == "unknown kernel backend 'fortran': allowed 'numba' or 'numpy'"


def test_graded_faces_raise_plain_value_errors():
    with pytest.raises(ValueError) as exc:
        graded_faces([0.0, 1.0], [0.5], 0.2, 0.1)
    assert "h_min = 0.2" in _plain(exc) and "h_max = 0.1" in str(exc.value)
    with pytest.raises(ValueError) as exc:
        graded_faces([0.0, 1.0], [0.5], 0.01, 0.1, growth=3.0)
    assert "growth = 3.0" in _plain(exc) and "1.0 to 2.0" in str(exc.value)


def test_solve_linear_raises_plain_errors(problem, monkeypatch):
    op = assemble_diffusion(problem.grid, np.ones(problem.grid.shape), problem.electrode_bc(1e3))
    with pytest.raises(ValueError) as exc:
        solve_linear(op, "cholesky")
    assert _plain(exc) == "unknown linear solver 'cholesky': allowed 'multigrid' or 'spsolve' or 'pyamg'"
    monkeypatch.setitem(sys.modules, "pyamg", None)   # as if pyamg were not installed
    with pytest.raises(ImportError, match="pip install pyamg"):
        solve_linear(op, "pyamg")


@pytest.mark.parametrize("controls, key, message", [
    (SolverSection(backend="fortran"), "solver.backend",
     "solver.backend = 'fortran' is invalid: allowed 'numba' or 'numpy'"),
    (SolverSection(linear_solver="cholesky"), "solver.linear_solver",
     "solver.linear_solver = 'cholesky' is invalid: allowed 'multigrid' or 'spsolve' or 'pyamg'"),
    (SolverSection(linear_solver="cholesky", backend="fortran"), "solver.linear_solver",
     "solver.linear_solver = 'cholesky' is invalid: allowed 'multigrid' or 'spsolve' or 'pyamg'"),
])
def test_the_model_layer_names_the_case_key(problem, controls, key, message):
    with pytest.raises(CaseError) as exc:
        solve_potential(problem, 1e3, 2.1e-9, 6.1, controls=controls)
    assert exc.value.key == key and str(exc.value) == message


def test_missing_pyamg_names_the_case_key(problem, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyamg", None)
    with pytest.raises(CaseError) as exc:
        solve_potential(problem, 1e3, 2.1e-9, 6.1, controls=SolverSection(linear_solver="pyamg"))
    assert str(exc.value) == ("solver.linear_solver = 'pyamg' is invalid: allowed 'multigrid' or 'spsolve' "
                              "(pyamg is not installed: pip install pyamg)")
