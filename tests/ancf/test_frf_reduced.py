"""The reduced (rational Krylov) FRF sweep against an independent reference: a dense complex solve
of (K - w^2 M + i w C) x = b at every line (numpy's LAPACK gesv, no code shared with the sweep),
on drives and spans over seeded random bands, line counts, tensions, damping (down to sharp
peaks), a loss factor, a point mass and two forces. The error is measured at every line, not only
at the sweep's own check lines, relative to each response's peak |H| in the band."""

import numpy as np
import pytest

from beltid.ancf import build_drive, build_span, frf, linearise, span_point
from beltid.ancf.frf import frf_vectors, point_vectors
from beltid.ancf.frf_reduced import reduced_frf
from beltid.defaults import FRF_REDUCED_TOL

C = 0.515


def _direct(lin, w, b, c):
    """Reference: one dense solve per line (numpy.linalg.solve, batched over the lines)."""
    Z = (lin.K_complex[None] - (w ** 2)[:, None, None] * lin.M[None]
         + 1j * w[:, None, None] * lin.C[None])
    x = np.linalg.solve(Z, np.broadcast_to(b.T.astype(complex), (w.size,) + b.T.shape))
    return np.einsum("rn,fnk->frk", c, x)


def _error(H, Href):
    return float((np.abs(H - Href) / np.abs(Href).max(0)[None]).max())


_DRIVES = {}


def _drive(n_el, F, alpha, beta, eta, masses):
    key = (n_el, F, alpha, beta, eta, masses)
    if key not in _DRIVES:
        s = build_drive(F, n_el, alpha=alpha, beta=beta, point_masses=masses)
        _DRIVES[key] = (s, linearise(s, eta=eta))
    return _DRIVES[key]


CASES = [  # elements, tension (N), alpha (1/s), beta (s), eta, point masses ((m, kg),)
    (32, 396.0, 2.0, 1e-5, 0.0, ()),
    (32, 198.0, 0.3, 1e-6, 0.0, ()),          # light damping: sharp, near-double peaks
    (24, 594.0, 2.0, 1e-5, 0.02, ()),         # complex K
    (32, 396.0, 1.0, 5e-6, 0.0, ((0.2, 0.03),)),
]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("seed", range(4))
def test_reduced_sweep_matches_direct_solves_at_every_line(case, seed):
    rng = np.random.default_rng(100 * seed + CASES.index(case))
    s, lin = _drive(*case)
    lo = rng.uniform(1.0, 120.0)
    hi = lo + rng.uniform(20.0, 300.0)
    lines = int(rng.choice([40, 200, 700, 1500]))
    f = np.linspace(lo, hi, lines)
    w = 2 * np.pi * f
    xs = span_point(s, rng.uniform(0.02, 0.2) * C)
    b = point_vectors(lin, [xs])
    c = point_vectors(lin, [span_point(s, x * C) for x in rng.uniform(0.1, 0.9, 2)])
    # bands of at most 300 Hz hold at most 13 of the drive's modes: the sweep must not decline
    H, info = reduced_frf(lin.K_complex, lin.M, lin.C, b, c, w)
    err = _error(H, _direct(lin, w, b, c))
    assert info.max_error < FRF_REDUCED_TOL
    assert err < 10 * FRF_REDUCED_TOL, (err, info)
    assert info.n_basis < lin.n_dof


def test_two_forces_and_unsorted_lines():
    s, lin = _drive(32, 396.0, 2.0, 1e-5, 0.0, ())
    b = point_vectors(lin, [span_point(s, 0.03), span_point(s, 0.3)])
    c = point_vectors(lin, [span_point(s, 0.2), span_point(s, 0.4)])
    f = np.random.default_rng(3).permutation(np.linspace(5.0, 300.0, 400))
    w = 2 * np.pi * f
    H, info = reduced_frf(lin.K, lin.M, lin.C, b, c, w)
    assert H.shape == (400, 2, 2)
    assert _error(H, _direct(lin, w, b, c)) < 10 * FRF_REDUCED_TOL
    # reciprocity of the symmetric drive: H_ij = H_ji for the same pair of points
    bc = point_vectors(lin, [span_point(s, 0.03), span_point(s, 0.2)])
    Hp, _ = reduced_frf(lin.K, lin.M, lin.C, bc, bc, w)
    assert np.abs(Hp[:, 0, 1] - Hp[:, 1, 0]).max() < 1e-7 * np.abs(Hp).max()


