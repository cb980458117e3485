"""Figures: one matplotlib style for every figure ehdflow writes, headless, saved atomically.

- ``new_figure(...)``: ``plt.subplots`` on the Agg backend under the project
  style (``STYLE``: sizes, grid, colour cycle, constrained layout);
- ``save_figure(fig, path, metadata=...)``: PNG at ``DPI`` (200), with the
  text chunks ``metadata`` (``read_png_text`` reads them back: what a figure
  drew, its scaling) and, when a vector format
  is chosen (``--figure-format svg|pdf``, i.e. ``set_figure_format`` or the
  environment variable ``EHDFLOW_FIGURE_FORMAT`` that worker processes
  inherit), the same figure as ``path.with_suffix(".svg"|".pdf")`` beside it
  (reports embed the PNG);
- ``outside_legend(ax)``: a legend beside the axes, so it never covers data;
- ``series_label(name)`` and ``quantity_label(column)``: readable names from
  internal identifiers (``gap1.2`` → ``gap 1.2 mm``, ``gap_mm`` → ``gap [mm]``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from ehdflow.io.atomic import atomic_path

DPI = 200
FORMATS = ("png", "svg", "pdf")
FORMAT_ENV = "EHDFLOW_FIGURE_FORMAT"
STYLE = {
    "font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8, "xtick.labelsize": 8,
    "ytick.labelsize": 8, "axes.grid": True, "grid.alpha": 0.3, "lines.markersize": 4, "legend.framealpha": 0.9,
    "figure.constrained_layout.use": True, "savefig.dpi": DPI, "image.cmap": "viridis",
    "axes.prop_cycle": None,  # filled in by _style (matplotlib's colour-blind friendly tab10 order)
}
_UNITS = {"mm": "mm", "kV": "kV", "V": "V", "Pa": "Pa", "mL_min": "mL/min", "V_m": "V/m", "s": "s", "Hz": "Hz",
          "uA": "µA", "mL": "mL", "rad_s": "rad/s", "rad": "rad", "m": "m", "C_m3": "C/m³", "m_s": "m/s"}


def set_figure_format(fmt: str) -> None:
    """Choose the extra vector format of every figure (``png`` for none); inherited by worker processes."""
    from ehdflow.errors import CaseError

    if fmt not in FORMATS:
        raise CaseError("--figure-format", fmt, "one of " + ", ".join(FORMATS))
    os.environ[FORMAT_ENV] = fmt


def figure_format() -> str:
    """The chosen figure format (``png`` by default)."""
    fmt = os.environ.get(FORMAT_ENV, "png").strip().lower() or "png"
    return fmt if fmt in FORMATS else "png"


def _style() -> dict:
    from cycler import cycler

    style = dict(STYLE)
    style["axes.prop_cycle"] = cycler(color=["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
                                             "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"])
    return style


def new_figure(*args, **kw):
    """A matplotlib figure on the Agg backend under the project style: ``plt.subplots(*args, **kw)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    matplotlib.rcParams.update(_style())
    return plt.subplots(*args, **kw)


def outside_legend(ax, **kw):
    """A legend to the right of ``ax`` (outside the data area); None when nothing is labelled."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kw)


def save_figure(fig, path, dpi: int = DPI, metadata: dict | None = None, **kw) -> Path:
    """Save ``fig`` as PNG at ``path`` (and in the chosen vector format beside it), atomically; close it.

    ``metadata``: {key: text} written into the PNG's text chunks (``read_png_text`` reads them back), its
    ``Title`` also into the vector file's metadata."""
    import matplotlib.pyplot as plt

    path = Path(path)
    kw.setdefault("bbox_inches", "tight")
    meta = {str(k): str(v) for k, v in (metadata or {}).items()}
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, **({"metadata": meta} if meta and path.suffix.lower() == ".png" else {}),
                        **kw)
        fmt = figure_format()
        if fmt != "png" and path.suffix.lower() == ".png":
            extra = {"metadata": {"Title": meta["Title"]}} if "Title" in meta else {}
            with atomic_path(path.with_suffix("." + fmt)) as tmp:
                fig.savefig(tmp, format=fmt, **extra, **kw)
    finally:
        plt.close(fig)
    return path


def read_png_text(path) -> dict:
    """The text chunks of a PNG file (what ``save_figure(..., metadata=...)`` wrote): {key: text}."""
    from PIL import Image

    with Image.open(path) as im:
        im.load()
        return dict(getattr(im, "text", {}) or {})


def series_label(name: str) -> str:
    """A readable series name: ``gap1.2`` → ``gap 1.2 mm``, ``arc_R2_25mm`` → ``arc, R2 = 25 mm``, else
    underscores become spaces."""
    text = str(name)
    m = re.fullmatch(r"gap[_-]?(\d+(?:\.\d+)?)", text)
    if m:
        return f"gap {m.group(1)} mm"
    text = re.sub(r"_([A-Za-z]\w*?)_(\d+(?:\.\d+)?)mm\b", r", \1 = \2 mm", text)  # arc_R2_25mm
    text = re.sub(r"(\d)mm\b", r"\1 mm", text)
    return text.replace("_", " ")


def quantity_label(column: str) -> str:
    """An axis label from a column or key name with its unit last: ``geometry.gap_mm`` → ``gap [mm]``."""
    name = column.split(".", 1)[-1]
    for suffix in sorted(_UNITS, key=len, reverse=True):
        if name.endswith("_" + suffix):
            return f"{name[:-len(suffix) - 1].replace('_', ' ')} [{_UNITS[suffix]}]"
    return name.replace("_", " ")
