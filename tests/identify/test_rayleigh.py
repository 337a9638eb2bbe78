"""Rayleigh damping alpha, beta (beltid.identify.rayleigh, docs/model.md (7), §4.4).

Independent references:

* the pinned tensioned span with C = alpha rho M_0 + beta EI K_b (beta on the bending stiffness
  only, equation (7)): the sine modes diagonalise M, K_b and the tension stiffness of the
  continuous span, so mode i (k = i pi / L) has omega^2 = (EI k^4 + F k^2)/rho and the bending
  share omega_M^2 = EI k^4/rho, and its complex root gives exactly
  xi_i = alpha/(2 omega_i) + beta omega_M,i^2/(2 omega_i); the FE span converges to it as h^4;
* a loss factor eta (K -> K (1 + i eta)) gives lambda = i omega sqrt(1 + i eta), i.e. eta/2 more
  damping ratio to O(eta^3);
* the drive: the complex modes of the ANCF drive built with alpha and beta in its own damping
  matrix (beltid.ancf.modes, damped=True: a dense eigensolution of the whole state-space pencil),
  not the damping model's recombined matrices, shift-invert solves and mode matching.

Synthetic tables carry seeded Gaussian noise; recovery is checked against the fit's own 1-sigma
(|error| < 3.5 sigma) and the sigma against the noise-propagated value (factor 2).
"""

import numpy as np
import pytest

from beltid.identify.rayleigh import fit_rayleigh, run_fit_rayleigh
from beltid.io import load_config
from beltid.io.types import DampingTable
from beltid.models.modal_damping import complex_modes_dense, damping_ratio
from beltid.models.span_damping import SpanDampingModel, span_damping, span_matrices

L, RHO, EI = 0.515, 0.096, 0.048          # m, kg/m, N m^2 (whole belt: 5 x 9.6e-3)
TENSIONS = np.array([198.0, 297.0, 396.0, 495.0, 594.0, 693.0])


def closed_form(F, mode, alpha, beta, eta=0.0):
    k = np.asarray(mode) * np.pi / L
    w2 = (EI * k**4 + np.asarray(F) * k**2) / RHO
    wM2 = EI * k**4 / RHO
    w = np.sqrt(w2)
    return alpha / (2 * w) + beta * wM2 / (2 * w) + eta / 2


def table(F, mode, xi, sensor=None, std=None, source="synthetic.csv"):
    return DampingTable(np.asarray(F, float), np.asarray(mode, int), np.asarray(xi, float),
                        None if sensor is None else np.asarray(sensor, dtype=object),
                        None if std is None else np.asarray(std, float), None, source,
                        {"path": source})


def long_format(sensors=("quarter", "sixth")):
    F = np.repeat(TENSIONS, 3 * len(sensors))
    mode = np.tile(np.repeat([1, 2, 3], len(sensors)), len(TENSIONS))
    sen = np.tile(list(sensors), 3 * len(TENSIONS))
    return F, mode, sen


def no_mass_config(*extra):
    # the closed form is the bare pinned span: no transducer mass
    return load_config(None, ["rig.transducer_mass_kg=0.0", *extra])


# ------------------------------------------------------------------------------- the models
def test_span_fe_converges_to_the_closed_form_as_h4():
    a, b = 2.8, 1.8e-4
    for F in (198.0, 693.0):
        ref = closed_form(F, [1, 2, 3], a, b)
        errs = []
        for n in (8, 16):
            xi, f = span_damping(F, 3, span_m=L, rho=RHO, EI=EI, alpha=a, beta=b, n_elements=n)
            errs.append(np.abs(xi / ref - 1))
        assert np.all(errs[1] < 3e-4), errs
        # h^4: halving h divides the error by ~16 (mode 3, the largest error)
        assert 10 < errs[0][2] / errs[1][2] < 22


def test_newton_roots_are_those_of_the_state_space_pencil():
    mats = span_matrices(396.0, span_m=L, rho=RHO, EI=EI, masses=((0.02, 0.0258),), n_elements=16)
    m = SpanDampingModel(span_m=L, rho=RHO, EI=EI, transducer=(0.02, 0.0258))
    for v in ({"alpha": 2.8, "beta": 1.8e-4}, {"alpha": 0.5, "beta": 6e-4,
                                                 "hysteretic-damping.eta": 0.02}):
        lam, _ = complex_modes_dense(mats, v["alpha"], v["beta"], v.get("hysteretic-damping.eta", 0), 3)
        xi = m(v, [396.0] * 3, [1, 2, 3])
        np.testing.assert_allclose(xi, damping_ratio(lam), rtol=1e-9)


def test_hysteretic_loss_factor_adds_half_eta_to_every_mode():
    kw = dict(span_m=L, rho=RHO, EI=EI, alpha=2.8, beta=1.8e-4)
    for F in (198.0, 693.0):
        x0, _ = span_damping(F, 3, **kw)
        for eta in (0.005, 0.02):
            x1, _ = span_damping(F, 3, eta=eta, **kw)
            np.testing.assert_allclose(x1 - x0, eta / 2, rtol=2e-3)


