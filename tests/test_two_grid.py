"""The two-grid coupling (``flow.coupling = "two_grid"``, ``coupled.two_grid``): the charge on its own grid,
the flow on the base grid, alternated to a fixed point of the velocity.

On one grid (no charge-grid keys: the transfers are identities) its states are the monolithic Newton
solve's; a refined charge grid conserves the net Coulomb force through the restriction (tested in
``test_grid_transfer``) and moves Δp₀ and Q₀ the way the frozen-flow study measured."""

from __future__ import annotations

import pytest

from ehdflow.config.case import load_case
from ehdflow.config.files import shipped
from ehdflow.errors import CaseError

COARSE = ["grid.h_min_mm=0.03", "grid.h_max_mm=0.2", "flow.load_points=2", "pump.characteristic_points=3"]


def _case(extra=()):
    return load_case(shipped("cases/paper_pump_curve.toml"), COARSE + list(extra))


def test_charge_refine_needs_the_two_grid_coupling():
    from ehdflow.domain.problem import build_problem

    with pytest.raises(CaseError) as err:
        build_problem(_case(["grid.charge_refine=1"]))
    assert "grid.charge_refine" in str(err.value) and "two_grid" in str(err.value)


def test_two_grid_coupling_refuses_unknown_branches():
    from ehdflow.coupled.two_grid import two_grid_coupling

    with pytest.raises(ValueError, match="subset of"):
        two_grid_coupling(None, _case(), 1e3, None, branches=("blocked", "loaded"))
    with pytest.raises(ValueError, match="non-empty"):
        two_grid_coupling(None, _case(), 1e3, None, branches=())


@pytest.mark.slow
def test_two_grid_coupling_on_one_grid_is_the_monolithic_solve():
    """Coarse 1.2 mm pump (101 × 19), 1 kV: the two-grid fixed point on identical grids gives the coupled
    Newton solve's blocked Δp₀ and free Q₀ to 1e-4 (coupling_tol 1e-7)."""
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.coupled.two_grid import two_grid_coupling, two_grid_problems
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model

    case = _case(["flow.coupling=two_grid", "flow.coupling_tol=1e-7", "flow.max_coupling=80"])
    model = get_model(case.electric.model)
    problems = two_grid_problems(case)
    assert problems.flow.grid.shape == problems.charge.grid.shape
    solve = two_grid_coupling(problems, case, 1000.0, model)
    mono_case = _case()
    pair = CoupledPair(build_problem(mono_case), mono_case, model, stability=False, average=False)
    blocked = pair.solve_state("blocked", 1000.0)
    free = pair.solve_state("free", 1000.0)
    assert solve.characteristic.blocked_pressure_rise == pytest.approx(blocked.pressure_rise, rel=1e-4)
    assert solve.characteristic.free_flow_rate == pytest.approx(free.flow_rate, rel=1e-4)
    # and the two-way states differ from the one-way start by far more than that (the test can fail)
    assert abs(solve.one_way[0] / blocked.pressure_rise - 1) > 0.1


def test_restricted_coulomb_force_of_a_real_charge_keeps_the_net_force():
    """The 1 kV injected charge on the charge grid (coarse pump, charge_refine = 1: 202 × 38) restricted to the
    flow grid (101 × 19): the net x force on the free faces (what the flow feels; the force the charge grid's
    free faces near an electrode's side put on a coarse wall face moves to its fluid neighbour) is the charge
    grid's to round-off, and the restricted field is not the flow grid's own Coulomb force."""
    import numpy as np

    from ehdflow.coupled.forces import face_coulomb_force
    from ehdflow.coupled.grid_transfer import free_faces
    from ehdflow.coupled.two_grid import restricted_force, two_grid_problems
    from ehdflow.electric.registry import get_model

    case = _case(["flow.coupling=two_grid", "grid.charge_refine=1"])
    problems = two_grid_problems(case)
    fg, cg = problems.flow.grid, problems.charge.grid
    assert cg.shape == (2 * fg.nx, 2 * fg.ny)
    model = get_model(case.electric.model)
    electric = model.solve(problems.charge, case, 1000.0)
    fx, _ = restricted_force(problems, electric)

    def free_net(grid, fluid, force):
        n = grid.nx
        free = free_faces(fluid)[0][:n]
        volumes = np.asarray(grid.dxf)[:n, None] * np.diff(grid.yf)[None, :]
        return float(np.sum(np.where(free, force[:n], 0.0) * volumes))

    fine, _ = face_coulomb_force(cg, electric.phi, electric.charge)
    expected = free_net(cg, problems.charge.tags.fluid, fine)
    assert free_net(fg, problems.flow.tags.fluid, fx) == pytest.approx(expected, rel=1e-12)
    coarse = model.solve(problems.flow, case, 1000.0)
    own, _ = face_coulomb_force(fg, coarse.phi, coarse.charge)
    assert np.max(np.abs(own - fx)) > 1e-3 * np.max(np.abs(own))


