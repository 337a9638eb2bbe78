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
        A = sp.coo_matrix((v[keep], (fr[keep], fc[keep])), shape=(n_free, n_free)).tocsr()
        A.sum_duplicates()
        return A
