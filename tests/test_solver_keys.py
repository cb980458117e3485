"""A ``[solver]`` key that a charge model does not use is refused with an error naming it, not silently ignored."""

import pytest

from ehdflow.config.case import load_case
from ehdflow.electric.registry import get_model
from ehdflow.errors import CaseError

CASE = "cases/paper_pump_injection.toml"
COARSE = ["electric.voltage_kV=2", "grid.h_min_mm=0.05", "grid.h_max_mm=0.2"]


@pytest.mark.parametrize("model", ["unipolar_injection", "bipolar_conduction", "injection_conduction"])
def test_space_charge_refuses_the_linear_solver_keys_it_would_ignore(model):
    case = load_case(CASE, [f"electric.model='{model}'", "solver.max_iterations=5", "solver.tol=1e-8"] + COARSE)
    with pytest.raises(CaseError) as exc:
        get_model(model).solve(None, case, 2e3)   # refused before the system is built
    assert exc.value.key == "solver.tol" and exc.value.value == 1e-8
    msg = str(exc.value)
    assert msg.startswith(f"solver.tol = 1e-08 is invalid: allowed the default 1e-10 with electric.model = '{model}'")
    assert "solver.tol, solver.max_iterations are not used by the space-charge models" in msg


def test_run_with_an_unused_solver_key_exits_2_naming_it(tmp_path, capsys):
    from ehdflow.cli.main import main

    out = tmp_path / "o"
    assert main(["run", CASE, "--out", str(out), "--quiet", "--set", "solver.max_iterations=5"]
                + [a for ov in COARSE for a in ("--set", ov)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("ehdflow: error: solver.max_iterations = 5 is invalid: allowed the default 200 with "
                              "electric.model = 'unipolar_injection'")
    assert not (out / "summary.json").exists()


def test_default_solver_keys_pass_the_check():
    from ehdflow.electric.space_charge import check_solver_keys

    assert check_solver_keys(load_case(CASE, COARSE), "unipolar_injection") is None
    assert check_solver_keys(load_case(CASE, ["solver.nonlinear_tol=1e-9", "solver.max_nonlinear=30"] + COARSE),
                             "unipolar_injection") is None
