"""Modal damping ratios of the ``span`` model with Rayleigh bending damping (docs/model.md (7), §4.4).

The span is the tensioned beam FE of :mod:`beltid.models.beam_fe` (the ANCF span linearised about
its straight equilibrium): K = EI K_b + F K_g (+ end springs), M = rho M_0 (+ point masses). The
Rayleigh damping of equation (7) acts on the belt elements only,

    C = alpha rho M_0 + beta EI K_b,

i.e. beta multiplies the bending stiffness, not the tension stiffness F K_g, and the point masses
(the shaker's transducer and mounting plate) are not damped. The hysteretic-damping effect
replaces K by K (1 + i eta). The damping ratios are those of the complex modes of (M, C, K) (dense
state-space eigenproblem, :func:`beltid.models.modal_damping.complex_modes_dense`, in the tests;
in the fits the same roots by Newton's method on the quadratic eigenproblem from the undamped
modes, :func:`~beltid.models.modal_damping.complex_modes_newton`, ten times faster); modes are
numbered 1, 2, 3 in frequency order, as in the frequency route. Kelvin-Voigt damping cA does not
enter: about the straight span the transverse motion does not stretch the belt to first order.
"""

from __future__ import annotations

import numpy as np


from beltid.models import span as span_model
from beltid.models.modal_damping import (DampingMatrices, TransducerEffects, complex_modes_newton,
                                         damping_ratio, undamped_modes)

#: Elements of the FE span. The damping ratios converge as h^4: against the closed form of the
#: pinned span (docs/model.md §4.4) 16 elements are 1.3e-4 (mode 3) off, 24 elements 2.5e-5, far
#: below the 1e-3 resolution of measured damping ratios; 16 keeps the fit fast.
N_ELEMENTS = 16


def span_matrices(F, *, span_m, rho, EI, k_theta=0.0, masses=(), n_elements=N_ELEMENTS,
                  extra=None):
    """:class:`DampingMatrices` of the FE span at tension F (N), whole-belt EI (N m^2), rho
    (kg/m), end springs k_theta (N m/rad) and point masses [(kg, m from the left pin)];
    ``extra(parts) -> {"K", "M", "C"}`` the enabled effects' matrix hook (K and M added to the
    model's, C to its damping beside Rayleigh's; beltid/effects/registry.py)."""
    # a node at every point mass (the kink it puts in the mode shapes)
    b = span_model.beam(span_m, n_elements, [x for m, x in masses if m], bool(k_theta))
    K, M = b.matrices(EI, F, rho, k_theta, masses, extra)
    ix = np.ix_(b.free, b.free)
    KM = EI * b.Kb[ix]
    MB = rho * b.M0[ix]
    C0 = np.zeros_like(M)
    if extra is not None:
        C0 = C0 + extra(b.parts(EI, F, rho)).get("C", 0.0)
    return DampingMatrices(M, K, MB, KM, C0)


def span_damping(F, n_modes, *, span_m, rho, EI, alpha, beta, eta=0.0, k_theta=0.0, masses=(),
                 n_elements=N_ELEMENTS):
    """(damping ratios, natural frequencies in Hz) of the first ``n_modes`` modes of the span."""
    mats = span_matrices(F, span_m=span_m, rho=rho, EI=EI, k_theta=k_theta, masses=masses,
                         n_elements=n_elements)
    w, phi = undamped_modes(mats, n_modes)
    lam = complex_modes_newton(mats, alpha, beta, eta, w, phi)
    return damping_ratio(lam), np.abs(lam) / (2 * np.pi)


class SpanDampingModel(TransducerEffects):
    """Callable ``(values, tension_N, mode) -> damping ratios`` of the span (module docstring).

    ``values`` holds ``alpha``, ``beta`` and effect parameters by their JSON names
    (``<effect>.<parameter>``), applied through the effect interface
    (:class:`beltid.effects.EffectSet`: effective tension, end springs, point masses, extra
    damping). Unless an effect places point masses, the rig's transducer ``transducer`` =
    (mass kg, position m) is attached.
    Matrices are cached per (tension, mass, spring); the damping parameters only recombine them.
    """

    def __init__(self, *, span_m, rho, EI, transducer=(0.0, 0.0), n_elements=N_ELEMENTS):
        self.span_m, self.rho, self.EI = float(span_m), float(rho), float(EI)
        self.transducer = (float(transducer[0]), float(transducer[1]))
        self.n_elements = int(n_elements)
        self._mats: dict = {}
        self.n_solves = 0


    def __call__(self, values, tension_N, mode):
        inputs = self._inputs(values, tension_N, mode)
        if inputs is None:
            return np.full(np.shape(tension_N), np.nan)
        v, es, F, mode, Feff = inputs
        k = es.end_springs()
        masses = self.masses(v, es)
        a, b, eta = float(v["alpha"]), float(v["beta"]), es.extra_damping()
        nmax = int(mode.max())
        extra = es.matrices if es.has_matrices() else None
        # the matrix effects' values are part of the cache key (their matrices depend on them)
        mkey = tuple(sorted((n, float(x)) for n, x in v.items() if "." in n
                            and any(e.matrices is not None and n.startswith(e.name + ".")
                                    for e in es.effects)))
        out = np.empty(F.shape)
        for Fk in np.unique(Feff):
            key = (float(Fk), masses, k, nmax, mkey)
            if key not in self._mats:
                mats = span_matrices(Fk, span_m=self.span_m, rho=self.rho, EI=self.EI,
                                     k_theta=k, masses=masses, n_elements=self.n_elements,
                                     extra=extra)
                self._mats[key] = (mats, *undamped_modes(mats, nmax))
            mats, w, phi = self._mats[key]
            lam = complex_modes_newton(mats, a, b, eta, w, phi)
            self.n_solves += 1
            sel = Feff == Fk
            out[sel] = damping_ratio(lam)[mode[sel] - 1]
        return out

    def close(self):
        pass


__all__ = ["N_ELEMENTS", "span_matrices", "span_damping", "SpanDampingModel"]
