"""The ``[geometry]`` case section: the periodic cell of one (or ``pairs_per_cell``) electrode pairs, lengths in mm."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ehdflow.config.files import read_toml
from ehdflow.config.schema import meta
from ehdflow.errors import CaseError

#: a geometry file may hold one section only
GEOMETRY_FILE_SECTIONS = ("geometry",)
#: how deep ``file =`` may nest (a chain longer than this is refused)
MAX_FILE_DEPTH = 16


@dataclass(frozen=True)
class GeometrySection:
    """Electrode-pair geometry (one periodic cell of the pump)."""

    name: str = meta("paper pump", doc="label used in outputs")
    file: str = meta("", doc="base geometry TOML (path relative to the case file); keys here override it")
    arrangement: str = meta("coplanar", choices=("coplanar", "sandwich"),
                            doc="both electrodes on the bottom wall, or emitter bottom / collector top")
    channel_height_mm: float = meta(1.0, "mm", "channel height h (not given in the paper: assumption)",
                                    lo=0.0, hi=100.0, lo_open=True)
    emitter_width_mm: float = meta(2.0, "mm", "emitter width along the channel", lo=0.0, hi=100.0, lo_open=True)
    collector_width_mm: float = meta(2.0, "mm", "collector width along the channel", lo=0.0, hi=100.0,
                                     lo_open=True)
    gap_mm: float = meta(1.2, "mm", "gap G from the emitter's downstream edge to the collector's upstream edge",
                         lo=0.0, hi=100.0, lo_open=True)
    spacing_mm: float = meta(4.0, "mm", "distance from the collector to the next pair's emitter",
                             lo=0.0, hi=100.0, lo_open=True)
    thickness_mm: float = meta(0.035, "mm", "electrode thickness (0 = flush with the wall)", lo=0.0, hi=10.0)
    face_angle_deg: float = meta(90.0, "deg", "angle between an electrode's side face and the wall "
                                 "(90 = square edge; < 90 bevelled, needs thickness > 0)",
                                 lo=10.0, hi=90.0)
    pairs: int = meta(10, "", "number of electrode pairs of the pump", lo=1, hi=10000)
    pairs_per_cell: int = meta(1, "", "electrode pairs in one periodic cell of the solve (in series, the "
                               "one-pair cell repeated); outputs stay per pair", lo=1, hi=4)
    depth_mm: float = meta(8.0, "mm", "electrode overlap, the third dimension of the 2D section",
                           lo=0.0, hi=1000.0, lo_open=True)
    electrode_length_mm: float = meta(10.0, "mm", "electrode finger length (informational)", lo=0.0,
                                      hi=1000.0, lo_open=True)


def resolve_geometry_file(geo: dict, base_dir: Path | None) -> dict:
    """The ``[geometry]`` table ``geo`` merged over the file it names (``file = …``), nested files followed.

    Each file is read relative to the file (or case) that names it; the keys of
    the naming table override those of the named file. A file holding any
    section other than ``[geometry]``, a chain that comes back to a file
    already read (a cycle) or one deeper than ``MAX_FILE_DEPTH`` is a
    CaseError naming the file. The ``file`` key of the result keeps the
    case's own spelling (a label: the merged keys carry the content).
    """
    if not geo.get("file"):
        return geo
    chain: list[Path] = []
    layers = [geo]
    table, here = geo, base_dir
    while table.get("file"):
        spelled = table["file"]
        key = "geometry.file" if not chain else f"geometry.file (in {chain[-1]})"
        if not isinstance(spelled, str):
            raise CaseError(key, spelled, "a path string to a geometry TOML file")
        path = Path(spelled)
        if not path.is_absolute():
            path = (here or Path.cwd()) / path
        try:
            resolved = path.resolve()
        except (OSError, RuntimeError):
            resolved = path
        if resolved in chain:
            raise CaseError(key, spelled, "a geometry file that does not name itself again",
                            "cycle: " + " -> ".join(str(p) for p in chain + [resolved]))
        if len(chain) >= MAX_FILE_DEPTH:
            raise CaseError(key, spelled, f"at most {MAX_FILE_DEPTH} nested geometry files")
        data = read_toml(path, key)
        extra = [name for name in data if name not in GEOMETRY_FILE_SECTIONS]
        if extra:
            raise CaseError(f"{key} [{extra[0]}]", str(path), "a geometry file with a [geometry] table only",
                            "unknown section (put other sections in the case file)")
        table = data.get("geometry")
        if not isinstance(table, dict):
            raise CaseError(key, spelled, "a TOML file with a [geometry] table")
        chain.append(resolved)
        layers.append(table)
        here = resolved.parent
    merged: dict = {}
    for layer in reversed(layers):
        merged.update(layer)
    merged["file"] = str(geo["file"])
    return merged
