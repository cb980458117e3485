"""The quick reproduction: a smoke test of the whole chain whose report says it is one, and whose check of the
two-way coupled model passes only on the stored values; its table has a finite ehdflow value for every paper
number."""

import json
import math

import pytest

from ehdflow.cli.main import main
from ehdflow.jobs import reproduce as R

EXPECTED = ["eq. 8 pressure coefficient a", "eq. 8 pressure coefficient b", "eq. 9 flow coefficient a",
            "eq. 9 flow coefficient b", "C_p", "C_q", "Fig. 6: 0.3 mm", "Fig. 6: 0.6 mm", "Fig. 6: 0.9 mm",
            "Fig. 6: 1.2 mm", "gap chosen for 10 kV", "Fig. 7", "Fig. 9a", "Fig. 9c: steady",
            "Fig. 9c: response", "Fig. 9b"]


def _point(**change):
    p = {"voltage_kV": 1.0, "flow_state": "steady_stable", "efficiency": 0.021, "energy_identity_residual": 7e-12,
         **R.QUICK_COUPLED_REFERENCE}
    p.update(change)
    return p


def test_the_coupled_check_passes_on_the_stored_values():
    c = R.coupled_check_result(_point())
    assert c["passed"] and all(c["checks"].values()) and c["relative_difference"]["pressure_per_pair_Pa"] == 0.0
    assert c["case"] == R.QUICK_COUPLED_CASE and c["overrides"] == R.QUICK_COUPLED


@pytest.mark.parametrize("change, failed", [
    ({"pressure_per_pair_Pa": R.QUICK_COUPLED_REFERENCE["pressure_per_pair_Pa"] * 1.01}, "values_within_tolerance"),
    ({"flow_rate_per_pair_mL_min": R.QUICK_COUPLED_REFERENCE["flow_rate_per_pair_mL_min"] * 0.99},
     "values_within_tolerance"),
    ({"flow_state": "time_averaged"}, "steady_stable"),
    ({"efficiency": 1.3}, "efficiency_in_0_1"),
    ({"energy_identity_residual": 1e-3}, "energy_identity_closes")])
def test_the_coupled_check_fails_on_anything_else(change, failed):
    c = R.coupled_check_result(_point(**change))
    assert not c["passed"] and [k for k, ok in c["checks"].items() if not ok] == [failed]


def test_a_quick_report_says_it_is_a_smoke_test_and_leads_with_its_check():
    check = R.coupled_check_result(_point())
    meta = {"version": "x", "mode": "quick", "wall_time_s": 100.0}
    md = R._markdown([], [], meta, quick_check=check)
    head = md.split("| quantity | paper |")[0]
    assert "(quick smoke run)" in md.splitlines()[0] and R.QUICK_NOTICE in head
    assert "## Quick check of the two-way coupled model: passed" in head
    failed = R._markdown([], [], meta, quick_check=R.coupled_check_result(_point(flow_state="x")))
    assert "## Quick check of the two-way coupled model: FAILED" in failed
    full = R._markdown([], [], {**meta, "mode": "full"})
    assert "quick" not in full.lower() and R.QUICK_NOTICE not in full


def test_the_stored_reference_is_the_coarse_grid_switch_on_value_of_the_docs():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "coupled.md").read_text(encoding="utf-8")
    ref = R.QUICK_COUPLED_REFERENCE
    assert f"| coarse | 1 | free | {ref['flow_rate_per_pair_mL_min']:.4f} mL/min" in text
    assert f"| coarse | 1 | blocked | {ref['pressure_per_pair_Pa']:.4f} Pa" in text
    assert "grid.h_min_mm=0.05" in R.QUICK_COUPLED and "grid.h_max_mm=0.4" in R.QUICK_COUPLED


@pytest.mark.slow  # one-way curves of four gaps, one two-way point, the ring and 2 identify samples: 2-3 minutes
def test_quick_reproduction(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--workers", "0"]) == 0
    s = json.loads((tmp_path / "report.json").read_text())
    names = [r["quantity"] for r in s["rows"]]
    for key in EXPECTED:
        hits = [r for r in s["rows"] if r["quantity"].startswith(key)]
        assert hits, (key, names)
        for r in hits:
            assert isinstance(r["ehdflow"], (int, float)) and math.isfinite(r["ehdflow"]), r
    assert s["recommendation"]["gap_mm"] == 1.2
    assert s["mode"] == "quick" and s["quick"]["coupled_check"]["passed"], s["quick"]
    assert set(s["stage_wall_time_s"]) >= {"pump_curves", "quick_coupled_check", "breakdown", "ring", "claims"}
    md = (tmp_path / "report.md").read_text()
    assert "| quantity | paper | ehdflow | difference | unit | comment |" in md
    assert md.startswith("# ehdflow reproduction of the seed paper (quick smoke run)")
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 5
