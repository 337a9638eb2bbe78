"""The ``span`` model: a tensioned pinned–pinned beam of span L_sp (docs/model.md §0, §4.2).

Frequencies by equation (11),

    f_i = sqrt( EI/rho * (pi i^2 / (2 L_sp^2))^2 + F/rho * (i / (2 L_sp))^2 )            (11)

(EI whole belt in N m^2, F in N, rho in kg/m, f in Hz), or, with end springs or point masses
that (11) cannot express, by the linear tensioned-beam FE of :mod:`beltid.models.beam_fe` (the
ANCF span linearised about its straight equilibrium). The span length may differ per point (an
effective length that depends on tension).
"""

from __future__ import annotations

import numpy as np

from beltid.models.beam_fe import SpanBeam, mesh_with_nodes_at


def frequencies_eq11(tension_N, mode, span_m, rho_kg_m, EI_Nm2):
    """Equation (11): natural frequencies in Hz of the pinned–pinned pre-tensioned beam."""
    i = np.asarray(mode, dtype=float)
    F = np.asarray(tension_N, dtype=float)
    bend = EI_Nm2 / rho_kg_m * (np.pi * i**2 / (2 * span_m**2)) ** 2
    return np.sqrt(bend + F / rho_kg_m * (i / (2 * span_m)) ** 2)


_BEAMS: dict = {}
_MAX_BEAMS = 64


def beam(span_m, n_elements=24, nodes_at=()) -> SpanBeam:
    """Cached assembled FE span with nodes at the points ``nodes_at`` (point masses; see
    :func:`beltid.models.beam_fe.mesh_with_nodes_at`). Assembly is done once per geometry; the
    cache keeps the last ``_MAX_BEAMS`` geometries, since a fitted length or position changes at
    every evaluation."""
    key = (float(span_m), int(n_elements), tuple(sorted(float(x) for x in nodes_at)))
    if key not in _BEAMS:
        if len(_BEAMS) >= _MAX_BEAMS:
            _BEAMS.pop(next(iter(_BEAMS)))
        nodes = mesh_with_nodes_at(span_m, n_elements, key[2]) if key[2] else None
        _BEAMS[key] = SpanBeam(span_m, n_elements, nodes)
    return _BEAMS[key]


def frequencies_fe(tension_N, mode, span_m, rho_kg_m, EI_Nm2, *, k_theta=0.0, masses=(),
                   n_elements=None, extra=None):
    """Natural frequencies in Hz at each (tension, mode) point from the FE span (a node at each
    point mass); modes are numbered 1, 2, 3 ... in frequency order. ``span_m`` a length or one
    per point. ``n_elements`` default 24 (plus the refinement beside each point mass,
    :data:`beltid.models.beam_fe.MASS_REFINEMENT`). ``extra(parts) -> {"K", "M"}``: matrices
    the enabled effects add (their matrix hook, :meth:`beltid.models.beam_fe.SpanBeam.parts`)."""
    if n_elements is None:
        n_elements = 24
    F = np.asarray(tension_N, dtype=float)
    mode = np.asarray(mode, dtype=int)
    Ls = np.broadcast_to(np.asarray(span_m, dtype=float), F.shape)
    out = np.empty(F.shape)
    nmax = int(mode.max())
    at = [x for m, x in masses if m]
    pairs = np.stack([F.ravel(), Ls.ravel()], axis=1)
    for Fk, Lk in np.unique(pairs, axis=0):  # one eigen-solve per (tension, length)
        sel = (F == Fk) & (Ls == Lk)
        f = beam(Lk, n_elements, at).frequencies(EI_Nm2, Fk, rho_kg_m, nmax, k_theta, masses,
                                                extra)
        out[sel] = f[mode[sel] - 1]
    return out
