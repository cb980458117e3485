"""Cells of 2-4 electrode pairs in series (``geometry.pairs_per_cell``) against the one-pair cell.

The N-pair cell is the one-pair grid repeated N times, so a state that repeats
every pair solves its discrete equations exactly: its per-pair outputs
(Δp over the cell / N, the same Q', the current / N) must equal the one-pair
ones to solver tolerance. Checked for one-way Stokes flow and for the two-way
coupled steady state at 1 kV (Re_E ≪ 1, stable) on a coarse grid of the
shipped 1.2 mm pair.
"""

from pathlib import Path

import numpy as np
import pytest

from ehdflow.config.case import load_case
from ehdflow.coupled.pair import CoupledPair
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model
from ehdflow.errors import CaseError
from ehdflow.pump.multipair import compare_pair_cells, compare_points, pair_asymmetry, with_pairs_per_cell
from ehdflow.pump.pair import pair_pump_point

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper_pump_curve.toml"
COARSE = ["grid.h_min_mm=0.05", "grid.h_max_mm=0.4"]
#: per-pair agreement of a steady state: Newton tolerance of the coupled solve (1e-8) and the flow (1e-10)
TOL_STOKES = 1e-9
TOL_COUPLED = 1e-6


def _case(*overrides):
    return load_case(CASE, [*COARSE, *overrides])


@pytest.mark.parametrize("n", [2, 3, 4])
def test_cell_is_the_one_pair_cell_repeated(n):
    one, many = build_problem(_case()), build_problem(_case(f"geometry.pairs_per_cell={n}"))
    assert many.pairs_per_cell == n and one.pairs_per_cell == 1
    assert many.grid.length == pytest.approx(n * one.grid.length, rel=1e-14)
    assert many.pair_length == pytest.approx(one.grid.length, rel=1e-14)
    assert np.allclose(np.diff(many.grid.xf), np.tile(np.diff(one.grid.xf), n), rtol=0, atol=1e-15)
    assert np.array_equal(many.grid.yf, one.grid.yf)
    for name in ("solid", "bottom", "top"):
        a, b = getattr(one.tags, name), getattr(many.tags, name)
        assert np.array_equal(b, np.tile(a, (n, 1)) if a.ndim == 2 else np.tile(a, n)), name
    assert len(many.geometry.electrodes) == 2 * n
    x0 = [e.x0 for e in many.geometry.electrodes]
    assert np.all(np.diff(x0) > 0)                      # emitter, collector, emitter, ... in order


def test_pairs_per_cell_range():
    with pytest.raises(CaseError, match="pairs_per_cell"):
        _case("geometry.pairs_per_cell=5")
    with pytest.raises(CaseError, match="pairs_per_cell"):
        _case("geometry.pairs_per_cell=0")
    with pytest.raises(CaseError, match="pairs_per_cell"):      # more pairs in the cell than in the pump
        build_problem(_case("geometry.pairs=2", "geometry.pairs_per_cell=3"))
    assert with_pairs_per_cell(_case(), 3).geometry.pairs_per_cell == 3


def test_one_way_stokes_two_pair_cell_equals_one_pair():
    case = _case("flow.coupling=one_way", "flow.inertia=false")
    cmp = compare_pair_cells(case, 2000.0, 2)
    assert cmp.steady_both
    assert cmp.one_pair["blocked_pressure_rise_Pa"] > 1.0 and cmp.one_pair["free_flow_rate_m2_s"] > 0
    for key in ("blocked_pressure_rise_Pa", "free_flow_rate_m2_s", "current_A_m", "electric_pressure_rise_Pa",
                "efficiency_matched"):
        assert cmp.differences[key] <= TOL_STOKES, (key, cmp.report())
    assert "largest relative difference" in cmp.report()
    assert cmp.asymmetry["free"] <= 1e-12 and cmp.asymmetry["blocked"] <= 1e-12
    assert "equal" in cmp.verdict


