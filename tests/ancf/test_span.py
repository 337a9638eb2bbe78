"""Pinned span: tension, convergence to equation (11), Rayleigh complex modes, FRFs; belt-weight vs (10)."""

import numpy as np
import pytest

from beltid.ancf import (build_belt_weight, build_span, frf, linearise, modes, one_dof_from_EA,
                         pinned_span_frequencies, solve_static, span_point, upper_span_frequencies)
from beltid.ancf.frf import frf_vectors, point_vectors
from beltid.errors import ConvergenceError, InputError

EI, RHO, LSP = 5 * 9.6e-3, 0.096, 0.515


@pytest.mark.parametrize("mode", ["prestretch", "end-force"])
@pytest.mark.parametrize("F", [198.0, 693.0])
def test_span_axial_force_equals_tension(F, mode):
    s = build_span(F, LSP, 8, tension_mode=mode, gravity=(mode == "end-force"))
    st = solve_static(s)
    X = np.linspace(0.05, 0.45, 5)
    if mode == "prestretch":
        assert np.allclose(s.axial_force(st.q_full, X), F, rtol=1e-10)
    else:  # with gravity sag: the axial force at the sliding end is F; it varies by ~rho g sag elsewhere
        end = s.info["upper_span"]["X1"]
        assert s.axial_force(st.q_full, [end])[0] == pytest.approx(F, rel=1e-6)
        assert st.info["tension_N"]["span"] == pytest.approx(F, rel=1e-4)


def test_span_frequencies_converge_to_eq11_at_fourth_order():
    """Cubic Hermite elements: the error of f_i falls as h^4 (measured rates 4.2-4.8 for modes 1-3 from 4 to 16 elements)."""
    F = 198.0
    fa = pinned_span_frequencies(EI, RHO, F, LSP)
    errs = np.array([upper_span_frequencies(build_span(F, LSP, n), 3) / fa - 1 for n in (4, 8, 16)])
    assert np.all(errs > 0)                     # conforming elements: frequencies from above
    rates = np.log2(errs[:-1] / errs[1:])
    assert np.all(rates > 3.7), rates
    assert np.all(rates < 5.0), rates
    assert np.abs(errs[-1]).max() < 5e-4 * 0.1   # 16 elements: < 0.005 % (target 0.05 % at 8)
    assert np.abs(errs[1]).max() < 5e-4


def test_stretch_convention():
    """'unstretched' parameters: the stretched span is lighter (rho/lambda) and stiffer in bending."""
    F = 693.0
    s = build_span(F, LSP, 16, parameters="unstretched")
    lam = s.info["stretch"]
    fa = pinned_span_frequencies(EI * lam**3, RHO / lam, F, LSP)
    assert np.allclose(upper_span_frequencies(s, 3), fa, rtol=2e-5)
    f_def = upper_span_frequencies(build_span(F, LSP, 16), 3)
    assert np.all(upper_span_frequencies(s, 3) / f_def - 1 > 1e-3)   # ~eps/2 = 0.23 % higher


@pytest.mark.parametrize("alpha,beta", [(2.0, 0.0), (0.0, 2e-5), (1.5, 1e-5)])
def test_rayleigh_damped_complex_modes(alpha, beta):
    s = build_span(396.0, LSP, 12, alpha=alpha, beta=beta, cA=0.0)
    # classical Rayleigh damping of the linearised model: xi = alpha/(2 w) + beta w / 2
    m = modes(linearise(s, rayleigh="tangent"), 6, damped=True)
    w = 2 * np.pi * m.frequency_Hz
    assert np.allclose(m.damping_ratio, alpha / (2 * w) + beta * w / 2, rtol=1e-6, atol=1e-12)
    # docs/model.md (7): beta acts on K_M only -> xi = alpha/(2w) + beta w_b^2/(2w), w_b^2 = phi^T K_M phi / phi^T M phi
    lin = linearise(s)
    mu = modes(lin, 6)
    KM = s._tKM.to_csr(s.free_index, s.n_dof).toarray()
    V = mu.shapes
    wb2 = np.einsum("ij,ik,kj->j", V, KM, V) / np.einsum("ij,ik,kj->j", V, lin.M, V)
    w = 2 * np.pi * mu.frequency_Hz
    md = modes(lin, 6, damped=True)
    assert np.allclose(md.damping_ratio, alpha / (2 * w) + beta * wb2 / (2 * w), rtol=1e-3, atol=1e-9)
    assert np.allclose(md.frequency_Hz, mu.frequency_Hz, rtol=1e-6)


def test_hysteretic_loss_factor_adds_eta_over_two():
    s = build_span(396.0, LSP, 10, cA=0.0)
    m = modes(linearise(s, eta=0.02), 5, damped=True)
    tr = [i for i, k in enumerate(m.kind) if k == "upper-span-transverse"]
    assert np.allclose(m.damping_ratio[tr], 0.01, rtol=1e-3)


