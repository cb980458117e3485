"""Sparse operators of the staggered (MAC) finite-volume discretisation.

Layout on a :class:`~ehdflow.numerics.grid.StructuredGrid` with ``nx × ny`` cells:

* ``p`` at cell centres, array shape ``(nx, ny)``;
* ``u`` on x-faces ``(xf[i], yc[j])``, array shape ``(nfx, ny)`` with
  ``nfx = nx + 1`` (walls at both ends) or ``nx`` (periodic: face ``nx`` is face 0);
* ``v`` on y-faces ``(xc[i], yf[j])``, array shape ``(nx, nfy)`` with
  ``nfy = ny + 1`` (walls) or ``ny`` (periodic in y, used for fully periodic boxes);
* "corners" ``(xf[i], yf[j])``, shape ``(nfx, nfy)``, carry the cross fluxes
  ``u v`` and the tangential viscous fluxes.

Every operator acts on C-ordered flattened arrays. Operators are built on the
full index sets; the caller restricts them to the free unknowns (velocity
components that are not on a wall or touching a solid cell, pressure in fluid
cells). Fixed velocities are zero except the tangential wall velocity of the
top wall (moving lid), which enters through boundary vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True, eq=False)
class Axis:
    """One grid direction: cells, unique faces and the 1-D stencils along it."""

    faces: np.ndarray
    periodic: bool

    @property
    def n(self) -> int:
        return self.faces.size - 1

    @property
    def nf(self) -> int:
        """Number of distinct faces (a periodic end face is counted once)."""
        return self.n if self.periodic else self.n + 1

    @property
    def centres(self) -> np.ndarray:
        return 0.5 * (self.faces[1:] + self.faces[:-1])

    @property
    def widths(self) -> np.ndarray:
        return np.diff(self.faces)

    @property
    def span(self) -> float:
        return float(self.faces[-1] - self.faces[0])

    def below(self) -> np.ndarray:
        """Distance from face k back to the centre before it (wrapped if periodic)."""
        c, f = self.centres, self.faces[: self.nf]
        lo = np.empty(self.nf)
        lo[1:] = f[1:] - c[: self.nf - 1]
        lo[0] = (self.faces[-1] - c[-1]) if self.periodic else 0.0
        return lo

    def above(self) -> np.ndarray:
        """Distance from face k forward to the centre after it (zero at the last wall)."""
        c, f = self.centres, self.faces[: self.nf]
        hi = np.zeros(self.nf)
        hi[: self.n] = c - f[: self.n]
        return hi

    def centre_distance(self) -> np.ndarray:
        """Centre-to-centre distance across each face (half a cell at a wall)."""
        return self.below() + self.above()

    # --- 1-D stencils ------------------------------------------------------------------
    def divergence(self) -> sp.csr_matrix:
        """faces -> cells: (g[k+1] - g[k]) / width[k]."""
        n, nf = self.n, self.nf
        i = np.arange(n)
        rows = np.r_[i, i]
        cols = np.r_[i, (i + 1) % nf]
        w = 1.0 / self.widths
        return sp.csr_matrix((np.r_[-w, w], (rows, cols)), shape=(n, nf))

    def gradient(self) -> sp.csr_matrix:
        """cells -> faces: (c[k] - c[k-1]) / distance[k]; a missing neighbour beyond a wall is 0."""
        n, nf = self.n, self.nf
        inv = 1.0 / self.centre_distance()
        rows, cols, vals = [], [], []
        k = np.arange(nf)
        has_hi = k < n
        rows.append(k[has_hi])
        cols.append(k[has_hi])
        vals.append(inv[has_hi])
        has_lo = (k > 0) | self.periodic
        kl = k[has_lo]
        rows.append(kl)
        cols.append((kl - 1) % n)
        vals.append(-inv[has_lo])
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(nf, n))

    def to_faces(self) -> sp.csr_matrix:
        """cells -> faces, linear interpolation (second order on non-uniform grids); 0 on walls."""
        n, nf = self.n, self.nf
        lo, hi = self.below(), self.above()
        k = np.arange(nf)
        inner = (k > 0) & (k < n) if not self.periodic else np.ones(nf, bool)
        kk = k[inner]
        tot = lo[kk] + hi[kk]
        rows = np.r_[kk, kk]
        cols = np.r_[(kk - 1) % n, kk]
        vals = np.r_[hi[kk] / tot, lo[kk] / tot]
        return sp.csr_matrix((vals, (rows, cols)), shape=(nf, n))

    def to_cells(self) -> sp.csr_matrix:
        """faces -> cells: arithmetic mean of the two faces (the centre is their midpoint)."""
        n, nf = self.n, self.nf
        i = np.arange(n)
        return sp.csr_matrix((np.full(2 * n, 0.5), (np.r_[i, i], np.r_[i, (i + 1) % nf])), shape=(n, nf))

    def jump_to_cells(self) -> sp.csr_matrix:
        """faces -> cells: g[k+1] - g[k] (the difference of the two faces of each cell)."""
        return (sp.diags(self.widths) @ self.divergence()).tocsr()

    def jump_to_faces(self) -> sp.csr_matrix:
        """cells -> faces: c[k] - c[k-1] across each interior face (wrapped if periodic); 0 on walls."""
        n, nf = self.n, self.nf
        k = np.arange(nf)
        kk = k[(k > 0) & (k < n)] if not self.periodic else k
        rows = np.r_[kk, kk]
        cols = np.r_[(kk - 1) % n, kk % n]
        vals = np.r_[-np.ones(kk.size), np.ones(kk.size)]
        return sp.csr_matrix((vals, (rows, cols)), shape=(nf, n))

    def face_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """(w_below, w_above): the weights of the cell before and after each face in :meth:`to_faces` (0 on walls)."""
        n, nf = self.n, self.nf
        lo, hi = self.below(), self.above()
        k = np.arange(nf)
        inner = (k > 0) & (k < n) if not self.periodic else np.ones(nf, bool)
        wb, wa = np.zeros(nf), np.zeros(nf)
        tot = lo[inner] + hi[inner]
        wb[inner] = hi[inner] / tot
        wa[inner] = lo[inner] / tot
        return wb, wa

    def face_lap(self) -> sp.csr_matrix:
        """Second difference of a face-located quantity (faces -> faces)."""
        return (self.gradient() @ self.divergence()).tocsr()


def wall_flux_operator(axis: Axis, node_index: np.ndarray, face_index: np.ndarray,
                       free: np.ndarray, inside: np.ndarray, n_nodes: int, n_faces: int,
                       hi_wall_value: float = 0.0):
    """Gradient along ``axis`` of a cell-located velocity component, evaluated on faces.

    ``node_index`` (A, n) and ``face_index`` (A, nf) map (line a, position k) to
    indices of the flattened node and face vectors. ``free`` marks unknown nodes,
    ``inside`` nodes buried in solid (both neighbouring cells solid). A face
    between a buried node and a free node, or a domain wall, is a no-slip wall:
    the gradient there is the derivative at the wall of the quadratic through
    the wall value and the two nearest free nodes (exact for parabolic
    profiles), or linear when only one free node is available. Elsewhere the
    gradient is the central difference. Returns (F, b) with gradient = F @ x + b;
    ``hi_wall_value`` is the tangential velocity of the wall at the upper end.
    """
    n, nf = axis.n, axis.nf
    lo, hi = axis.below(), axis.above()
    rows, cols, vals = [], [], []
    b = np.zeros(n_faces)

    def add(r, cidx, v):
        rows.append(r)
        cols.append(cidx)
        vals.append(np.broadcast_to(v, r.shape).astype(float))

    for k in range(nf):
        fr = face_index[:, k]
        has_lo = k > 0 or axis.periodic
        has_hi = k < n
        km, kp = (k - 1) % n, k % n
        if has_lo and has_hi:
            wall_lo = inside[:, km] & free[:, kp]
            wall_hi = free[:, km] & inside[:, kp]
            plain = ~(wall_lo | wall_hi)
            d = lo[k] + hi[k]
            add(fr[plain], node_index[plain, kp], 1.0 / d)
            add(fr[plain], node_index[plain, km], -1.0 / d)
            w_lo_val = np.zeros(wall_lo.sum())
            w_hi_val = np.zeros(wall_hi.sum())
            _wall_lo(add, fr[wall_lo], node_index[wall_lo], free[wall_lo], k, axis, w_lo_val, b)
            _wall_hi(add, fr[wall_hi], node_index[wall_hi], free[wall_hi], k, axis, w_hi_val, b)
        elif has_hi:  # domain wall at the lower end (value 0)
            _wall_lo(add, fr, node_index, free, k, axis, np.zeros(fr.size), b)
        else:  # domain wall at the upper end (value = hi_wall_value)
            _wall_hi(add, fr, node_index, free, k, axis, np.full(fr.size, hi_wall_value), b)
    F = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_faces, n_nodes))
    return F, b


def _wall_lo(add, fr, nodes, free, k, axis, wall_value, b):
    """Wall at face k, fluid after it (nodes k, k+1)."""
    if fr.size == 0:
        return
    n = axis.n
    lo, hi = axis.below(), axis.above()
    k0 = k % n
    a = hi[k]  # distance wall -> centre k
    k1 = (k + 1) % n
    exists = (k + 1 < n) or axis.periodic
    quad = free[:, k1] if exists else np.zeros(fr.size, bool)
    lin = ~quad
    add(fr[lin], nodes[lin, k0], 1.0 / a)
    np.add.at(b, fr[lin], -wall_value[lin] / a)
    if quad.any():
        bb = a + lo[(k + 1) % axis.nf] + hi[(k + 1) % axis.nf]
        add(fr[quad], nodes[quad, k0], bb / (a * (bb - a)))
        add(fr[quad], nodes[quad, k1], -a / (bb * (bb - a)))
        np.add.at(b, fr[quad], -wall_value[quad] * (a + bb) / (a * bb))


def _wall_hi(add, fr, nodes, free, k, axis, wall_value, b):
    """Wall at face k, fluid before it (nodes k-1, k-2); d/d(axis) = -d/d(distance from wall)."""
    if fr.size == 0:
        return
    n = axis.n
    lo, hi = axis.below(), axis.above()
    a = lo[k]
    k1 = (k - 1) % n
    k2 = (k - 2) % n
    exists = (k - 2 >= 0) or axis.periodic
    quad = free[:, k2] if exists else np.zeros(fr.size, bool)
    lin = ~quad
    add(fr[lin], nodes[lin, k1], -1.0 / a)
    np.add.at(b, fr[lin], wall_value[lin] / a)
    if quad.any():
        fm = (k - 1) % axis.nf
        bb = a + lo[fm] + hi[fm]
        add(fr[quad], nodes[quad, k1], -bb / (a * (bb - a)))
        add(fr[quad], nodes[quad, k2], a / (bb * (bb - a)))
        np.add.at(b, fr[quad], wall_value[quad] * (a + bb) / (a * bb))
