"""``ehdflow ring optimise`` and ``ring frequency-sweep`` (rom.optimise).

The optimiser is tested on analytic objectives whose optimum is known (inside the box, on its edge, with a
fixed variable); on the shipped robot its optimum over duty and frequency is checked by a direct sweep about
it. The search box honours the drive circuit's limits and a pump curve's breakdown margin.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ehdflow.cli.main import main
from ehdflow.errors import CaseError
from rom.optimise import (
    PowerCurve,
    design_bounds,
    design_objective,
    evaluate_design,
    load_power_curve,
    margin_voltage_limit,
    maximise,
    natural_frequency,
    neighbourhood_check,
)
from rom.params import load_params

BOX = [(0.2, 1.6), (0.05, 0.95), (1.0, 20.0), (2.0, 5.2)]


@pytest.fixture(scope="module")
def robot():
    return load_params()


def test_finds_an_interior_optimum():
    best = np.array([0.73, 0.41, 12.5, 4.1])
    scale = np.array([1.0, 1.0, 100.0, 4.0])

    def f(x):
        return 3.0 - float(np.sum((x - best) ** 2 / scale))

    opt = maximise(f, BOX, seed=3, popsize=6, generations=12)
    assert opt.value == pytest.approx(3.0, abs=1e-5)
    assert np.allclose(opt.x, best, atol=np.sqrt(scale) * 3e-3), opt.x
    again = maximise(f, BOX, seed=3, popsize=6, generations=12)
    assert np.array_equal(opt.x, again.x)   # seeded: reproducible


def test_finds_an_optimum_on_the_edge_and_keeps_a_fixed_variable():
    """Speed-like: rising in duty and voltage (best at their upper bounds), a resonance peak in frequency at
    3.9 Hz; the fill fixed at 0.4 mL."""
    def f(x):
        return x[1] * x[3] + 2.0 * math.exp(-((x[2] - 3.9) / 1.5) ** 2) - 0.1 * (x[0] - 0.4) ** 2

    box = [(0.4, 0.4), *BOX[1:]]
    opt = maximise(f, box, seed=1, popsize=6, generations=15)
    assert opt.x[0] == 0.4
    assert opt.x[1] == pytest.approx(0.95, abs=1e-3) and opt.x[3] == pytest.approx(5.2, abs=1e-3)
    assert opt.x[2] == pytest.approx(3.9, abs=0.02)
    assert opt.value == pytest.approx(0.95 * 5.2 + 2.0, abs=1e-3)


def test_neighbourhood_check_finds_a_better_point():
    def f(x):
        return -float((x[0] - 0.5) ** 2)

    bad = neighbourhood_check(f, [0.2], [(0.0, 1.0)], f(np.array([0.2])), [0.1], 1e-6)
    assert not bad["ok"] and bad["best_grid_x"] == [pytest.approx(0.3)]
    good = neighbourhood_check(f, [0.5], [(0.0, 1.0)], 0.0, [0.1], 1e-6)
    assert good["ok"] and good["grid_points"] == 3


def test_natural_frequency_of_the_shipped_robot(robot):
    from rom.dynamics import RingModel

    assert natural_frequency(RingModel.from_params(robot)) == pytest.approx(3.91, abs=0.01)


def test_bounds_follow_the_circuit_limits(robot):
    box, why = design_bounds(robot)
    assert box[2] == (1.0, 20.0) and box[3] == (2.0, 5.2)
    assert "max_frequency_Hz" in why["frequency_Hz"] and "max_frequency_voltage_kV" in why["voltage_kV"]
    with pytest.raises(CaseError) as e:
        design_bounds(robot, {"frequency_Hz": (1.0, 25.0)})
    assert e.value.key == "--frequency-Hz" and "20" in e.value.allowed
    with pytest.raises(CaseError) as e:
        design_bounds(robot, {"voltage_kV": (2.0, 6.0)})
    assert e.value.key == "--voltage-kV" and "5.2" in e.value.allowed
    with pytest.raises(CaseError) as e:
        design_bounds(robot, {"volume_mL": (0.2, 5.0)})
    assert e.value.key == "--volume-mL"
    with pytest.raises(CaseError):
        design_bounds(robot, {"speed": (0, 1)})


def test_breakdown_margin_cuts_the_voltage(robot, tmp_path):
    csv = tmp_path / "pump_curve.csv"
    csv.write_text("voltage_kV,pressure_Pa,current_per_pair_uA,breakdown_margin\n1,1,0.1,3.0\n3,10,0.5,2.0\n"
                   "5,30,1.0,1.0\n")
    pc = load_power_curve(csv, robot_pairs=19)
    assert pc.current_at(3e3) == pytest.approx(0.5e-6 * 19)
    assert margin_voltage_limit(pc, 1.5) == pytest.approx(4e3)
    box, why = design_bounds(robot, power_curve=pc, min_margin=1.5)
    assert box[3][1] == pytest.approx(4.0) and "breakdown margin" in why["voltage_kV"]
    assert pc.power(3e3, 0.5) == pytest.approx(3e3 * 0.5e-6 * 19 * 0.5)


def test_speed_per_watt(robot):
    pc = PowerCurve((0.0, 10e3), (0.0, 10e-6), (), "test", "current_uA as given")
    x = (0.4, 0.7, 5.0, 4.5)
    d = evaluate_design(robot, x, 4.0, "speed_per_watt", pc)
    assert d["power_W"] == pytest.approx(4.5e3 * 4.5e-6 * 0.7)
    assert d["objective"] == pytest.approx(d["mean_angular_velocity_rad_s"] / d["power_W"])
    with pytest.raises(CaseError, match="--power-curve"):
        design_objective(robot, goal="speed_per_watt")


def test_robot_optimum_is_confirmed_by_a_direct_sweep(robot):
    """Duty and frequency at 0.4 mL, 4.5 kV (4 s runs): no point of a 5 x 5 grid about the optimum (cut to the
    box: at least 3 x 3 distinct points) beats it by more than 0.5 %."""
    box = [(0.4, 0.4), (0.3, 0.95), (1.0, 20.0), (4.5, 4.5)]
    objective = design_objective(robot, duration=4.0)
    opt = maximise(objective, box, seed=2, popsize=5, generations=6, polish_evaluations=20)
    check = neighbourhood_check(objective, opt.x, box, opt.value, [0.0, 0.05, 1.0, 0.0], 0.005 * opt.value,
                                points=5)
    assert check["ok"], check
    axes = check["axes"]
    assert len(axes[1]) >= 3 and len(axes[2]) >= 3 and check["grid_points"] == len(axes[1]) * len(axes[2])
    assert opt.x[1] == pytest.approx(0.95, abs=0.01)   # the speed rises with the duty (no peak in this model)


def test_cli_optimise_and_alias(tmp_path):
    out = tmp_path / "opt"
    args = ["--volume-mL", "0.4", "0.4", "--voltage-kV", "4.5", "4.5", "--frequency-Hz", "5", "5",
            "--duty", "0.5", "0.9", "--duration-s", "3", "--popsize", "3", "--generations", "2", "--quiet"]
    assert main(["ring", "optimise", *args, "--out", str(out)]) == 0
    d = json.loads((out / "optimise.json").read_text())
    assert {"ehdflow_version", "input_hash", "config"} <= set(d)
    s = d["summary"]
    assert s["optimum"]["volume_mL"] == 0.4 and 0.5 <= s["optimum"]["duty"] <= 0.9
    assert s["neighbourhood_check"]["ok"]
    assert (out / "optimise.csv").read_text().startswith("volume_mL,duty,frequency_Hz,voltage_kV,objective")
    assert main(["ring", "optimize", *args, "--out", str(tmp_path / "opt2")]) == 0
    assert json.loads((tmp_path / "opt2" / "optimise.json").read_text())["summary"]["optimum"] == s["optimum"]
    assert main(["ring", "optimise", "--frequency-Hz", "1", "30", "--out", str(tmp_path / "bad")]) == 2


def test_cli_frequency_sweep(tmp_path):
    out = tmp_path / "fs"
    assert main(["ring", "frequency-sweep", "--frequencies-Hz", "2", "4", "6", "--duration-s", "3",
                 "--out", str(out), "--quiet"]) == 0
    d = json.loads((out / "frequency_sweep.json").read_text())["summary"]
    assert d["natural_frequency_Hz"] == pytest.approx(3.91, abs=0.01)
    assert [p["frequency_Hz"] for p in d["points"]] == [2.0, 4.0, 6.0]
    assert (out / "frequency_sweep.csv").read_text().startswith("frequency_Hz,angular_velocity_rad_s,regime")
    assert main(["ring", "frequency-sweep", "--frequencies-Hz", "0", "--out", str(tmp_path / "b")]) == 2


def test_cli_dynamic_fill_sweep(tmp_path):
    """Mean speed against the fill: the slug's natural frequency falls as the slug lengthens (3.91 Hz at the
    shipped 0.4 mL); an overfull ring is an input error naming the option."""
    out = tmp_path / "dfs"
    assert main(["ring", "dynamic-fill-sweep", "--volumes-mL", "0.4", "1.2", "3", "--duration-s", "2",
                 "--out", str(out), "--quiet"]) == 0
    d = json.loads((out / "dynamic_fill_sweep.json").read_text())["summary"]
    fn = [p["natural_frequency_Hz"] for p in d["points"]]
    assert fn[0] == pytest.approx(3.91, abs=0.01) and fn[0] > fn[1] > fn[2]
    assert [p["volume_mL"] for p in d["points"]] == [0.4, 0.8, 1.2]
    assert (out / "dynamic_fill_sweep.csv").read_text().startswith("volume_mL,angular_velocity_rad_s,regime")
    assert main(["ring", "dynamic-fill-sweep", "--volumes-mL", "0.4", "3", "2", "--out", str(tmp_path / "b")]) == 2


@pytest.mark.slow
def test_shipped_robot_optimum_over_all_four_variables(robot, tmp_path):
    """`ehdflow ring optimise` on the shipped robot (10 s runs): its own direct sweep about the optimum finds
    nothing better, and duty and voltage sit at their upper bounds (the mean speed rises with both)."""
    from rom.optimise import optimise_design

    s = optimise_design(robot, tmp_path)
    assert s["neighbourhood_check"]["ok"]
    assert s["at_bound"]["duty"] == "upper" and s["at_bound"]["voltage_kV"] == "upper"
    assert s["optimum"]["voltage_kV"] <= 5.2 and s["optimum"]["frequency_Hz"] <= 20.0
