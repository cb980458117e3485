"""Electrode-pair geometries and their mapping onto the structured grid.

A geometry is one periodic pair cell of an interdigitated EHD pump, seen in
a 2D section along the channel: x along the channel, y across it (bottom
wall y = 0, top wall y = h). Case files give lengths in mm; everything here
is SI.

Arrangements
------------
``coplanar``: emitter and collector both on the bottom wall.
``sandwich``: emitter on the bottom wall, collector on the top wall, offset
along the channel by the gap.
Asymmetric widths (``emitter_width_mm != collector_width_mm``) and
bevelled/inclined electrode faces (``face_angle_deg < 90`` with a raised
electrode) combine with either arrangement.

Multi-pair cells
----------------
``pairs_per_cell = N`` (1-4) lays N identical pairs in series in one periodic
cell of length N·L₁ (L₁ the one-pair length); the grid is the one-pair grid
repeated N times, so a state that repeats every pair is the one-pair state
exactly. Every emitter carries the tag ``EMITTER`` and every collector
``COLLECTOR``: electrode currents and forces summed over the cell are N times
the per-pair ones, and the pressure rise across the cell is N·Δp_pair. Per-pair
outputs divide by :attr:`PairGeometry.pairs_per_cell` (the pressure through
:attr:`PairGeometry.pair_length`); the flow rate Q' is the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ehdflow.config.geometry import GeometrySection
from ehdflow.config.units import MM
from ehdflow.errors import CaseError
from ehdflow.numerics.grid import StructuredGrid, graded_faces

EMITTER, COLLECTOR = 1, 2
ELECTRODE_NAMES = {EMITTER: "emitter", COLLECTOR: "collector"}


@dataclass(frozen=True)
class Electrode:
    """One electrode in SI: base span [x0, x1] on its wall, thickness, face angle."""

    tag: int
    wall: str  # "bottom" or "top"
    x0: float
    x1: float
    thickness: float
    face_angle: float  # radians

    @property
    def name(self) -> str:
        return ELECTRODE_NAMES[self.tag]

    @property
    def bevel(self) -> float:
        """Horizontal inset of the top face relative to the base [m]."""
        if self.thickness == 0.0:
            return 0.0
        return self.thickness / math.tan(self.face_angle)

    def dilated(self, d: float) -> "Electrode":
        """The electrode grown by ``d`` [m] on its sides and top (for exclusion bands)."""
        return Electrode(self.tag, self.wall, self.x0 - d, self.x1 + d, self.thickness + d, self.face_angle)

    def edge_points(self, height: float) -> list[tuple[float, float]]:
        """The convex corners where the field is singular (knife or corner edges)."""
        b = self.bevel
        y = self.thickness if self.wall == "bottom" else height - self.thickness
        return [(self.x0 + b, y), (self.x1 - b, y)]

    def contains(self, x: np.ndarray, y: np.ndarray, height: float) -> np.ndarray:
        """True where (x, y) lies inside the (raised) electrode's cross-section."""
        if self.thickness == 0.0:
            return np.zeros(np.broadcast(x, y).shape, bool)
        s = y if self.wall == "bottom" else height - y
        inset = s / math.tan(self.face_angle)
        return (s >= 0) & (s <= self.thickness) & (x >= self.x0 + inset) & (x <= self.x1 - inset)


@dataclass(frozen=True)
class PairGeometry:
    """The SI geometry of one periodic pair cell."""

    section: GeometrySection
    height: float
    length: float
    electrodes: tuple[Electrode, ...]

    @property
    def gap(self) -> float:
        return self.section.gap_mm * MM

    @property
    def depth(self) -> float:
        return self.section.depth_mm * MM

    @property
    def pairs_per_cell(self) -> int:
        """Electrode pairs in the periodic cell (``geometry.pairs_per_cell``)."""
        return int(self.section.pairs_per_cell)

    @property
    def pair_length(self) -> float:
        """Length of one pair [m]: the cell length over ``pairs_per_cell``."""
        return self.length / self.pairs_per_cell

    def electrode(self, tag: int) -> Electrode:
        """The first electrode with ``tag`` (the one of the first pair in a multi-pair cell)."""
        return next(e for e in self.electrodes if e.tag == tag)

    def separations(self) -> dict:
        """Electrode separations [m] of the periodic cell, see :func:`separations`."""
        return separations(self.section)

    def smallest_separation(self) -> tuple[str, float]:
        """(name, [m]) of the smallest electrode separation, see :func:`smallest_separation`."""
        return smallest_separation(self.section)

    def clear_height(self) -> float:
        """Liquid height [m] above a raised bottom electrode (below a top one in a sandwich)."""
        t = self.section.thickness_mm * MM
        return self.height - (t if self.section.arrangement == "coplanar" else 2 * t)