def test_frf_modal_equals_direct_and_modal_superposition():
    s = build_span(297.0, LSP, 10, alpha=3.0, beta=2e-5, point_masses=[(0.05, 0.02)])
    lin = linearise(s, rayleigh="tangent")
    f = np.linspace(5.0, 400.0, 500)
    xf, xr = span_point(s, 0.05), [span_point(s, LSP / 4), span_point(s, LSP / 2)]
    H = frf(lin, f, xf, xr)
    Hd = frf(lin, f, xf, xr, method="direct")
    assert np.abs(H - Hd).max() < 1e-8 * np.abs(Hd).max()
    # proportional damping: superposition of undamped modes with xi_r
    b = point_vectors(lin, xf)[0]
    c = point_vectors(lin, xr)
    m = modes(lin, lin.n_dof)
    V = m.shapes / np.sqrt(np.einsum("ij,ik,kj->j", m.shapes, lin.M, m.shapes))
    w = 2 * np.pi * m.frequency_Hz
    W = 2 * np.pi * f
    Hs = np.einsum("rm,m,fm->fr", c @ V, V.T @ b,
                   1.0 / (w**2 - W[:, None] ** 2 + 2j * m.damping_ratio * w * W[:, None]))
    assert np.abs(H - Hs).max() < 1e-6 * np.abs(Hs).max()
    # the peak sits at the first transverse mode
    k = np.argmax(np.abs(H[:, 1]))
    assert f[k] == pytest.approx(upper_span_frequencies(lin, 1)[0], abs=1.0)


def test_frf_quantities_and_bad_input():
    s = build_span(297.0, LSP, 6, alpha=1.0)
    f = np.array([10.0, 50.0])
    H = frf(s, f, 0.1, 0.2)
    A = frf(s, f, 0.1, 0.2, quantity="accelerance")
    assert np.allclose(A, -(2 * np.pi * f) ** 2 * H)
    with pytest.raises(InputError):
        frf(s, f, 0.1, 0.2, quantity="velocityish")
    with pytest.raises(InputError):
        frf(s, [-1.0], 0.1, 0.2)
    with pytest.raises(InputError):
        frf(s, f, 0.1, 5.0)                 # outside the belt


@pytest.mark.parametrize("bad", [dict(n_elements=0), dict(n_elements=2.5), dict(tension=-1.0),
                                 dict(tension_mode="magic"), dict(parameters="other")])
def test_span_bad_arguments(bad):
    kw = dict(tension=198.0, span_length=LSP, n_elements=4)
    kw.update(bad)
    with pytest.raises(InputError):
        build_span(**kw)


def test_static_failure_raises_convergence_error_with_residual():
    s = build_belt_weight(0.3, 66.4, 4, gravity=True)
    with pytest.raises(ConvergenceError, match="residual norm"):
        solve_static(s, max_iter=1)


@pytest.mark.parametrize("L,f0,delta", [(0.2, 16.9, 0.007), (0.39, 12.5, 0.005)])
def test_belt_weight_reproduces_one_dof_model(L, f0, delta):
    """EA = w0^2 m L, cA = 2 delta m L w0 (10): the ANCF specimen gives the 1-DOF frequency and damping
    ratio with the belt's own mass added by Rayleigh (m_eff = m + rho L / 3)."""
    m_kg = 66.4
    w0 = 2 * np.pi * f0
    EA, cA = w0**2 * m_kg * L, 2 * delta * m_kg * L * w0
    s = build_belt_weight(L, m_kg, 4, EA=EA, cA=cA)
    md = modes(s, 3, damped=True)
    i = md.kind.index("longitudinal")
    f_ref, z_ref = one_dof_from_EA(EA, cA, L, m_kg, RHO)
    assert md.frequency_Hz[i] == pytest.approx(f_ref, rel=1e-7)
    assert md.damping_ratio[i] == pytest.approx(z_ref, rel=1e-6)
    # and the correction is resolved: without it the frequency would be off by ~rho L/(6 m)
    assert abs(md.frequency_Hz[i] / f0 - 1) > 0.5 * RHO * L / (6 * m_kg)
    # gravity pre-stretch stiffens the Green-strain spring by ~3 m g / EA (documented)
    sg = build_belt_weight(L, m_kg, 4, EA=EA, cA=cA, gravity=True)
    solve_static(sg)
    fg = modes(sg, 1, damped=True).frequency_Hz[0]
    assert fg / md.frequency_Hz[i] - 1 == pytest.approx(1.5 * m_kg * 9.81 / EA, rel=0.1)
