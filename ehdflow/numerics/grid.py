"""Structured 2D tensor-product grid for cell-centred finite volumes.

x runs along the channel (flow direction), y across it (0 = bottom wall,
``height`` = top wall). All lengths in metres. Cell and face geometry is
computed once, at construction, and stored as read-only arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehdflow.errors import value_text


def _readonly(a) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class StructuredGrid:
    """Cell-centred tensor-product grid.

    Parameters
    ----------
    xf, yf : face coordinates [m], strictly increasing (nx+1 and ny+1 values).
    periodic_x : if True the faces ``xf[0]`` and ``xf[-1]`` are the same face.

    Derived (read-only) arrays: ``xc``, ``yc`` cell centres [m]; ``dx``, ``dy``
    cell widths [m]; ``dxf`` (nx+1) and ``dyf`` (ny+1) the distance between the
    two cell centres either side of each face [m] (half a cell at a wall, the
    wrapped distance at a periodic end).
    """

    xf: np.ndarray
    yf: np.ndarray
    periodic_x: bool = False
    xc: np.ndarray = field(init=False, repr=False)
    yc: np.ndarray = field(init=False, repr=False)
    dx: np.ndarray = field(init=False, repr=False)
    dy: np.ndarray = field(init=False, repr=False)
    dxf: np.ndarray = field(init=False, repr=False)
    dyf: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        for name in ("xf", "yf"):
            f = np.asarray(getattr(self, name), dtype=float)
            if f.ndim != 1 or f.size < 2 or np.any(np.diff(f) <= 0):
                raise ValueError(f"grid faces {name} ({f.size} faces) are invalid: allowed a strictly increasing "
                                 "1-D array of at least 2 faces")
            object.__setattr__(self, name, _readonly(f))
        xc = 0.5 * (self.xf[1:] + self.xf[:-1])
        yc = 0.5 * (self.yf[1:] + self.yf[:-1])
        dxf = np.empty(xc.size + 1)
        dxf[1:-1] = np.diff(xc)
        if self.periodic_x:
            wrap = (xc[0] - self.xf[0]) + (self.xf[-1] - xc[-1])
            dxf[0] = dxf[-1] = wrap
        else:
            dxf[0] = xc[0] - self.xf[0]
            dxf[-1] = self.xf[-1] - xc[-1]
        dyf = np.empty(yc.size + 1)
        dyf[1:-1] = np.diff(yc)
        dyf[0] = yc[0] - self.yf[0]
        dyf[-1] = self.yf[-1] - yc[-1]
        for name, val in (("xc", xc), ("yc", yc), ("dx", np.diff(self.xf)),
                          ("dy", np.diff(self.yf)), ("dxf", dxf), ("dyf", dyf)):
            object.__setattr__(self, name, _readonly(val))

    @property
    def nx(self) -> int:
        return self.xc.size

    @property
    def ny(self) -> int:
        return self.yc.size

    @property
    def shape(self) -> tuple[int, int]:
        """(nx, ny): arrays of cell values are indexed [i, j]."""
        return (self.nx, self.ny)

    @property
    def length(self) -> float:
        return float(self.xf[-1] - self.xf[0])

    @property
    def height(self) -> float:
        return float(self.yf[-1] - self.yf[0])

    @property
    def cell_area(self) -> np.ndarray:
        """Cell areas [m²] (per unit depth), shape (nx, ny)."""
        return np.outer(self.dx, self.dy)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Meshgrid of cell centres, each of shape (nx, ny)."""
        return np.meshgrid(self.xc, self.yc, indexing="ij")

    def refined(self, factor: int = 2) -> "StructuredGrid":
        """Split every cell into ``factor`` equal parts in x and y (nested refinement)."""
        return StructuredGrid(_split(self.xf, factor), _split(self.yf, factor), self.periodic_x)

    @classmethod
    def uniform(cls, nx: int, ny: int, length: float = 1.0, height: float = 1.0,
                periodic_x: bool = False, x0: float = 0.0, y0: float = 0.0) -> "StructuredGrid":
        return cls(np.linspace(x0, x0 + length, nx + 1), np.linspace(y0, y0 + height, ny + 1), periodic_x)


def _split(f: np.ndarray, factor: int) -> np.ndarray:
    t = np.arange(factor) / factor
    inner = (f[:-1, None] + np.diff(f)[:, None] * t[None, :]).ravel()
    return np.append(inner, f[-1])


def graded_faces(breakpoints, refine_at, h_min: float, h_max: float, growth: float = 1.15,
                 layers=()) -> np.ndarray:
    """Faces on [breakpoints[0], breakpoints[-1]] graded towards the points ``refine_at``.

    Every breakpoint is a face. The target spacing is
    ``h(x) = min(h_max, h_min + (growth - 1) * d(x))`` with ``d`` the distance to
    the nearest refinement point, i.e. cell sizes grow by about ``growth`` per
    cell away from electrode edges. ``layers``: further (point, h, growth) triples, each lowering the
    target spacing to ``h + (growth - 1) |x − point|`` near its point (a thin physical layer, e.g. the
    injection layer at an emitter face). Within each segment faces equidistribute ``∫ dx / h``.
    Lengths in metres.
    """
    bp = np.unique(np.asarray(breakpoints, dtype=float))
    pts = np.asarray(refine_at, dtype=float)
    if not (0 < h_min <= h_max):
        raise ValueError(f"graded faces: h_min = {value_text(h_min)} is invalid: allowed 0 < h_min <= h_max = "
                         f"{value_text(h_max)}")
    if not (1.0 <= growth <= 2.0):
        raise ValueError(f"graded faces: growth = {value_text(growth)} is invalid: allowed 1.0 to 2.0")
    for point, h_layer, g_layer in layers:
        if not (0 < h_layer <= h_max) or not (1.0 <= g_layer <= 2.0):
            raise ValueError(f"graded faces: layer at {value_text(point)} with h = {value_text(h_layer)}, growth = "
                             f"{value_text(g_layer)} is invalid: allowed 0 < h <= h_max = {value_text(h_max)} and "
                             "growth 1.0 to 2.0")
    faces = [bp[:1]]
    for a, b in zip(bp[:-1], bp[1:]):
        s = np.linspace(a, b, 2001)
        if layers:                                  # sample each layer at a quarter of its cell size
            near = [p + hl * 0.25 * np.arange(-400, 401) for p, hl, _ in layers]
            s = np.unique(np.clip(np.concatenate([s, *near]), a, b))
        d = np.min(np.abs(s[:, None] - pts[None, :]), axis=1) if pts.size else np.full_like(s, np.inf)
        h = np.minimum(h_max, h_min + (growth - 1.0) * d)
        for point, h_layer, g_layer in layers:
            h = np.minimum(h, h_layer + (g_layer - 1.0) * np.abs(s - point))
        inv = 1.0 / h
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s))])
        n = max(1, int(np.ceil(cum[-1] - 1e-9)))
        target = np.linspace(0.0, cum[-1], n + 1)
        seg = np.interp(target, cum, s)
        seg[0], seg[-1] = a, b
        faces.append(seg[1:])
    return np.concatenate(faces)