#: what each separation name means, for messages and reports
SEPARATION_TEXT = {"gap": "gap G (emitter to its collector)",
                   "spacing": "spacing S (collector to the next pair's emitter)"}


def separations(g: GeometrySection) -> dict:
    """Shortest distance [m] between facing electrodes across the gap and across the spacing.

    Coplanar: the distances along the wall, G and S. Sandwich (electrodes on
    opposite walls): the corner-to-corner distances √(G² + c²) and √(S² + c²),
    c = h − 2t the liquid between the electrode faces. The spacing is listed
    only for a pump of more than one pair (a single pair's collector faces no
    next emitter).
    """
    G, S = g.gap_mm * MM, g.spacing_mm * MM
    if g.arrangement == "sandwich":
        c = max(g.channel_height_mm - 2 * g.thickness_mm, 0.0) * MM
        G, S = math.hypot(G, c), math.hypot(S, c)
    out = {"gap": G}
    if g.pairs > 1:
        out["spacing"] = S
    return out


def smallest_separation(g: GeometrySection) -> tuple[str, float]:
    """(name, distance [m]) of the smallest electrode separation: the gap unless the spacing is smaller."""
    seps = separations(g)
    name = min(seps, key=lambda k: (seps[k], k != "gap"))
    return name, seps[name]


def build_pair_geometry(g: GeometrySection) -> PairGeometry:
    """Check a geometry section for consistency and lay out the pair cell."""
    h = g.channel_height_mm * MM
    we, wc, G, S, t = (g.emitter_width_mm * MM, g.collector_width_mm * MM, g.gap_mm * MM,
                       g.spacing_mm * MM, g.thickness_mm * MM)
    theta = math.radians(g.face_angle_deg)
    if t == 0.0 and g.face_angle_deg != 90.0:
        raise CaseError("geometry.face_angle_deg", g.face_angle_deg, "90 for flush electrodes",
                        "an inclined face needs geometry.thickness_mm > 0")
    limit = h if g.arrangement == "coplanar" else 0.5 * h
    if t >= limit:
        raise CaseError("geometry.thickness_mm", g.thickness_mm,
                        f"< {limit / MM:g} mm", f"electrodes would fill the {g.channel_height_mm:g} mm channel")
    bevel = t / math.tan(theta) if t > 0 else 0.0
    for key, w in (("emitter_width_mm", we), ("collector_width_mm", wc)):
        if 2 * bevel >= w:
            raise CaseError(f"geometry.{key}", w / MM, f"> {2 * bevel / MM:.4g} mm",
                            "the bevelled faces would meet: raise face_angle_deg or the width")
    L = we + G + wc + S
    x_e0 = 0.5 * S
    x_c0 = x_e0 + we + G
    wall = "bottom" if g.arrangement == "coplanar" else "top"
    n = int(g.pairs_per_cell)
    if n > g.pairs:
        raise CaseError("geometry.pairs_per_cell", n, f"<= geometry.pairs = {g.pairs}",
                        "a cell cannot hold more pairs than the pump has")
    electrodes = []
    for k in range(n):  # pair k shifted by k·L: emitter, collector, next emitter, ...
        o = k * L
        electrodes += [Electrode(EMITTER, "bottom", o + x_e0, o + x_e0 + we, t, theta),
                       Electrode(COLLECTOR, wall, o + x_c0, o + x_c0 + wc, t, theta)]
    return PairGeometry(g, h, n * L, tuple(electrodes))


