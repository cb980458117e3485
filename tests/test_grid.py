"""Grid geometry: centres, distances, periodic wrap, grading, nested refinement."""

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
