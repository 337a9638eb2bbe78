"""The 1-sigma uncertainties of EA and cA against Monte Carlo references that do not use the code
under test: per specimen (equation (10) pushed through correlated samples of omega0 and delta, and
decay records with noise through the whole decay fit), and jointly (the least-squares fit over
many noise draws, with honest, understated and unknown measurement uncertainties: the Birge-ratio
inflation must restore the coverage of the reported 1-sigma when the scatter exceeds the stated
uncertainties). Coverage of a correct 1-sigma interval is 68.3 %; with 200 draws its binomial
1-sigma is 3.3 %, so each accepted band is about +-3.5 of those wide.
"""

import numpy as np
import pytest

from beltid.identify.longitudinal import SpecimenObs, fit_longitudinal
from beltid.models.belt_weight import ea_ca_from_modal
from beltid.signal.decay import fit_decay, logarithmic_decrement
from tests.conftest import CA_TRUE, EA_TRUE, MASS_KG, RIBS, modal_of, synth_decay

COVER = 0.6827  # P(|x - mu| < sigma) of a normal variable


def _coverage(est, std, true):
    return float(np.mean(np.abs(np.asarray(est) - true) < np.asarray(std)))


@pytest.mark.parametrize("rho", [-0.8, 0.0, 0.8])
def test_equation_10_uncertainty_against_correlated_monte_carlo(rho):
    """omega0, delta drawn from a bivariate normal with correlation rho; EA = omega0^2 m L and
    cA = 2 delta m L omega0 evaluated by hand on every draw: their sample std must equal the
    propagated 1-sigma (first order; relative spreads of 1 % keep the second-order terms < 0.1 %)."""
    rng = np.random.default_rng(11)
    m, L = 66.4, 0.3
    w0, d0 = 2 * np.pi * 40.0, 0.02
    sw, sd = 0.01 * w0, 0.01 * d0
    cov = rho * sw * sd
    draws = rng.multivariate_normal([w0, d0], [[sw**2, cov], [cov, sd**2]], size=40_000)
    w, d = draws[:, 0], draws[:, 1]
    EA_mc, cA_mc = w**2 * m * L, 2 * d * m * L * w
    EA, EA_std, cA, cA_std = ea_ca_from_modal(w0, d0, m, L, sw, sd, cov)
    assert EA == pytest.approx(w0**2 * m * L, rel=1e-12)
    assert cA == pytest.approx(2 * d0 * m * L * w0, rel=1e-12)
    # sample std of 40 000 draws: 0.35 % relative 1-sigma
    assert EA_std == pytest.approx(EA_mc.std(ddof=1), rel=0.02)
    assert cA_std == pytest.approx(cA_mc.std(ddof=1), rel=0.02)
    # for rho = +-0.8 the covariance term moves cA_std by a factor sqrt(3.6/0.4) = 3
    if rho:
        assert cA_std == pytest.approx(np.sqrt(2 * (1 + rho)) * 0.01 * cA, rel=1e-9)


# --------------------------------------------------------------------- through the decay fit
F0, ZETA, T_REC, FS, NOISE = 10.0, 0.2, 0.4, 500.0, 2e-5
N_DRAWS = 200
L_SPEC = 0.3


@pytest.fixture(scope="module")
def decay_fits():
    """200 noisy decays of one known system (seed = draw index), each fitted. Heavy damping and a
    short record make omega0 and delta visibly correlated (about -0.2), so that the sign of the
    reported covariance is testable."""
    w0 = 2 * np.pi * F0
    return [fit_decay(*synth_decay(w0, ZETA, T=T_REC, fs=FS, noise=NOISE, seed=s))
            for s in range(N_DRAWS)]


def test_decay_fit_one_sigma_covers_the_truth(decay_fits):
    w0 = 2 * np.pi * F0
    w = np.array([f.omega0 for f in decay_fits])
    d = np.array([f.delta for f in decay_fits])
    assert all(f.success for f in decay_fits)
    assert 0.57 < _coverage(w, [f.omega0_std for f in decay_fits], w0) < 0.80
    assert 0.57 < _coverage(d, [f.delta_std for f in decay_fits], ZETA) < 0.80


def test_decay_fit_covariance_of_omega_and_delta_matches_monte_carlo(decay_fits):
    """The reported omega0-delta correlation against the sample correlation of the 200 fits
    (sample 1-sigma ~0.07): same sign, same size."""
    w = np.array([f.omega0 for f in decay_fits])
    d = np.array([f.delta for f in decay_fits])
    emp = np.corrcoef(w, d)[0, 1]
    rep = np.mean([f.cov_omega0_delta / (f.omega0_std * f.delta_std) for f in decay_fits])
    assert emp < -0.1 and rep < -0.1, (emp, rep)
    assert abs(rep - emp) < 0.15, (emp, rep)


