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


def eq11_derivatives(tension_N, mode, span_m, rho_kg_m, EI_Nm2):
    """Equation (11) and its derivatives: {"f" (Hz), "EI" (Hz per N m^2 whole belt), "F" (Hz per
    N)} at each (tension, mode) point; from f^2 = EI/rho (pi i^2/(2 L^2))^2 + F/rho (i/(2 L))^2."""
    i = np.asarray(mode, dtype=float)
    f = frequencies_eq11(tension_N, mode, span_m, rho_kg_m, EI_Nm2)
    inv = 1.0 / (2 * rho_kg_m * np.maximum(f, 1e-300))
    return {"f": f, "EI": (np.pi * i**2 / (2 * span_m**2)) ** 2 * inv,
            "F": (i / (2 * span_m)) ** 2 * inv}


_BEAMS: dict = {}
_MAX_BEAMS = 64


def beam(span_m, n_elements=24, nodes_at=(), ends=False) -> SpanBeam:
    """Cached assembled FE span with nodes at the points ``nodes_at`` (point masses, forces,
    sensors) and, with ``ends``, refined at both ends (end springs; see
    :func:`beltid.models.beam_fe.mesh_with_nodes_at`). Assembly is done once per geometry; the
    cache keeps the last ``_MAX_BEAMS`` geometries, since a fitted length or position changes at
    every evaluation."""
    key = (float(span_m), int(n_elements), tuple(sorted(float(x) for x in nodes_at)), bool(ends))
    if key not in _BEAMS:
        if len(_BEAMS) >= _MAX_BEAMS:
            _BEAMS.pop(next(iter(_BEAMS)))
        nodes = (mesh_with_nodes_at(span_m, n_elements, key[2], ends=key[3])
                 if key[2] or key[3] else None)
        _BEAMS[key] = SpanBeam(span_m, n_elements, nodes)
    return _BEAMS[key]


def frequencies_fe(tension_N, mode, span_m, rho_kg_m, EI_Nm2, *, k_theta=0.0, masses=(),
                   n_elements=None, nodes_at=None, extra=None, ends=None):
    """Natural frequencies in Hz at each (tension, mode) point from the FE span (a node at each
    point mass); modes are numbered 1, 2, 3 ... in frequency order. ``span_m`` a length or one
    per point. ``n_elements`` default 24 (plus the refinement beside each point mass,
    :data:`beltid.models.beam_fe.MASS_REFINEMENT`). ``nodes_at``: the points with nodes instead
    of the masses' positions (the same mesh with and without masses, :func:`frequencies`).
    ``extra(parts) -> {"K", "M"}``: matrices the enabled effects add (their matrix hook,
    :meth:`beltid.models.beam_fe.SpanBeam.parts`). ``ends``: the mesh refined at both ends
    (default: where there are end springs)."""
    if n_elements is None:
        n_elements = 24
    F = np.asarray(tension_N, dtype=float)
    mode = np.asarray(mode, dtype=int)
    Ls = np.broadcast_to(np.asarray(span_m, dtype=float), F.shape)
    out = np.empty(F.shape)
    nmax = int(mode.max())
    at = [x for m, x in masses if m] if nodes_at is None else list(nodes_at)
    if np.ndim(span_m) == 0:
        # one length (every fit but a fitted per-point length): group by tension only, without
        # the row-wise unique's cost (a third of this function's overhead)
        groups = [(Fk, float(span_m)) for Fk in np.unique(F)]
    else:
        groups = np.unique(np.stack([F.ravel(), Ls.ravel()], axis=1), axis=0)
    for Fk, Lk in groups:  # one eigen-solve per (tension, length)
        sel = (F == Fk) & (Ls == Lk)
        b = beam(Lk, n_elements, at, bool(k_theta) if ends is None else ends)
        f = b.frequencies(EI_Nm2, Fk, rho_kg_m, nmax, k_theta, masses, extra)
        out[sel] = f[mode[sel] - 1]
    return out


