"""The documented grid study (``ehdflow pump-curve CASE --grid-study``) on flow cases.

It used to fail on every flow case: the linear Stokes step was solved towards 1e-12 and judged against
that, while the LU round-off floor of the finer levels lies above it (1.9e-12 on the 338 x 66 cells of the
shipped 1.2 mm pump's first refinement), although the requested tolerance was 1e-10.
"""

import csv
import math

import pytest

import ehdflow.pump.curve as curve
from ehdflow.cli.main import main
from ehdflow.config.case import load_case
from ehdflow.domain.problem import build_problem
from ehdflow.flow.steady import solve_steady_flow

CASE = "cases/paper_pump_curve.toml"
CHEAP = ["flow.coupling='one_way'", "flow.inertia=false", "grid.h_min_mm=0.1", "grid.h_max_mm=0.4",
         "output.peak_field_distance_mm=0.1", "pump.voltage_min_kV=1", "pump.voltage_max_kV=2"]


def test_stokes_step_converges_at_its_round_off_floor():
    """The refined shipped grid (338 x 66 cells): the Stokes conductance solve meets the case tolerance 1e-10."""
    case = load_case(CASE)
    p = build_problem(case, 1)
    assert p.grid.shape == (338, 66)
    sol = solve_steady_flow(p.grid, 0.0, case.liquid.viscosity_Pa_s, solid=~p.tags.fluid, pressure_gradient=1.0,
                            tol=case.flow.tol)
    assert sol.residual_history[-1] <= case.flow.tol
    assert sol.flow_rate > 0


def _gci(f1, f2, f3, cap):
    """Roache's three-grid estimate written out (r = 2, F_s = 1.25), independent of ehdflow.numerics.gci."""
    e21, e32 = f1 - f2, f2 - f3
    if e32 / e21 <= 0:
        return math.nan, f1, 3.0 * max(abs(e21), abs(e32))
    p = math.log(e32 / e21) / math.log(2.0)
    if p <= 0:
        return p, f1, 3.0 * max(abs(e21), abs(e32))
    return p, f1 + e21 / (2 ** p - 1), 1.25 * abs(e21) / (2 ** min(p, cap) - 1)


def test_grid_study_command_on_a_flow_case(tmp_path):
    """One-way Stokes on a coarse grid, 1 and 2 kV, three levels: the CSV's GCI columns equal the three-grid
    estimate of the per-level values (10 significant digits in the CSV)."""
    out = tmp_path / "gs"
    assert main(["pump-curve", CASE, "--out", str(out), "--workers", "0", "--quiet", "--grid-study",
                 *[a for c in CHEAP for a in ("--set", c)]]) == 0
    rows = list(csv.DictReader(open(out / "pump_curve.csv")))
    assert [float(r["voltage_kV"]) for r in rows] == [1.0, 2.0]
    case = load_case(CASE, CHEAP + ["pump.grid_study=true"])
    calls = []
    real = curve.pair_pump_point
    curve.pair_pump_point = lambda *a, **k: calls.append(a) or real(*a, **k)
    try:
        levels = curve.compute_levels(case, [0, 1, 2], out / ".cache")  # the command's cached points
    finally:
        curve.pair_pump_point = real
    assert calls == []
    for k, row in enumerate(rows):
        for name, col, unit in (("pressure", "pressure_per_pair_Pa", "Pa"),
                                ("flow_rate", "flow_rate_per_pair_mL_min", "mL_min")):
            f3, f2, f1 = (levels[lv][k][col] for lv in (0, 1, 2))
            assert float(row[col]) == pytest.approx(f1, rel=1e-9)      # the finest level is reported
            p, ext, band = _gci(f1, f2, f3, curve.formal_order(case))
            pump = float(row[f"{name}_Pa" if name == "pressure" else f"{name}_mL_min"])
            factor = pump / f1
            assert float(row[f"{name}_gci"]) == pytest.approx(band / abs(f1), rel=1e-8)
            assert float(row[f"{name}_band_{unit}"]) == pytest.approx(band * abs(factor), rel=1e-8)
            assert float(row[f"{name}_richardson_{unit}"]) == pytest.approx(ext * factor, rel=1e-8)
            if math.isnan(p):
                assert row[f"{name}_observed_order"] in ("", "nan", "NaN")
            else:
                assert float(row[f"{name}_observed_order"]) == pytest.approx(p, rel=1e-8)
            assert band > 0


def test_order_cap_follows_the_schemes():
    base = ["flow.coupling='one_way'"]
    assert curve.formal_order(load_case(CASE, base)) == 1.0
    assert curve.formal_order(load_case(CASE, [*base, "charge.transport_scheme='tvd'"])) == 2.0
    assert curve.formal_order(load_case(CASE, [*base, "charge.transport_scheme='tvd'",
                                               "flow.convection_scheme='upwind'"])) == 1.0
    assert curve.formal_order(load_case(CASE, [*base, "charge.transport_scheme='tvd'", "flow.inertia=false",
                                               "flow.convection_scheme='upwind'"])) == 2.0