def test_per_specimen_EA_cA_one_sigma_covers_the_truth(decay_fits):
    """Each decay as one belt-weight specimen of fit-longitudinal: the per-specimen EA and cA
    (equation (10)) and their 1-sigma against the true values w0^2 m L and 2 zeta m L w0."""
    w0 = 2 * np.pi * F0
    specs = [SpecimenObs(f"s{i}", L_SPEC, MASS_KG, f.omega0, f.delta, f.omega0_std, f.delta_std,
                         f.cov_omega0_delta) for i, f in enumerate(decay_fits)]
    r = fit_longitudinal(specs, RIBS)
    EA_true = w0**2 * MASS_KG * L_SPEC / RIBS
    cA_true = 2 * ZETA * MASS_KG * L_SPEC * w0 / RIBS
    ea = [g["parameters"]["EA"] for g in r.groups]
    ca = [g["parameters"]["cA"] for g in r.groups]
    assert 0.57 < _coverage([p.value for p in ea], [p.std for p in ea], EA_true) < 0.80
    assert 0.57 < _coverage([p.value for p in ca], [p.std for p in ca], cA_true) < 0.80


# --------------------------------------------------------------------------------- jointly
LENGTHS = np.linspace(0.15, 0.5, 8)
REL_F, REL_Z = 2e-3, 3e-2     # true relative scatter of the measured frequency and damping ratio


def _joint_coverage(stated_factor, n_draws=200):
    """Coverage of the joint EA and cA 1-sigma over ``n_draws`` noisy 8-specimen data sets whose
    stated uncertainties are ``stated_factor`` x the true scatter (None: not stated)."""
    w_true, z_true = modal_of(EA_TRUE, CA_TRUE, MASS_KG, LENGTHS)
    hit = np.zeros(2)
    chi = []
    for s in range(n_draws):
        rng = np.random.default_rng(1000 + s)
        w = w_true * (1 + REL_F * rng.standard_normal(LENGTHS.size))
        z = z_true * (1 + REL_Z * rng.standard_normal(LENGTHS.size))
        if stated_factor is None:
            specs = [SpecimenObs(f"L{L}", L, MASS_KG, wi, zi) for L, wi, zi in zip(LENGTHS, w, z)]
        else:
            specs = [SpecimenObs(f"L{L}", L, MASS_KG, wi, zi, stated_factor * REL_F * wt,
                                 stated_factor * REL_Z * zt)
                     for L, wi, zi, wt, zt in zip(LENGTHS, w, z, w_true, z_true)]
        r = fit_longitudinal(specs, RIBS)
        assert r.success
        for j, (name, true) in enumerate((("EA", EA_TRUE), ("cA", CA_TRUE))):
            p = r.parameters[name]
            hit[j] += abs(p.whole_belt - true) < p.std * RIBS
        chi.append(r.extra["diagnostics"]["reduced_chi2"]["frequency"])
    return hit / n_draws, np.median(chi)


def test_joint_one_sigma_covers_with_honest_uncertainties():
    """Stated = true scatter: coverage 68 % or a little more (the Birge ratio only ever widens)."""
    cov, chi = _joint_coverage(1.0)
    assert np.all(cov > 0.60) and np.all(cov < 0.88), cov
    assert 0.6 < chi < 1.4


def test_joint_birge_inflation_restores_coverage_of_understated_uncertainties():
    """Stated = true scatter / 3: without inflation the 1-sigma would cover only 26 %; with the
    Birge ratio (reduced chi-square ~ 9) it covers like a Student-t interval with 7 dof (65 %)."""
    cov, chi = _joint_coverage(1.0 / 3.0)
    assert 6.0 < chi < 13.0, chi
    assert np.all(cov > 0.55) and np.all(cov < 0.80), cov


def test_joint_one_sigma_covers_with_unknown_uncertainties():
    """No stated uncertainties: each residual group's sigma from its own scatter (t-like, 65 %)."""
    cov, _ = _joint_coverage(None)
    assert np.all(cov > 0.55) and np.all(cov < 0.80), cov


# ------------------------------------------------------------------- logarithmic decrement
def test_logarithmic_decrement_is_exact_for_heavy_damping():
    """Successive peaks of exp(-sigma t) cos(w_d t + phi) are one damped period apart with ratio
    exp(-sigma T_d), so the decrement gives sigma exactly and zeta = sigma / sqrt(w_d^2 + sigma^2).
    At zeta = 0.2 dropping the sqrt correction (sigma / w_d) would be 2 % high."""
    for zeta in (0.05, 0.2):
        w0 = 2 * np.pi * 10.0
        t, y = synth_decay(w0, zeta, T=2.0, fs=20_000.0, offset=0.0)
        wd = w0 * np.sqrt(1 - zeta**2)
        d = logarithmic_decrement(t, y, wd / (2 * np.pi))
        assert d == pytest.approx(zeta, rel=2e-3), (zeta, d)
