"""The flat face list the charge-transport kernels work on.

Built once per grid from the potential operator's face data, so charge and
potential share the same faces, distances and electrode tags: interior
faces between two liquid cells, and electrode faces (a wall electrode or the
surface of a raised, solid electrode) where one side is a boundary value.
Insulating walls and faces inside solids carry no flux and are left out.
Cells are numbered row-major, ``c = i * ny + j``, as in
``numerics.diffusion.five_point_sparse``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the TVD limiter's ε in units of q_s h/d² (see ``limiter_epsilon4``)
TVD_EPSILON = 1.0


@dataclass(frozen=True, eq=False)
class TransportFaces:
    """Faces carrying charge flux (positive from ``left`` to ``right``).

    ``left``/``right``: flat cell index or −1 (boundary side); ``h``: distance
    between the two points whose potentials give the normal field (centre to
    centre, or centre to electrode face) [m]; ``area``: face length per unit
    depth [m]; ``axis``: 0 for x-faces, 1 for y-faces; ``index``: the (i, j)
    of the face in its (nx+1, ny) or (nx, ny+1) array; ``tag``: electrode
    tag on electrode faces (0 inside the liquid); ``vb``: the electrode
    potential there per volt of applied voltage. ``dl``, ``dr``: distances from the
    left/right cell centre to the face (0 on a boundary side) [m]. ``up_l``: the face
    on the far side of the left cell along the same axis (the second upwind point of a
    rightward flux), ``up_r`` that beyond the right cell; −1 where there is none (an
    insulating wall, a boundary side).
    """

    left: np.ndarray
    right: np.ndarray
    h: np.ndarray
    area: np.ndarray
    axis: np.ndarray
    index: tuple
    tag: np.ndarray
    vb: np.ndarray
    n_cells: int
    dl: np.ndarray = None
    dr: np.ndarray = None
    up_l: np.ndarray = None
    up_r: np.ndarray = None

    @property
    def boundary(self) -> np.ndarray:
        return (self.left < 0) | (self.right < 0)

    @property
    def into_liquid(self) -> np.ndarray:
        """+1 where the boundary is on the left (flux +F enters the liquid), −1 where on the right."""
        return np.where(self.left < 0, 1.0, np.where(self.right < 0, -1.0, 0.0))

    def normal_field(self, phi_flat: np.ndarray, voltage: float) -> np.ndarray:
        """E·n (left → right) on every face [V/m] from cell potentials and electrode values."""
        pl = np.where(self.left >= 0, phi_flat[np.maximum(self.left, 0)], self.vb * voltage)
        pr = np.where(self.right >= 0, phi_flat[np.maximum(self.right, 0)], self.vb * voltage)
        return (pl - pr) / self.h

    def normal_velocity(self, velocity, grid) -> np.ndarray:
        """u·n on every face from a velocity (u, v): face arrays, or cell arrays averaged to faces."""
        u, v = (np.asarray(a, dtype=float) for a in velocity)
        nx, ny = grid.shape
        if u.shape == (nx, ny):
            ext = np.concatenate([u[-1:] if grid.periodic_x else u[:1], u, u[:1] if grid.periodic_x else u[-1:]])
            u = 0.5 * (ext[:-1] + ext[1:])
        if v.shape == (nx, ny):
            ext = np.concatenate([v[:, :1], v, v[:, -1:]], axis=1)
            v = 0.5 * (ext[:, :-1] + ext[:, 1:])
        if u.shape != (nx + 1, ny) or v.shape != (nx, ny + 1):
            raise ValueError(f"velocity must be cell arrays {(nx, ny)} or face arrays {(nx + 1, ny)}, "
                             f"{(nx, ny + 1)}; got {u.shape}, {v.shape}")
        ix, jx = self.index
        out = np.where(self.axis == 0, u[np.minimum(ix, nx), np.minimum(jx, ny - 1)],
                       v[np.minimum(ix, nx - 1), np.minimum(jx, ny)])
        return out


def build_faces(grid, op, voltage: float) -> TransportFaces:
    """Face list of ``grid`` from a potential operator ``op`` assembled at ``voltage`` [V] (≠ 0)."""
    nx, ny = grid.shape
    idx = np.arange(nx * ny).reshape(nx, ny)
    parts = []
    for fd, axis in ((op.fx, 0), (op.fy, 1)):
        n = nx if axis == 0 else ny
        shape = fd.c.shape
        I, J = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
        k = I if axis == 0 else J           # face position along the axis, 0..n
        lo_i = I - 1 if axis == 0 else I
        lo_j = J if axis == 0 else J - 1
        if axis == 0 and grid.periodic_x:
            lo_i = np.where(lo_i < 0, nx - 1, lo_i)
        hi_i, hi_j = I, J
        lo_ok = (lo_i >= 0) & (lo_j >= 0)
        hi_ok = (k < n)
        L = np.where(lo_ok, idx[np.clip(lo_i, 0, nx - 1), np.clip(lo_j, 0, ny - 1)], -1)
        R = np.where(hi_ok, idx[np.clip(hi_i, 0, nx - 1), np.clip(hi_j, 0, ny - 1)], -1)
        interior = fd.c > 0
        if axis == 0 and grid.periodic_x:
            interior &= k < n               # the seam is stored twice: keep face 0
        bnd_lo = (fd.side == 1)             # free cell on the high side, electrode on the low side
        bnd_hi = (fd.side == -1)
        if axis == 0 and grid.periodic_x:
            bnd_lo &= k < n
            bnd_hi &= k > 0
        zero = np.zeros(shape)
        for mask, left, right, h, dl, dr in ((interior, L, R, fd.hl + fd.hr, fd.hl, fd.hr),
                                             (bnd_lo, -1, R, fd.hr, zero, fd.hr),
                                             (bnd_hi, L, -1, fd.hl, fd.hl, zero)):
            sel = np.nonzero(mask)
            cnt = sel[0].size
            parts.append(dict(
                left=np.broadcast_to(left, shape)[sel] if np.ndim(left) else np.full(cnt, -1),
                right=np.broadcast_to(right, shape)[sel] if np.ndim(right) else np.full(cnt, -1),
                h=np.asarray(h)[sel], dl=np.asarray(dl)[sel], dr=np.asarray(dr)[sel],
                area=(grid.dy[None, :] if axis == 0 else grid.dx[:, None]) * np.ones(shape),
                axis=np.full(cnt, axis), i=sel[0], j=sel[1],
                tag=np.where(mask & ~interior, fd.tag, 0)[sel], vb=(fd.v / voltage)[sel] if cnt else np.zeros(0)))
            parts[-1]["area"] = parts[-1]["area"][sel]
    cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    left, right, axis = cat["left"].astype(np.int64), cat["right"].astype(np.int64), cat["axis"].astype(np.int64)
    up_l, up_r = _upwind_neighbours(left, right, axis, nx * ny)
    return TransportFaces(left, right, cat["h"].astype(float), cat["area"].astype(float), axis,
                          (cat["i"].astype(np.int64), cat["j"].astype(np.int64)), cat["tag"].astype(np.int64),
                          cat["vb"].astype(float), nx * ny, cat["dl"].astype(float), cat["dr"].astype(float),
                          up_l, up_r)


def _upwind_neighbours(left, right, axis, n_cells):
    """(up_l, up_r): per face, the face beyond its left cell and the face beyond its right cell (−1: none)."""
    nf = left.size
    low = np.full((2, n_cells), -1, dtype=np.int64)    # the face whose right side is the cell, per axis
    high = np.full((2, n_cells), -1, dtype=np.int64)   # the face whose left side is the cell
    f = np.arange(nf)
    m = right >= 0
    low[axis[m], right[m]] = f[m]
    m = left >= 0
    high[axis[m], left[m]] = f[m]
    up_l = np.where(left >= 0, low[axis, np.maximum(left, 0)], -1)
    up_r = np.where(right >= 0, high[axis, np.maximum(right, 0)], -1)
    return up_l.astype(np.int64), up_r.astype(np.int64)


def limiter_epsilon4(faces: TransportFaces, q_scale: float, length: float) -> np.ndarray:
    """ε⁴ per face of the TVD limiter: ε = ``TVD_EPSILON`` q_s h/d² (a slope below which the reconstruction
    fades out; q_s = ``q_scale`` the density scale, d = ``length`` the reference length, h the face's centre
    distance): O(h), so a flat region loses at most O(h²)."""
    return (TVD_EPSILON * q_scale * faces.h / length ** 2) ** 4


def second_upwind_cells(faces: TransportFaces) -> tuple[np.ndarray, np.ndarray]:
    """(c_LL, c_RR): per face, the cell beyond its left cell and that beyond its right cell (−1: none, or a
    boundary value): the outer columns of the TVD flux's four-point stencil."""
    gl, gr = np.maximum(faces.up_l, 0), np.maximum(faces.up_r, 0)
    return (np.where(faces.up_l >= 0, faces.left[gl], -1), np.where(faces.up_r >= 0, faces.right[gr], -1))


