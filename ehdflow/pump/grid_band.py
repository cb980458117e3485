"""The grid band of every pump_curve.csv row: the discretisation error of Δp₀ and Q₀, and where it came from.

Each row carries ``dp0_grid_band_Pa`` and ``Q0_grid_band_mL_min`` (absolute half-widths of the row's
``pressure_Pa`` and ``flow_rate_mL_min``, the pump values after scaling) and ``grid_band_source``. The
sources, in order:

1. this run's own grid study (``[pump] grid_study``, ``--grid-study``): the GCI band of the finest of the
   three grids that the row already carries (``pressure_band_Pa``, ``flow_rate_band_mL_min``);
2. a stored grid study of the case family (``[pump] grid_band_file``, a JSON file of relative bands per
   voltage, see ``write_grid_band_file``), interpolated linearly in V and held at its end values beyond
   its voltages (the source then says so). It applies only when the run's ``[grid]`` equals the study's
   ``grid`` entry; otherwise the row says ``not estimated (grid differs from the stored study's)``;
3. otherwise ``not estimated``, the band cells empty.

The stored file (one JSON object)::

    {"case_family": "...", "grid": {every [grid] key of the grid the bands belong to},
     "created": "ISO 8601 time", "method": "how the bands were obtained",
     "voltages_kV": [strictly increasing], "dp0_rel": [>= 0, one per voltage], "Q0_rel": [...]}

A relative band is the half-width over the value (a GCI as a fraction): it is the same for the pump, the
unfactored and the per-pair values. ``read_grid_band_file`` checks a file and ``write_grid_band_file``
writes one (atomically, after the same checks), so a study script can produce it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ehdflow.config.files import read_text
from ehdflow.config.schema import build_section, section_dict
from ehdflow.config.sections import GridSection
from ehdflow.errors import CaseError
from ehdflow.io.atomic import file_digest, write_json_atomic
from ehdflow.pump.table import GRID_BAND_COLUMNS, MAX_VOLTAGE_KV

#: the case key naming a stored grid study
KEY = "pump.grid_band_file"
#: the pump_curve.csv columns of the grid band
DP0_COLUMN, Q0_COLUMN, SOURCE_COLUMN = GRID_BAND_COLUMNS
#: the entries of a stored grid study, in the order they are written
FILE_KEYS = ("case_family", "grid", "created", "method", "voltages_kV", "dp0_rel", "Q0_rel")
#: ``grid_band_source`` texts of the rows without a stored band (the stored band's own text: ``stored_source``)
OWN_STUDY = "grid study of this run: GCI of the finest of three nested grids"
GRID_DIFFERS = "not estimated (grid differs from the stored study's)"
NOT_ESTIMATED = "not estimated"
BEYOND = "extrapolated beyond the stored study's range"
#: a row voltage this close to an end of the study (relative) is inside it
_END_TOLERANCE = 1e-9


@dataclass(frozen=True)
class StoredGridStudy:
    """A checked stored grid study (``read_grid_band_file``): relative bands of Δp₀ and Q₀ per voltage.

    ``grid``: every ``[grid]`` key of the grid the bands belong to (defaults filled in); ``path`` the file
    read and ``sha256`` its bytes' digest."""

    path: str
    sha256: str
    case_family: str
    grid: dict
    created: str
    method: str
    voltages_kV: tuple
    dp0_rel: tuple
    Q0_rel: tuple

    def relative_band(self, voltage_kV: float) -> tuple[float, float, bool]:
        """(dp0_rel, Q0_rel, beyond) at ``voltage_kV``: linear in V between the stored voltages, the end value
        beyond them (``beyond`` True)."""
        v = float(voltage_kV)
        lo, hi = self.voltages_kV[0], self.voltages_kV[-1]
        beyond = v < lo - _END_TOLERANCE * max(1.0, abs(lo)) or v > hi + _END_TOLERANCE * max(1.0, abs(hi))
        return (float(np.interp(v, self.voltages_kV, self.dp0_rel)), float(np.interp(v, self.voltages_kV,
                                                                                     self.Q0_rel)), beyond)

    def grid_differences(self, grid: dict) -> dict:
        """{key: {"study": value, "run": value}} of the ``[grid]`` keys where ``grid`` (a run's, every key)
        differs from the study's; empty when the stored bands apply."""
        return {k: {"study": self.grid.get(k), "run": grid.get(k)} for k in sorted(set(self.grid) | set(grid))
                if self.grid.get(k) != grid.get(k)}

    def source_text(self, beyond: bool) -> str:
        """``grid_band_source`` of a row that carries the stored band."""
        lo, hi = self.voltages_kV[0], self.voltages_kV[-1]
        text = f"stored grid study {Path(self.path).name} ({self.case_family}), linear in V"
        return text + (f"; {BEYOND} {lo:g}-{hi:g} kV (end value held)" if beyond else "")

    def describe(self) -> dict:
        """What pump_curve.json says of the study (the file, its digest and its entries)."""
        return {"file": self.path, "sha256": self.sha256, "case_family": self.case_family, "grid": self.grid,
                "created": self.created, "method": self.method, "voltages_kV": list(self.voltages_kV),
                "dp0_rel": list(self.dp0_rel), "Q0_rel": list(self.Q0_rel)}


