"""The Python API: the user's jobs as functions that take a case (or a case file) and return results with
their tables as NumPy arrays.

``run_case``, ``pump_curve``, ``breakdown_study``, ``parametric_sweep`` (``ehdflow sweep --vary``) and
``calibrate`` do what the commands of those names do, write the same files, and return a
result object. Every table is a ``dict`` of column name → array with the unit
in the name (``voltage_kV``, ``pressure_Pa``), exactly the columns of the CSV
file written beside it. Inputs are what the case files and the command line
take (kV, mm); ``CaseError`` names a bad key, its value and what is allowed.

All of them are importable from ``ehdflow`` itself (``ehdflow.pump_curve``),
loaded on first use. The examples below are run by the test suite
(``tests/test_api.py``); ``docs/api.md`` is generated from these docstrings
(``api_reference_markdown``; ``python docs/scripts/api_reference.py > docs/api.md``).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ehdflow.threads import limit_threads

__all__ = ["RunResult", "PumpCurveResult", "BreakdownResult", "SweepResult", "CalibrationResult",
           "run_case", "pump_curve", "breakdown_study", "parametric_sweep", "calibrate", "table_of"]


def table_of(rows, columns=None) -> dict:
    """Columns of a list of row dicts as arrays: float arrays where every value is a number or None (→ NaN),
    otherwise object arrays. ``columns``: which, in order (default: every key, first row's order first)."""
    if columns is None:
        columns = []
        for r in rows:
            columns += [k for k in r if k not in columns]
    out = {}
    for c in columns:
        vals = [r.get(c) for r in rows]
        numeric = all(v is None or (isinstance(v, (int, float, np.number)) and not isinstance(v, bool))
                      for v in vals)
        out[c] = (np.array([np.nan if v is None else float(v) for v in vals]) if numeric
                  else np.array(vals, dtype=object))
    return out


def _case(case, overrides=()):
    """A ``Case`` from a Case or a path (``overrides`` applied like ``--set``)."""
    from ehdflow.config.case import Case, load_case

    if isinstance(case, Case):
        if overrides:
            from ehdflow.config.schema import parse_override

            for text in overrides:
                section, key, value = parse_override(text)
                case = case.replace(section, **{key: value})
        return case
    return load_case(case, overrides)


def _out(out, prefix: str) -> Path:
    return Path(out) if out is not None else Path(tempfile.mkdtemp(prefix=f"ehdflow-{prefix}-"))


@dataclass
class RunResult:
    """One case solved at its voltage (``ehdflow run``).

    ``summary``: the summary.json dictionary (configuration, version, input hash, currents, fields, solver);
    ``out_dir``: where fields.vtu/png and summary.json are.
    """

    summary: dict
    out_dir: Path

    @property
    def voltage_kV(self) -> float:
        return self.summary["voltage_kV"]

    @property
    def peak_field_V_m(self) -> float:
        return self.summary["fields"]["peak_field_V_m"]

    @property
    def currents(self) -> dict:
        """Currents into each electrode, per metre of depth [A/m] and per pump [µA]."""
        return self.summary["currents"]

    @property
    def pump(self) -> dict | None:
        """The pump point (blocked pressure rise, free flow, ...) when ``[flow] enabled``."""
        return self.summary.get("pump")


def run_case(case, out=None, overrides=(), allow_breakdown: bool = False, log=None) -> RunResult:
    """Solve one case at its voltage and write its outputs, as ``ehdflow run CASE --out OUT`` does.

    ``case``: a ``Case`` or a case-file path; ``out``: output directory (default: a new temporary one);
    ``overrides``: ``"section.key=value"`` texts like ``--set``; ``log``: a function for the progress lines
    (default: silent).

    >>> import ehdflow
    >>> r = ehdflow.run_case("cases/paper_pump_ohmic.toml", "out/api_run", ["electric.voltage_kV=5"])
    >>> r.voltage_kV
    5.0
    >>> r.peak_field_V_m > 5e3 / 1.2e-3  # the edges concentrate the field above V/G
    True
    >>> sorted(p.name for p in r.out_dir.glob("*.*"))
    ['fields.png', 'fields.vtu', 'summary.json']
    """
    from ehdflow.jobs.run import run_case as _run

    limit_threads()  # one BLAS thread, whatever the caller imported first

    c = _case(case, overrides)
    d = _out(out, "run")
    summary = _run(c, d, log=log or (lambda *a: None), allow_breakdown=allow_breakdown)
    return RunResult(summary, d)


@dataclass
class PumpCurveResult:
    """A pump curve (``ehdflow pump-curve``): one row per voltage.

    ``table``: the columns of pump_curve.csv as arrays (``voltage_kV``, ``pressure_Pa``,
    ``flow_rate_mL_min``, ``current_uA``, per-pair values, breakdown margin, ...); ``fits``: P and Q fitted as
    a V² + b V (V in kV) with intervals; ``summary``: pump_curve.json; ``out_dir``.
    """

    table: dict
    fits: dict
    summary: dict
    out_dir: Path
    warnings: list = field(default_factory=list)

    @property
    def voltage_kV(self) -> np.ndarray:
        return self.table["voltage_kV"]

    @property
    def pressure_Pa(self) -> np.ndarray:
        return self.table["pressure_Pa"]

    @property
    def flow_rate_mL_min(self) -> np.ndarray:
        return self.table["flow_rate_mL_min"]


def pump_curve(case, out=None, overrides=(), grid_study: bool = False, progress=None) -> PumpCurveResult:
    """The pump curve of one case, as ``ehdflow pump-curve CASE --out OUT`` computes it (in this process).

    Every voltage of ``[pump]`` (``voltage_min_kV`` … ``voltage_max_kV``) is solved with continuation and
    cached under ``OUT/.cache``, so a second call with the same inputs returns at once. ``grid_study``: three
    grids, Richardson extrapolation and GCI per point. ``progress(done, total, text)``: called after each
    voltage (``ehdflow.io.progress.StepProgress("curve")`` prints it).

    The example keeps the shipped case's two-way coupling (the charge convected by the flow, inertial flow) and
    coarsens its grid for speed (about 30 s for the two voltages; a coarser grid has a larger grid error,
    docs/grid_convergence.md); its rows carry no validity warning (efficiency about 0.02).

    >>> import ehdflow
    >>> c = ehdflow.pump_curve("cases/paper_pump_curve.toml", "out/api_curve",
    ...                        ["pump.voltage_min_kV=1", "pump.voltage_max_kV=2",
    ...                         "grid.h_min_mm=0.05", "grid.h_max_mm=0.2"])
    >>> c.voltage_kV.tolist()
    [1.0, 2.0]
    >>> c.table["coupling"].tolist()
    ['two_way', 'two_way']
    >>> bool(c.pressure_Pa[1] > c.pressure_Pa[0] > 0), bool(c.flow_rate_mL_min[1] > c.flow_rate_mL_min[0] > 0)
    (True, True)
    >>> c.warnings
    []
    >>> sorted(c.fits)
    ['flow_rate_mL_min', 'pressure_Pa', 'voltage_unit']
    >>> (c.out_dir / "pump_curve.csv").exists()
    True
    """
    from ehdflow.breakdown import check_breakdown
    from ehdflow.pump.curve import pump_curve as compute_curve
    from ehdflow.pump.table import FIRST_COLUMNS

    limit_threads()  # one BLAS thread, whatever the caller imported first

    c = _case(case, list(overrides) + (["pump.grid_study=true"] if grid_study else []))
    d = _out(out, "curve")
    run = compute_curve(c, d, d / ".cache", check_breakdown, progress=progress)
    rows, summary = run.rows, run.summary
    cols = [k for k in FIRST_COLUMNS if k in rows[0]] + sorted({k for r in rows for k in r} - set(FIRST_COLUMNS))
    return PumpCurveResult(table_of(rows, cols), summary["fits"], summary, d, summary.get("validity_warnings", []))


@dataclass
class BreakdownResult:
    """A breakdown-margin study (``ehdflow breakdown``).

    ``table``: breakdown.csv as arrays (one row per case × voltage: ``gap_mm``, ``voltage_kV``,
    ``peak_field_V_m``, ``margin``, ``verdict``, ...); ``per_case``: maximum safe voltages and margins at the
    target; ``recommendation``: the gap to choose; ``study``: the ``BreakdownStudy``; ``out_dir``.
    """

    table: dict
    per_case: list
    recommendation: dict
    study: object
    out_dir: Path


def breakdown_study(cases, voltages_kV=(2, 4, 6, 8, 10), out=None, gaps_mm=None, target_kV: float = 10.0,
                    margin: float = 1.2, overrides=(), progress=None) -> BreakdownResult:
    """Breakdown margins of ``cases`` (paths) at ``voltages_kV`` and the gap recommended for ``target_kV``.

    ``gaps_mm``: repeat every case at these gaps (the paper's gap family); the fitted law is the paper's
    Fig. 6 data. Writes breakdown.csv/json, report.md/html and figures into ``out``.

    >>> import ehdflow
    >>> b = ehdflow.breakdown_study(["cases/paper_pump_ohmic.toml"], [2, 10], "out/api_breakdown")
    >>> b.table["voltage_kV"].tolist(), b.table["gap_mm"].tolist()
    ([2.0, 10.0], [1.2, 1.2])
    >>> bool(b.table["margin"][0] > b.table["margin"][1])  # the margin falls as the voltage rises
    True
    >>> set(b.table["verdict"]) <= {"safe", "marginal", "fails"}, "gap_mm" in b.recommendation
    (True, True)
    """
    from ehdflow.breakdown.study import COLUMNS
    from ehdflow.config.units import KV, MM
    from ehdflow.jobs.breakdown import breakdown_report

    limit_threads()  # one BLAS thread, whatever the caller imported first

    paths = [cases] if isinstance(cases, (str, Path)) else list(cases)
    d = _out(out, "breakdown")
    study = breakdown_report(paths, d, tuple(float(v) * KV for v in voltages_kV), target_kV * KV, margin,
                             gaps=[g * MM for g in gaps_mm] if gaps_mm else None, overrides=overrides,
                             progress=progress)
    return BreakdownResult(table_of(study.rows, list(COLUMNS)), study.per_case, study.recommendation, study, d)


@dataclass
class SweepResult:
    """A parametric sweep (``ehdflow sweep --vary``): one row per point of the product.

    ``table``: sweep_table.csv as arrays (``case``, one column per varied key such as ``geometry.gap_mm``,
    ``status``, then ``voltage_kV``, ``peak_field_V_m``, pump and breakdown values); ``report``: sweep.json;
    ``out_dir``.
    """

    table: dict
    report: dict
    out_dir: Path

    @property
    def ok(self) -> bool:
        return self.report["failed"] == 0


def _vary_text(key: str, values) -> str:
    if isinstance(values, str):
        return f"{key}={values}"
    from ehdflow.jobs.sweep_cases import toml_value

    return f"{key}=" + ",".join(toml_value(v) for v in values)


def parametric_sweep(cases, vary: dict, out=None, overrides=(), workers: int = 0, scheduler=None,
          progress: bool = False) -> SweepResult:
    """Run case files at every point of a parametric product, as ``ehdflow sweep CASES --vary ...`` does.

    ``vary``: ``{"section.key": values}``, values a list or a ``"FIRST:LAST:STEP"`` text (LAST included);
    every point is checked like ``--set`` before anything runs. Cached and resumable: a second call computes
    only the points it has not done. ``workers``: local processes (0: in this process).

    >>> import ehdflow
    >>> s = ehdflow.parametric_sweep("cases/paper_pump_ohmic.toml", {"geometry.gap_mm": [0.9, 1.2],
    ...                   "electric.voltage_kV": "4:8:4"}, "out/api_sweep", ["output.write_fields=false"])
    >>> s.ok, len(s.table["status"])
    (True, 4)
    >>> s.table["geometry.gap_mm"].tolist(), s.table["electric.voltage_kV"].tolist()
    ([0.9, 0.9, 1.2, 1.2], [4.0, 8.0, 4.0, 8.0])
    >>> bool(s.table["peak_field_V_m"][1] > s.table["peak_field_V_m"][0])
    True
    """
    import csv

    from ehdflow.jobs.sweep_cases import sweep_cases

    limit_threads()  # one BLAS thread, whatever the caller imported first

    paths = [cases] if isinstance(cases, (str, Path)) else list(cases)
    d = _out(out, "sweep")
    texts = [_vary_text(k, v) for k, v in vary.items()]
    _, report = sweep_cases(paths, d, overrides, workers=workers, scheduler=scheduler, progress=progress,
                            vary=texts)
    rows = list(csv.DictReader(open(d / "sweep_table.csv", encoding="utf-8"))) if texts else []

    def num(v):
        try:
            return float(v) if v != "" else None
        except ValueError:
            return v

    rows = [{k: num(v) for k, v in r.items()} for r in rows]
    return SweepResult(table_of(rows, report.get("table", {}).get("columns")), report, d)


@dataclass
class CalibrationResult:
    """C_p and C_q fitted to a measured curve (``ehdflow calibrate``): ``Cp``, ``Cq`` (value, ci95, r_squared),
    ``factor_mode``, the calibrated curve ``table`` (voltage_kV, pressure_Pa, flow_rate_mL_min), ``out_dir`` and
    ``voltages`` (the measured voltages used: ``used_kV``, ``left_out_kV``, both ranges)."""

    Cp: object
    Cq: object
    factor_mode: str
    table: dict
    out_dir: Path
    #: the measured voltages used, the overlap of the two ranges (``ehdflow.pump.calibrate.VoltageOverlap``)
    voltages: object = None


def calibrate(simulated, measured, out=None, mode: str = "divide") -> CalibrationResult:
    """Calibrate a pump_curve.csv against a measured ``voltage_kV,pressure_Pa,flow_rate_mL_min`` CSV.

    Writes calibration.json, calibrated_pump_curve.csv and calibration.png into ``out``.

    Only the measured voltages inside the simulated range are used (``cal.voltages`` names them).

    >>> import ehdflow
    >>> c = ehdflow.pump_curve("cases/paper_pump_curve.toml", "out/api_curve",
    ...                        ["pump.voltage_min_kV=1", "pump.voltage_max_kV=2",
    ...                         "grid.h_min_mm=0.05", "grid.h_max_mm=0.2"])
    >>> from pathlib import Path
    >>> measured = Path("out/measured.csv")  # the paper's eqs. 8-9 at 1, 2 and 3 kV (data/paper_eq8_eq9.csv)
    >>> _ = measured.write_text("voltage_kV,pressure_Pa,flow_rate_mL_min\\n"
    ...                         "1,0.121,0.0243\\n2,4.546,0.0638\\n3,13.275,0.1185\\n")
    >>> cal = ehdflow.calibrate(c.out_dir / "pump_curve.csv", measured, "out/api_cal")
    >>> bool(cal.Cp.value > 0 and cal.Cq.value > 0)
    True
    >>> cal.voltages.used_kV, cal.voltages.left_out_kV  # 3 kV lies outside the simulated 1-2 kV
    ((1.0, 2.0), (3.0,))
    >>> cal.table["voltage_kV"].tolist()
    [1.0, 2.0]
    """
    from ehdflow.jobs.calibrate import calibrate_curve
    from ehdflow.pump.table import read_table

    d = _out(out, "calibration")
    cal = calibrate_curve(simulated, measured, d, mode)
    t = read_table(d / "calibrated_pump_curve.csv", "calibrated curve")
    return CalibrationResult(cal.Cp, cal.Cq, cal.factor_mode, {k: np.asarray(v) for k, v in t.items()}, d,
                             cal.voltages)


def _doc_markdown(doc: str) -> list[str]:
    """A docstring as Markdown: ``>>>`` examples as Python code blocks, ``code`` spans kept."""
    import inspect

    lines = inspect.cleandoc(doc or "").splitlines()
    out, in_code = [], False
    for ln in lines:
        is_code = ln.startswith(">>>") or ln.startswith("...") or (in_code and ln.strip() != "")
        if is_code and not in_code:
            out += ["", "```python"]
        elif not is_code and in_code:
            out += ["```", ""]
        in_code = is_code
        out.append(ln)
    if in_code:
        out.append("```")
    return out


def api_reference_markdown() -> str:
    """docs/api.md: the module docstring, then each function and result type with its signature and docstring."""
    import inspect

    md = ["# Python API", "", "<!-- generated from the docstrings of ehdflow/api.py by "
          "docs/scripts/api_reference.py; do not edit by hand -->", ""]
    md += _doc_markdown(__doc__) + [""]
    md += ["## Functions", ""]
    for name in ("run_case", "pump_curve", "breakdown_study", "parametric_sweep", "calibrate", "table_of"):
        obj = globals()[name]
        md += [f"### `ehdflow.{name}{inspect.signature(obj)}`", ""] + _doc_markdown(obj.__doc__) + [""]
    md += ["## Result types", ""]
    for name in ("RunResult", "PumpCurveResult", "BreakdownResult", "SweepResult", "CalibrationResult"):
        obj = globals()[name]
        fields = ", ".join(f"`{f}`" for f in obj.__dataclass_fields__)
        props = [p for p, v in vars(obj).items() if isinstance(v, property)]
        md += [f"### `ehdflow.{name}`", ""] + _doc_markdown(obj.__doc__) + ["", f"Fields: {fields}."]
        if props:
            md += ["", "Properties: " + ", ".join(f"`{p}`" for p in props) + "."]
        md += [""]
    md += ["## Lower-level names", "",
           "`ehdflow` also exports the building blocks the jobs use: `load_case`, `case_from_dict`, `Case`, "
           "`build_problem`, `build_pair_geometry`, `solve_potential`, `get_model`, `StructuredGrid`, "
           "`ElectricResult` and the errors `EhdflowError`, `CaseError`, `ConvergenceError` "
           "(see [Architecture](architecture.md) for where each lives).", ""]
    return "\n".join(md).rstrip() + "\n"
