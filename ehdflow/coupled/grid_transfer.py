"""Transfers between two rectilinear grids of one pair cell: the velocity fine-ward, the force coarse-ward.

Used when the charge has its own grid (``flow.coupling = "two_grid"``, ``coupled.two_grid``) and by the
frozen-flow measurement (``verification.frozen_flow``).

- **Velocity** (flow grid → charge grid) through its stream function: ψ at the nodes of the source grid
  (ψ = 0 on y = y₀, integrated upward along the x-faces), bilinearly interpolated to the target's nodes
  and differenced over the target's faces. The target velocity is discretely divergence-free (each cell's
  fluxes telescope) and keeps the walls' no-penetration exactly.
- **Force** (charge grid → flow grid), conservative: the face force density of the source is taken
  constant over each source face's momentum control volume (an x-face's spans the two cell centres in x
  and its cell in y; a y-face's likewise), integrated exactly over each target control volume (the
  overlaps are separable on rectilinear grids: cumulative integrals in y, then in x, periodic in x) and
  divided by its volume. The force on every target volume, and so the net force, is the source's.
"""

from __future__ import annotations

import numpy as np

__all__ = ["stream_function", "interpolate_nodes", "face_velocities", "transfer_velocity", "restrict_face_force",
           "free_faces"]


def stream_function(grid, u_faces) -> np.ndarray:
    """ψ at the nodes (nx+1, ny+1) [m²/s] from the x-face velocities (nx+1, ny): ψ = 0 on y = y₀ and
    ψ(i, j+1) = ψ(i, j) + u(i, j) Δy_j."""
    dy = np.diff(grid.yf)
    return np.concatenate([np.zeros((u_faces.shape[0], 1)), np.cumsum(u_faces * dy[None, :], axis=1)], axis=1)


def interpolate_nodes(xf_a, yf_a, values, xf_b, yf_b) -> np.ndarray:
    """Bilinear interpolation of node values on the rectilinear grid (xf_a, yf_a) to the nodes (xf_b, yf_b)."""
    along_y = np.array([np.interp(yf_b, yf_a, row) for row in values])              # (nxa+1, nyb+1)
    return np.array([np.interp(xf_b, xf_a, col) for col in along_y.T]).T            # (nxb+1, nyb+1)


def face_velocities(grid, psi) -> tuple[np.ndarray, np.ndarray]:
    """(u on the x-faces (nx+1, ny), v on the y-faces (nx, ny+1)) [m/s] of the node stream function ψ."""
    u = np.diff(psi, axis=1) / np.diff(grid.yf)[None, :]
    v = -np.diff(psi, axis=0) / np.diff(grid.xf)[:, None]
    return u, v


def transfer_velocity(source, u_faces, target) -> tuple[np.ndarray, np.ndarray]:
    """The face velocities (u, v) [m/s] on grid ``target`` of the x-face velocity ``u_faces`` of grid ``source``
    (same cell, divergence-free on the target)."""
    psi = interpolate_nodes(np.asarray(source.xf), np.asarray(source.yf), stream_function(source, u_faces),
                            np.asarray(target.xf), np.asarray(target.yf))
    return face_velocities(target, psi)


def _centre_edges(faces, periodic: bool) -> np.ndarray:
    """Edges of the face control volumes along one direction: the cell centres, with the ends.

    Periodic: n + 1 edges, the first the last centre shifted by −L (face 0's volume spans the seam);
    otherwise n + 2 edges (the end faces' half volumes)."""
    c = 0.5 * (faces[1:] + faces[:-1])
    if periodic:
        return np.concatenate([[c[-1] - (faces[-1] - faces[0])], c])
    return np.concatenate([[faces[0]], c, [faces[-1]]])


def _integrate_1d(edges_a, values, edges_b, axis: int, period: float | None = None) -> np.ndarray:
    """Integrals over the intervals of ``edges_b`` of the piecewise-constant ``values`` on ``edges_a``
    (along ``axis``); with ``period``, the function is extended periodically (its intervals span one period)."""
    v = np.moveaxis(np.asarray(values, float), axis, 0)
    widths = np.diff(edges_a)
    cum = np.concatenate([np.zeros((1,) + v.shape[1:]), np.cumsum(v * widths.reshape((-1,) + (1,) * (v.ndim - 1)),
                                                                   axis=0)])
    x = np.asarray(edges_b, float)
    shift = np.zeros_like(x)
    if period is not None:
        shift = np.floor((x - edges_a[0]) / period)
        x = x - shift * period
    x = np.clip(x, edges_a[0], edges_a[-1])
    flat = cum.reshape(cum.shape[0], -1)
    at = np.stack([np.interp(x, edges_a, col) for col in flat.T], axis=1) + shift[:, None] * flat[-1][None, :]
    out = np.diff(at, axis=0).reshape((x.size - 1,) + v.shape[1:])
    return np.moveaxis(out, 0, axis)


