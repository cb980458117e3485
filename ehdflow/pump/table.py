"""The pump curve: one type, and the one reader and writer of pump-curve CSV files.

``PumpCurve`` holds pressure [Pa] and flow rate [m³/s] against voltage [V]
(SI), sampled as a table, or the paper's fitted polynomial (eq. 8) where no
table exists. Every consumer uses it: the ring model (``rom``), the
breakdown study, calibration and ``reproduce``.

At the file edge the columns are ``voltage_kV``, ``pressure_Pa`` and
``flow_rate_mL_min`` (an ehdflow ``pump_curve.csv`` has more columns, among
them the unfactored values ``pressure_unfactored_Pa`` and
``flow_rate_unfactored_mL_min`` and the case's electrode gap ``gap_mm``);
``read_table`` reads any of them, ``pump_curve_csv_text`` writes ehdflow's
own, and ``read_pump_curves`` (``ehdflow breakdown --pump-curves``) reads it
back keyed by its gap.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ehdflow.config.files import read_text
from ehdflow.config.paper import PAPER_EQ8, PAPER_EQ9
from ehdflow.config.units import KV, ML_PER_MIN, MM
from ehdflow.errors import CaseError
from ehdflow.io.tables import number_text, rows_csv_text

#: the largest voltage a table may hold [kV]: the upper end of ``[electric] voltage_kV``. A larger value is
#: almost always a column in volts under a ``voltage_kV`` header.
MAX_VOLTAGE_KV = 100.0
#: magnitudes no EHD pump table holds (1 GPa, 1e9 mL/min): larger values are a unit or file mistake
MAX_PRESSURE_PA = 1e9
MAX_FLOW_ML_MIN = 1e9
EQ8_LABEL = "paper eq. 8 fallback, P = 2.152 V² − 2.031 V (fitted for the 1.2 mm pump; gap-independent)"
CSV_COLUMNS = ("voltage_kV", "pressure_Pa", "flow_rate_mL_min")
#: the statistical interval of a time-averaged row (``ehdflow.pump.curve.interval_columns``): 95 % half-widths
#: of the mean of Δp₀ and Q₀, in the units and scaling of ``pressure_Pa`` and ``flow_rate_mL_min``
INTERVAL_COLUMNS = ("dp0_ci95_Pa", "Q0_ci95_mL_min")
#: the grid band of every row (``ehdflow.pump.grid_band``): half-widths of ``pressure_Pa`` and
#: ``flow_rate_mL_min`` and where they came from
GRID_BAND_COLUMNS = ("dp0_grid_band_Pa", "Q0_grid_band_mL_min", "grid_band_source")
#: the columns ehdflow's pump_curve.csv puts first (each band beside the statistical interval, then the status
#: of each interval, the flow state of each state and whether the solved coupling holds)
FIRST_COLUMNS = ["voltage_kV", "pressure_Pa", "flow_rate_mL_min", "current_uA", "pressure_per_pair_Pa",
                 "flow_rate_per_pair_mL_min", "current_per_pair_uA", "breakdown_margin", "breakdown_verdict",
                 "gap_mm", INTERVAL_COLUMNS[0], GRID_BAND_COLUMNS[0], INTERVAL_COLUMNS[1], GRID_BAND_COLUMNS[1],
                 GRID_BAND_COLUMNS[2], "dp0_average_status", "Q0_average_status", "flow_state", "flow_states",
                 "coupling_adequate"]
_GAP_IN_NAME = re.compile(r"gap[_-]?(\d+(?:\.\d+)?)")


def paper_pressure_Pa(voltage_kV, a: float = PAPER_EQ8[0], b: float = PAPER_EQ8[1]):
    """Eq. 8 as printed, P = a V² + b V with V in kV, read as Pa (may be < 0)."""
    v = np.asarray(voltage_kV, dtype=float)
    return a * v ** 2 + b * v


def paper_flow_rate_mL_min(voltage_kV, a: float = PAPER_EQ9[0], b: float = PAPER_EQ9[1]):
    """Eq. 9 as printed, Q = a V² + b V with V in kV, in mL/min."""
    v = np.asarray(voltage_kV, dtype=float)
    return a * v ** 2 + b * v


@dataclass(frozen=True)
class PumpCurve:
    """Pressure [Pa] and flow rate [m³/s] of a pump against voltage [V].

    ``voltage_V``, ``pressure_Pa`` and ``flow_rate_m3_s`` are a sampled table
    (linear interpolation; ``flow_rate_m3_s`` may be empty where only the
    pressure is known). An empty table with ``polynomial`` set is the paper's
    eq. 8, evaluated exactly at any voltage. ``pairs``: the electrode pairs the
    curve was computed or measured with; ``gap`` [m] where known.
    """

    voltage_V: tuple
    pressure_Pa: tuple
    flow_rate_m3_s: tuple = ()
    pairs: int = 1
    source: str = ""
    gap: float | None = None
    polynomial: tuple | None = None

    @property
    def is_fallback(self) -> bool:
        """True for the paper's eq. 8 without a table (gap-independent)."""
        return not self.voltage_V

    @property
    def voltage_max(self) -> float:
        """Largest voltage of the table [V] (inf for eq. 8)."""
        return math.inf if self.is_fallback else max(self.voltage_V)

    def pressure(self, voltage_V: float) -> float:
        """Pressure [Pa] at ``voltage_V`` [V]: eq. 8, or the table, held constant beyond its ends."""
        if self.is_fallback:
            return float(paper_pressure_Pa(voltage_V / KV, *self.polynomial))
        return float(np.interp(abs(voltage_V), self.voltage_V, self.pressure_Pa))

    def pressure_within(self, voltage_V: float) -> float:
        """Pressure [Pa] at ``voltage_V`` [V]; NaN outside the table's voltage range."""
        if not self.is_fallback and not (min(self.voltage_V) <= voltage_V <= max(self.voltage_V)):
            return math.nan
        return self.pressure(voltage_V)

    def flow_rate(self, voltage_V: float) -> float:
        """Free flow rate [m³/s] at ``voltage_V`` [V] (table, held constant beyond its ends)."""
        if not self.flow_rate_m3_s:
            raise CaseError("pump curve", self.source, "a table with a flow_rate_mL_min column")
        return float(np.interp(abs(voltage_V), self.voltage_V, self.flow_rate_m3_s))

    def pressure_per_pair(self, voltage_V: float) -> float:
        """Pressure [Pa] contributed by one electrode pair."""
        return self.pressure(voltage_V) / self.pairs


