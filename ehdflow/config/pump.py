"""The ``[pump]`` case section: the voltage sweep and the pair-to-pump scaling."""

from __future__ import annotations

from dataclasses import dataclass

from ehdflow.config.ranges import inclusive_range
from ehdflow.config.schema import meta
from ehdflow.config.units import KV
from ehdflow.errors import CaseError

#: pump value from the simulated one (``[pump] factor_mode``): / C, × C, or unchanged
FACTOR_MODES = ("divide", "multiply", "none")
#: the factor modes a calibration can fit C_p and C_q for (``ehdflow calibrate --mode``)
CALIBRATION_MODES = ("divide", "multiply")


@dataclass(frozen=True)
class PumpSection:
    """Pump-curve sweep and the scaling from one pair to the pump."""

    voltage_min_kV: float = meta(1.0, "kV", "first voltage of the sweep", lo=0.0, hi=100.0, lo_open=True)
    voltage_max_kV: float = meta(11.0, "kV", "last voltage of the sweep (included; equal to "
                                 "voltage_min_kV: one operating point)", lo=0.0, hi=100.0,
                                 lo_open=True)
    voltage_step_kV: float = meta(1.0, "kV", "voltage step", lo=0.0, hi=100.0, lo_open=True)
    arrangement: str = meta("series", choices=("series", "parallel"),
                            doc="pairs in series add pressure at the same flow; in parallel add flow at the "
                                "same pressure")
    pressure_factor_Cp: float = meta(15.0, "", "empirical pressure factor C_p (paper: 15)", lo=0.0, hi=1e6,
                                     lo_open=True)
    flow_factor_Cq: float = meta(11.0, "", "empirical flow-rate factor C_q (paper: 11)", lo=0.0, hi=1e6,
                                 lo_open=True)
    factor_mode: str = meta("divide", choices=FACTOR_MODES,
                            doc="pump value = simulated / C (divide: the factors amend an over-predicting "
                                "rigid-wall simulation for wall deformation and losses), × C, or unchanged")
    grid_study: bool = meta(False, doc="also solve on two nested refinements of the case grid (r = 2) and report "
                                       "the finest grid's values with Richardson extrapolation and the grid "
                                       "convergence index per point")
    grid_band_file: str = meta("", doc="stored grid study (JSON, path relative to the case file, written by "
                               "ehdflow.pump.grid_band.write_grid_band_file) whose relative Δp₀ and Q₀ bands, "
                               "interpolated in V, every pump_curve.csv row carries as its grid band when the run's "
                               "[grid] equals the study's and grid_study is off; \"\": none. The file holds "
                               "relative bands >= 0 at strictly increasing voltages in [0, 100] kV "
                               "(docs/pump_curves.md)")
    characteristic_points: int = meta(5, "", "points of the Δp(Q) characteristic per voltage, free and blocked "
                                      "included (two-way: prescribed mean flows Q₀·k/(n−1), plus Q₀/2 when n is "
                                      "even; one-way: the flow solve's equally spaced loads)", lo=3, hi=12)
    average_rel_interval: float = meta(0.05, "", "relative precision of a time-averaged state (an unstable or "
                                       "unsteady one): its run stops when the half-width of the interval of its "
                                       "mean at average_confidence is at most this fraction of the mean's "
                                       "magnitude, with status converged (else at 42 windows, the first 2 always "
                                       "burn-in, with status imprecise, drifting or too_short; docs/coupled.md)",
                                       lo=1e-4, hi=0.5)
    average_confidence: float = meta(0.95, "", "confidence level of the interval of a time-averaged mean "
                                     "(batch means, Student t; docs/coupled.md)", lo=0.5, hi=0.999)
    average_trajectories: int = meta(1, "", "independent trajectories a time-averaged state's mean is pooled "
                                     "from (perturbed starts, each run to average_rel_interval·√N, pooled with "
                                     "length weights and a consistency test; docs/coupled.md)", lo=1, hi=64)
    average_workers: int = meta(0, "", "local processes that run the trajectories of a time-averaged state "
                                "(0: one after another in the solving process); how the work runs, not what "
                                "it computes: not part of a point's input hash", lo=0, hi=64)
    breakdown_margin: float = meta(1.2, "", "required breakdown margin; rows below it are marked", lo=0.0,
                                   hi=100.0, lo_open=True)

    def voltages(self):
        """The sweep voltages [V] (SI), min to max, the maximum always included and never exceeded; one voltage
        when ``voltage_min_kV == voltage_max_kV`` (one operating point, ``ehdflow pump-point``)."""
        import numpy as np

        if self.voltage_max_kV < self.voltage_min_kV:
            raise CaseError("pump.voltage_max_kV", self.voltage_max_kV, f">= pump.voltage_min_kV = "
                            f"{self.voltage_min_kV:g} kV")
        if (self.voltage_max_kV - self.voltage_min_kV) / self.voltage_step_kV + 1 > 1000:
            raise CaseError("pump.voltage_step_kV", self.voltage_step_kV, "a step giving at most 1000 voltages")
        kv = np.array(inclusive_range(self.voltage_min_kV, self.voltage_max_kV, self.voltage_step_kV,
                                      "pump.voltage_step_kV", max_count=1001))
        return kv * KV  # one voltage (min == max) is one operating point: ehdflow pump-point