def test_pair_asymmetry_and_verdicts():
    """A field repeating every pair has asymmetry 0; the verdict separates a second steady solution from a
    state that does not repeat every pair."""
    from types import SimpleNamespace

    rng = np.random.default_rng(2)
    u = rng.standard_normal((12, 5))
    assert pair_asymmetry(np.vstack([u, u, u, u[:1]]), 3) == 0.0
    assert pair_asymmetry(np.vstack([u, 1.1 * u]), 2) == pytest.approx(0.1 / 1.1, rel=1e-12)

    def point(dp, field, state="steady_stable"):
        sol = SimpleNamespace(u_faces=field)
        return SimpleNamespace(scalars={"blocked_pressure_rise_Pa": dp, "free_flow_rate_m2_s": 1.0,
                                        "flow_state": state},
                               characteristic=SimpleNamespace(free_flow=sol, blocked_flow=sol))
    tiled = np.vstack([u, u, u[:1]])
    assert "equal" in compare_points(point(1.0, u), point(1.0, tiled), 1e3, 2).verdict
    assert "several solutions" in compare_points(point(1.0, u), point(1.01, tiled), 1e3, 2).verdict
    assert "does not repeat" in compare_points(point(1.0, u), point(1.01, np.vstack([u, -u])), 1e3, 2).verdict
    assert "time-averaged" in compare_points(point(1.0, u, "time_averaged"), point(1.01, tiled), 1e3, 2).verdict


def test_the_check_sees_a_difference():
    """The comparison is not blind: a 2-pair cell at another voltage differs from the 1-pair cell."""
    case = _case("flow.coupling=one_way", "flow.inertia=false")
    model = get_model(case.electric.model)
    a = pair_pump_point(build_problem(case), case, 2000.0, model)
    c2 = with_pairs_per_cell(case, 2)
    b = pair_pump_point(build_problem(c2), c2, 2100.0, model)
    cmp = compare_points(a, b, 2000.0, 2)
    assert cmp.differences["blocked_pressure_rise_Pa"] > 1e-2


def _coupled_states(n, voltage=1000.0):
    case = _case(f"geometry.pairs_per_cell={n}")
    problem = build_problem(case)
    pair = CoupledPair(problem, case, get_model(case.electric.model), solver="superlu", stability=False,
                       average=False)
    return {b: pair.solve_state(b, voltage) for b in ("free", "blocked")}


def test_two_way_steady_two_pair_cell_equals_one_pair():
    one, two = _coupled_states(1), _coupled_states(2)
    q1, q2 = one["free"].flow_rate, two["free"].flow_rate
    dp1, dp2 = one["blocked"].pressure_rise, two["blocked"].pressure_rise
    assert q1 > 0 and dp1 > 0
    assert abs(q2 - q1) <= TOL_COUPLED * abs(q1)
    assert abs(dp2 - dp1) <= TOL_COUPLED * abs(dp1)
    for b in ("free", "blocked"):
        for key in ("emitter_current_A_m", "electric_power_W_m", "coulomb_work_W_m"):
            a, c = one[b].power[key], two[b].power[key]
            assert abs(c - a) <= TOL_COUPLED * abs(a), (b, key, a, c)
        assert two[b].power["energy_identity_residual"] < 1e-6


@pytest.mark.slow
def test_two_way_pump_point_report_two_pairs():
    """The full pump point (free, loads, blocked, stability) at 1 kV: the report of the check (about 40 s)."""
    cmp = compare_pair_cells(_case(), 1000.0, 2)
    assert cmp.steady_both
    assert cmp.max_difference <= TOL_COUPLED, cmp.report()
    assert max(cmp.asymmetry.values()) <= TOL_COUPLED


@pytest.mark.slow
def test_time_averaged_two_pair_state_is_started_off_the_one_pair_periodicity():
    """The coarse-grid blocked state at 2 kV continued on its own has a growing real mode (1.136 s⁻¹); the
    two-pair cell has it and a pair-alternating one (1.134 s⁻¹). Both are excited at the start of its time
    average, so its state need not repeat every pair: measured, its net charge differs from pair to pair by
    2.5 % of its largest value, and its mean Δp per pair lies 7.7e-4 from the one-pair cell's (32.388 against
    32.413 Pa, intervals ±0.024 and ±0.034 Pa). Started from the leading mode alone (before), the two-pair
    state stayed exactly periodic in L and returned the one-pair mean to the last digit."""
    case0 = load_case(CASE, COARSE)
    model = get_model(case0.electric.model)
    out = {}
    for n in (1, 2):
        case = with_pairs_per_cell(case0, n)
        problem = build_problem(case)
        pair = CoupledPair(problem, case, model, solver="superlu")
        st = pair.solve_state("blocked", 2000.0)
        q = pair.system.net_charge(st.x[pair.system.sl_e]).reshape(problem.grid.nx, problem.grid.ny)
        out[n] = st, pair_asymmetry(q, n)
    (one, _), (two, asym) = out[1], out[2]
    assert one.flow_state == two.flow_state == "time_averaged"
    assert asym > 1e-3
    assert abs(two.pressure_rise - one.pressure_rise) <= 2 * (one.average.ci95 + two.average.ci95)
