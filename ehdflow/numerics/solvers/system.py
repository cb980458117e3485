"""The protocol of a system the solver toolkit solves: residual and Jacobian, mass matrix, scales.

A system is M ẋ + R(x; p) = 0 in unknowns x (a flat array) at a parameter p
(the coupled pair's applied voltage [V]). The solvers ask it for:

- ``evaluate(x, p, jacobian=True) -> (R, J)``: the residual and its sparse
  Jacobian ∂R/∂x (``J`` None when ``jacobian=False``);
- ``scales(p)``: a positive scale per residual row, the row's own forcing;
  the convergence measure is max|R/scales|;
- ``unknown_scales(p, x)``: a positive scale per unknown (column
  equilibration, local error norms);
- ``nonnegative``: the unknowns that are clipped at zero after each update
  (a slice or index array; ion densities);
- ``mass()``: the diagonal of M (zeros on algebraic rows), for time stepping;
- ``pseudo_mass(p)``, ``time_scale(p)`` [s] and ``project(x)``: the
  pseudo-time mass, the time unit of the pseudo-time steps and the
  projection of a start onto the constraints, for ``newton.newton_steady``;
- optionally ``parameter_label(p)`` (how an error names p, e.g. "3 kV") and
  ``block_norms(R, scales)`` (per-block residuals, diagnostics).

``ehdflow.coupled.system.CoupledSystem`` is the production implementation;
``check_system`` tells which methods a candidate lacks.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class NonlinearSystem(Protocol):
    """Residual, Jacobian and scales: what Newton and the tangent predictor need."""

    nonnegative: object

    def evaluate(self, x, p, jacobian: bool = True): ...

    def scales(self, p): ...

    def unknown_scales(self, p, x): ...


@runtime_checkable
class SteadySystem(NonlinearSystem, Protocol):
    """A nonlinear system solved by pseudo-transient Newton (``newton.newton_steady``)."""

    def pseudo_mass(self, p): ...

    def time_scale(self, p) -> float: ...

    def project(self, x): ...


@runtime_checkable
class TimeDependentSystem(NonlinearSystem, Protocol):
    """M ẋ + R(x) = 0, integrated by ``bdf``."""

    def mass(self): ...


def check_system(system, protocol=SteadySystem) -> list[str]:
    """The names of ``protocol``'s members that ``system`` lacks (empty when it implements it)."""
    names = [n for n in dir(protocol) if not n.startswith("_")]
    names += [n for cls in protocol.__mro__ for n in vars(cls).get("__annotations__", {})]   # not inherited
    return sorted({n for n in names if not hasattr(system, n)})