def eq8_curve(gap: float | None = None) -> PumpCurve:
    """The paper's eq. 8 as a curve (no table), labelled as a fallback; ``gap`` [m]."""
    return PumpCurve((), (), (), 1, EQ8_LABEL, gap, PAPER_EQ8)


def polynomial_curve(pressure_coefficients_Pa=PAPER_EQ8, flow_coefficients_mL_min=PAPER_EQ9,
                     pairs: int = 10, max_voltage_kV: float = 11.0, samples: int = 221) -> PumpCurve:
    """Tabulate the paper's polynomials (eqs. 8–9) on 0..max_voltage_kV.

    The pressure fit is negative below b/a = 0.94 kV; it is clipped to zero
    there (a pump does not suck the liquid backwards at low voltage).
    """
    v_kV = np.linspace(0.0, max_voltage_kV, samples)
    p = np.clip(paper_pressure_Pa(v_kV, *pressure_coefficients_Pa), 0.0, None)
    q = np.clip(paper_flow_rate_mL_min(v_kV, *flow_coefficients_mL_min), 0.0, None)
    return PumpCurve(tuple(v_kV * KV), tuple(p), tuple(q * ML_PER_MIN), pairs,
                     f"polynomial P={tuple(pressure_coefficients_Pa)} Pa, "
                     f"Q={tuple(flow_coefficients_mL_min)} mL/min (V in kV)")


# ---------------------------------------------------------------- checks

def check_voltages_kV(v_kV, key: str, source: str = "", allow_zero: bool = True) -> None:
    """A ``voltage_kV`` column: finite, ≥ 0 (> 0 without ``allow_zero``), at most ``MAX_VOLTAGE_KV``, no repeats.

    The order is not checked (callers sort). A column whose largest value
    exceeds ``MAX_VOLTAGE_KV`` is reported as one holding volts.
    """
    v = np.asarray(v_kV, dtype=float)
    where = f"{key} {source}".strip()
    if v.size == 0:
        raise CaseError(where, "(no rows)", "at least one row")
    if not np.all(np.isfinite(v)):
        raise CaseError(f"{where} voltage_kV", float(v[~np.isfinite(v)][0]), "finite voltages")
    low = v < 0 if allow_zero else v <= 0
    if np.any(low):
        raise CaseError(f"{where} voltage_kV", float(v[low][0]), "voltages >= 0 kV" if allow_zero else
                        "voltages > 0 kV")
    if v.max() > MAX_VOLTAGE_KV:
        raise CaseError(f"{where} voltage_kV", float(v.max()), f"at most {MAX_VOLTAGE_KV:g} kV",
                        "the column looks like volts: divide by 1000")
    vs = np.sort(v)
    dup = vs[1:][np.diff(vs) == 0]
    if dup.size:
        raise CaseError(f"{where} voltage_kV", float(dup[0]), "each voltage once", "repeated voltage")


