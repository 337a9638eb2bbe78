"""Linearisation about an equilibrium: M, tangent stiffness K_t, tangent damping C_t (docs/model.md §3).

``K_t = -df/dq`` and ``C_t = -df/dv`` of the system protocol at ``(q_eq, v = 0)``, i.e.
``K_t = d(f_l + K_M e - Q_contact)/de`` and ``C_t = alpha M + beta K_M + d f_c/de' + contact damping``
(+ the regularised friction's tangential damping when that law is active).

Options:

* ``eta``: hysteretic loss factor, ``K_t -> K_t (1 + i eta)`` (frequency-independent; meaningful in
  the frequency domain: FRFs and complex modes).
* ``rayleigh="bending"`` (default, docs/model.md (7)): the beta term damps the bending stiffness K_M only.
  ``rayleigh="tangent"``: replace ``beta K_M`` by ``beta K_t`` (classical Rayleigh damping of the
  linearised model, for which every mode has xi = alpha/(2 omega) + beta omega/2 when alpha acts on
  the whole mass; see :func:`linearise`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from .system import triplets_to_csr


@dataclass
class LinearModel:
    """Linearised model over the system's free DOFs (dense arrays; small systems)."""

    system: object
    q_full: np.ndarray
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    eta: float = 0.0

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    @property
    def K_complex(self):
        return self.K * (1.0 + 1j * self.eta) if self.eta else self.K


def linearise(system, state=None, *, eta: float = 0.0, rayleigh: str = "bending", t: float = 0.0) -> LinearModel:
    """Tangent matrices of ``system`` at ``state`` (a StaticState, a full-coordinate vector, or None
    for the system's reference configuration, which solve_static sets to the equilibrium).

    ``rayleigh="tangent"`` uses ``alpha M + beta K_t`` with the *whole* mass matrix M (point masses
    and rigid bodies included) instead of the belt-element Rayleigh matrix of docs/model.md (7).
    """
    if rayleigh not in ("bending", "tangent"):
        raise InputError(f"unknown rayleigh option {rayleigh!r}; choose 'bending' or 'tangent'")
    if not eta >= 0:
        raise InputError(f"loss factor eta must be non-negative, got {eta!r}")
    if state is None:
        q_full = system.q_ref.copy()
    elif hasattr(state, "q_full"):
        q_full = np.asarray(state.q_full, float)
    else:
        q_full = np.asarray(state, float)
    tK, tC = system.jacobian_triplets(q_full, np.zeros(system.n_full), t)
    n = system.n_dof
    K = triplets_to_csr(tK, system.free_index, n, dense=True)
    C = triplets_to_csr(tC, system.free_index, n, dense=True)
    M = system.mass_matrix().toarray()
    if rayleigh == "tangent":
        CR = triplets_to_csr(system._tCR, system.free_index, n, dense=True)
        C = C - CR + system.props.alpha * M + system.props.beta * K
    return LinearModel(system, q_full, M, K, C, float(eta))


def as_sparse(lin: LinearModel):
    return sp.csr_matrix(lin.M), sp.csr_matrix(lin.K), sp.csr_matrix(lin.C)