def test_span_model_and_auto_choice():
    s = build_span(396.0, C, 32, alpha=1.0, beta=5e-6)
    lin = linearise(s)
    f = np.linspace(5.0, 600.0, 1500)
    H, info = frf(lin, f, 0.05, [0.2, 0.4], full_output=True)
    assert info["solver"] == "reduced" and lin.n_dof >= 100
    b = point_vectors(lin, [0.05])
    c = point_vectors(lin, [0.2, 0.4])
    assert _error(H[:, :, None], _direct(lin, 2 * np.pi * f, b, c)) < 10 * FRF_REDUCED_TOL


def test_wide_band_falls_back_to_the_exact_expansion_and_says_so():
    s, lin = _drive(32, 396.0, 2.0, 1e-5, 0.0, ())
    f = np.linspace(1.0, 4000.0, 300)       # nearly every mode of the 32-element drive
    xf, xr = span_point(s, 0.03), span_point(s, 0.3)
    H, info = frf(lin, f, xf, xr, method="reduced", full_output=True)
    assert info["solver"] == "modal" and "reduced basis" in info["reduced_declined"]
    b, c = point_vectors(lin, [xf]), point_vectors(lin, [xr])
    assert _error(H[:, None, None], _direct(lin, 2 * np.pi * f, b, c)) < 1e-7


def test_sturm_count_equals_the_eigenvalue_count():
    import scipy.linalg as sla

    from beltid.ancf.frf_reduced import _Pencil

    s, lin = _drive(32, 396.0, 2.0, 1e-5, 0.0, ((0.2, 0.03),))
    fn = np.sqrt(np.abs(sla.eigh(lin.K, lin.M, eigvals_only=True))) / (2 * np.pi)
    Z = _Pencil(lin.K, lin.M, lin.C)
    for lo, hi in ((5.0, 300.0), (100.0, 200.0), (0.0, 3000.0), (301.0, 302.0)):
        assert Z.modes_between(2 * np.pi * lo, 2 * np.pi * hi) == int(((fn >= lo) & (fn <= hi)).sum())


def test_frf_vectors_solvers_agree_and_report():
    s, lin = _drive(32, 396.0, 2.0, 1e-5, 0.0, ())
    f = np.linspace(5.0, 300.0, 500)
    b = point_vectors(lin, [span_point(s, 0.03)])
    c = point_vectors(lin, [span_point(s, 0.3)])
    Hr, ir = frf_vectors(lin, f, b, c, full_output=True)
    Hm, im = frf_vectors(lin, f, b, c, method="modal", full_output=True)
    assert ir["solver"] == "reduced" and im["solver"] == "modal"
    assert ir["n_basis"] < lin.n_dof and ir["max_measured_error"] < ir["tol"]
    assert _error(Hr, Hm) < 10 * FRF_REDUCED_TOL
    with pytest.raises(ValueError, match="unknown FRF method"):
        frf_vectors(lin, f, b, c, method="krylov")


def test_resonance_near_a_point_on_a_coarse_grid():
    """A case found while building the sweep: 50 lines over 20-200 Hz, where the reduced model
    was 1.6e-7 of the peak off at the 126 Hz pair's resonance while the checks measured 5e-9:
    the symmetric complex-mode shortcut diag(1/a) P^T (whose normalisations a_r nearly vanish
    for a near-double pair) had lost it; the reduced model now uses its left eigenvectors."""
    s, lin = _drive(32, 396.0, 2.0, 1e-5, 0.0, ())
    w = 2 * np.pi * np.linspace(20.0, 200.0, 50)
    b = point_vectors(lin, [span_point(s, 0.05)])
    c = point_vectors(lin, [span_point(s, C / 4)])
    H, info = reduced_frf(lin.K, lin.M, lin.C, b, c, w)
    assert _error(H, _direct(lin, w, b, c)) < 10 * FRF_REDUCED_TOL, info


@pytest.mark.parametrize("scale", [1e-9, 1e9])
def test_linear_in_the_force_whatever_its_scale(scale):
    """H(a b) = a H(b): the basis does not depend on the vectors' units (each column is scaled
    to unit length before the rank decision)."""
    s, lin = _drive(32, 396.0, 2.0, 1e-5, 0.0, ())
    w = 2 * np.pi * np.linspace(5.0, 300.0, 300)
    b = point_vectors(lin, [span_point(s, 0.05)])
    c = point_vectors(lin, [span_point(s, 0.3)])
    H1, _ = reduced_frf(lin.K, lin.M, lin.C, b, c, w)
    Hs, _ = reduced_frf(lin.K, lin.M, lin.C, scale * b, c, w)
    assert _error(Hs / scale, H1) < 10 * FRF_REDUCED_TOL