def free_faces(fluid) -> tuple[np.ndarray, np.ndarray]:
    """(x-faces (nx+1, ny), y-faces (nx, ny+1)) between two fluid cells of the periodic cell mask ``fluid``
    (nx, ny): the faces whose momentum the flow solves (walls and electrode faces are not free)."""
    fluid = np.asarray(fluid, bool)
    fx = np.empty((fluid.shape[0] + 1, fluid.shape[1]), bool)
    fx[1:-1] = fluid[:-1] & fluid[1:]
    fx[0] = fx[-1] = fluid[-1] & fluid[0]
    fy = np.zeros((fluid.shape[0], fluid.shape[1] + 1), bool)
    fy[:, 1:-1] = fluid[:, :-1] & fluid[:, 1:]
    return fx, fy


def _fold_into_free(integral, free, axis: int, periodic: bool) -> np.ndarray:
    """Integrals of non-free faces moved to their free neighbour along ``axis`` (the fluid side of a wall
    face: its volume's fluid half carries the force of the source's free faces there); a face with no free
    neighbour keeps it (it lies in a solid, where the source force is zero)."""
    out = np.where(free, integral, 0.0)
    n = integral.shape[axis]
    for idx in zip(*np.nonzero(~free & (integral != 0.0))):
        for step in (-1, 1):
            k = idx[axis] + step
            if periodic:
                k %= n - 1           # x-faces: n - 1 distinct (the seam twice)
            if not 0 <= k < n:
                continue
            nb = tuple(k if a == axis else i for a, i in enumerate(idx))
            if free[nb]:
                out[nb] += integral[idx]
                break
    return out


def restrict_face_force(source, force, target, target_free=None) -> tuple[np.ndarray, np.ndarray]:
    """The face force density (f_x on x-faces (nx+1, ny), f_y on y-faces (nx, ny+1)) [N/m³] of grid
    ``source`` on the faces of grid ``target``, conserving its integral over every target control volume.

    Both grids span the same cell; periodic in x when ``source.periodic_x`` (the seam face's two copies
    then carry one value). ``target_free``: the target's free faces (``free_faces``); the integral a wall or
    electrode face of the target collects (the source's free faces within half a target cell of a wall) then
    moves to its free neighbour, so the net force on the free faces — the force the flow feels — is the
    source's."""
    fx, fy = (np.asarray(a, float) for a in force)
    periodic = bool(source.periodic_x)
    L = float(source.xf[-1] - source.xf[0])
    sxf, syf, txf, tyf = (np.asarray(a, float) for a in (source.xf, source.yf, target.xf, target.yf))
    # x-faces: volumes [centre_{i-1}, centre_i] × [yf_j, yf_j+1]
    fx_src = fx[:-1] if periodic else fx
    ex_s, ex_t = _centre_edges(sxf, periodic), _centre_edges(txf, periodic)
    ix = _integrate_1d(ex_s, _integrate_1d(syf, fx_src, tyf, axis=1), ex_t, axis=0, period=L if periodic else None)
    if periodic:
        ix = np.concatenate([ix, ix[:1]], axis=0)
    if target_free is not None:
        ix = _fold_into_free(ix, np.asarray(target_free[0], bool), 0, periodic)
        if periodic:
            ix[-1] = ix[0]
    widths = np.diff(ex_t)
    gx = ix / (np.concatenate([widths, widths[:1]]) if periodic else widths)[:, None] / np.diff(tyf)[None, :]
    # y-faces: volumes [xf_i, xf_i+1] × [centre_{j-1}, centre_j] (half volumes at the walls)
    ey_s, ey_t = _centre_edges(syf, False), _centre_edges(tyf, False)
    iy = _integrate_1d(sxf, _integrate_1d(ey_s, fy, ey_t, axis=1), txf, axis=0)
    if target_free is not None:
        iy = _fold_into_free(iy, np.asarray(target_free[1], bool), 1, False)
    gy = iy / (np.diff(txf)[:, None] * np.diff(ey_t)[None, :])
    return gx, gy
