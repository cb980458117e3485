"""Measured behaviour of a ring robot, read from a CSV with units in the column names.

One row is one measurement; its kind is the one value column it fills:

* ``angular_velocity_rad_s`` at ``time_s``: the ring's angular velocity ω(t);
* ``mean_angular_velocity_rad_s``: with ``time_s`` the one-period mean (θ(t) − θ(t − T))/T at that time
  (``rom.metrics.period_speed``), without it the steady mean speed of the drive (the classifier's net speed
  over the last window of a run);
* ``distance_mm`` at ``time_s``: the distance rolled since t = 0, R1 θ(t);
* ``lift_mm`` at ``voltage_kV``: the static lift of the slug's centre of mass (``rom.statics.static_lift``).

Condition columns, blank where the defaults (the command line or the robot case) hold: ``voltage_kV``,
``frequency_Hz``, ``duty_pct`` (percent) and ``volume_mL`` (the fill). Optional columns: ``uncertainty_rad_s``
or ``uncertainty_mm`` (one standard uncertainty of the value, in its unit), ``relation`` (``=``, the default;
``>=`` or ``<=`` for a stated bound: only a model value on the wrong side counts as misfit; ``max`` for a
stated optimum: among the ``max`` rows of one kind the model must be largest at the row of the largest value,
the values being the stated order, not measurements), ``in_fit`` (``1``/``0``: a ``0`` row is compared with
the model, not fitted; ``max`` rows must be ``0``) and ``source`` / ``note`` (free text,
provenance). Lines starting with ``#`` are comments; the leading ones are the file's header (provenance).

Everything after the reader is SI (s, rad/s, m, V, Hz, duty as a fraction, m³). Any problem is a
``CaseError`` naming the file, the line, the column, the value and what is allowed.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from dataclasses import dataclass
from pathlib import Path

from ehdflow.config.files import read_text, shipped_root
from ehdflow.config.units import KV, ML, MM
from ehdflow.errors import CaseError

#: the paper's stated results as a measured file (data/README.md)
PAPER_RESULTS = shipped_root() / "data" / "paper_ring_results.csv"

#: value column -> (kind, file unit, SI per file unit)
VALUE_COLUMNS = {"angular_velocity_rad_s": ("omega", "rad/s", 1.0),
                 "mean_angular_velocity_rad_s": ("mean_omega", "rad/s", 1.0),
                 "distance_mm": ("distance", "mm", MM),
                 "lift_mm": ("lift", "mm", MM)}
#: condition column -> (SI per file unit, lowest allowed, lowest open, highest allowed)
CONDITION_COLUMNS = {"time_s": (1.0, 0.0, False, 1e4), "voltage_kV": (KV, 0.0, True, 100.0),
                     "frequency_Hz": (1.0, 0.0, True, 1e4), "duty_pct": (0.01, 0.0, True, 100.0),
                     "volume_mL": (ML, 0.0, True, 100.0)}
#: uncertainty column -> the file unit it belongs to
UNCERTAINTY_COLUMNS = {"uncertainty_rad_s": "rad/s", "uncertainty_mm": "mm"}
TEXT_COLUMNS = ("relation", "in_fit", "source", "note")
RELATIONS = ("=", ">=", "<=", "max")
ALL_COLUMNS = (*VALUE_COLUMNS, *CONDITION_COLUMNS, *UNCERTAINTY_COLUMNS, *TEXT_COLUMNS)
#: kinds: the time response ones (a simulation each drive), and the static one
DYNAMIC_KINDS = ("omega", "mean_omega_t", "mean_omega", "distance")
KIND_UNITS = {"omega": "rad/s", "mean_omega_t": "rad/s", "mean_omega": "rad/s", "distance": "mm", "lift": "mm"}
KIND_SCALE = {"omega": 1.0, "mean_omega_t": 1.0, "mean_omega": 1.0, "distance": MM, "lift": MM}
KIND_LABELS = {"omega": "angular velocity ω(t)", "mean_omega_t": "one-period mean ω(t)",
               "mean_omega": "steady mean ω of a drive", "distance": "distance rolled x(t)",
               "lift": "static lift of the slug's centre of mass"}
MAX_ROWS = 1_000_000


@dataclass(frozen=True)
class Measurement:
    """One measured value (SI) and its conditions (None: the default applies)."""

    kind: str                  # one of KIND_UNITS
    value: float               # rad/s or m
    line: int                  # line of the file
    time: float | None = None  # s
    voltage: float | None = None    # V
    frequency: float | None = None  # Hz
    duty: float | None = None       # fraction
    volume: float | None = None     # m^3
    uncertainty: float | None = None  # one standard uncertainty, SI
    relation: str = "="
    in_fit: bool = True
    source: str = ""

    @property
    def unit(self) -> str:
        return KIND_UNITS[self.kind]

    def in_file_unit(self, x: float) -> float:
        """``x`` [SI] in this kind's file unit (rad/s or mm)."""
        return x / KIND_SCALE[self.kind]