def check_values(values, column: str, bound: float, key: str, source: str = "") -> None:
    """A data column: finite and within ±``bound`` (CaseError naming the column and the first bad value)."""
    x = np.asarray(values, dtype=float)
    bad = ~np.isfinite(x) | (np.abs(x) > bound)
    if np.any(bad):
        raise CaseError(f"{key} {source} {column}".replace("  ", " ").strip(), float(x[bad][0]),
                        f"finite values within ±{bound:g}")


# ---------------------------------------------------------------- reading

def read_table(path, key: str, columns=CSV_COLUMNS, optional=(), text: str | None = None) -> dict:
    """The named numeric columns of a CSV file as float arrays.

    Lines starting with ``#`` are comments. Every column in ``columns`` must
    exist and hold a finite number in every row; ``optional`` columns are
    returned where present. Any problem is a CaseError naming ``key`` and the
    file (and the line, for a bad cell).
    """
    source = str(path)
    if text is None:
        text = read_text(path, key, "a readable CSV file")
    lines = [ln for ln in text.removeprefix("\ufeff").splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    try:
        reader = csv.DictReader(io.StringIO("\n".join(lines)))
        header = [(h or "").strip() for h in (reader.fieldnames or [])]
        raw_rows = list(reader)
    except csv.Error as exc:
        raise CaseError(key, source, "a readable CSV file", str(exc)) from None
    missing = [c for c in columns if c not in header]
    if missing:
        raise CaseError(key, source, "a CSV with columns " + ", ".join(columns), f"missing {', '.join(missing)}")
    want = list(columns) + [c for c in optional if c in header]
    out = {c: [] for c in want}
    for i, raw in enumerate(raw_rows, start=2):
        row = {k.strip(): v.strip() if isinstance(v, str) else v for k, v in raw.items() if k is not None}
        for c in want:
            cell = row.get(c)
            try:
                x = float(cell)
            except (TypeError, ValueError):  # TypeError: a short row (missing cell is None)
                raise CaseError(f"{key} line {i}", cell, f"a number in column {c}") from None
            if not math.isfinite(x):
                raise CaseError(f"{key} line {i}", cell, f"a finite number in column {c}", "nan or inf found")
            out[c].append(x)
    if not raw_rows:
        raise CaseError(key, source, "a CSV with at least one data row")
    return {c: np.array(v, dtype=float) for c, v in out.items()}


def read_measured_curve(path, key: str = "--measured"):
    """(voltage_kV, pressure_Pa, flow_rate_mL_min) arrays of a measured-curve CSV."""
    t = read_table(path, key)
    return t["voltage_kV"], t["pressure_Pa"], t["flow_rate_mL_min"]


#: the operating-point columns of a ``pump_curve.csv`` computed on a ``[load]`` (``ehdflow.pump.operating``)
OPERATING_COLUMNS = ("operating_flow_rate_unfactored_mL_min", "operating_pressure_unfactored_Pa")


def read_simulated_curve(path, key: str = "simulated") -> dict:
    """The columns of an ehdflow ``pump_curve.csv`` that calibration and reports use (the operating-point
    columns where the curve was computed on a load)."""
    return read_table(path, key, ("voltage_kV", "pressure_Pa", "flow_rate_mL_min", "pressure_unfactored_Pa",
                                  "flow_rate_unfactored_mL_min"), optional=OPERATING_COLUMNS)


def load_pump_table(path, pairs: int = 10, key: str = "pump.table") -> PumpCurve:
    """A ``voltage_kV,pressure_Pa,flow_rate_mL_min`` CSV as a PumpCurve (a zero point added at 0 V)."""
    path = Path(path)
    if not path.is_file():
        raise CaseError(key, str(path), "an existing CSV file")
    t = read_table(path, key)
    data = np.column_stack([t[c] for c in CSV_COLUMNS])
    if len(data) < 2:
        raise CaseError(key, str(path), "at least two rows")
    check_voltages_kV(data[:, 0], key, str(path))
    check_values(data[:, 1], "pressure_Pa", MAX_PRESSURE_PA, key, str(path))
    check_values(data[:, 2], "flow_rate_mL_min", MAX_FLOW_ML_MIN, key, str(path))
    data = data[np.argsort(data[:, 0], kind="stable")]
    if np.any(data[:, 1] < 0) or np.any(data[:, 2] < 0):
        raise CaseError(key, str(path), "non-negative pressure and flow rate")
    if data[0, 0] > 0:
        data = np.vstack([[0.0, 0.0, 0.0], data])
    return PumpCurve(tuple(data[:, 0] * KV), tuple(data[:, 1]), tuple(data[:, 2] * ML_PER_MIN), pairs,
                     f"table {path}")


def pump_curve_files(path) -> list[Path]:
    """The CSV files of one ``--pump-curves`` entry: a file itself; the ``pump_curve.csv`` of an
    ``ehdflow pump-curve`` output folder (one holding ``pump_curve.json``, whose other CSV files are not
    curves); a folder's ``*.csv``; or, in a folder without CSV files, the ``pump_curve.csv`` of every
    pump-curve output folder below it (``ehdflow pump-curve`` with several cases or ``--vary``)."""
    path = Path(path)
    if not path.is_dir():
        return [path]
    if (path / "pump_curve.json").is_file():
        return [path / "pump_curve.csv"]
    return sorted(path.glob("*.csv")) or [m.with_name("pump_curve.csv") for m in sorted(path.rglob("pump_curve.json"))]


def read_pump_curves(paths, key: str = "--pump-curves") -> dict:
    """{gap [m]: PumpCurve} from CSV files and directories of CSV files (``voltage_kV,pressure_Pa[,gap_mm]``)
    and from what ``ehdflow pump-curve`` writes (its output folder or its ``pump_curve.csv``, which has a
    ``gap_mm`` column; see ``pump_curve_files``).

    Without a ``gap_mm`` column the gap comes from the file name (``...gap0.3...``).
    """
    out = {}
    for path in paths or ():
        path = Path(path)
        files = pump_curve_files(path)
        if not files:
            raise CaseError(key, str(path), "a CSV file, a directory containing *.csv or an ehdflow pump-curve "
                            "output folder")
        for f in files:
            t = read_table(f, f"{key} {f}", ("voltage_kV", "pressure_Pa"), optional=("gap_mm",))
            if "gap_mm" in t:
                gaps = t["gap_mm"]
            else:
                m = _GAP_IN_NAME.search(f.name)
                if not m:
                    raise CaseError(f"{key} {f}", "(no gap)",
                                    "a gap_mm column or a file name containing gap<mm>, e.g. pump_gap0.3.csv")
                gaps = np.full(t["voltage_kV"].size, float(m.group(1)))
            if np.any(t["voltage_kV"] < 0) or np.any(gaps <= 0):
                raise CaseError(f"{key} {f}", "a row", "voltage_kV >= 0, gap_mm > 0, finite pressure")
            check_values(t["pressure_Pa"], "pressure_Pa", MAX_PRESSURE_PA, key, str(f))
            for g in np.unique(gaps):
                sel = gaps == g
                check_voltages_kV(t["voltage_kV"][sel], f"{key} {f}", f"(gap {g:g} mm)")
                order = np.argsort(t["voltage_kV"][sel], kind="stable")
                v, p = t["voltage_kV"][sel][order], t["pressure_Pa"][sel][order]
                if v.size < 2:
                    raise CaseError(f"{key} {f}", f"gap {g:g} mm: {v.size} point", "at least two points")
                gap = round(float(g) * MM, 12)
                out[gap] = PumpCurve(tuple(v * KV), tuple(p), (), 1, str(f), gap)
    return out


# ---------------------------------------------------------------- writing

def pump_table_csv_text(voltage_kV, pressure_Pa, flow_rate_mL_min) -> str:
    """A ``voltage_kV,pressure_Pa,flow_rate_mL_min`` table (what ``load_pump_table`` reads), numbers through
    ``ehdflow.io.tables.number_text`` (10 significant digits)."""
    return "voltage_kV,pressure_Pa,flow_rate_mL_min\n" + "".join(
        f"{number_text(v)},{number_text(p)},{number_text(q)}\n"
        for v, p, q in zip(voltage_kV, pressure_Pa, flow_rate_mL_min))


def pump_curve_csv_text(rows) -> str:
    """ehdflow's ``pump_curve.csv``: the documented columns first, then the rest sorted (scalar columns only:
    the per-voltage characteristic, a list, is ``pump_characteristic.csv``)."""
    nested = {k for r in rows for k, v in r.items() if isinstance(v, (list, tuple, dict))}
    cols = [c for c in FIRST_COLUMNS if c in rows[0]] + sorted({k for r in rows for k in r} - set(FIRST_COLUMNS)
                                                               - nested)
    return rows_csv_text(rows, cols)
