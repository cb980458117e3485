"""Grid geometry: centres, distances, periodic wrap, grading, nested refinement."""

from pathlib import Path

import numpy as np
import pytest

from ehdflow.errors import CaseError
from ehdflow.numerics.grid import StructuredGrid, graded_faces


def test_uniform_geometry_and_wall_distances():
    g = StructuredGrid.uniform(4, 3, length=2.0, height=3.0)
    assert np.allclose(g.xc, [0.25, 0.75, 1.25, 1.75])
    assert np.allclose(g.dxf, [0.25, 0.5, 0.5, 0.5, 0.25])
    assert np.allclose(g.dyf, [0.5, 1.0, 1.0, 0.5])
    assert g.cell_area.sum() == pytest.approx(6.0, rel=1e-14)


def test_periodic_wrap_distance_on_nonuniform_grid():
    g = StructuredGrid(np.array([0.0, 0.1, 0.5, 1.0]), np.array([0.0, 1.0]), periodic_x=True)
    wrap = (0.05 - 0.0) + (1.0 - 0.75)
    assert g.dxf[0] == pytest.approx(wrap) and g.dxf[-1] == pytest.approx(wrap)


def test_graded_faces_hit_breakpoints_and_respect_growth():
    bp = [0.0, 2e-3, 3.2e-3, 5.2e-3, 9.2e-3]
    f = graded_faces(bp, [2e-3, 3.2e-3], 10e-6, 200e-6, growth=1.15)
    for b in bp:
        assert np.min(np.abs(f - b)) < 1e-15
    h = np.diff(f)
    assert h.min() >= 0.9 * 10e-6 and h.max() <= 200e-6 * 1.01
    assert np.max(h[1:] / h[:-1]) < 1.2 and np.min(h[1:] / h[:-1]) > 1 / 1.2


def test_refined_is_nested():
    g = StructuredGrid(np.array([0.0, 0.3, 1.0]), np.array([0.0, 0.2, 0.5]))
    r = g.refined(2)
    assert r.shape == (4, 4)
    assert np.all(np.isin(g.xf, r.xf)) and np.allclose(r.dx, [0.15, 0.15, 0.35, 0.35])


def test_bad_faces_rejected():
    with pytest.raises(ValueError, match="grid faces xf .*strictly increasing") as exc:
        StructuredGrid(np.array([0.0, 1.0, 0.5]), np.array([0.0, 1.0]))
    assert not isinstance(exc.value, CaseError)   # numerics raise plain errors; the model layer names case keys


def test_graded_faces_resolve_a_layer_at_its_own_size_and_growth():
    """A layer (point, h, growth) sets the first cells beside its point to h, growing by its own ratio."""
    bp = [0.0, 35e-6, 1e-3]
    f = graded_faces(bp, [0.0, 35e-6, 1e-3], 10e-6, 100e-6, growth=1.15, layers=[(35e-6, 0.5e-6, 1.15)])
    i = int(np.argmin(np.abs(f - 35e-6)))
    above, below = f[i + 1] - f[i], f[i] - f[i - 1]
    assert above == pytest.approx(0.5e-6, rel=0.1) and below == pytest.approx(0.5e-6, rel=0.1)
    h = np.diff(f)
    assert np.max(h[1:] / h[:-1]) < 1.25 and np.min(h[1:] / h[:-1]) > 1 / 1.25
    plain = graded_faces(bp, [0.0, 35e-6, 1e-3], 10e-6, 100e-6, growth=1.15)
    assert f.size > plain.size + 20                           # about ln(10/0.5)/ln(1.15) ≈ 21 cells per side
    with pytest.raises(ValueError, match="layer at"):
        graded_faces(bp, [0.0], 10e-6, 100e-6, layers=[(35e-6, 0.0, 1.15)])


def test_injection_layer_grid_follows_the_gap_and_C():
    """grid.injection_layer_cells puts x*/cells (x* = 9 d/(16 C²)) normal to the emitter's top and side faces."""
    from ehdflow.config.case import load_case
    from ehdflow.domain.geometry import injection_layer_thickness
    from ehdflow.domain.problem import build_problem

    case_file = Path(__file__).resolve().parents[1] / "cases" / "paper_pump_curve.toml"
    assert injection_layer_thickness(1.2e-3, 10.0) == pytest.approx(6.75e-6)
    for C, cells in ((10.0, 8.0), (5.0, 4.0)):
        p = build_problem(load_case(case_file, [f"grid.injection_layer_cells={cells}",
                                                f"charge.injection_strength_C={C}"]))
        g, em = p.grid, p.geometry.electrodes[0]
        h = 9 * 1.2e-3 / (16 * C ** 2) / cells
        j = int(np.argmin(np.abs(g.yf - em.thickness)))
        assert g.yf[j] == pytest.approx(em.thickness, abs=1e-12)
        assert g.yf[j + 1] - g.yf[j] == pytest.approx(h, rel=0.1)
        for edge in (em.x0, em.x1):
            i = int(np.argmin(np.abs(g.xf - edge)))
            assert g.xf[i + 1] - g.xf[i] == pytest.approx(h, rel=0.1)
    off = build_problem(load_case(case_file)).grid
    assert off.shape == (169, 33)                             # 0 (the default): the grid of before
    with pytest.raises(CaseError, match="grid.injection_layer_cells"):
        build_problem(load_case(case_file, ["grid.injection_layer_cells=8", "charge.injection_law='schottky'"]))


def test_charge_layer_band_sets_the_spacing_at_its_height_and_grows_two_percent_away():
    """grid.charge_layer_h_mm = 1.5 µm at charge_layer_y_mm = 0.12 mm: the cell at y = 120 µm is 1.5 µm (±5 %),
    the spacing grows by at most 1.02 per cell within 60 µm of it, no cell of the band region is above
    1.5 µm + 2 % of its distance; off by default; a height outside the channel is refused."""
    from ehdflow.config.case import load_case
    from ehdflow.domain.problem import build_problem

    case_file = Path(__file__).resolve().parents[1] / "cases" / "paper_pump_curve.toml"
    g = build_problem(load_case(case_file, ["grid.charge_layer_h_mm=0.0015"])).grid
    yc, dy = g.yc, np.diff(g.yf)
    j = int(np.argmin(np.abs(yc - 120e-6)))
    assert dy[j] == pytest.approx(1.5e-6, rel=0.05)
    near = np.abs(yc - 120e-6) < 60e-6
    ratio = dy[1:] / dy[:-1]
    assert np.all(np.abs(np.log(ratio[near[1:] & near[:-1]])) <= np.log(1.02) + 0.01)
    band = (yc > 35e-6) & (yc < 400e-6)
    assert np.all(dy[band] <= 1.05 * (1.5e-6 + 0.02 * np.abs(yc[band] - 120e-6)))
    assert build_problem(load_case(case_file)).grid.shape == (169, 33)
    with pytest.raises(CaseError, match="grid.charge_layer_y_mm"):
        build_problem(load_case(case_file, ["grid.charge_layer_h_mm=0.0015", "grid.charge_layer_y_mm=1.5"]))
