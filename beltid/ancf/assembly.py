"""Assembly of element arrays into global vectors and sparse matrices, and reduction to free DOFs.

All elements at once: element matrices (n_el, 8, 8) with connectivity (n_el, 8) become COO triplets,
summed into CSR by scipy. The reduction to free DOFs maps full indices through ``free_index`` (-1
for a fixed DOF) and drops fixed rows/columns before building the matrix, so that no full-size matrix
is ever sliced.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def element_triplets(conn: np.ndarray, mats: np.ndarray):
    """(rows, cols, vals) of element matrices ``mats`` (n, m, m) placed at ``conn`` (n, m)."""
    m = conn.shape[1]
    rows = np.broadcast_to(conn[:, :, None], (conn.shape[0], m, m)).ravel()
    cols = np.broadcast_to(conn[:, None, :], (conn.shape[0], m, m)).ravel()
    return rows, cols, np.asarray(mats).ravel()


def assemble_vector(conn: np.ndarray, vals: np.ndarray, n: int) -> np.ndarray:
    """Sum element vectors ``vals`` (n_el, m) into a length-``n`` vector at indices ``conn``."""
    return np.bincount(conn.ravel(), weights=np.asarray(vals).ravel(), minlength=n)


class Triplets:
    """A growable list of COO triplets (rows, cols, vals) in full-coordinate numbering."""

    __slots__ = ("rows", "cols", "vals")

    def __init__(self):
        self.rows, self.cols, self.vals = [], [], []

    def add(self, rows, cols, vals):
        self.rows.append(np.asarray(rows, dtype=np.int64).ravel())
        self.cols.append(np.asarray(cols, dtype=np.int64).ravel())
        self.vals.append(np.asarray(vals, dtype=float).ravel())
        return self

    def add_elements(self, conn, mats, scale=1.0):
        r, c, v = element_triplets(conn, mats)
        return self.add(r, c, scale * v if scale != 1.0 else v)

    def extend(self, other: "Triplets", scale=1.0):
        self.rows.extend(other.rows)
        self.cols.extend(other.cols)
        self.vals.extend(other.vals if scale == 1.0 else [scale * v for v in other.vals])
        return self

    def arrays(self):
        if not self.rows:
            e = np.zeros(0, dtype=np.int64)
            return e, e, np.zeros(0)
        return np.concatenate(self.rows), np.concatenate(self.cols), np.concatenate(self.vals)

    def to_csr(self, free_index: np.ndarray, n_free: int) -> sp.csr_matrix:
        """CSR matrix over the free DOFs (``free_index``: full -> free index, -1 when fixed)."""
        r, c, v = self.arrays()
        fr, fc = free_index[r], free_index[c]
        keep = (fr >= 0) & (fc >= 0)
        return _PATTERNS.csr(fr[keep] * n_free + fc[keep], v[keep], n_free)


class _PatternCache:
    """COO -> CSR with the sparsity pattern's sort done once. A solver assembles the same
    structure again and again (every Newton step, every parameter variant); scipy's COO -> CSR
    sorts and sums ~60k duplicates each time (2.7 ms of a 7.6 ms tangent at 96 elements). Here a
    structure seen before (the same linear indices, compared exactly) is summed by one
    ``np.bincount`` on its cached map to the CSR slots (~0.3 ms); a new one is sorted once and
    kept (the last few, since contact sets change between solves)."""

    SIZE = 8

    def __init__(self):
        self.entries = {}

    def csr(self, lin, vals, n):
        key = (int(n), int(lin.size))
        hit = self.entries.get(key)
        if hit is None or not np.array_equal(hit[0], lin):
            uniq, inverse = np.unique(lin, return_inverse=True)
            rows = uniq // n
            indptr = np.zeros(n + 1, dtype=np.int32)
            np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
            hit = (lin.copy(), inverse.astype(np.intp), indptr, (uniq % n).astype(np.int32))
            if len(self.entries) >= self.SIZE:
                self.entries.pop(next(iter(self.entries)))
            self.entries[key] = hit
        _, inverse, indptr, indices = hit
        data = np.bincount(inverse, weights=vals, minlength=indices.size)
        A = sp.csr_matrix((data, indices.copy(), indptr.copy()), shape=(n, n))
        A.has_sorted_indices = True
        A.has_canonical_format = True
        return A


_PATTERNS = _PatternCache()