def test_transducer_mass_off_the_pin_changes_the_damping():
    m0 = SpanDampingModel(span_m=L, rho=RHO, EI=EI, transducer=(0.0, 0.0258))
    m1 = SpanDampingModel(span_m=L, rho=RHO, EI=EI, transducer=(0.02, 0.0258))
    v = {"alpha": 2.8, "beta": 1.8e-4}
    x0, x1 = m0(v, [396.0] * 3, [1, 2, 3]), m1(v, [396.0] * 3, [1, 2, 3])
    # the undamped mass lowers omega (alpha/(2 omega) up) but is not Rayleigh-damped itself
    assert np.all(np.abs(x1 / x0 - 1) > 1e-3)


# ------------------------------------------------------------------------------- recovery
@pytest.mark.parametrize("weighted", [False, True])
def test_recovers_alpha_beta_from_a_noisy_span_table(weighted):
    a, b, sd = 3.0, 2.5e-4, 2e-4
    F, mode, sen = long_format()
    rng = np.random.default_rng(7)
    xi = closed_form(F, mode, a, b) + sd * rng.standard_normal(F.size)
    std = np.full(F.size, sd) if weighted else None
    cfg = no_mass_config()
    r = run_fit_rayleigh(table(F, mode, xi, sen, std), cfg, model="span")
    assert r.success, r.message
    pa, pb = r.parameters["alpha"], r.parameters["beta"]
    assert abs(pa.value - a) < 3.5 * pa.std and abs(pb.value - b) < 3.5 * pb.std
    # sigma against the noise propagated through the (linear) closed form
    A = np.column_stack([closed_form(F, mode, 1.0, 0.0), closed_form(F, mode, 0.0, 1.0)])
    cov = sd**2 * np.linalg.inv(A.T @ A)
    # and exactly: with stated sigmas (J^T W J)^-1 times the Birge ratio floored at 1, without
    # them (J^T J)^-1 RSS/(n - 2) (the closed form's J: the FE span matches it to 1e-4)
    res = xi - r.tables["damping"].model
    n = F.size
    if weighted:
        want = np.sqrt(np.diag(cov) * max(1.0, float(np.sum((res / sd) ** 2)) / (n - 2)))
    else:
        want = np.sqrt(np.diag(np.linalg.inv(A.T @ A)) * float(res @ res) / (n - 2))
    assert [pa.std, pb.std] == pytest.approx(want, rel=0.01)
    corr = r.extra["correlation_alpha_beta"]
    assert corr == pytest.approx(cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]), abs=0.1)
    assert ("weighted by 1/damping_ratio_std" if weighted else "unweighted") in r.extra["fit"]["weights"]
    assert r.tables["damping"].rms == pytest.approx(sd, rel=0.35)


def test_negative_rayleigh_coefficient_is_held_at_zero():
    F, mode, sen = long_format(("quarter",))
    xi = closed_form(F, mode, 0.0, 3e-4) - 0.2 * closed_form(F, mode, 1.0, 0.0)  # alpha < 0
    r = run_fit_rayleigh(table(F, mode, np.maximum(xi, 0), sen), no_mass_config(), model="span")
    assert r.parameters["alpha"].value == pytest.approx(0.0, abs=1e-12)
    assert any("bound" in w for w in r.warnings)


def hysteretic_table():
    a, b, eta, sd = 3.0, 2.5e-4, 0.006, 1e-4
    F, mode, sen = long_format(("quarter",))
    rng = np.random.default_rng(3)
    xi = closed_form(F, mode, a, b, eta) + sd * rng.standard_normal(F.size)
    return table(F, mode, xi, sen), (a, b, eta)


def test_hysteretic_effect_recovers_the_loss_factor_with_alpha_beta():
    tb, (a, b, eta) = hysteretic_table()
    r = run_fit_rayleigh(tb, no_mass_config(), model="span", effects={"hysteretic-damping": {}})
    p = r.parameters
    for name, true in (("alpha", a), ("beta", b), ("hysteretic-damping.eta", eta)):
        assert abs(p[name].value - true) < 3.5 * p[name].std, (name, p[name], true)
    # without the effect alpha and beta absorb it and the residuals are far above the noise
    r0 = run_fit_rayleigh(tb, no_mass_config(), model="span")
    assert r0.rms_residual > 3 * r.rms_residual


@pytest.mark.slow
def test_diagnose_finds_a_hysteretic_loss_factor():
    tb, (a, b, eta) = hysteretic_table()
    r = run_fit_rayleigh(tb, no_mass_config(), model="span", diagnose=True)
    d = r.extra["diagnosis"]
    best = d["candidates"][0]
    assert best["effect"] == "hysteretic-damping" and best["clearly_better"], d
    assert best["parameters"]["hysteretic-damping.eta"]["value"] == pytest.approx(eta, rel=0.15)


