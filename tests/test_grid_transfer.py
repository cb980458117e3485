"""Transfers between a flow grid and a charge grid of one pair cell (coupled.grid_transfer)."""

import numpy as np
import pytest

from ehdflow.coupled.grid_transfer import restrict_face_force, transfer_velocity
from ehdflow.numerics.grid import StructuredGrid


def _grid(nx, ny, seed=None, periodic=True, L=2e-3, H=5e-4):
    rng = np.random.default_rng(seed)
    if seed is None:
        xf, yf = np.linspace(0, L, nx + 1), np.linspace(0, H, ny + 1)
    else:
        xf = np.concatenate([[0], np.sort(rng.uniform(0, L, nx - 1)), [L]])
        yf = np.concatenate([[0], np.sort(rng.uniform(0, H, ny - 1)), [H]])
    return StructuredGrid(xf, yf, periodic)


def _volumes_x(g):
    return np.asarray(g.dxf)[:, None] * np.diff(g.yf)[None, :]


def _volumes_y(g):
    return np.diff(g.xf)[:, None] * np.asarray(g.dyf)[None, :]


@pytest.mark.parametrize("seeds", [(1, 2), (3, None), (None, 4)])
def test_force_restriction_conserves_the_net_force_and_a_constant(seeds):
    src, dst = _grid(37, 23, seeds[0]), _grid(11, 9, seeds[1])
    rng = np.random.default_rng(7)
    fx, fy = rng.normal(size=(src.nx + 1, src.ny)), rng.normal(size=(src.nx, src.ny + 1))
    fx[-1] = fx[0]  # the periodic seam's two copies
    gx, gy = restrict_face_force(src, (fx, fy), dst)
    assert gx.shape == (dst.nx + 1, dst.ny) and gy.shape == (dst.nx, dst.ny + 1)
    # periodic x-faces: the seam volume once
    assert np.sum(gx[:-1] * _volumes_x(dst)[:-1]) == pytest.approx(np.sum(fx[:-1] * _volumes_x(src)[:-1]), rel=1e-12)
    assert np.sum(gy * _volumes_y(dst)) == pytest.approx(np.sum(fy * _volumes_y(src)), rel=1e-12)
    cx, cy = restrict_face_force(src, (np.full_like(fx, 2.5), np.full_like(fy, -1.5)), dst)
    np.testing.assert_allclose(cx, 2.5, rtol=1e-12)
    np.testing.assert_allclose(cy, -1.5, rtol=1e-12)
    same = restrict_face_force(src, (fx, fy), src)
    np.testing.assert_allclose(same[0], fx, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(same[1], fy, rtol=1e-11, atol=1e-12)


def test_force_restriction_is_the_volume_mean_on_a_nested_grid():
    coarse = _grid(8, 6)
    fine = coarse.refined(2)
    rng = np.random.default_rng(3)
    fy = rng.normal(size=(fine.nx, fine.ny + 1))
    _, gy = restrict_face_force(fine, (np.zeros((fine.nx + 1, fine.ny)), fy), coarse)
    # the coarse interior y-face (i, j) volume = fine cells 2i, 2i+1 in x; in y the fine face 2j with halves of 2j±1
    i, j = 3, 2
    w = _volumes_y(fine)
    vol = np.diff(coarse.xf)[i] * coarse.dyf[j]
    expect = (np.sum(fy[2 * i:2 * i + 2, 2 * j] * w[2 * i:2 * i + 2, 2 * j])
              + 0.5 * np.sum(fy[2 * i:2 * i + 2, 2 * j - 1] * w[2 * i:2 * i + 2, 2 * j - 1])
              + 0.5 * np.sum(fy[2 * i:2 * i + 2, 2 * j + 1] * w[2 * i:2 * i + 2, 2 * j + 1])) / vol
    assert gy[i, j] == pytest.approx(expect, rel=1e-12)


def test_velocity_transfer_is_divergence_free_and_exact_for_a_linear_stream_function():
    src, dst = _grid(13, 7, 5), _grid(41, 29, 6)
    # ψ = a y + b x y: u = a + b x (x-faces), v = −b y (y-faces)
    a, b = 0.02, 3.0
    u_src = a + b * np.asarray(src.xf)[:, None] + 0 * np.asarray(src.yc)[None, :]
    u, v = transfer_velocity(src, u_src, dst)
    div = np.diff(u, axis=0) * np.diff(dst.yf)[None, :] + np.diff(v, axis=1) * np.diff(dst.xf)[:, None]
    assert np.max(np.abs(div)) < 1e-15 * a * dst.height * 100
    np.testing.assert_allclose(u, a + b * np.asarray(dst.xf)[:, None] + 0 * np.asarray(dst.yc)[None, :], rtol=1e-12)
    np.testing.assert_allclose(v, -b * np.asarray(dst.yf)[None, :] + 0 * np.asarray(dst.xc)[:, None], atol=1e-15)
