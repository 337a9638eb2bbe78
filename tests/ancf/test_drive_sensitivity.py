"""Eigenvalue sensitivities of the drive (beltid/models/drive_sensitivity.py) against finite
differences of full solves, the warm-started statics against cold ones, and the damping-ratio
sensitivities of complex modes against differences in alpha and beta."""

import numpy as np
import pytest

from beltid.ancf import build_drive, build_span, linearise, upper_span_frequencies
from beltid.io import load_config
from beltid.models.drive import _solve_linear, drive_options
from beltid.models.drive_sensitivity import damping_sensitivities, upper_span_sensitivity

CFG = load_config()
OPTS = drive_options(CFG, 32)          # rig configuration: pulleys free, lift-off mesh


def _fd(F, EI, method, rel=1e-3, **kw):
    """Central difference of full solves (continuation from EI), d f/d EI (Hz per N m^2)."""
    opts = {**OPTS, **kw}
    st = build_drive(F, EI=EI, **opts).info["static_state"]
    fp = upper_span_frequencies(build_drive(F, EI=EI * (1 + rel), initial_state=st, **opts), 3,
                                method=method)
    fm = upper_span_frequencies(build_drive(F, EI=EI * (1 - rel), initial_state=st, **opts), 3,
                                method=method)
    return (fp - fm) / (2 * rel * EI)


@pytest.mark.parametrize("F, EI, method", [(198.0, 0.01, "weighted"), (693.0, 0.03, "dominant")])
def test_frequency_sensitivity_matches_finite_differences(F, EI, method):
    """d f_k/d EI of the upper-span orders (statics, belt-length matching, moving lift-off mesh
    and pair weights included) equals the difference quotient of exact solves. Measured agreement
    ~1e-6 relative at 32 elements; the difference quotient itself carries ~1e-5 (round-off of
    the solves over a 0.2 % step, truncation)."""
    s = build_drive(F, EI=EI, **OPTS)
    f, df = upper_span_sensitivity(s, 3, method=method)
    np.testing.assert_allclose(f, upper_span_frequencies(s, 3, method=method), rtol=1e-12)
    fd = _fd(F, EI, method)
    np.testing.assert_allclose(df, fd, rtol=2e-4)
    # the statics' change matters: the fixed-geometry term K_M/EI alone is far off
    from beltid.ancf import modes as modes_fn

    lin = linearise(s)
    m = modes_fn(lin, 40)
    KM = s._tKM.to_csr(s.free_index, lin.n_dof).toarray() / EI
    geo = np.einsum("ij,ik,kj->j", m.shapes, KM, m.shapes) / np.einsum("ij,ik,kj->j", m.shapes,
                                                                       lin.M, m.shapes)
    assert np.all(np.isfinite(geo))
    _, _, info = upper_span_sensitivity(s, 3, method=method, full_output=True)
    sel = info["weights"].max(axis=1) > 0
    assert np.max(np.abs(geo[sel] / info["dlambda"][sel] - 1)) > 0.3


def test_fixed_belt_length_and_mesh_variant():
    """With the belt length given (no centre-distance matching) and the mesh held (mesh_EI), the
    derivative is that of the same model by differences."""
    EI = 0.02
    s = build_drive(198.0, EI=EI, mesh_EI=EI, **OPTS)
    L = s.info["static_state"].info["belt_length_m"]
    s = build_drive(198.0, EI=EI, mesh_EI=EI, belt_length=L, **OPTS)
    f, df = upper_span_sensitivity(s, 3)
    fd = _fd(198.0, EI, "weighted", mesh_EI=EI, belt_length=L)
    np.testing.assert_allclose(df, fd, rtol=2e-4)


def test_warm_start_gives_the_cold_equilibrium(monkeypatch):
    """A solve continued from a neighbouring EI with the first-order predictor (in sqrt(EI):
    q + dq/dEI 2 sqrt(EI0) (sqrt(EI1) - sqrt(EI0)), L likewise, Newton correction) ends at the equilibrium of a cold solve: same belt length,
    coordinates and frequencies to the static tolerance."""
    F, EI0, EI1 = 396.0, 0.012, 0.0132
    f0, df0, st0 = _solve_linear((F, EI0, (), 3, OPTS, "weighted", None, True))
    assert "predictor" in st0.info
    from beltid.ancf.system import MechanicalSystem

    tangents = []                  # static tangents assembled: the cost of a static solve
    orig = MechanicalSystem.force_jacobians_full_base

    def counted(self, *a, **k):
        tangents[-1] += 1
        return orig(self, *a, **k)

    monkeypatch.setattr(MechanicalSystem, "force_jacobians_full_base", counted)
    tangents.append(0)
    f_warm, _, st_w = _solve_linear((F, EI1, (), 3, OPTS, "weighted", st0, True))
    tangents.append(0)
    f_cold, _, st_c = _solve_linear((F, EI1, (), 3, OPTS, "weighted", None, True))
    assert tangents[0] < tangents[1]
    # the centre distance is matched to 1e-11 C (secant on L, dC/dL = lambda/2): L to ~1e-11
    np.testing.assert_allclose(st_w.info["belt_length_m"], st_c.info["belt_length_m"], rtol=1e-11)
    np.testing.assert_allclose(st_w.q_full, st_c.q_full, rtol=0, atol=1e-9)
    np.testing.assert_allclose(f_warm, f_cold, rtol=1e-8)
    # and the predictor is first-order accurate: f(EI1) ~ f(EI0) + df (EI1 - EI0)
    np.testing.assert_allclose(f0 + df0 * (EI1 - EI0), f_cold, rtol=1e-5)