def drive_truth(cfg, F, alpha, beta, n_el, transducer):
    """Damping ratios of upper-span orders 1-3 from the ANCF drive built with alpha and beta
    (its own Rayleigh matrices) and the dense complex modes of beltid.ancf.modes; order k is the
    complex mode nearest in frequency to the frequency route's order-k frequency."""
    from beltid.ancf import build_drive, linearise, modes, upper_span_frequencies
    from beltid.models.drive import drive_options

    opts = drive_options(cfg, n_el)
    s = build_drive(F, EI=EI, alpha=alpha, beta=beta, point_masses=[(transducer[1], transducer[0])],
                    **opts)
    lin = linearise(s)
    fk = upper_span_frequencies(lin, 3, method="dominant")
    md = modes(lin, 30, damped=True)
    return np.array([md.damping_ratio[np.argmin(np.abs(md.frequency_Hz - f))] for f in fk])


def test_recovers_alpha_beta_on_the_drive():
    cfg = load_config(None, ["simulator.elements=16"])
    a, b, sd = 3.0, 2.5e-4, 5e-5
    transducer = (0.02, 0.0258)
    Fs = (198.0, 495.0)
    rng = np.random.default_rng(11)
    F, mode, xi = [], [], []
    for Fk in Fs:
        x = drive_truth(cfg, Fk, a, b, 16, transducer)
        F += [Fk] * 3
        mode += [1, 2, 3]
        xi += list(x + sd * rng.standard_normal(3))
    r = run_fit_rayleigh(table(F, mode, xi), cfg, model="drive")
    assert r.success, r.message
    pa, pb = r.parameters["alpha"], r.parameters["beta"]
    assert abs(pa.value - a) < max(3.5 * pa.std, 0.05 * a), (pa, a)
    assert abs(pb.value - b) < max(3.5 * pb.std, 0.05 * b), (pb, b)
    assert r.extra["elements"] == 16 and r.extra["worst_mode_match_mac"] > 0.9


def test_drive_damping_model_matches_the_dense_eigensolution():
    from beltid.models.drive_damping import DriveDampingModel

    cfg = load_config(None)
    ref = drive_truth(cfg, 396.0, 2.8, 1.8e-4, 16, (0.02, 0.0258))
    m = DriveDampingModel(cfg, EI=EI, transducer=(0.02, 0.0258), elements=16)
    xi = m({"alpha": 2.8, "beta": 1.8e-4}, [396.0] * 3, [1, 2, 3])
    m.close()
    np.testing.assert_allclose(xi, ref, rtol=1e-6)


# ------------------------------------------------------------------------------- the two routes
@pytest.mark.slow
def test_frf_time_route_agrees_with_the_modal_route_within_the_circle_fit_error():
    """One tension, modes 1 and 2, heavy damping (short records): the virtual shaker test (ANCF
    span, 8 elements, time integration, H1, circle fit) against the complex eigenvalues of the FE
    span with the same transducer mass. Budget: twice the circle fit's own 1-sigma plus the
    window's resolution bias it warns about (2/3 (1.5 df/B)^2)."""
    from beltid.models.damping_time import ShakerDampingSolver
    from beltid.signal.h1 import damping_resolution_bias

    cfg = load_config(None)
    v = {"alpha": 20.0, "beta": 5e-4}
    transducer = (0.02, 0.0258)
    modal = SpanDampingModel(span_m=L, rho=RHO, EI=EI, transducer=transducer)
    xm = modal(v, [396.0, 396.0], [1, 2])
    ts = ShakerDampingSolver(cfg, "span", transducer=transducer, xi_min={396.0: 0.01},
                             elements=8, segment_s=2.0, averages=4)
    xt = ts(v, [396.0, 396.0], [1, 2], ["quarter", "quarter"])
    recs = {(s, m): (x, sd, f) for s, m, x, sd, f in ts.cache[next(iter(ts.cache))]["records"]}
    ts.close()
    for k, m in enumerate((1, 2)):
        x, sd, f = recs[("quarter", m)]
        bias = damping_resolution_bias(2 * xm[k] * f, 1 / 2.0, 1.5)
        assert abs(xt[k] - xm[k]) <= 2 * sd + bias * xm[k] + 1e-4, (m, xt[k], xm[k], sd, bias)
    # the sixth sensor measures the same modes
    assert np.isfinite(recs[("sixth", 1)][0]) and np.isfinite(recs[("sixth", 2)][0])


@pytest.mark.parametrize("n_points,ok", [(2, False), (3, True)])
def test_a_fit_needs_more_distinct_points_than_parameters(n_points, ok):
    """alpha and beta (2 parameters) on 2 distinct (tension, mode) points would fit them exactly
    with nothing left for an uncertainty: bad input naming the column; 3 points are enough."""
    from beltid.errors import InputError
    from beltid.identify.rayleigh import check_table
    from beltid.io.types import DampingTable

    F = np.array([198.0, 198.0, 396.0])[:n_points]
    m = np.array([1, 2, 1])[:n_points]
    tab = DampingTable(F, m, np.full(n_points, 0.004), source="d.csv")
    if ok:
        check_table(tab, [], n_free=2)
    else:
        with pytest.raises(InputError, match="need at least 3") as e:
            check_table(tab, [], n_free=2)
        assert "tension_N" in str(e.value)
