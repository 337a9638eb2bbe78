"""Belt topology: nodes with 4 coordinates (x, y, x', y'), element connectivity, graded meshes.

A belt of ``n_el`` elements has ``n_el + 1`` nodes when open and ``n_el`` nodes when closed (the last
element ends on node 0, so position and slope continuity round the loop is exact). Node ``i`` owns
the global coordinates ``4 i + (0, 1, 2, 3)`` = (x, y, x', y').
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

NODE_DOF = 4


@dataclass(frozen=True)
class BeltMesh:
    """Reference (material) mesh of the belt.

    ``X``: material (reference arc-length) coordinate of every element boundary, shape (n_el + 1,),
    increasing from 0 to the reference belt length. ``closed``: whether the last node is the first.
    """

    X: np.ndarray
    closed: bool

    def __post_init__(self):
        X = np.asarray(self.X, dtype=float)
        if X.ndim != 1 or X.size < 2:
            raise InputError("a belt mesh needs at least one element")
        if np.any(np.diff(X) <= 0):
            raise InputError("belt mesh coordinates must be strictly increasing")
        object.__setattr__(self, "X", X)

    @property
    def n_elements(self) -> int:
        return self.X.size - 1

    @property
    def n_nodes(self) -> int:
        return self.n_elements if self.closed else self.n_elements + 1

    @property
    def n_dof(self) -> int:
        return NODE_DOF * self.n_nodes

    @property
    def lengths(self) -> np.ndarray:
        return np.diff(self.X)

    @property
    def total_length(self) -> float:
        return float(self.X[-1] - self.X[0])

    @property
    def node_X(self) -> np.ndarray:
        """Material coordinate of each node (n_nodes,)."""
        return self.X[:-1] if self.closed else self.X

    def element_nodes(self) -> np.ndarray:
        """(n_el, 2) node numbers of every element."""
        i = np.arange(self.n_elements)
        return np.stack([i, (i + 1) % self.n_nodes if self.closed else i + 1], axis=1)

    def connectivity(self) -> np.ndarray:
        """(n_el, 8) global dof indices of every element, in the element ordering of element.py."""
        nodes = self.element_nodes()
        return (NODE_DOF * nodes[:, :, None] + np.arange(NODE_DOF)[None, None, :]).reshape(-1, 8)

    def locate(self, X):
        """Material coordinates -> (element index, xi). Closed belts wrap round; open ones must lie
        within [X0, X_end]."""
        X = np.atleast_1d(np.asarray(X, dtype=float))
        if self.closed:
            X = self.X[0] + np.mod(X - self.X[0], self.total_length)
        elif np.any(X < self.X[0] - 1e-12) or np.any(X > self.X[-1] + 1e-12):
            raise InputError(f"material coordinate outside the belt [{self.X[0]}, {self.X[-1]}] m")
        j = np.clip(np.searchsorted(self.X, X, side="right") - 1, 0, self.n_elements - 1)
        xi = np.clip((X - self.X[j]) / self.lengths[j], 0.0, 1.0)
        return j, xi


def uniform_mesh(length: float, n_elements: int, closed: bool = False) -> BeltMesh:
    """Equal elements over ``length`` (m)."""
    n = _check_count(n_elements)
    if not length > 0:
        raise InputError(f"belt length must be positive, got {length!r}")
    return BeltMesh(np.linspace(0.0, float(length), n + 1), closed)


def graded_segments(segment_lengths, counts, grading=None) -> np.ndarray:
    """Element boundaries of a belt made of consecutive segments (e.g. span, arc, span, arc).

    ``counts[k]`` elements on segment k. ``grading[k]`` (default 1) is the ratio of the middle
    element's length to the end elements' length on that segment: a symmetric geometric progression
    that is finer at both segment ends (the tangent points) and coarser in the middle.
    Returns boundaries from 0 to sum(segment_lengths).
    """
    segment_lengths = np.asarray(segment_lengths, float)
    counts = [_check_count(c) for c in counts]
    grading = [1.0] * len(counts) if grading is None else list(grading)
    pieces = []
    for Ls, n, g in zip(segment_lengths, counts, grading):
        pieces.append(Ls * _symmetric_progression(n, float(g)))
    bounds = [0.0]
    for p in pieces:
        bounds.extend(bounds[-1] + np.cumsum(p))
    return np.asarray(bounds)


def _symmetric_progression(n: int, g: float) -> np.ndarray:
    """n positive weights summing to 1, symmetric, growing geometrically from the ends to the middle
    with middle/end ratio g."""
    if n <= 2 or g == 1.0:
        return np.full(n, 1.0 / n)
    half = (n + 1) // 2
    r = g ** (1.0 / max(half - 1, 1))
    w_half = r ** np.arange(half)
    w = np.concatenate([w_half, w_half[: n - half][::-1]])
    return w / w.sum()


def _check_count(n) -> int:
    if isinstance(n, (bool, np.bool_)) or int(n) != n or int(n) < 1:
        raise InputError(f"element count must be a positive integer, got {n!r}")
    return int(n)