@dataclass(frozen=True, eq=False)
class GridTags:
    """Where the electrodes sit on the grid.

    ``bottom``/``top`` (nx,): electrode tag of each wall face (0 = insulating
    wall), used for flush electrodes. ``solid`` (nx, ny): electrode tag of
    each blocked cell (0 = liquid), used for raised electrodes.
    """

    bottom: np.ndarray
    top: np.ndarray
    solid: np.ndarray

    @property
    def fluid(self) -> np.ndarray:
        return self.solid == 0


#: rough memory per grid cell [bytes] of an electric solve, and of one with the flow (sparse LU fill-in)
BYTES_PER_CELL = {"electric": 600, "flow": 8000}


def available_memory() -> float | None:
    """Bytes of memory available to a new allocation (Linux /proc/meminfo), None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_grid_budget(cells: int, max_cells: int, flow: bool = False, available: float | None = None) -> None:
    """Refuse a grid of ``cells`` cells above ``max_cells`` or whose memory estimate exceeds the memory available.

    Called before the grid is refined or any field is allocated, so a grid
    that cannot fit ends in one clear error, not a MemoryError.
    """
    need = cells * BYTES_PER_CELL["flow" if flow else "electric"]
    est = f"{cells:,} cells, about {need / 1e9:.3g} GB for the {'flow and electric' if flow else 'electric'} solve"
    how = "coarsen grid.h_min_mm / grid.h_max_mm or lower grid.refine"
    if cells > max_cells:
        raise CaseError("grid", f"{cells:,} cells", f"at most grid.max_cells = {max_cells:,} cells",
                        f"about {need / 1e9:.3g} GB; {how}, or raise the limit with --set grid.max_cells=N")
    avail = available_memory() if available is None else available
    if avail is not None and need > 0.8 * avail:
        raise CaseError("grid", est, f"a memory estimate below 80 % of the {avail / 1e9:.3g} GB available",
                        how)


#: cell-to-cell growth away from an emitter face in its injection layer
INJECTION_GROWTH = 1.15
#: growth ratio of the cells away from the charge-layer band's centre (``pair_grid(charge_layer=)``)
CHARGE_LAYER_GROWTH = 1.02


def injection_layer_thickness(gap: float, strength_C: float) -> float:
    """Thickness [m] of the injection layer at an emitter injecting q₀ = C ε V/d² (``gap`` d [m]).

    In the planar space-charge problem with the injected density q₀ held at the emitter, j = K q E and
    ε dE/dx = q give E² = E₀² + 2 j x/(ε K): the density falls as q₀ (1 + x/x*)^(−1/2) with
    x* = ε E₀/(2 q₀). With the current near its space-charge limit j ≈ 9 ε K V²/(8 d³) and E₀ = j/(K q₀),
    x* = 9 d/(16 C²): 6.75 µm for the 1.2 mm pump at C = 10, independent of the voltage. (A weak
    injector, C ≲ 1, has no such layer: x* then exceeds the gap.)"""
    return 9.0 * gap / (16.0 * strength_C ** 2)


def pair_grid(geom: PairGeometry, h_min: float, h_max: float, growth: float,
              refine: int = 0, periodic: bool = True, max_cells: int | None = None,
              flow: bool = False, h_min_y: float | None = None, h_injection: float = 0.0,
              charge_layer: tuple[float, float] | None = None, growth_x: float | None = None) -> StructuredGrid:
    """Graded grid of the pair cell: faces at every electrode edge, refined towards them.

    Cells grow from ``h_min`` [m] at the electrode edges (x) and from ``h_min_y`` (default
    ``h_min``) at the walls and the electrodes' faces (y) to ``h_max``. With ``h_injection`` > 0 [m]
    the cells normal to the emitter's faces (its top face in y, its side faces in x; the wall under a
    flush emitter) start at that size and grow by 1.15 per cell: the injection layer
    (``injection_layer_thickness``). With ``charge_layer = (y, h)`` [m] the cells across the channel are at
    most h at the height y above each wall that carries an electrode, growing by ``CHARGE_LAYER_GROWTH``
    per cell away from it: the band where the gap's wall jet carries the edge of the injected charge.
    ``growth_x`` (default ``growth``): the growth ratio of the x spacing away from the electrode edges.

    A multi-pair cell gets the one-pair x faces repeated ``pairs_per_cell``
    times (identical cells in every pair). With ``max_cells`` the size of the
    refined grid is checked (``check_grid_budget``) before it is built.
    """
    n_pairs = getattr(geom, "pairs_per_cell", 1)
    L1 = geom.length / n_pairs
    xs = [0.0, L1]
    refine_x = []
    ys = [0.0, geom.height]
    refine_y = [0.0, geom.height]
    for e in geom.electrodes[:2]:  # the first pair: the others repeat it
        xs += [e.x0, e.x1, e.x0 + e.bevel, e.x1 - e.bevel]
        refine_x += [e.x0 + e.bevel, e.x1 - e.bevel]
        if e.thickness > 0:
            y = e.thickness if e.wall == "bottom" else geom.height - e.thickness
            ys.append(y)
            refine_y.append(y)
    h_min_y = h_min if h_min_y is None else h_min_y
    layers_x, layers_y = [], []
    for e in geom.electrodes[:2]:
        if h_injection > 0 and e.tag == EMITTER:
            if h_injection < h_min:
                layers_x += [(e.x0, h_injection, INJECTION_GROWTH), (e.x1, h_injection, INJECTION_GROWTH)]
            y = e.thickness if e.wall == "bottom" else geom.height - e.thickness
            if h_injection < h_min_y:
                layers_y.append((y, h_injection, INJECTION_GROWTH))
    if charge_layer is not None and charge_layer[1] > 0:
        y_layer, h_layer = charge_layer
        for wall in sorted({e.wall for e in geom.electrodes}):
            y = y_layer if wall == "bottom" else geom.height - y_layer
            if not 0.0 < y < geom.height:
                from ehdflow.errors import CaseError

                raise CaseError("grid.charge_layer_y_mm", y_layer * 1e3, f"in (0, {geom.height * 1e3:g}) mm "
                                "(the channel height)")
            if h_layer < h_min_y:
                layers_y.append((y, h_layer, CHARGE_LAYER_GROWTH))
    if max_cells is not None and max(geom.length / h_min, geom.height / h_min_y) > max_cells:  # one row too long
        check_grid_budget(int(max(geom.length / h_min, geom.height / h_min_y)), max_cells, flow)
    xf = graded_faces(xs, refine_x, h_min, h_max, growth if growth_x is None else growth_x, layers=layers_x)
    if n_pairs > 1:
        xf = np.concatenate([xf[:-1] + k * L1 for k in range(n_pairs)] + [[geom.length]])
    yf = graded_faces(ys, refine_y, h_min_y, h_max, growth, layers=layers_y)
    if max_cells is not None:
        check_grid_budget((len(xf) - 1) * (len(yf) - 1) * 4 ** int(refine), max_cells, flow)
    grid = StructuredGrid(xf, yf, periodic)
    for _ in range(refine):
        grid = grid.refined(2)
    return grid


def tag_grid(geom: PairGeometry, grid: StructuredGrid) -> GridTags:
    """Map the electrodes onto ``grid`` (cell-centre test for raised electrodes)."""
    nx, ny = grid.shape
    bottom = np.zeros(nx, int)
    top = np.zeros(nx, int)
    solid = np.zeros((nx, ny), int)
    X, Y = grid.centres()
    for e in geom.electrodes:
        if e.thickness == 0.0:
            on = (grid.xc > e.x0) & (grid.xc < e.x1)
            (bottom if e.wall == "bottom" else top)[on] = e.tag
        else:
            solid[e.contains(X, Y, geom.height)] = e.tag
    for e in geom.electrodes:
        covered = np.count_nonzero(solid == e.tag) if e.thickness > 0 else \
            np.count_nonzero((bottom if e.wall == "bottom" else top) == e.tag)
        if covered == 0:
            raise CaseError("grid.h_min_mm", h_str(grid), "fine enough to resolve every electrode",
                            f"the {e.name} covers no cell")
    return GridTags(bottom, top, solid)


def h_str(grid: StructuredGrid) -> float:
    return float(min(grid.dx.min(), grid.dy.min()) / MM)


def check_gap_resolution(geom: PairGeometry, grid: StructuredGrid, min_cells: int = 8) -> None:
    """Raise if fewer than ``min_cells`` cells span the electrode gap, or the spacing to the next pair.

    Electrodes that touch on the grid (no liquid cell between them) fail this too.
    """
    e, c = geom.electrode(EMITTER), geom.electrode(COLLECTOR)
    a, b = e.x1 - e.bevel, c.x0 + c.bevel
    n = int(np.count_nonzero((grid.xc > a) & (grid.xc < b)))
    if n < min_cells:
        raise CaseError("grid.h_max_mm", float(grid.dx.max() / MM),
                        f"small enough for at least {min_cells} cells across the "
                        f"{geom.section.gap_mm:g} mm gap", f"only {n} cells span it")
    if geom.section.pairs > 1:
        # from the first collector to the next emitter, one pair length on (wrapping round a one-pair cell)
        a, b = c.x1 - c.bevel, e.x0 + e.bevel + geom.pair_length
        s = np.mod(grid.xc - a, grid.length)
        n = int(np.count_nonzero((s > 0) & (s < b - a)))
        if n < min_cells:
            raise CaseError("grid.h_max_mm", float(grid.dx.max() / MM),
                            f"small enough for at least {min_cells} cells across the "
                            f"{geom.section.spacing_mm:g} mm spacing to the next pair", f"only {n} cells span it")


def check_peak_distance(geom: PairGeometry, distance: float, h_min: float) -> None:
    """``output.peak_field_distance_mm`` against the geometry and the grid (CaseError otherwise).

    The circles of radius ``distance`` [m] round the electrode edges must stay
    within half the smallest separation (else they reach the facing electrode)
    and below the liquid height above the electrodes, and be at least one cell
    of the finest spacing ``h_min`` [m] (else no grid value lies on them). When no distance can satisfy
    both (the liquid above the electrodes, or half the separation, is below ``h_min``) the error names the
    electrode thickness (or ``grid.h_min_mm``) and the range that leaves room, never an empty range.
    """
    name, sep = geom.smallest_separation()
    clear = geom.clear_height()
    hi = min(0.5 * sep, clear)
    if hi < h_min:   # no distance fits: name the geometry (or grid) key that empties the range
        g = geom.section
        if clear < h_min:
            share = 1.0 if g.arrangement == "coplanar" else 0.5
            t_max = share * (g.channel_height_mm - h_min / MM)
            allowed = (f"<= {t_max:.4g} mm (at most {share:g} x (channel_height_mm - grid.h_min_mm), so that at "
                       "least one finest cell of liquid lies above the electrodes)" if t_max > 0 else
                       "any value: the channel is no higher than one finest cell; raise "
                       "geometry.channel_height_mm or lower grid.h_min_mm")
            raise CaseError("geometry.thickness_mm", g.thickness_mm, allowed,
                            f"the {clear / MM:.4g} mm of liquid above the electrodes is thinner than grid.h_min_mm "
                            f"= {h_min / MM:.4g} mm, so no output.peak_field_distance_mm fits between them; "
                            "or lower grid.h_min_mm")
        raise CaseError("grid.h_min_mm", h_min / MM, f"<= {0.5 * sep / MM:.4g} mm (half the smallest separation, "
                        f"the {SEPARATION_TEXT[name]} of {sep / MM:.4g} mm)",
                        "no output.peak_field_distance_mm fits between the finest cell and half the separation")
    if not (h_min <= distance <= hi):
        why = (f"half the smallest separation, the {SEPARATION_TEXT[name]} of {sep / MM:g} mm"
               if 0.5 * sep <= geom.clear_height() else
               f"the {geom.clear_height() / MM:g} mm of liquid above the electrodes")
        raise CaseError("output.peak_field_distance_mm", distance / MM,
                        f"in [{h_min / MM:.4g}, {hi / MM:.4g}] mm: at least grid.h_min_mm and at most {why}")
