"""Pump curves P(V), Q(V): per-pair solves scaled to the pump, fits, grid uncertainty, calibration."""

from .calibrate import CalibrationResult, calibrate_factors
from .fit import QuadraticFit, fit_quadratic
from .gci import GridConvergence, grid_convergence
from .scaling import PumpScaling, scale_to_pump
from .section import PumpSection

__all__ = ["CalibrationResult", "calibrate_factors", "QuadraticFit", "fit_quadratic", "GridConvergence",
           "grid_convergence", "PumpScaling", "scale_to_pump", "PumpSection"]