@dataclass(frozen=True)
class MeasuredData:
    """A measured file: its rows, its header (the leading comment lines), its path and sha256."""

    rows: tuple
    header: str
    path: str
    sha256: str

    def kinds(self) -> list:
        return sorted({m.kind for m in self.rows}, key=list(KIND_UNITS).index)


def _number(key: str, line: int, column: str, cell: str, lo: float, lo_open: bool, hi: float) -> float:
    try:
        x = float(cell)
    except ValueError:
        raise CaseError(f"{key} line {line}", cell, f"a number in column {column}") from None
    ok = math.isfinite(x) and (x > lo if lo_open else x >= lo) and x <= hi
    if not ok:
        raise CaseError(f"{key} line {line} column {column}", cell,
                        f"a finite number in {'(' if lo_open else '['}{lo:g}, {hi:g}]")
    return x


def _flag(key: str, line: int, cell: str) -> bool:
    c = cell.strip().lower()
    if c in ("", "1", "true", "yes"):
        return True
    if c in ("0", "false", "no"):
        return False
    raise CaseError(f"{key} line {line} column in_fit", cell, "1 or 0 (true/false, yes/no; blank: 1)")


def parse_measured(text: str, key: str = "measured data", path: str = "") -> MeasuredData:
    """MeasuredData of a measured CSV's text (module docstring); ``key`` names the file in errors."""
    text = text.removeprefix("\ufeff")
    lines = text.splitlines()
    header = []
    for ln in lines:
        if ln.lstrip().startswith("#"):
            header.append(ln.lstrip()[1:].strip())
        elif ln.strip():
            break
    numbered = [(i, ln) for i, ln in enumerate(lines, start=1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise CaseError(key, path or "(text)", "a CSV with a header line and at least one data row",
                        hint="the file is empty")
    try:
        reader = csv.reader(io.StringIO("\n".join(ln for _, ln in numbered)))
        table = list(reader)
    except csv.Error as exc:
        raise CaseError(key, path, "a readable CSV file", str(exc)) from None
    names = [h.strip() for h in table[0]]
    unknown = [n for n in names if n not in ALL_COLUMNS]
    if unknown:
        raise CaseError(f"{key} column", unknown[0], "one of " + ", ".join(ALL_COLUMNS),
                        hint="units belong in the column name (time_s, duty_pct, lift_mm, ...)")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise CaseError(f"{key} column", dup, "each column once")
    values = [n for n in names if n in VALUE_COLUMNS]
    if not values:
        raise CaseError(key, path or "(text)", "a CSV with at least one value column: " + ", ".join(VALUE_COLUMNS),
                        hint="columns found: " + ", ".join(names))
    if len(table) < 2:
        raise CaseError(key, path or "(text)", "a CSV with at least one data row", hint="only the header line")
    if len(table) - 1 > MAX_ROWS:
        raise CaseError(key, len(table) - 1, f"at most {MAX_ROWS} rows")
    rows = []
    for (line, _), cells in zip(numbered[1:], table[1:]):
        if len(cells) > len(names):
            raise CaseError(f"{key} line {line}", ",".join(cells), f"at most {len(names)} cells (the header's)")
        row = {n: (cells[k].strip() if k < len(cells) else "") for k, n in enumerate(names)}
        filled = [c for c in values if row[c] != ""]
        if len(filled) != 1:
            raise CaseError(f"{key} line {line}", ", ".join(filled) or "no value",
                            "exactly one value column filled (" + ", ".join(values) + ")")
        col = filled[0]
        kind, unit, si = VALUE_COLUMNS[col]
        value = _number(key, line, col, row[col], -1e6, False, 1e6) * si
        cond = {}
        for c, (csi, lo, lo_open, hi) in CONDITION_COLUMNS.items():
            cell = row.get(c, "")
            cond[c] = _number(key, line, c, cell, lo, lo_open, hi) * csi if cell != "" else None
        t = cond["time_s"]
        if kind == "mean_omega" and t is not None:
            kind = "mean_omega_t"
        if kind in ("omega", "distance") and t is None:
            raise CaseError(f"{key} line {line} column time_s", "", f"the time of the {col} value (a number of s)")
        if kind == "lift":
            if t is not None:
                raise CaseError(f"{key} line {line} column time_s", row["time_s"],
                                "blank for lift_mm (a static lift, not a time response)")
            if cond["voltage_kV"] is None:
                raise CaseError(f"{key} line {line} column voltage_kV", "", "the voltage of the lift_mm value")
        u_col = next(c for c, u in UNCERTAINTY_COLUMNS.items() if u == unit)
        other = [c for c, u in UNCERTAINTY_COLUMNS.items() if u != unit and row.get(c, "") != ""]
        if other:
            raise CaseError(f"{key} line {line} column {other[0]}", row[other[0]],
                            f"blank for a {col} value (its uncertainty goes in {u_col})")
        u = row.get(u_col, "")
        unc = _number(key, line, u_col, u, 0.0, True, 1e6) * si if u != "" else None
        rel = row.get("relation", "") or "="
        if rel not in RELATIONS:
            raise CaseError(f"{key} line {line} column relation", rel, "one of " + ", ".join(RELATIONS))
        in_fit = _flag(key, line, row.get("in_fit", ""))
        if rel == "max" and in_fit:
            raise CaseError(f"{key} line {line} column in_fit", row.get("in_fit", "") or "(blank: 1)",
                            "0 for relation max (a stated optimum is checked, not fitted)")
        rows.append(Measurement(kind, value, line, t, cond["voltage_kV"], cond["frequency_Hz"], cond["duty_pct"],
                                cond["volume_mL"], unc, rel, in_fit,
                                row.get("source", "") or row.get("note", "")))
    digest = hashlib.sha256(text.encode()).hexdigest()
    return MeasuredData(tuple(rows), "\n".join(header), path, digest)


def load_measured(path, key: str = "measured data") -> MeasuredData:
    """Read a measured CSV (module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise CaseError(key, str(path), "an existing CSV file of measurements")
    return parse_measured(read_text(path, key, "a readable CSV file"), key, str(path))


def overlay_steady_speeds(ax, voltage: float, frequency: float, path=None) -> int:
    """Plot the steady mean speeds of a measured file (default: the paper's stated results) at ``voltage`` [V]
    and ``frequency`` [Hz] on a duty [%] axis: a value with its uncertainty as an error bar, a bound as a
    triangle pointing into its allowed side. Returns the number of rows drawn (0 if the file is unreadable)."""
    try:
        data = load_measured(PAPER_RESULTS if path is None else path)
    except CaseError:
        return 0
    rows = [m for m in data.rows if m.kind == "mean_omega" and m.duty is not None
            and (m.voltage is None or abs(m.voltage - voltage) <= 1e-6 * abs(voltage))
            and (m.frequency is None or abs(m.frequency - frequency) <= 1e-9 * frequency)]
    name = "paper (stated)" if path is None else "measured"
    labelled = set()
    for m in rows:
        marker = {"=": "D", ">=": "^", "<=": "v"}.get(m.relation, "D")
        label = name if m.relation == "=" else f"{name}, bound"
        ax.errorbar([m.duty * 100], [m.value], yerr=[m.uncertainty or 0.0] if m.relation == "=" else None,
                    fmt=marker, color="black", ms=5, mfc="none", label=None if label in labelled else label)
        labelled.add(label)
    return len(rows)
