"""A sparse matrix built into a fixed CSC pattern once; each evaluation writes its values only.

A Jacobian on one grid has the same sparsity pattern at every state; only its
values change. :class:`PatternBuilder` collects the matrix as a sum of terms,
each placed at a block offset (``row0``, ``col0``):

- ``product(name, D, A)``: D diag(w) A, with D (m × K), A (K × n) fixed and
  the K weights w given at evaluation (a convection Jacobian: divergence ×
  diag(velocity) × interpolation);
- ``values(name, rows, cols, right=None)``: entries at fixed (row, col)
  positions whose values are given at evaluation (one weight per entry, in
  the given order: the data array of a matrix of fixed pattern, or a COO
  list), optionally times a fixed matrix ``right`` (entries (r, k) become
  (r, c) with the factor right[k, c]);
- ``constant(name, M)``: a fixed matrix M times one weight (a scalar).

:meth:`PatternBuilder.build` gives a frozen :class:`FixedPattern`: the CSC
pattern (``indptr``, ``indices``, sorted, no duplicates) of the union of all
terms, and an index map of contributions, ``data[target[t]] += coef[t] ·
weights[source[t]]``, sorted by target (stably: the contributions to one entry
are summed in the order their terms were added, so add small terms before
large ones on the same entries). :meth:`FixedPattern.data` evaluates
it with the ``scatter`` kernel family (numba, or its NumPy twin). A term's
weights occupy ``slots[name]`` of the weight vector (:meth:`FixedPattern.weights`).

Contributions whose fixed factor is exactly zero are left out, so the pattern
is that of the products scipy would form for nonzero weights. An entry whose
weights are zero at some state stays in the pattern as an explicit zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ehdflow.numerics.kernels import get_backend


@dataclass(frozen=True, eq=False)
class FixedPattern:
    """The CSC pattern of a sparse matrix and the index map of its contributions (see the module docstring).

    ``shape`` (rows, columns); ``indptr``, ``indices`` the CSC pattern (int32);
    ``target``, ``source``, ``coef`` the contributions (sorted by ``target``);
    ``slots`` the weight-vector slice of each named term; ``n_weights`` its length.
    """

    shape: tuple
    indptr: np.ndarray
    indices: np.ndarray
    target: np.ndarray
    source: np.ndarray
    coef: np.ndarray
    slots: dict = field(default_factory=dict)
    n_weights: int = 0

    @property
    def nnz(self) -> int:
        return int(self.indices.size)

    def weights(self) -> np.ndarray:
        """A zero weight vector (fill ``w[slots[name]]`` for each term, then call :meth:`data`)."""
        return np.zeros(self.n_weights)

    def data(self, weights, backend: str = "numba") -> np.ndarray:
        """The CSC data array for ``weights`` (length ``n_weights``), through the ``scatter`` kernel."""
        w = np.ascontiguousarray(weights, dtype=float)
        if w.shape != (self.n_weights,):
            raise ValueError(f"fixed pattern: {self.n_weights} weights expected, not shape {w.shape}")
        k = get_backend(backend, "scatter")
        return k.scatter_values(self.target, self.source, self.coef, w, np.empty(self.nnz))

    def matrix(self, data) -> sp.csc_matrix:
        """The CSC matrix of ``data`` on this pattern (its own copies of the index arrays)."""
        A = sp.csc_matrix((data, self.indices.copy(), self.indptr.copy()), shape=self.shape)
        A.has_sorted_indices = True
        return A


class PatternBuilder:
    """Collects the terms of a matrix of ``shape`` (see the module docstring); ``build()`` freezes them."""

    def __init__(self, shape):
        self.shape = (int(shape[0]), int(shape[1]))
        self._parts = []                     # (rows, cols, source, coef) with global source indices
        self.slots = {}
        self.n_weights = 0

    def _slot(self, name: str, size: int) -> int:
        if name in self.slots:
            raise ValueError(f"fixed pattern: term {name!r} added twice")
        start = self.n_weights
        self.slots[name] = slice(start, start + int(size))
        self.n_weights += int(size)
        return start

    def _add(self, rows, cols, source, coef, row0, col0):
        keep = coef != 0.0
        rows, cols = np.asarray(rows, np.int64)[keep] + row0, np.asarray(cols, np.int64)[keep] + col0
        if rows.size and (rows.min() < 0 or rows.max() >= self.shape[0] or cols.min() < 0
                          or cols.max() >= self.shape[1]):
            raise ValueError(f"fixed pattern: a term at ({row0}, {col0}) lies outside the {self.shape} matrix")
        self._parts.append((rows, cols, np.asarray(source, np.int64)[keep], np.asarray(coef, float)[keep]))

    def product(self, name: str, D, A, row0: int = 0, col0: int = 0) -> slice:
        """The term D diag(w) A at (``row0``, ``col0``); w (length D.shape[1]) fills ``slots[name]``."""
        Dc, Ar = sp.csc_matrix(D, copy=True), sp.csr_matrix(A, copy=True)
        Dc.sum_duplicates()
        Ar.sum_duplicates()
        K = Dc.shape[1]
        if Ar.shape[0] != K:
            raise ValueError(f"fixed pattern: product {name!r} of shapes {Dc.shape} and {Ar.shape}")
        start = self._slot(name, K)
        cd, ca = np.diff(Dc.indptr), np.diff(Ar.indptr)
        k_of_d = np.repeat(np.arange(K), cd)              # the column k of each entry of D
        reps = ca[k_of_d]                                 # pairs it makes with the entries of A's row k
        d_idx = np.repeat(np.arange(k_of_d.size), reps)
        first = np.repeat(np.cumsum(reps) - reps, reps)
        a_idx = Ar.indptr[k_of_d[d_idx]] + (np.arange(d_idx.size) - first)
        self._add(Dc.indices[d_idx], Ar.indices[a_idx], start + k_of_d[d_idx], Dc.data[d_idx] * Ar.data[a_idx],
                  row0, col0)
        return self.slots[name]

    def values(self, name: str, rows, cols, row0: int = 0, col0: int = 0, right=None) -> slice:
        """Entries at (``rows``, ``cols``), one weight each in that order (``slots[name]``); with ``right``
        (a fixed matrix), entry (r, k) contributes right[k, c] times its weight to (r, c)."""
        rows, cols = np.asarray(rows, np.int64).ravel(), np.asarray(cols, np.int64).ravel()
        if rows.shape != cols.shape:
            raise ValueError(f"fixed pattern: values {name!r} with {rows.size} rows and {cols.size} columns")
        start = self._slot(name, rows.size)
        if right is None:
            self._add(rows, cols, start + np.arange(rows.size), np.ones(rows.size), row0, col0)
            return self.slots[name]
        Pr = sp.csr_matrix(right, copy=True)
        Pr.sum_duplicates()
        reps = np.diff(Pr.indptr)[cols]
        e = np.repeat(np.arange(rows.size), reps)
        first = np.repeat(np.cumsum(reps) - reps, reps)
        p_idx = Pr.indptr[cols[e]] + (np.arange(e.size) - first)
        self._add(rows[e], Pr.indices[p_idx], start + e, Pr.data[p_idx], row0, col0)
        return self.slots[name]

    def constant(self, name: str, M, row0: int = 0, col0: int = 0) -> slice:
        """The fixed matrix M at (``row0``, ``col0``) times one weight (``slots[name]``, length 1)."""
        C = sp.coo_matrix(M)
        start = self._slot(name, 1)
        self._add(C.row, C.col, np.full(C.nnz, start), C.data, row0, col0)
        return self.slots[name]

    def build(self) -> FixedPattern:
        """The :class:`FixedPattern` of the terms added so far."""
        n_rows, n_cols = self.shape
        if self._parts:
            rows, cols, source, coef = (np.concatenate(a) for a in zip(*self._parts))
        else:
            rows = cols = source = np.zeros(0, np.int64)
            coef = np.zeros(0)
        keys = cols * n_rows + rows                       # column-major: CSC order
        order = np.argsort(keys, kind="stable")
        keys, source, coef = keys[order], source[order], coef[order]
        unique, target = np.unique(keys, return_inverse=True)
        indptr = np.zeros(n_cols + 1, np.int64)
        np.cumsum(np.bincount(unique // n_rows, minlength=n_cols), out=indptr[1:])
        idx = np.int32 if max(n_rows, unique.size) < np.iinfo(np.int32).max else np.int64
        return FixedPattern(self.shape, indptr.astype(idx), (unique % n_rows).astype(idx), target.astype(np.intp),
                            source.astype(np.intp), coef, dict(self.slots), self.n_weights)