def _reject_constant(name: str):
    raise ValueError(f"{name} is not valid JSON")


def check_grid_band(data, source: str) -> dict:
    """The entries of a stored grid study ``data`` (parsed JSON), checked and normalised: the grid with every
    ``[grid]`` key, the lists as floats. Any problem is a CaseError naming ``pump.grid_band_file``, ``source``
    (the file) and what is allowed."""
    if not isinstance(data, dict):
        raise CaseError(KEY, source, "a JSON object with the entries " + ", ".join(FILE_KEYS),
                        f"found a {type(data).__name__}")
    missing = [k for k in FILE_KEYS if k not in data]
    if missing:
        raise CaseError(KEY, source, "a JSON object with the entries " + ", ".join(FILE_KEYS),
                        "missing " + ", ".join(missing))
    for k in ("case_family", "created", "method"):
        if not isinstance(data[k], str) or not data[k].strip():
            raise CaseError(KEY, source, f"a non-empty text as {k!r}", f"{k} = {data[k]!r}")
    if not isinstance(data["grid"], dict):
        raise CaseError(KEY, source, "a 'grid' entry that is a [grid] table (a JSON object)",
                        f"grid = {data['grid']!r}")
    try:
        grid = section_dict(build_section(GridSection, "grid", data["grid"]))
    except CaseError as exc:
        raise CaseError(KEY, source, "a 'grid' entry that is a valid [grid] table", str(exc)) from None
    lists = {}
    for k in ("voltages_kV", "dp0_rel", "Q0_rel"):
        x = data[k]
        if not isinstance(x, list) or not x:
            raise CaseError(KEY, source, f"a non-empty list of numbers as {k!r}", f"{k} = {x!r}")
        for i, v in enumerate(x):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise CaseError(KEY, source, f"finite numbers in {k!r}", f"{k}[{i}] = {v!r}")
        lists[k] = tuple(float(v) for v in x)
    n = {k: len(v) for k, v in lists.items()}
    if len(set(n.values())) > 1:
        raise CaseError(KEY, source, "voltages_kV, dp0_rel and Q0_rel of equal length (one band per voltage)",
                        "lengths " + ", ".join(f"{k} {m}" for k, m in n.items()))
    v = lists["voltages_kV"]
    for i, x in enumerate(v):
        if not 0.0 <= x <= MAX_VOLTAGE_KV:
            raise CaseError(KEY, source, f"voltages_kV within [0, {MAX_VOLTAGE_KV:g}] kV", f"voltages_kV[{i}] = {x!r}")
        if i and x <= v[i - 1]:
            raise CaseError(KEY, source, "strictly increasing voltages_kV",
                            f"voltages_kV[{i}] = {x!r} after {v[i - 1]!r}")
    for k in ("dp0_rel", "Q0_rel"):
        for i, x in enumerate(lists[k]):
            if x < 0:
                raise CaseError(KEY, source, f"relative bands >= 0 in {k!r} (half-width over the value)",
                                f"{k}[{i}] = {x!r}")
    return {"case_family": data["case_family"], "grid": grid, "created": data["created"], "method": data["method"],
            **lists}


def read_grid_band_file(path) -> StoredGridStudy:
    """The stored grid study in ``path``, checked (``check_grid_band``); a missing or unreadable file, broken
    JSON or a bad entry is a CaseError naming ``pump.grid_band_file``."""
    path = Path(path)
    text = read_text(path, KEY, "a readable grid-band JSON file")
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except ValueError as exc:  # JSONDecodeError, NaN/Infinity
        raise CaseError(KEY, str(path), "a valid JSON file (strict: no NaN or Infinity)", str(exc)) from None
    entries = check_grid_band(data, str(path))
    return StoredGridStudy(str(path), file_digest(path), **{k: entries[k] for k in FILE_KEYS})


def stored_grid_study(case) -> StoredGridStudy | None:
    """The stored grid study ``case`` names (``pump.grid_band_file``, relative to the case file), checked; None
    when the key is empty."""
    spelled = case.pump.grid_band_file
    return read_grid_band_file(case.path_of(spelled)) if spelled else None