def _span_damping_mats(alpha, beta):
    from beltid.models.modal_damping import DampingMatrices

    s = build_span(300.0, 0.515, 12, EI=0.05, cA=5.0)
    lin = linearise(s)
    nd = lin.n_dof
    MB = s._M_belt.to_csr(s.free_index, nd).toarray()
    KM = s._tKM.to_csr(s.free_index, nd).toarray()
    return DampingMatrices(lin.M, lin.K, MB, KM, lin.C), nd


def test_damping_ratio_sensitivities_match_differences():
    """d xi/d alpha, d xi/d beta (and d f/d alpha, d f/d beta) of complex modes of Rayleigh
    bending damping against central differences of the complex eigenvalues."""
    from beltid.models.modal_damping import complex_modes_dense

    mats, _ = _span_damping_mats(0.0, 0.0)
    a, b = 2.0, 2e-4
    lam, X = complex_modes_dense(mats, a, b, n=4)
    sens = damping_sensitivities(mats, a, b, lam, X)
    # steps large enough that eig's absolute round-off (~eps |M^-1 K|, the stiff axial modes)
    # stays below 1e-6 of the differences; xi is smooth enough for central differences there
    for name, h, args in (("alpha", 0.05, lambda d: (a + d, b)), ("beta", 5e-6, lambda d: (a, b + d))):
        lp, _ = complex_modes_dense(mats, *args(h), n=4)
        lm, _ = complex_modes_dense(mats, *args(-h), n=4)
        xi_fd = (-lp.real / np.abs(lp) + lm.real / np.abs(lm)) / (2 * h)
        f_fd = (np.abs(lp) - np.abs(lm)) / (2 * h) / (2 * np.pi)
        np.testing.assert_allclose(sens[f"dxi_d{name}"], xi_fd, rtol=1e-4)
        # the undamped natural frequency hardly moves with Rayleigh damping (second order in
        # xi): the derivative is tiny and must agree to the differences' own resolution
        df = sens[f"df_d{name}_Hz"]
        np.testing.assert_allclose(df, f_fd, rtol=0.05, atol=1e-2 * np.abs(f_fd).max() + 1e-10)
    np.testing.assert_allclose(sens["xi"], -lam.real / np.abs(lam))
    # classical check: for alpha on the belt mass only (all mass here), d xi/d alpha = 1/(2 omega)
    np.testing.assert_allclose(sens["dxi_dalpha"], 1 / (2 * np.abs(lam)), rtol=2e-2)


@pytest.mark.slow
def test_order_damping_sensitivities_of_the_drive():
    """fit-rayleigh's drive model (models/drive_damping.py): d xi_k/d alpha and d xi_k/d beta of
    the upper-span orders against differences of its own order_damping."""
    from beltid.models.drive_damping import _prepare, order_damping
    from beltid.models.drive_sensitivity import order_damping_sensitivities

    prep = _prepare((198.0, 0.01, (), 3, OPTS, "weighted", None))
    a, b = 3.0, 3e-5
    sens = order_damping_sensitivities(prep, a, b)
    xi0, _, _ = order_damping(prep, a, b)
    np.testing.assert_allclose(sens["xi"], xi0, rtol=1e-9)
    for key, h, args in (("dxi_dalpha", 0.3, lambda d: (a + d, b)),
                         ("dxi_dbeta", 3e-6, lambda d: (a, b + d))):
        xp, _, _ = order_damping(prep, *args(h))
        xm, _, _ = order_damping(prep, *args(-h))
        np.testing.assert_allclose(sens[key], (xp - xm) / (2 * h), rtol=1e-4)


def test_tension_mass_and_position_sensitivities_match_differences():
    """d f/d F (span force), d f/d m and d f/d x (a point mass and its position on the upper
    span) of the upper-span orders equal central differences of exact solves: the derivatives
    the drive fits' Jacobian uses for tension offsets and added masses (models/drive.py
    ``least_squares_jacobian``), so that their columns cost no solve."""
    F, EI, x, m = 300.0, 0.012, 0.06, 0.01
    opts = {k: v for k, v in OPTS.items()}

    def f_at(F_, m_, x_, start=None):
        s_ = build_drive(F_, EI=EI, point_masses=[(x_, m_)], initial_state=start, **opts)
        return upper_span_frequencies(s_, 3, method="dominant"), s_

    f0, s = f_at(F, m, x)
    f, df, info = upper_span_sensitivity(s, 3, method="dominant", tension=True, positions=True)
    np.testing.assert_allclose(f, f0, rtol=1e-12)
    st = s.info["static_state"]
    for key, h, args in (("df_dF", 1e-3 * F, lambda d: (F + d, m, x)),
                         ("df_dm", 1e-2 * m, lambda d: (F, m + d, x)),
                         ("df_dx", 1e-4, lambda d: (F, m, x + d))):
        fd = (f_at(*args(h), start=st)[0] - f_at(*args(-h), start=st)[0]) / (2 * h)
        got = info[key] if key == "df_dF" else info[key][0]
        assert np.all(np.abs(fd) > 0), key
        np.testing.assert_allclose(got, fd, rtol=5e-4, err_msg=key)   # measured 1e-7, 2e-5, 8e-5
