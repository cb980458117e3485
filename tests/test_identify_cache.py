"""``ring identify``'s per-sample cache knows the content of the pump files, not only their paths.

A robot driven by an ehdflow pump curve (``pump.source = "table"``) names the
file by its path; a curve rewritten at the same path must be recomputed (and
only the samples that read it), an unchanged one must come from the cache.
The claims are the static fill comparison only (no simulation), so each
sample costs milliseconds; the analytic screens report the over-the-top
ratio, which is proportional to the pump pressure: doubling every pressure of
the file must double it exactly (to the CSV's 10 digits) in the recomputed samples.
"""

import copy
import csv
import dataclasses
import io
import json

import pytest

from ehdflow.errors import CaseError
from rom.identify import draw, identify_worker, run_identify, spec_from_dict, tasks_for
from rom.params import PAPER_ROBOT
from tests.test_rom_pump_coupling import write_pump_curve

VOLTS = (1.0, 2.0, 4.0, 6.0)   # kV: covers the screens' 4.5 kV and the fill claim's 5 kV
SAMPLES = 4                    # a Latin hypercube: two samples on each pump file
CSV_RTOL = 2e-9                # samples.csv holds 10 significant digits: a ratio of two cells to 2 parts in 1e9


def table_spec(tmp_path):
    """The shipped robot on one of two pump-curve files (an unknown with two choices), k1 sampled."""
    a = write_pump_curve(tmp_path / "pump_a", pairs=10, volts=VOLTS)
    b = write_pump_curve(tmp_path / "pump_b", pairs=10, volts=VOLTS, dp_scale=1.5)
    raw = {"identify": {"robot": str(PAPER_ROBOT), "samples": SAMPLES, "seed": 5, "duration_s": 1.0},
           "claims": {"check_peak": False, "check_sway": False, "check_steady": False, "check_response": False,
                      "check_continuous": False, "check_fill": True},
           "unknowns": {"pump.table": {"choices": [str(a), str(b)]},
                        "ring.rolling_resistance_coefficient": {"range": [1e-3, 4e-3], "log": True}}}
    spec = spec_from_dict(raw, base_dir=".", source="test")
    robot = copy.deepcopy(spec.robot_raw)
    pump = robot.setdefault("pump", {})
    for k in ("pressure_coefficients_Pa", "flow_coefficients_mL_min", "flow_coefficients_unit", "curve_pairs"):
        pump.pop(k, None)
    pump.update(source="table", table=str(a))
    return dataclasses.replace(spec, robot_raw=robot), a, b


def rows(out):
    return {int(r["sample"]): r for r in csv.DictReader(io.StringIO((out / "samples.csv").read_text()))}


def test_a_rewritten_pump_file_recomputes_exactly_its_samples(tmp_path):
    spec, a, b = table_spec(tmp_path)
    out = tmp_path / "out"
    first = run_identify(spec, out, workers=0, progress=False)
    assert (first["computed"], first["cached"], first["failed"]) == (SAMPLES, 0, 0)
    assert first["valid_samples"] == SAMPLES
    before = rows(out)
    on_a = {i for i, r in before.items() if r["pump.table"] == str(a)}
    assert len(on_a) == SAMPLES // 2 and {before[i]["pump.table"] for i in set(before) - on_a} == {str(b)}

    # unchanged files: every sample from the cache, the same numbers
    again = run_identify(spec, out, workers=0, progress=False)
    assert (again["computed"], again["cached"]) == (0, SAMPLES)
    assert rows(out) == before

    # pump_a rewritten in place with every pressure doubled: its samples recomputed, pump_b's cached
    write_pump_curve(tmp_path / "pump_a", pairs=10, volts=VOLTS, dp_scale=2.0)
    third = run_identify(spec, out, workers=0, progress=False)
    assert (third["computed"], third["cached"], third["failed"]) == (SAMPLES // 2, SAMPLES // 2, 0)
    after = rows(out)
    for i in before:
        ratio = float(after[i]["screen_over_the_top_ratio"]) / float(before[i]["screen_over_the_top_ratio"])
        assert ratio == pytest.approx(2.0 if i in on_a else 1.0, rel=CSV_RTOL)

    # and that state is cached in turn
    assert run_identify(spec, out, workers=0, progress=False)["cached"] == SAMPLES


def test_a_file_appearing_beside_the_curve_changes_the_key(tmp_path):
    """A pump_response.json written beside the curve is read by the next load: the keys of its samples change."""
    spec, a, b = table_spec(tmp_path)
    values = draw(spec)
    keys = [t.key for t in tasks_for(spec, values)]
    assert keys == [t.key for t in tasks_for(spec, values)]       # deterministic
    (a.parent / "pump_response.json").write_text(json.dumps({"voltages": [
        {"voltage_kV": 2.0, "tau_on_s": 0.01, "delay_on_s": 0.0, "tau_off_s": 0.01, "delay_off_s": 0.0}]}))
    now = [t.key for t in tasks_for(spec, values)]
    changed = {v["pump.table"] for v, k0, k1 in zip(values, keys, now) if k0 != k1}
    assert changed == {str(a)}


def test_a_polynomial_pump_reads_no_file(tmp_path):
    """The shipped robot (eqs. 8-9): no pump file in its tasks."""
    spec, _, _ = table_spec(tmp_path)
    poly = spec_from_dict({"identify": {"robot": str(PAPER_ROBOT), "samples": 2}}, base_dir=".")
    assert all(t.payload["pump_files"] == {} for t in tasks_for(poly, draw(poly)))


def test_a_file_changed_during_the_run_fails_the_sample(tmp_path):
    """The worker checks the content it was keyed by: a curve rewritten between keying and running fails."""
    spec, a, _ = table_spec(tmp_path)
    values = draw(spec)
    task = next(t for t, v in zip(tasks_for(spec, values), values) if v["pump.table"] == str(a))
    assert identify_worker(task.payload, str(tmp_path))["valid"]
    write_pump_curve(tmp_path / "pump_a", pairs=10, volts=VOLTS, dp_scale=3.0)
    with pytest.raises(CaseError) as exc:
        identify_worker(task.payload, str(tmp_path))
    assert str(a) in str(exc.value)