def tvd_face_fluxes(kernels, faces: TransportFaces, w, D: float, qL, qR, e4):
    """TVD face fluxes F and (dF/dq_L, dF/dq_R, dF/dq_LL, dF/dq_RR, dF/dw) of one species on ``faces``.

    ``kernels``: the "charge_tvd" kernel module (``numerics.kernels.get_backend(name, "charge_tvd")``);
    ``w``: drift velocity per face (left → right) [m/s]; ``D``: diffusivity [m²/s]; ``qL``, ``qR``: the
    densities either side of every face (boundary values on boundary sides); ``e4``: the limiter's ε⁴ per
    face (``limiter_epsilon4``). The second upwind values q_LL, q_RR are the left value of the face beyond
    the left cell and the right value of the face beyond the right cell (so boundary densities serve there
    too). This is the reconstruction ``ChargeSystem`` uses."""
    nf = w.size
    has_l, has_r = faces.up_l >= 0, faces.up_r >= 0
    gl, gr = np.maximum(faces.up_l, 0), np.maximum(faces.up_r, 0)
    qLL = np.where(has_l, qL[gl], 0.0)        # the left-side value of the face beyond the left cell
    qRR = np.where(has_r, qR[gr], 0.0)
    hLL = np.where(has_l, faces.h[gl], 0.0)
    hRR = np.where(has_r, faces.h[gr], 0.0)
    bL = (faces.left < 0).astype(np.int64)
    bR = (faces.right < 0).astype(np.int64)
    F, dqL, dqR, dqLL, dqRR, dw = (np.empty(nf) for _ in range(6))
    kernels.tvd_fluxes(w, D, faces.h, faces.dl, faces.dr, faces.area, qL, qR, qLL, qRR, hLL, hRR, bL, bR, e4,
                       F, dqL, dqR, dqLL, dqRR, dw)
    return F, (dqL, dqR, dqLL, dqRR, dw)
