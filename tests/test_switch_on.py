"""Branch selection: the state a pump switched on at full voltage reaches, against the continued one."""

from pathlib import Path

import numpy as np
import pytest

from ehdflow.config.case import load_case
from ehdflow.coupled.pair import CoupledPair
from ehdflow.coupled.switch_on import switch_on
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper_pump_curve.toml"
COARSE = ["grid.h_min_mm=0.05", "grid.h_max_mm=0.4"]


@pytest.mark.slow
@pytest.mark.parametrize("branch", ["free", "blocked"])
def test_switched_on_pump_settles_on_the_continued_state_at_1_kV(branch):
    """Coarse 1.2 mm pair at 1 kV, from rest (Laplace potential, no charge, no flow) with the voltage
    applied at t = 0: after six viscous times the cell has settled (its end state lies within 1e-3 of the
    scales from the steady state Newton reaches from it; measured 5e-7 free, 1.5e-4 blocked, whose slowest
    mode decays at 0.76 s⁻¹), and that steady state is the one the voltage continuation reached, to 1e-6 of
    the scales (the Newton tolerance is 1e-8 of the residual scales)."""
    case = load_case(CASE, COARSE)
    pair = CoupledPair(build_problem(case), case, get_model(case.electric.model), solver="superlu",
                       stability=False, average=False)
    x, _ = pair.steady(branch, 1000.0)
    sw = switch_on(pair, branch, 1000.0)
    assert sw.steady is not None and sw.distance < 1e-3
    assert sw.matches(x, tol=1e-6), sw.difference(x)
    assert np.all(np.diff(sw.history.times) > 0) and sw.history.times[-1] == pytest.approx(sw.t_end)
    if branch == "blocked":
        assert abs(pair.system.flow_rate(sw.x_end)) < 1e-12      # no net flow at any instant


def test_switch_on_job_writes_its_comparison(tmp_path):
    """``ehdflow switch-on`` at 1 kV, free branch, coarse grid: the CSV row says the pump reaches the continued
    state and gives both flows (equal to 1e-6), the history ends at t_end, the JSON carries the configuration,
    version and input hash, and the figure is written."""
    import csv
    import json

    from ehdflow.cli.main import main

    out = tmp_path / "sw"
    rc = main(["switch-on", str(CASE), "--voltages-kV", "1", "--branches", "free", "--out", str(out), "--quiet",
               *[a for kv in COARSE for a in ("--set", kv)]])
    assert rc == 0
    (row,) = list(csv.DictReader((out / "switch_on.csv").open()))
    assert row["branch"] == "free" and row["settled"] == "True" and row["same_state"] == "True"
    assert float(row["switched_on_steady"]) == pytest.approx(float(row["continued"]), rel=1e-6)
    assert 3.0 < float(row["continued"]) < 10.0                  # mL/min per pair (coarse grid: 5.19)
    hist = list(csv.DictReader((out / "switch_on_history.csv").open()))
    assert float(hist[-1]["time_s"]) == pytest.approx(float(row["t_end_s"]))
    meta = json.loads((out / "switch_on.json").read_text())
    assert meta["input_hash"] and meta["ehdflow_version"] and meta["config"]["voltages_kV"] == [1.0]
    assert (out / "switch_on.png").stat().st_size > 10_000


def test_switch_on_job_rejects_a_bad_voltage(tmp_path):
    from ehdflow.errors import CaseError
    from ehdflow.jobs.switch_on import switch_on_study

    with pytest.raises(CaseError, match="voltages-kV"):
        switch_on_study(CASE, [-1.0], tmp_path)


def test_switch_on_job_refuses_a_voltage_beyond_breakdown(tmp_path):
    """The 1.2 mm gap breaks down near 11.3 kV by the paper's law: 30 kV is refused before any solve."""
    from ehdflow.errors import CaseError
    from ehdflow.jobs.switch_on import switch_on_study

    with pytest.raises(CaseError, match="breakdown"):
        switch_on_study(CASE, [30.0], tmp_path)


def test_a_failed_voltage_keeps_the_finished_ones(tmp_path, monkeypatch):
    """A switch-on run that does not converge at the second voltage leaves a row naming the error; the first
    voltage's row and history are written and kept."""
    import csv

    import ehdflow.coupled.switch_on as so
    from ehdflow.errors import ConvergenceError
    from ehdflow.jobs.switch_on import switch_on_study

    real = so.switch_on

    def flaky(pair, branch, voltage, **kw):
        if voltage > 1500.0:
            raise ConvergenceError("BDF2 at t = 0.1 s, 2 kV: 40 step attempts rejected", [1.0], 1e-8)
        return real(pair, branch, voltage, **kw)

    monkeypatch.setattr(so, "switch_on", flaky)
    switch_on_study(CASE, [1.0, 2.0], tmp_path, branches=("free",),
                    overrides=[*COARSE, "pump.voltage_max_kV=2"])
    rows = list(csv.DictReader((tmp_path / "switch_on.csv").open()))
    assert [r["voltage_kV"] for r in rows] == ["1", "2"]
    assert rows[0]["same_state"] == "True" and not rows[0]["error"]
    assert "40 step attempts rejected" in rows[1]["error"] and rows[1]["settled"] == "False"
    hist = list(csv.DictReader((tmp_path / "switch_on_history.csv").open()))
    assert hist and {h["voltage_kV"] for h in hist} == {"1"}