def frequencies(tension_N, mode, span_m, rho_kg_m, EI_Nm2, *, k_theta=0.0, masses=(),
                n_elements=None, extra=None):
    """Natural frequencies in Hz of the span with end springs and point masses: equation (11)
    plus the FE span's change from the springs and masses,
    f = f_(11) + f_FE(k, masses) - f_FE(0, none), both FE spans on one mesh (nodes at the
    masses). Why the difference: it is exactly (11) where the springs and masses are zero, so
    the model is continuous as they appear (a spring of 1e-20 N m/rad had switched from (11) to
    the FE span, whose 1e-6 discretisation error then stood above a baseline the refit
    contained), and the FE's error on the smooth part of the modes cancels. ``extra``: the
    effects' matrix hook (:func:`frequencies_fe`), in the FE span with the springs and masses."""
    masses = [(m, x) for m, x in masses if m]
    f11 = frequencies_eq11(tension_N, mode, span_m, rho_kg_m, EI_Nm2)
    if not k_theta and not masses and extra is None:
        return f11
    at = [x for _, x in masses]
    kw = dict(n_elements=n_elements, nodes_at=at, ends=bool(k_theta))
    return (f11 + frequencies_fe(tension_N, mode, span_m, rho_kg_m, EI_Nm2, k_theta=k_theta,
                                 masses=masses, extra=extra, **kw)
            - _bare_fe(tension_N, mode, span_m, rho_kg_m, EI_Nm2, **kw))


_BARE: dict = {}


def _bare_fe(tension_N, mode, span_m, rho_kg_m, EI_Nm2, **kw):
    """:func:`frequencies_fe` without springs and masses on a given mesh, remembered: a global
    refit screens many springs and masses at one EI and one mass position, and this part of
    :func:`frequencies` is the same for all of them."""
    F, m = np.asarray(tension_N, dtype=float), np.asarray(mode, dtype=int)
    key = (F.tobytes(), m.tobytes(), np.asarray(span_m, dtype=float).tobytes(), float(rho_kg_m),
           float(EI_Nm2), kw.get("n_elements"), tuple(kw.get("nodes_at") or ()),
           bool(kw.get("ends")))
    got = _BARE.get(key)
    if got is None:
        if len(_BARE) >= 4 * _MAX_BEAMS:
            _BARE.pop(next(iter(_BARE)))
        got = _BARE[key] = frequencies_fe(F, m, span_m, rho_kg_m, EI_Nm2, **kw)
    return got.copy()


def derivatives(tension_N, mode, span_m, rho_kg_m, EI_Nm2, *, k_theta=0.0, masses=(),
                n_elements=None):
    """:func:`frequencies` and its exact derivatives ({"f", "EI", "F", "k_theta", "mass",
    "position"} as :func:`fe_derivatives`): those of (11) plus the FE span's change, the springs'
    and masses' own from the FE span with them (zero masses count)."""
    d11 = eq11_derivatives(tension_N, mode, span_m, rho_kg_m, EI_Nm2)
    at = [x for m, x in masses if m]
    kw = dict(n_elements=n_elements, nodes_at=at, ends=bool(k_theta))
    d = fe_derivatives(tension_N, mode, span_m, rho_kg_m, EI_Nm2, k_theta=k_theta,
                       masses=masses, **kw)
    if not k_theta and not at:
        d.update(d11)
        return d
    d0 = fe_derivatives(tension_N, mode, span_m, rho_kg_m, EI_Nm2, **kw)
    for k in ("f", "EI", "F"):
        d[k] = d11[k] + d[k] - d0[k]
    return d


def fe_derivatives(tension_N, mode, span_m, rho_kg_m, EI_Nm2, *, k_theta=0.0, masses=(),
                   n_elements=None, nodes_at=None, ends=False):
    """The FE span's frequencies (as :func:`frequencies_fe`, one span length) and their exact
    first-order derivatives at each (tension, mode) point (:meth:`SpanBeam.sensitivities`):
    {"f", "EI", "F", "k_theta"} arrays like ``tension_N``, {"mass", "position"} arrays
    (n_masses, n_points). Zero masses count (their derivatives say what a mass there would do)
    but put no node in the mesh (``nodes_at``: the points with nodes instead)."""
    if n_elements is None:
        n_elements = 24
    F = np.asarray(tension_N, dtype=float)
    mode = np.asarray(mode, dtype=int)
    nmax = int(mode.max())
    b = beam(float(span_m), n_elements,
             [x for m, x in masses if m] if nodes_at is None else list(nodes_at), ends)
    nm = len(masses)
    out = {k: np.empty(F.shape) for k in ("f", "EI", "F", "k_theta")}
    out["mass"], out["position"] = np.empty((nm,) + F.shape), np.empty((nm,) + F.shape)
    for Fk in np.unique(F):
        sel = F == Fk
        d = b.sensitivities(EI_Nm2, Fk, rho_kg_m, nmax, k_theta, masses)
        ix = mode[sel] - 1
        for k in ("f", "EI", "F", "k_theta"):
            out[k][sel] = d[k][ix]
        out["mass"][:, sel] = d["mass"][:, ix]
        out["position"][:, sel] = d["position"][:, ix]
    return out
