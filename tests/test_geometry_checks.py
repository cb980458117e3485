"""A geometry that does not describe what the user meant is an error, and breakdown looks at the closest pair.

The checks: the smallest electrode separation of the periodic cell (gap or
spacing to the next pair) governs the breakdown verdict and says which it is;
nested geometry files are followed (cycles refused); a geometry file holding
another section is refused; the peak-field distance must fit the geometry
and the grid; the input hash does not depend on how a path is spelled.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ehdflow.breakdown import check_breakdown
from ehdflow.config.case import load_case
from ehdflow.config.units import KV, MM
from ehdflow.domain.geometry import build_pair_geometry, smallest_separation
from ehdflow.domain.problem import build_problem
from ehdflow.errors import CaseError

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper_pump_ohmic.toml"


def test_spacing_smaller_than_gap_governs_breakdown():
    """At 8 kV the 1.2 mm gap is safe, but a 0.3 mm spacing to the next pair is not."""
    wide = load_case(CASE, ["electric.voltage_kV=8"])
    close = load_case(CASE, ["electric.voltage_kV=8", "geometry.spacing_mm=0.3"])
    v_wide, m_wide, msg_wide = check_breakdown(wide, 8 * KV)
    v_close, m_close, msg_close = check_breakdown(close, 8 * KV)
    assert v_wide == "safe" and "gap 1.2 mm" in msg_wide
    assert smallest_separation(close.geometry) == ("spacing", pytest.approx(0.3 * MM))
    assert "spacing" in msg_close and "0.3 mm" in msg_close
    # the verdict is that of a 0.3 mm gap, not of the 1.2 mm one
    as_gap = load_case(CASE, ["electric.voltage_kV=8", "geometry.gap_mm=0.3"])
    assert m_close == pytest.approx(check_breakdown(as_gap, 8 * KV)[1])
    assert v_close == "fails" and m_close < m_wide


def test_single_pair_has_no_spacing_neighbour():
    one = load_case(CASE, ["geometry.spacing_mm=0.3", "geometry.pairs=1"])
    assert smallest_separation(one.geometry)[0] == "gap"


def test_sandwich_separation_crosses_the_channel():
    c = load_case(CASE, ["geometry.file='../geometries/sandwich.toml'"])
    name, sep = smallest_separation(c.geometry)
    g = c.geometry
    assert name == "gap"
    assert sep == pytest.approx(math.hypot(g.gap_mm, g.channel_height_mm - 2 * g.thickness_mm) * MM)


def test_spacing_must_be_resolved_by_the_grid():
    with pytest.raises(CaseError) as exc:
        build_problem(load_case(CASE, ["geometry.spacing_mm=0.3", "grid.h_min_mm=0.1"]))
    assert exc.value.key == "grid.h_max_mm" and "spacing" in str(exc.value)
    build_problem(load_case(CASE, ["geometry.spacing_mm=0.3"]))  # graded towards the edges, it is resolved


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_nested_geometry_file_is_followed(tmp_path):
    (tmp_path / "geo").mkdir()
    _write(tmp_path / "geo" / "inner.toml", f'[geometry]\nfile = "{ROOT / "geometries" / "paper_pump_gap0.3.toml"}"'
                                           '\nname = "inner"\n')
    _write(tmp_path / "outer.toml", '[geometry]\nfile = "geo/inner.toml"\nname = "outer"\n')
    case_file = _write(tmp_path / "case.toml", '[geometry]\nfile = "outer.toml"\n')
    g = load_case(case_file).geometry
    assert g.gap_mm == 0.3            # from the innermost file
    assert g.name == "outer"          # the nearer file overrides
    assert g.file == "outer.toml"     # the case's own spelling


def test_geometry_file_cycle_is_refused(tmp_path):
    _write(tmp_path / "a.toml", '[geometry]\nfile = "b.toml"\n')
    _write(tmp_path / "b.toml", '[geometry]\nfile = "a.toml"\n')
    case_file = _write(tmp_path / "case.toml", '[geometry]\nfile = "a.toml"\n')
    with pytest.raises(CaseError) as exc:
        load_case(case_file)
    assert "geometry.file" in exc.value.key and "cycle" in str(exc.value)


def test_unknown_section_in_a_geometry_file_is_refused(tmp_path):
    _write(tmp_path / "g.toml", '[geometry]\ngap_mm = 0.3\n\n[grid]\nh_max_mm = 0.05\n')
    case_file = _write(tmp_path / "case.toml", '[geometry]\nfile = "g.toml"\n')
    with pytest.raises(CaseError) as exc:
        load_case(case_file)
    assert "[grid]" in exc.value.key and "unknown section" in str(exc.value)


@pytest.mark.parametrize("distance", [10.0, 1.0, 1e-6, 0.001])
def test_peak_field_distance_must_fit_the_geometry(distance):
    case = load_case(CASE, [f"output.peak_field_distance_mm={distance}"])
    with pytest.raises(CaseError) as exc:
        build_problem(case)
    assert exc.value.key == "output.peak_field_distance_mm"
    assert exc.value.value == pytest.approx(distance)


def test_default_peak_field_distance_is_accepted():
    build_problem(load_case(CASE))


def test_input_hash_ignores_path_spelling(tmp_path, monkeypatch):
    rel = load_case(CASE)
    absolute = load_case(CASE, [f"geometry.file='{(ROOT / 'geometries' / 'paper_pump_gap1.2.toml').resolve()}'"])
    dotted = load_case(CASE, ["geometry.file='../cases/../geometries/./paper_pump_gap1.2.toml'"])
    assert build_pair_geometry(rel.geometry).length == build_pair_geometry(absolute.geometry).length
    assert rel.input_hash() == absolute.input_hash() == dotted.input_hash()
    monkeypatch.chdir(tmp_path)  # where the command runs from does not matter either
    assert load_case(CASE).input_hash() == rel.input_hash()
    changed = load_case(CASE, ["geometry.gap_mm=0.9"])
    assert changed.input_hash() != rel.input_hash()


def test_breakdown_hash_ignores_paths(tmp_path):
    """The breakdown study's input hash follows the contents of its inputs, not their paths."""
    from ehdflow.breakdown import build_model
    from ehdflow.breakdown.study import run_study
    from ehdflow.pump.table import read_pump_curves

    case = load_case(CASE, ["grid.h_min_mm=0.05", "grid.h_max_mm=0.1"])
    text = "voltage_kV,pressure_Pa\n2,5\n4,20\n"
    (tmp_path / "one").mkdir()
    (tmp_path / "two" / "deeper").mkdir(parents=True)
    p1 = tmp_path / "one" / "pump_gap1.2.csv"
    p2 = tmp_path / "two" / "deeper" / "curve_gap1.2.csv"
    p1.write_text(text)
    p2.write_text(text)
    model = build_model()

    def digest(path):  # e.g. reproduce reads its curves from inside its output folder
        return run_study([case], [4 * KV], model, pump_curves=read_pump_curves([path]), levels=(0, 1, 2),
                         extra_config={"data_file": None, "calibration_case": None}).input_hash

    assert digest(p1) == digest(p2)
    p2.write_text("voltage_kV,pressure_Pa\n2,5\n4,21\n")
    assert digest(p2) != digest(p1)


