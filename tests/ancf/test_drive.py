"""Two-pulley drive: static tension, penalty insensitivity, mesh convergence, the odd/even split."""

import numpy as np
import pytest

from beltid.ancf import (build_drive, frf, linearise, modes, pinned_span_frequencies, span_point,
                         upper_span_frequencies)
from beltid.errors import InputError

EI, RHO, C = 5 * 9.6e-3, 0.096, 0.515


@pytest.mark.parametrize("F", [198.0, 693.0])
def test_drive_equilibrium_carries_span_tension(F):
    s = build_drive(F, 48)
    info = s.info["static_state"].info
    assert info["tension_N"]["upper"] == pytest.approx(F, rel=1e-3)
    assert info["tension_N"]["lower"] == pytest.approx(F, rel=1e-3)
    assert info["center_distance_m"] == pytest.approx(C, abs=1e-8)
    assert info["constraint_reaction"] < 1e-6          # the static regularisation carries no load
    assert info["max_penetration_m"] < 1e-3 * 0.027
    # the dynamic model (penalty-stick, no regularisation) is in equilibrium at the solved state too
    f = s.forces(s.q0, np.zeros(s.n_dof), 0.0)
    assert np.abs(f).max() < 1e-6 * 2 * F


def test_drive_fixed_belt_length_finds_its_centre_distance():
    s = build_drive(198.0, 32, belt_length=1.2)
    info = s.info["static_state"].info
    assert info["tension_N"]["upper"] == pytest.approx(198.0, rel=3e-3)
    assert 0.515 < info["center_distance_m"] < 0.5175


def test_span_frequencies_insensitive_to_penalty():
    """Penalty rule k_P = F/(r R^2): r in [1e-5, 1e-4] changes the span frequencies by < 0.1 %;
    far softer penalties (r = 1e-2, 0.27 mm penetration) do not."""
    f = {r: upper_span_frequencies(build_drive(198.0, 64, arc_elements=16, penetration_ratio=r), 3)
         for r in (1e-5, 1e-4, 1e-2)}
    assert np.abs(f[1e-5] / f[1e-4] - 1).max() < 1e-3
    assert np.abs(f[1e-2] / f[1e-4] - 1).max() > 5e-3


@pytest.mark.slow
def test_drive_frequencies_converged_and_mesh_position_insensitive():
    """Lift-off mesh, 32 elements per pulley arc: 128 vs 192 elements within 0.01 % (measured
    0.001 %; 0.01-0.04 % with the point contact scheme, whose lift-off edge was resolved only by the
    contact-point spacing), and shifting every node by 0.3 element lengths along the belt changes
    them by < 0.005 % (measured 1e-5; 0.02 % before)."""
    f128 = upper_span_frequencies(build_drive(198.0, 128, arc_elements=32), 3)
    f192 = upper_span_frequencies(build_drive(198.0, 192, arc_elements=48), 3)
    fsh = upper_span_frequencies(build_drive(198.0, 128, arc_elements=32, mesh_shift=0.3), 3)
    assert np.abs(f128 / f192 - 1).max() < 1e-4
    assert np.abs(fsh / f128 - 1).max() < 5e-5


def test_odd_even_split_from_longitudinal_coupling():
    """Sticking belt on held pulleys: symmetric span modes 1 and 3 couple, through the curved
    bending transitions at the span ends, with the stretch of the span and are raised ~8 % above
    (11); antisymmetric mode 2 is not. Letting the belt slide (frictionless) removes the split for
    the pair member that needs no slider motion."""
    fa = pinned_span_frequencies(EI, RHO, 198.0, C)
    stick = upper_span_frequencies(build_drive(198.0, 96, arc_elements=24), 3, method="dominant")
    rel = stick / fa - 1
    assert rel[0] > 0.05 and rel[2] > 0.05
    assert abs(rel[1]) < 0.01
    free = modes(build_drive(198.0, 96, arc_elements=24, friction="none"), 12)
    span1 = [f for f, k in zip(free.frequency_Hz, free.kind) if k.endswith("span-transverse")][0]
    assert span1 / fa[0] - 1 == pytest.approx(0.0, abs=0.01)
    # smaller bending stiffness -> shorter, flatter transitions -> the split nearly vanishes
    soft = upper_span_frequencies(build_drive(198.0, 96, arc_elements=24, EI=EI / 10), 3)
    fs = pinned_span_frequencies(EI / 10, RHO, 198.0, C)
    assert np.abs(soft / fs - 1).max() < 0.01


def test_transducer_mass_breaks_the_span_pair_and_lowers_upper_modes():
    """Symmetric drive: every span mode is an upper/lower pair with 50/50 shares. A 20 g mass on the
    upper span separates them: the upper-span modes then carry almost all the upper-span energy."""
    base, _, W0 = upper_span_frequencies(build_drive(198.0, 48), 3, full_output=True)
    m, _, W1 = upper_span_frequencies(build_drive(198.0, 48, point_masses=[(0.1, 0.020)]), 3, full_output=True)
    assert np.allclose(W0.max(axis=0), 0.5, atol=0.03)
    assert np.all(W1.max(axis=0) > 0.9)
    assert np.all(m < 0.95 * base)