@pytest.mark.slow
def test_run_with_two_grids_writes_the_flow_on_its_own_grid(tmp_path):
    """``ehdflow run`` of the coarse pump at 1 kV with flow.coupling = two_grid and charge_refine = 1: the
    charge fields on the 202 × 38 charge grid, the flow fields on the 101 × 19 flow grid in flow_fields.vtu,
    and the summary's Δp₀ positive and below the one-grid value (the finer charge grid lowers it)."""
    import json

    import meshio

    from ehdflow.cli import main

    out = tmp_path / "run"
    sets = COARSE + ["flow.enabled=true", "flow.coupling=two_grid", "grid.charge_refine=1", "output.write_fields=true",
                     "electric.voltage_kV=1", "electric.model=unipolar_injection"]
    args = ["run", str(shipped("cases/paper_pump_curve.toml")), "--out", str(out), "--quiet"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    charge = meshio.read(out / "fields.vtu")
    flow = meshio.read(out / "flow_fields.vtu")
    assert len(charge.cells[0].data) == 202 * 38 and len(flow.cells[0].data) == 101 * 19
    assert "u_free_m_s" in flow.cell_data and "u_free_m_s" not in charge.cell_data
    dp0 = json.loads((out / "summary.json").read_text())["pump"]["blocked_pressure_rise_Pa"]
    assert 0.0 < dp0 < 6.767  # the one-grid coarse value (docs/coupled.md)


@pytest.mark.slow
def test_two_grid_pump_points_continue_in_voltage():
    """Two pump points of the coarse pump with the charge refined once (1 → 1.5 kV): the second starts from the
    first's flows and charges (no one-way start: its two-way change is not defined), both states converge, Δp₀
    and Q₀ grow with the voltage, and the point cache stores the state as a plain charge state."""
    import math

    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model
    from ehdflow.pump.pair import pair_pump_point, stored_state

    case = _case(["flow.coupling=two_grid", "grid.charge_refine=1", "flow.coupling_tol=1e-4", "flow.max_coupling=80"])
    problem, model = build_problem(case), get_model(case.electric.model)
    first = pair_pump_point(problem, case, 1000.0, model)
    second = pair_pump_point(problem, case, 1500.0, model, state=first.state)
    assert first.flow_problem.grid.shape == (101, 19) and problem.grid.shape == (202, 38)
    assert not math.isnan(first.scalars["two_way_change_dp0"])
    assert math.isnan(second.scalars["two_way_change_dp0"])
    for key in ("blocked_pressure_rise_Pa", "free_flow_rate_m2_s"):
        assert second.scalars[key] > 1.5 * first.scalars[key] > 0
    assert max(second.coupling_history[-1], first.coupling_history[-1]) <= 1e-4
    assert set(stored_state(second.state)) == {"plain"}


def test_the_charge_grids_x_growth_refines_x_only_and_leaves_the_flow_grid_alone():
    from ehdflow.coupled.two_grid import two_grid_problems
    from ehdflow.domain.problem import build_problem

    base = build_problem(_case()).grid
    finer = build_problem(_case(["grid.charge_growth_x=1.05"])).grid
    assert finer.nx > base.nx and finer.ny == base.ny
    assert abs(finer.xf[-1] - base.xf[-1]) < 1e-15 and (finer.yf == base.yf).all()
    pr = two_grid_problems(_case(["flow.coupling=two_grid", "grid.charge_growth_x=1.05"]))
    assert pr.charge.grid.nx == finer.nx and pr.flow.grid.shape == base.shape


def test_an_x_growth_below_one_is_refused_by_name(tmp_path):
    from ehdflow.cli.main import main
    from ehdflow.domain.problem import build_problem

    msg = r"grid\.charge_growth_x = 0\.5 is invalid: allowed 0 \(grid\.growth\) or 1\.0 to 2\.0"
    with pytest.raises(CaseError, match=msg):
        build_problem(_case(["grid.charge_growth_x=0.5"]))
    out = tmp_path / "run"
    assert main(["run", str(shipped("cases/paper_pump_ohmic.toml")), "--out", str(out), "--quiet",
                 "--set", "grid.charge_growth_x=0.5"]) == 2
    assert not (out / "summary.json").exists()
