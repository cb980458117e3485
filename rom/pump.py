"""Pump curves: stall pressure and flow rate of the ring's EHD pumps versus voltage.

SI inside (V in volts, pressure in Pa, flow rate in m^3/s). The file edge uses
kV and mL/min: a CSV with columns ``voltage_kV,pressure_Pa,flow_rate_mL_min``
(an ehdflow ``pump_curve.csv``) or the paper's fitted polynomials (eqs. 8-9).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehdflow.errors import CaseError

ML_MIN_TO_M3_S = 1e-6 / 60.0
CSV_COLUMNS = ("voltage_kV", "pressure_Pa", "flow_rate_mL_min")


@dataclass(frozen=True)
class PumpCurve:
    """Pressure [Pa] and flow rate [m^3/s] of a fully wetted pump versus voltage [V].

    ``voltage_V``, ``pressure_Pa`` and ``flow_rate_m3_s`` are sampled tables
    (linear interpolation, zero at 0 V, held constant beyond the last point).
    ``pairs`` is the number of electrode pairs the curve was measured with,
    so that ``pressure_per_pair`` can be scaled to any number of wetted pairs.
    """

    voltage_V: tuple
    pressure_Pa: tuple
    flow_rate_m3_s: tuple
    pairs: int
    source: str

    def pressure(self, voltage_V: float) -> float:
        """Stall pressure [Pa] of the fully wetted pump at ``voltage_V`` [V]."""
        return float(np.interp(abs(voltage_V), self.voltage_V, self.pressure_Pa))

    def flow_rate(self, voltage_V: float) -> float:
        """Free flow rate [m^3/s] of the fully wetted pump at ``voltage_V`` [V]."""
        return float(np.interp(abs(voltage_V), self.voltage_V, self.flow_rate_m3_s))

    def pressure_per_pair(self, voltage_V: float) -> float:
        """Stall pressure [Pa] contributed by one wetted electrode pair."""
        return self.pressure(voltage_V) / self.pairs


def paper_pressure_Pa(voltage_kV, a: float = 2.152, b: float = -2.031):
    """Eq. 8 as printed, P = a V^2 + b V with V in kV, read as Pa (may be < 0)."""
    v = np.asarray(voltage_kV, dtype=float)
    return a * v**2 + b * v


def paper_flow_rate_mL_min(voltage_kV, a: float = 0.0076, b: float = 0.0167):
    """Eq. 9 as printed, Q = a V^2 + b V with V in kV, read as mL/min."""
    v = np.asarray(voltage_kV, dtype=float)
    return a * v**2 + b * v


def polynomial_curve(pressure_coefficients_Pa=(2.152, -2.031),
                     flow_coefficients_mL_min=(0.0076, 0.0167),
                     pairs: int = 10, max_voltage_kV: float = 11.0,
                     samples: int = 221) -> PumpCurve:
    """Tabulate the paper's polynomials (eqs. 8-9) on 0..max_voltage_kV.

    The pressure fit is negative below b/a = 0.94 kV; it is clipped to zero
    there (a pump does not suck the liquid backwards at low voltage).
    """
    v_kV = np.linspace(0.0, max_voltage_kV, samples)
    p = np.clip(paper_pressure_Pa(v_kV, *pressure_coefficients_Pa), 0.0, None)
    q = np.clip(paper_flow_rate_mL_min(v_kV, *flow_coefficients_mL_min), 0.0, None)
    return PumpCurve(tuple(v_kV * 1e3), tuple(p), tuple(q * ML_MIN_TO_M3_S), pairs,
                     f"polynomial P={pressure_coefficients_Pa} Pa, "
                     f"Q={flow_coefficients_mL_min} mL/min (V in kV)")


def load_pump_table(path, pairs: int = 10) -> PumpCurve:
    """Read a ``voltage_kV,pressure_Pa,flow_rate_mL_min`` CSV into a PumpCurve."""
    path = Path(path)
    key = "pump.table"
    if not path.is_file():
        raise CaseError(key, str(path), "an existing CSV file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(key, str(path), "a readable CSV file", hint=type(exc).__name__) from None
    with io.StringIO(text, newline="") as fh:
        reader = csv.DictReader(row for row in fh if not row.lstrip().startswith("#"))
        missing = [c for c in CSV_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise CaseError(key, str(path), f"a CSV with columns {','.join(CSV_COLUMNS)}",
                            hint=f"missing {missing}")
        rows = []
        for i, row in enumerate(reader, start=2):
            try:
                rows.append([float(row[c]) for c in CSV_COLUMNS])
            except (TypeError, ValueError):
                raise CaseError(f"{key}:line {i}", row, "numbers in every column") from None
    data = np.array(rows, dtype=float).reshape(-1, 3)
    if len(data) < 2:
        raise CaseError(key, str(path), "at least two rows")
    if not np.isfinite(data).all():
        raise CaseError(key, str(path), "finite numbers in every row", hint="nan or inf found")
    data = data[np.argsort(data[:, 0])]
    if np.any(np.diff(data[:, 0]) <= 0) or data[0, 0] < 0:
        raise CaseError(key, str(path), "distinct, non-negative voltages")
    if np.any(data[:, 1] < 0) or np.any(data[:, 2] < 0):
        raise CaseError(key, str(path), "non-negative pressure and flow rate")
    if data[0, 0] > 0:
        data = np.vstack([[0.0, 0.0, 0.0], data])
    return PumpCurve(tuple(data[:, 0] * 1e3), tuple(data[:, 1]),
                     tuple(data[:, 2] * ML_MIN_TO_M3_S), pairs, f"table {path}")