def test_drive_complex_modes_and_frf():
    s = build_drive(396.0, 32, alpha=2.0, beta=1e-5)
    lin = linearise(s)
    md = modes(lin, 10, damped=True)
    assert np.all(md.damping_ratio > 0)
    # without the belt's Kelvin-Voigt cA only Rayleigh damping is left, on the belt alone: every
    # mode is damped less than alpha/(2 w) + beta w/2 (its full-Rayleigh value), since part of
    # its kinetic and strain energy sits in the undamped pulleys, slider and contact springs;
    # with no damping at all the modes are undamped to round-off
    for a, b, bound in ((2.0, 1e-5, True), (0.0, 0.0, False)):
        m0 = modes(linearise(build_drive(396.0, 32, alpha=a, beta=b, cA=0.0)), 10, damped=True)
        w = 2 * np.pi * np.asarray(m0.frequency_Hz)
        z = np.asarray(m0.damping_ratio)
        if bound:
            assert np.all(z > 0) and np.all(z < a / (2 * w) + b * w / 2), z
        else:
            assert np.all(np.abs(z) < 1e-6), z
    assert "upper-span-transverse" in md.kind and "pulley" in md.kind
    f = np.linspace(20, 200, 50)
    xf, xr = span_point(s, 0.05), span_point(s, C / 4)
    assert np.allclose(frf(lin, f, xf, xr), frf(lin, f, xf, xr, method="direct"), rtol=1e-6, atol=1e-12)


def test_static_and_ten_modes_of_32_element_drive():
    """Static + 10 modes of the 32-element drive (its wall time is in benchmarks/simulator.py,
    not asserted here): ten positive, sorted frequencies, the upper-span modes among them near
    (11) (within the 8 % odd/even split and the 0.6 % mesh error of 32 elements)."""
    s = build_drive(198.0, 32)
    md = modes(s, 10)
    f = np.asarray(md.frequency_Hz)
    assert f.size == 10 and np.all(f > 0) and np.all(np.diff(f) >= 0)
    fa = pinned_span_frequencies(EI, RHO, 198.0, C)
    span = upper_span_frequencies(s, 3)
    assert np.all(np.abs(span / fa - 1) < 0.12), span / fa


@pytest.mark.parametrize("bad", [dict(friction="sticky"), dict(n_elements=0), dict(n_elements=3),
                                 dict(pulleys="loose"), dict(tension=0.0), dict(slider="x"),
                                 dict(point_masses=[(2.0, 0.02)])])
def test_drive_bad_arguments(bad):
    kw = dict(tension=198.0, n_elements=32)
    kw.update(bad)
    with pytest.raises(InputError):
        build_drive(**kw)


def _upper_span_kick(s, amp=0.05):
    v0 = np.zeros(s.n_dof)
    for i in np.nonzero(s.node_region == "upper-span")[0]:
        v0[s.free_index[4 * i + 1]] = amp * np.sin(np.pi * s.q_ref[4 * i] / C)
    return v0


def test_lcp_friction_time_response_matches_penalty_stick():
    """friction="lcp" (Coulomb sticking forces by Lemke, the reference) and the penalty-stick law
    give the same free response of the kicked upper span (RK4, 1.2 ms; cA = 0 keeps RK4's step large)."""
    from beltid.ancf import integrate

    y = {}
    for law in ("penalty-stick", "lcp"):
        s = build_drive(198.0, 12, friction=law, cA=0.0, v_reg=1e-4 if law == "lcp" else 1e-3)
        r = integrate.rk4(s, s.q0, _upper_span_kick(s), 1.2e-3, 4e-6, output_every=10)
        P = s.point_operator(span_point(s, C / 2)).toarray()[1]
        y[law] = np.array([P @ s.expand(q) for q in r.q])
    swing = np.ptp(y["penalty-stick"])
    assert swing > 1e-5
    assert np.abs(y["lcp"] - y["penalty-stick"]).max() < 1e-2 * swing


def test_energy_shares_node_by_node_equal_the_projector_formulation():
    """classify resolves each node's position and slope pairs along the belt without building
    the projectors P_g: the shares (undamped real and damped complex shapes, a drive with a
    point mass) equal phi^H P_g M phi / phi^H M phi of the sparse projectors, and add up to 1."""
    from beltid.ancf.modes import _classify_by_projectors, classify

    s = build_drive(300.0, EI=0.01, n_elements=24, point_masses=[(0.15, 0.01)])
    lin = linearise(s)
    for shapes in (np.real(modes(lin, 20).shapes), modes(lin, 8, damped=True).shapes):
        shares, kinds = classify(s, lin.q_full, shapes)
        np.testing.assert_allclose(shares, _classify_by_projectors(s, lin.q_full, shapes),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(shares.sum(axis=1), 1.0, atol=1e-12)
        assert "upper-span-transverse" in kinds and "lower-span-transverse" in kinds