def test_wall_cell_height_grades_y_alone():
    """grid.h_min_y_mm sets the first cell height at the walls and electrode faces and leaves x alone;
    0 (the default) is h_min_mm; above h_max_mm it is refused, naming the key."""
    base = build_problem(load_case(CASE, [])).grid
    same = build_problem(load_case(CASE, ["grid.h_min_y_mm=0.01"])).grid
    fine = build_problem(load_case(CASE, ["grid.h_min_y_mm=0.001"])).grid
    assert same.xf.tolist() == base.xf.tolist() and same.yf.tolist() == base.yf.tolist()
    assert fine.xf.tolist() == base.xf.tolist()
    dy = fine.dy
    thickness = load_case(CASE, []).geometry.thickness_mm * MM
    for y in (0.0, thickness, fine.yf[-1]):                       # walls and the electrodes' top face
        k = int(abs(fine.yf - y).argmin())
        near = [dy[j] for j in (k - 1, k) if 0 <= j < dy.size]
        assert min(near) == pytest.approx(0.001 * MM, rel=0.1)
    assert fine.ny > base.ny and dy.max() <= base.dy.max() * (1 + 1e-12)
    with pytest.raises(CaseError) as exc:
        build_problem(load_case(CASE, ["grid.h_min_y_mm=0.5"]))
    assert exc.value.key == "grid.h_min_y_mm" and "0.5" in str(exc.value)
    with pytest.raises(CaseError) as exc:
        load_case(CASE, ["grid.h_min_y_mm=-1"])
    assert exc.value.key.endswith("h_min_y_mm")
