"""Does the flow repeat every pair? The one-pair cell against a cell of N pairs in series.

A periodic cell of one pair assumes that the state repeats every pair. A
cell of N pairs (``geometry.pairs_per_cell = N``, the one-pair grid repeated)
also admits states of period 2L…NL. Where the one-pair state is steady and
stable against those longer modes, the N-pair cell returns it exactly (per
pair: the pressure rise over N, the same flow rate, the current over N), to
solver tolerance. Where it is not (an oscillating or time-averaged state, or
a growing mode of longer wavelength), the per-pair averages differ, and
:func:`compare_pair_cells` says by how much.

A steady problem can also have several solutions: the two cells, continued
along different Newton paths, may then land on different steady states that
both repeat every pair. :func:`pair_asymmetry` tells these cases apart: it
measures how far the N-pair cell's velocity field is from repeating every pair.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ehdflow.config.units import KV
from ehdflow.domain.problem import build_problem
from ehdflow.pump.pair import pair_pump_point

#: per-pair scalars of a pump point compared between the two cells (those present in both)
COMPARED = ("blocked_pressure_rise_Pa", "free_flow_rate_m2_s", "loaded_pressure_rise_Pa", "loaded_flow_rate_m2_s",
            "current_A_m", "current_free_A_m", "current_blocked_A_m", "electrical_power_W_m",
            "hydraulic_power_W_m", "efficiency_matched", "electric_pressure_rise_Pa")


@dataclass(frozen=True)
class PairCellComparison:
    """Per-pair results of the one-pair cell and of the N-pair cell at one voltage [V].

    ``one_pair`` and ``n_pairs``: the compared scalars (SI, per pair, per unit
    depth); ``differences``: |x_N − x_1| / |x_1| for each (absolute where
    x_1 = 0); ``flow_states``: (one-pair, N-pair) ``flow_state`` of each state;
    ``asymmetry``: :func:`pair_asymmetry` of the N-pair free and blocked flows.
    """

    voltage: float
    pairs_per_cell: int
    one_pair: dict
    n_pairs: dict
    differences: dict
    flow_states: dict
    asymmetry: dict = field(default_factory=dict)

    @property
    def max_difference(self) -> float:
        return max(self.differences.values(), default=0.0)

    @property
    def steady_both(self) -> bool:
        """Every state steady (not time-averaged) in both cells: the case where they must agree."""
        return all(a != "time_averaged" and b != "time_averaged" for a, b in self.flow_states.values())

    @property
    def verdict(self) -> str:
        """What the differences mean (see the module docstring)."""
        asym = max(self.asymmetry.values(), default=0.0)
        if not self.steady_both:
            return "a time-averaged state: the difference measures the error of the one-pair periodicity"
        if self.max_difference <= TOL_AGREE:
            return "all states steady and equal: the one-pair cell is exact here"
        if asym <= TOL_AGREE:
            return ("all states steady and repeating every pair, yet different: the steady problem has several "
                    "solutions and the two cells landed on different ones")
        return "a steady state that does not repeat every pair: the one-pair cell misses it"

    def report(self) -> str:
        """Plain-text table: quantity, one-pair value, N-pair value, relative difference."""
        n = self.pairs_per_cell
        lines = [f"one-pair cell vs {n}-pair cell at {self.voltage / KV:.4g} kV (per pair, per unit depth)",
                 f"{'quantity':<28} {'1 pair':>14} {f'{n} pairs':>14} {'rel. diff':>10}"]
        for k, d in self.differences.items():
            lines.append(f"{k:<28} {self.one_pair[k]:>14.6e} {self.n_pairs[k]:>14.6e} {d:>10.2e}")
        for k, (a, b) in self.flow_states.items():
            lines.append(f"{k:<28} {a:>14} {b:>14}")
        for k, a in self.asymmetry.items():
            lines.append(f"{n}-pair {k} flow, pair asymmetry {a:.2e} (max |u(x + L) - u(x)| / max |u|)")
        lines.append(f"largest relative difference {self.max_difference:.3e}; {self.verdict}")
        return "\n".join(lines)


#: relative difference below which two per-pair results (or two pairs of one cell) count as equal
TOL_AGREE = 1e-6


def pair_asymmetry(u_faces, n: int) -> float:
    """max |u(x + k L) − u(x)| / max |u| over the ``n`` pairs of a cell (0 for a state repeating every pair).

    ``u_faces``: x-velocity on the x-faces of the periodic cell, shape (nx + 1, ny) or (nx, ny).
    """
    u = np.asarray(u_faces, float)
    nx = u.shape[0] - 1 if u.shape[0] % n else u.shape[0]
    u = u[:nx]
    if n == 1:
        return 0.0
    blocks = u.reshape(n, nx // n, -1)
    scale = float(np.max(np.abs(u)))
    return float(np.max(np.abs(blocks - blocks[:1]))) / scale if scale > 0 else 0.0


def with_pairs_per_cell(case, n: int):
    """``case`` with ``geometry.pairs_per_cell = n`` (the range check of the key applies)."""
    from ehdflow.config.schema import build_section, section_dict

    geo = section_dict(case.geometry)
    geo["pairs_per_cell"] = int(n)
    return dataclasses.replace(case, geometry=build_section(type(case.geometry), "geometry", geo))


def compare_points(one, many, voltage: float, n: int) -> PairCellComparison:
    """Compare two pump points (``PumpPoint``) of a one-pair and an ``n``-pair cell."""
    a, b = one.scalars, many.scalars
    keys = [k for k in COMPARED if k in a and k in b]
    diff = {}
    for k in keys:
        ref = abs(a[k])
        diff[k] = abs(b[k] - a[k]) / ref if ref > 0 else abs(b[k] - a[k])
    states = {k: (a[k], b[k]) for k in sorted(a) if k.endswith("flow_state") and k in b}
    asym = {}
    pc = getattr(many, "characteristic", None)
    for name in ("free", "blocked"):
        sol = getattr(pc, f"{name}_flow", None)
        if sol is not None:
            asym[name] = pair_asymmetry(sol.u_faces, n)
    return PairCellComparison(voltage, n, {k: a[k] for k in keys}, {k: b[k] for k in keys}, diff, states, asym)


def compare_pair_cells(case, voltage: float, pairs_per_cell: int = 2, model=None, log=None) -> PairCellComparison:
    """Solve the pump point of ``case`` at ``voltage`` [V] in a one-pair and a ``pairs_per_cell``-pair cell.

    Both are solved as ``pair_pump_point`` solves them (one-way or two-way,
    steady or time-averaged per ``[flow]``), each from its own cold start.
    """
    from ehdflow.electric.registry import get_model

    model = get_model(case.electric.model) if model is None else model
    points = []
    for n in (1, pairs_per_cell):
        c = with_pairs_per_cell(case, n)
        points.append(pair_pump_point(build_problem(c), c, voltage, model, log=log))
    return compare_points(points[0], points[1], voltage, pairs_per_cell)
