"""Case files: TOML in, frozen dataclasses out.

A case file has the sections ``[case] [geometry] [liquid] [electric]
[charge] [flow] [pump] [grid] [solver] [output]`` (every key optional; defaults are the paper's pump in
HFE-7300). ``geometry.file`` names a geometry TOML in ``geometries/`` whose
``[geometry]`` table is the base the case's own keys override. ``--set
section.key=value`` overrides are applied last, with the same checks.
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ._version import __version__
from .errors import CaseError
from .charge.section import ChargeSection
from .flow_section import FlowSection
from .geometry import GeometrySection
from .pumpcurve.section import PumpSection
from .schema import build_section, meta, parse_override, section_dict


@dataclass(frozen=True)
class CaseSection:
    """Case identification."""

    name: str = meta("unnamed case", doc="label used in outputs and reports")
    description: str = meta("", doc="free text")


@dataclass(frozen=True)
class LiquidSection:
    """Liquid properties (defaults: HFE-7300, REFERENCE.md §1)."""

    name: str = meta("HFE-7300", doc="label")
    density_kg_m3: float = meta(1660.0, "kg/m³", "density ρ", lo=0.0, hi=1e5, lo_open=True)
    viscosity_Pa_s: float = meta(1.18e-3, "Pa·s", "dynamic viscosity η", lo=0.0, hi=1e3, lo_open=True)
    permittivity_rel: float = meta(6.1, "", "relative permittivity ε_r", lo=1.0, hi=1000.0)
    conductivity_S_m: float = meta(2.1e-9, "S/m", "ohmic conductivity σ₀", lo=0.0, hi=1.0, lo_open=True)
    temperature_K: float = meta(298.15, "K", "temperature (Onsager function, Einstein diffusivity)",
                                lo=1.0, hi=1000.0)
    mobility_m2_Vs: float = meta(1.7e-8, "m²/(V·s)", "ion mobility K (not in the paper; Walden's rule "
                                 "K·η ≈ 2e-11 C/m gives 1.7e-8)", lo=0.0, hi=1e-3, lo_open=True)
    surface_tension_N_m: float = meta(0.015, "N/m", "surface tension (maker's data; not used by the 2D solver)",
                                      lo=0.0, hi=1.0)


@dataclass(frozen=True)
class ElectricSection:
    """Electric problem: model, applied voltage, conductivity law."""

    model: str = meta("ohmic", doc="charge model, by registry name (`ehdflow models` lists them)")
    voltage_kV: float = meta(10.0, "kV", "emitter voltage (collector grounded)", lo=0.0, hi=100.0,
                             lo_open=True)
    conductivity_law: str = meta("uniform", choices=("uniform", "onsager"),
                                 doc="σ uniform, or σ₀√F(w(|E|)) with Onsager field enhancement (nonlinear)")


@dataclass(frozen=True)
class GridSection:
    """Structured grid of the pair cell."""

    h_min_mm: float = meta(0.01, "mm", "cell size at electrode edges and walls", lo=1e-5, hi=10.0)
    h_max_mm: float = meta(0.1, "mm", "largest cell size", lo=1e-5, hi=10.0)
    growth: float = meta(1.15, "", "cell-to-cell growth ratio away from edges", lo=1.0, hi=2.0)
    refine: int = meta(0, "", "number of uniform 2× refinements applied to the graded grid", lo=0, hi=6)
    periodic: bool = meta(True, doc="periodic pair cell in x (false: insulating end walls)")


@dataclass(frozen=True)
class SolverSection:
    """Linear and nonlinear solver controls."""

    linear_solver: str = meta("multigrid", choices=("multigrid", "spsolve", "pyamg"),
                              doc="multigrid-preconditioned CG (numba), scipy's direct spsolve, or pyamg "
                                  "(if installed)")
    backend: str = meta("numba", choices=("numba", "numpy"), doc="kernel implementation")
    tol: float = meta(1e-10, "", "relative residual of each linear solve", lo=1e-15, hi=1e-2)
    max_iterations: int = meta(200, "", "iterations of each linear solve", lo=1, hi=100000)
    nonlinear_tol: float = meta(1e-8, "", "relative potential change that ends a nonlinear iteration",
                                lo=1e-14, hi=1e-1)
    max_nonlinear: int = meta(60, "", "nonlinear (Picard) iterations", lo=1, hi=10000)


@dataclass(frozen=True)
class OutputSection:
    """What a run writes, and how the peak field is measured."""

    peak_field_distance_mm: float = meta(0.05, "mm", "peak field = max |E| on arcs at this distance from "
                                         "each electrode edge (the edge field itself is singular)",
                                         lo=0.0, hi=10.0, lo_open=True)
    write_fields: bool = meta(True, doc="write the fields as VTU (ParaView) through meshio")
    write_plots: bool = meta(True, doc="write PNG plots")


SECTIONS = {
    "case": CaseSection,
    "geometry": GeometrySection,
    "liquid": LiquidSection,
    "electric": ElectricSection,
    "charge": ChargeSection,
    "flow": FlowSection,
    "pump": PumpSection,
    "grid": GridSection,
    "solver": SolverSection,
    "output": OutputSection,
}


@dataclass(frozen=True)
class Case:
    """A fully checked case: one frozen section object per TOML section."""

    case: CaseSection
    geometry: GeometrySection
    liquid: LiquidSection
    electric: ElectricSection
    charge: ChargeSection
    flow: FlowSection
    pump: PumpSection
    grid: GridSection
    solver: SolverSection
    output: OutputSection
    source: str = ""

    def to_dict(self) -> dict:
        """The effective configuration, defaults included (file units)."""
        return {name: section_dict(getattr(self, name)) for name in SECTIONS}

    def input_hash(self) -> str:
        """sha256 of the effective configuration and the package version."""
        blob = json.dumps({"config": self.to_dict(), "version": __version__}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def replace(self, section: str, **changes) -> "Case":
        """A copy with some keys of one section changed (checked like --set)."""
        raw = self.to_dict()
        raw[section].update(changes)
        base = Path(self.source).resolve().parent if self.source else None
        return case_from_dict(raw, source=self.source, base_dir=base)


def _read_toml(path: Path, key: str = "case file") -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise CaseError(key, str(path), "an existing TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(key, str(path), "valid TOML", str(exc)) from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # directory, permissions, binary, NUL in the name
        raise CaseError(key, str(path), "a readable TOML file", type(exc).__name__) from None


def case_from_dict(raw: dict, source: str = "", base_dir: Path | None = None) -> Case:
    """Build and check a Case from a parsed TOML dictionary."""
    raw = copy.deepcopy(raw)
    for key in raw:
        if key not in SECTIONS:
            raise CaseError(key, raw[key], "a section: " + ", ".join(f"[{s}]" for s in SECTIONS),
                            "unknown section")
    geo = raw.get("geometry", {})
    if isinstance(geo, dict) and geo.get("file"):
        if not isinstance(geo["file"], str):
            raise CaseError("geometry.file", geo["file"], "a path string to a geometry TOML file")
        gpath = Path(geo["file"])
        if not gpath.is_absolute():
            gpath = (base_dir or Path.cwd()) / gpath
        base = _read_toml(gpath, "geometry.file").get("geometry")
        if not isinstance(base, dict):
            raise CaseError("geometry.file", geo["file"], "a TOML file with a [geometry] table")
        merged = dict(base)
        merged.update(geo)
        merged["file"] = str(geo["file"])
        raw["geometry"] = merged
    sections = {name: build_section(cls, name, raw.get(name, {})) for name, cls in SECTIONS.items()}
    return Case(**sections, source=source)


def load_case(path, overrides=()) -> Case:
    """Read a case file, apply ``section.key=value`` overrides, check everything."""
    path = Path(path)
    raw = _read_toml(path)
    for text in overrides:
        section, key, value = parse_override(text)
        if section not in SECTIONS:
            raise CaseError(f"--set {section}", value, "a section: " + ", ".join(SECTIONS))
        raw.setdefault(section, {})
        if not isinstance(raw[section], dict):
            raise CaseError(section, raw[section], "a TOML table")
        raw[section][key] = value
    return case_from_dict(raw, source=str(path), base_dir=path.resolve().parent)


def case_reference_markdown() -> str:
    from .schema import reference_markdown

    return reference_markdown(SECTIONS)