def write_grid_band_file(path, case_family: str, grid_section_dict: dict, voltages_kV, dp0_rel, Q0_rel,
                         method: str, created: str | None = None) -> Path:
    """Write a stored grid study to ``path`` atomically, after the checks ``read_grid_band_file`` makes.

    ``grid_section_dict``: the ``[grid]`` section of the grid whose values the bands bound (a dict such as
    ``section_dict(case.grid)``, or the ``GridSection``; keys left out are filled with their defaults). The GCI of
    a ``--grid-study`` run bounds its finest grid: the case's ``[grid]`` with ``refine`` raised by 2, and only
    a run on that grid takes those bands. ``voltages_kV`` strictly increasing; ``dp0_rel``, ``Q0_rel`` the
    relative half-widths per voltage (e.g. ``pressure_gci``, ``flow_rate_gci`` of pump_curve.csv); ``method``:
    how they were obtained; ``created``: an ISO 8601 time (default: now, UTC). Returns the path."""
    def floats(x):
        return [float(v) if isinstance(v, (int, float, np.number)) and not isinstance(v, bool) else v
                for v in (np.asarray(x).tolist() if isinstance(x, np.ndarray) else list(x))]

    if dataclasses.is_dataclass(grid_section_dict):  # a GridSection itself
        grid_section_dict = section_dict(grid_section_dict)
    data = {"case_family": case_family, "grid": dict(grid_section_dict),
            "created": created or datetime.now(timezone.utc).isoformat(timespec="seconds"), "method": method,
            "voltages_kV": floats(voltages_kV), "dp0_rel": floats(dp0_rel), "Q0_rel": floats(Q0_rel)}
    entries = check_grid_band(data, str(path))
    return write_json_atomic(path, {k: entries[k] for k in FILE_KEYS}, nonfinite="error")


def grid_band_columns(row: dict, study: StoredGridStudy | None = None, grid: dict | None = None) -> dict:
    """The grid-band columns of one pump_curve.csv row (``pump_rows``): from the row's own grid study when it
    has one (``pressure_band_Pa``), else from ``study`` when ``grid`` (the run's ``[grid]``, every key) equals
    the study's, else not estimated (None: an empty cell)."""
    if "pressure_band_Pa" in row:
        return {DP0_COLUMN: row["pressure_band_Pa"], Q0_COLUMN: row["flow_rate_band_mL_min"],
                SOURCE_COLUMN: OWN_STUDY}
    if study is None:
        return {DP0_COLUMN: None, Q0_COLUMN: None, SOURCE_COLUMN: NOT_ESTIMATED}
    if study.grid_differences(grid or {}):
        return {DP0_COLUMN: None, Q0_COLUMN: None, SOURCE_COLUMN: GRID_DIFFERS}
    rel_p, rel_q, beyond = study.relative_band(row["voltage_kV"])
    return {DP0_COLUMN: rel_p * abs(row["pressure_Pa"]), Q0_COLUMN: rel_q * abs(row["flow_rate_mL_min"]),
            SOURCE_COLUMN: study.source_text(beyond)}


def uncertainty_summary(rows, study: StoredGridStudy | None = None, grid: dict | None = None, extra=()) -> dict:
    """pump_curve.json's ``numerical_uncertainty``: the source of the grid band (the same words as the rows'
    ``grid_band_source``), the stored study and whether it applies, and the band of every point (with the
    row's ``extra`` columns, e.g. its statistical interval, and with its own grid study the GCI columns)."""
    own = bool(rows) and "pressure_band_Pa" in rows[0]
    differs = study.grid_differences(grid or {}) if study is not None else {}
    if own:
        source, note = OWN_STUDY, "Richardson extrapolation and GCI per point from the three grids of this run"
    elif study is None:
        source, note = NOT_ESTIMATED, ("set [pump] grid_study = true (or --grid-study) for Richardson/GCI per "
                                       "point, or name a stored grid study of the case family in "
                                       "[pump] grid_band_file")
    elif differs:
        source, note = GRID_DIFFERS, "the run's [grid] differs from the stored study's in " + ", ".join(differs)
    else:
        source, note = "stored grid study", ("relative bands of the stored study, linear in V, held at the end "
                                             f"values beyond {study.voltages_kV[0]:g}-{study.voltages_kV[-1]:g} kV")
    points = []
    for r in rows:
        p = {"voltage_kV": r["voltage_kV"], DP0_COLUMN: r.get(DP0_COLUMN), Q0_COLUMN: r.get(Q0_COLUMN),
             SOURCE_COLUMN: r.get(SOURCE_COLUMN), **{k: r.get(k) for k in extra}}
        if own:
            p.update({k: r.get(k) for k in ("pressure_band_Pa", "flow_rate_band_mL_min", "pressure_gci",
                                            "flow_rate_gci", "pressure_observed_order", "flow_rate_observed_order")})
        points.append(p)
    return {"grid_band_source": source, "note": note,
            "stored_study": None if study is None else {**study.describe(), "applies": not own and not differs,
                                                        "grid_differences": differs},
            "points": points}
