"""The drive's upper-span frequencies are smooth, monotone functions of EI (what the EI fit needs).

With point-wise stiff penalty contact (the docs/model.md reference scheme, ``contact_scheme="points"``)
the lift-off point of the belt, which clamps the span, jumped by a contact-point spacing as EI
changed: frequencies fell by up to 2 % when EI rose by 13 % (32 elements), 0.6 % at 64 and
0.17 % at 128. The continuous contact integral plus the lift-off mesh (nodes at the predicted
contact edge, moving with EI) make them smooth; see beltid/ancf/NOTES.md.
"""

import numpy as np
import pytest

from beltid.ancf import build_drive, upper_span_frequencies
from beltid.ancf.contact import segment_integrals

RIG = dict(pulleys="free", friction="penalty-stick")     # the fit's configuration


def _scan(F, EIs, n, **kw):
    out, state = [], None
    for EI in EIs:
        s = build_drive(F, n, EI=EI, initial_state=state, **RIG, **kw)
        state = s.info["static_state"]
        out.append(upper_span_frequencies(s, 3))
    return np.array(out)


@pytest.mark.parametrize("F", [198.0, 693.0])
def test_frequencies_monotone_and_smooth_in_EI(F):
    """Default mesh (96 elements), EI = 0.005-0.1 N m^2 on 15 points: every step raises all three
    frequencies, and the relative second differences stay at the curve's own curvature (measured
    max 0.14 % for mode 3 at 198 N, 0.02 % at 693 N; the point scheme had 1.8-2.7 %)."""
    EIs = np.linspace(0.005, 0.1, 15)
    f = _scan(F, EIs, 96)
    step = np.diff(f, axis=0) / f[:-1]
    assert step.min() > 0.0, step.min(axis=0)
    d2 = np.abs(np.diff(f, 2, axis=0)) / f[1:-1]
    assert d2.max() < 2.5e-3


def test_frequencies_smooth_at_fine_scale():
    """+-4 % around EI = 0.01 N m^2 (the fitted value) on 9 points: the frequencies follow a
    quadratic in EI to < 2e-7 relative (measured 2e-8; the fixed graded mesh 2e-5, the point
    scheme jumps of 1e-3)."""
    EIs = 0.01 * np.linspace(0.96, 1.04, 9)
    f = _scan(198.0, EIs, 64)
    for k in range(3):
        p = np.polyfit(EIs, f[:, k], 2)
        assert np.abs(np.polyval(p, EIs) / f[:, k] - 1).max() < 2e-7


def test_reference_point_scheme_still_available_and_jumps():
    """The docs/model.md reference (5 points per element, point law) stays selectable; on the old
    32-element mesh it shows the jump this module guards against (mode 2 falls 2 %)."""
    kw = dict(contact_scheme="points", contact_points=5, liftoff_mesh=False, arc_elements=5,
              arc_grading=1.0, span_grading=3.0)
    f = _scan(198.0, [0.0148, 0.0167], 32, **kw)
    assert f[1, 1] < 0.99 * f[0, 1]


def test_warm_start_does_not_change_the_result():
    """Continuation (initial_state from another EI, on a mesh that has moved) gives the cold-start
    frequencies to the round-off of the statics."""
    cold = build_drive(396.0, 64, EI=0.06, **RIG)
    start = build_drive(396.0, 64, EI=0.015, **RIG).info["static_state"]
    warm = build_drive(396.0, 64, EI=0.06, initial_state=start, **RIG)
    assert np.abs(upper_span_frequencies(warm, 3) / upper_span_frequencies(cold, 3) - 1).max() < 1e-7
    assert warm.info["static_state"].info["tension_N"]["upper"] == pytest.approx(396.0, rel=1e-4)


def test_segment_integrals_are_continuous_with_consistent_derivatives():
    """Penalty integral over the linear interpolant of the gaps: P = dU/dg, H = dP/dg and dH =
    dH/dg (finite differences), all continuous when a gap crosses zero."""
    rng = np.random.default_rng(3)
    G = rng.normal(0.0, 1.0, (200, 9))
    P, H, dH = segment_integrals(G, jacobians=True)
    h = 1e-7
    for j in range(9):
        e = np.zeros(9)
        e[j] = h
        Pp, Hp, _ = segment_integrals(G + e)
        Pm, Hm, _ = segment_integrals(G - e)
        assert np.allclose((Pp - Pm) / (2 * h), H[:, :, j], atol=1e-6)
        ok = np.all(np.abs(G) > 1e-5, axis=1)          # away from the kinks of dH
        assert np.allclose(((Hp - Hm) / (2 * h))[ok], dH[ok][:, :, :, j], atol=1e-5)
    # continuity across g = 0 of one point, the other gaps fixed
    G0 = np.array([[1.0, 0.5, 0.0, -0.5, 2.0]])
    a, b = G0.copy(), G0.copy()
    a[0, 2], b[0, 2] = 1e-12, -1e-12
    for x, y in zip(segment_integrals(a)[:2], segment_integrals(b)[:2]):
        assert np.allclose(x, y, atol=1e-10)
    # fully penetrating: the consistent (hat-function) quadrature of k g
    P1, H1, _ = segment_integrals(np.full((1, 5), 2.0))
    assert np.allclose(P1, 2.0 * np.array([0.5, 1, 1, 1, 0.5]))
    assert np.allclose(H1.sum(axis=2), [0.5, 1, 1, 1, 0.5])


def test_fit_solver_lattice_interpolation_is_accurate_and_differentiable():
    """DriveFrequencySolver (the fit's drive model) interpolates between exact solves on a 20 %
    lattice in EI with the nodes' analytic derivatives (cubic Hermite in ln EI): within 5e-5 of
    the exact frequencies at 32 elements (measured 1.6e-5, 2.7e-6 with a 10 % lattice: the h^4
    law; at 96 elements, whose curves are smoother, 5e-8 against 4e-8, the round-off floor), its
    derivative (``jacobian_EI``) is the derivative of the interpolant (difference quotient at
    the least-squares step ~1.5e-8 N m^2/rib), free of the exact solves' ~5e-9 round-off noise,
    and close to the exact model's derivative."""
    from beltid.io import load_config
    from beltid.models.drive import DriveFrequencySolver

    cfg = load_config()
    lat = DriveFrequencySolver(cfg, elements=32)
    exact = DriveFrequencySolver(cfg, elements=32, lattice=0)
    F, mode = np.array([198.0, 198.0, 693.0]), np.array([1, 3, 1])
    EI = 0.0113
    assert np.abs(lat(F, mode, EI) / exact(F, mode, EI) - 1).max() < 5e-5
    h = 5 * 1.49e-8
    d_small = (lat(F, mode, EI + h) - lat(F, mode, EI - h)) / (2 * h)
    assert np.allclose(lat.jacobian_EI(F, mode, EI), d_small, rtol=1e-4)
    d_exact = exact.jacobian_EI(F, mode, EI)
    assert np.abs(lat.jacobian_EI(F, mode, EI) - d_exact).max() < 0.3 * np.abs(d_exact).max()
    assert lat.interpolation_nodes == 4          # two nodes per tension, one interval
