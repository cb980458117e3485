"""Breakdown observations: the paper's Fig. 6 points and user CSV files.

A breakdown CSV has the columns ``gap_mm,breakdown_voltage_kV,censored`` and
optionally ``uncertainty_kV``. ``censored`` is 1 (or true/yes) when the gap
*withstood* that voltage (a lower bound on its breakdown voltage) and 0 when
it broke down there. A missing or empty ``uncertainty_kV`` means "unknown":
the fit then estimates the scatter from the residuals. Lines starting with
``#`` are comments. The file is in mm and kV; the reader converts to SI, so a
``BreakdownPoint`` holds metres and volts.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

from ehdflow.config.files import read_text
from ehdflow.config.units import KV, MM
from ehdflow.errors import CaseError

REQUIRED_COLUMNS = ("gap_mm", "breakdown_voltage_kV", "censored")
_TRUE = {"1", "true", "yes", "y", "t"}
_FALSE = {"0", "false", "no", "n", "f"}


@dataclass(frozen=True)
class BreakdownPoint:
    """One observation: a gap [m] broke down at (or withstood, if censored) a voltage [V].

    ``uncertainty`` is the standard uncertainty of the voltage [V] (None: unknown).
    """

    gap: float
    voltage: float
    censored: bool = False
    uncertainty: float | None = None


#: docs/reference.md §1.5, Fig. 6 of the paper: 0.3 mm fails at about 6 kV, 0.6 mm at
#: 8 kV, 0.9 mm at 10 kV; 1.2 mm withstands 10 kV (censored). "About" is read
#: as a standard uncertainty of 0.5 kV. data/breakdown_paper_fig6.csv is the
#: same table in the CSV format users supply.
PAPER_FIG6 = (
    BreakdownPoint(0.3 * MM, 6.0 * KV, False, 0.5 * KV),
    BreakdownPoint(0.6 * MM, 8.0 * KV, False, 0.5 * KV),
    BreakdownPoint(0.9 * MM, 10.0 * KV, False, 0.5 * KV),
    BreakdownPoint(1.2 * MM, 10.0 * KV, True, 0.5 * KV),
)
PAPER_SOURCE = "paper Fig. 6 (docs/reference.md §1.5), ±0.5 kV"


def _number(text, key, line, allowed, lo_open=0.0):
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise CaseError(key, text, allowed, f"line {line}: expected a number") from None
    if not math.isfinite(v) or v <= lo_open:
        raise CaseError(key, text, allowed, f"line {line}")
    return v


def parse_breakdown_csv(text: str, source: str = "<csv>") -> tuple[BreakdownPoint, ...]:
    """Parse breakdown observations from CSV text (see the module docstring) into SI points."""
    lines = [ln for ln in text.removeprefix("\ufeff").splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise CaseError(f"{source}", "(empty)", "a CSV with columns " + ",".join(REQUIRED_COLUMNS))
    reader = csv.DictReader(io.StringIO("\n".join(lines)))
    header = [h.strip() for h in (reader.fieldnames or [])]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise CaseError(f"{source} columns", ",".join(header),
                        "a header with " + ",".join(REQUIRED_COLUMNS) + " [,uncertainty_kV]",
                        "missing " + ", ".join(missing))
    points = []
    for i, raw in enumerate(reader, start=2):
        row = {(k or "").strip(): (v or "").strip() for k, v in raw.items() if k is not None}
        g = _number(row["gap_mm"], f"{source}: gap_mm", i, "a number > 0 mm")
        v = _number(row["breakdown_voltage_kV"], f"{source}: breakdown_voltage_kV", i, "a number > 0 kV")
        flag = row["censored"].lower()
        if flag not in _TRUE | _FALSE:
            raise CaseError(f"{source}: censored", row["censored"], "0/1 (or true/false)", f"line {i}")
        u = row.get("uncertainty_kV", "")
        unc = None if u == "" else _number(u, f"{source}: uncertainty_kV", i, "a number > 0 kV, or empty")
        points.append(BreakdownPoint(g * MM, v * KV, flag in _TRUE, None if unc is None else unc * KV))
    if not points:
        raise CaseError(f"{source}", "(no data rows)", "at least two breakdown observations")
    return tuple(points)


def read_breakdown_csv(path) -> tuple[BreakdownPoint, ...]:
    """Read a breakdown CSV file into SI points (CaseError naming the file and field on any problem)."""
    return parse_breakdown_csv(read_text(path, "--data", "a readable breakdown CSV file"), source=str(path))
