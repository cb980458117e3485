"""Case files: TOML in, frozen dataclasses out.

A case file has the sections ``[case] [geometry] [liquid] [electric]
[charge] [flow] [pump] [grid] [solver] [output] [load]`` (every key optional; defaults are the paper's pump in
HFE-7300). ``geometry.file`` names a geometry TOML in ``geometries/`` whose
``[geometry]`` table is the base the case's own keys override. ``--set
section.key=value`` overrides are applied last, with the same checks.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from ehdflow._version import __version__
from ehdflow.config.charge import ChargeSection
from ehdflow.config.files import read_toml
from ehdflow.config.flow import FlowSection
from ehdflow.config.geometry import GeometrySection, resolve_geometry_file
from ehdflow.config.load import LoadSection
from ehdflow.config.pump import PumpSection
from ehdflow.config.schema import build_section, parse_override, section_dict
from ehdflow.config.sections import (
    CaseSection,
    ElectricSection,
    GridSection,
    LiquidSection,
    OutputSection,
    SolverSection,
)
from ehdflow.errors import CaseError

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
    "load": LoadSection,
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
    load: LoadSection
    source: str = ""

    def to_dict(self) -> dict:
        """The effective configuration, defaults included (file units)."""
        return {name: section_dict(getattr(self, name)) for name in SECTIONS}

    def input_hash(self) -> str:
        """sha256 of the effective configuration and the package version.

        Computed from resolved contents: ``geometry.file`` is left out (its keys
        are merged into ``[geometry]``), so how the path is spelled, or where
        the case file and the output live, does not change the hash."""
        config = self.to_dict()
        config["geometry"].pop("file", None)
        blob = json.dumps({"config": config, "version": __version__}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    @property
    def folder(self) -> Path | None:
        """The folder of the case file that file keys are relative to (None for a case built without a file)."""
        return Path(self.source).resolve().parent if self.source else None

    def path_of(self, spelled: str) -> Path:
        """The file a file key of this case names (e.g. ``pump.grid_band_file``): ``spelled`` as given when it
        is absolute, else relative to the case file's folder (the working directory for a case without a file),
        as ``geometry.file`` is read."""
        path = Path(spelled)
        return path if path.is_absolute() else (self.folder or Path.cwd()) / path

    def replace(self, section: str, **changes) -> "Case":
        """A copy with some keys of one section changed (checked like --set)."""
        raw = self.to_dict()
        raw[section].update(changes)
        return case_from_dict(raw, source=self.source, base_dir=self.folder)


def case_from_dict(raw: dict, source: str = "", base_dir: Path | None = None) -> Case:
    """Build and check a Case from a parsed TOML dictionary."""
    raw = copy.deepcopy(raw)
    for key in raw:
        if key not in SECTIONS:
            raise CaseError(key, raw[key], "a section: " + ", ".join(f"[{s}]" for s in SECTIONS),
                            "unknown section")
    geo = raw.get("geometry", {})
    if isinstance(geo, dict) and geo.get("file"):
        raw["geometry"] = resolve_geometry_file(geo, base_dir)
    sections = {name: build_section(cls, name, raw.get(name, {})) for name, cls in SECTIONS.items()}
    return Case(**sections, source=source)


def load_case(path, overrides=()) -> Case:
    """Read a case file, apply ``section.key=value`` overrides, check everything."""
    path = Path(path)
    raw = read_toml(path)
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
    from ehdflow.config.ring import ROBOT_SECTIONS
    from ehdflow.config.schema import reference_markdown

    return (reference_markdown(SECTIONS)
            + "\n## Ring-robot case files (`cases/ring/*.toml`, `ehdflow ring --params`)\n\n"
            "The reduced-order [ring-robot model](ring_model.md) reads its own case files. Keys whose "
            "default is *required* must be given; the model converts every value to SI.\n\n"
            + reference_markdown(ROBOT_SECTIONS))

