"""Calibration of the 1-sigma of EI (and of a fitted tension offset) from span natural
frequencies: ``fit-ei --model span`` (equation (11)) and ``--model string`` with the
bending-stiffness or tension-offset effect, over many noise draws of data made here from the
closed form of a tensioned pinned beam (written out below; no beltid model code).

Per case, N draws of white noise on the 18 published (tension, mode) points, stated as the true
noise (c = 1), as a third of it (c = 1/3: the Birge ratio must restore the error bars) or not at
all (the residual scatter gives them). The reference figures (std ratio, +-2 sigma coverage and
their sampling sigmas) are those of tests/calibration/mc.py for dof = n - p = 17. N = 200 makes
the std ratio's sampling sigma 5.1 %; the tolerance is 4 of those (20 %), which a 3x error bar
(ratio 0.33) or a missing Birge inflation fails by far. The exact bookkeeping (which dof, the
floor of the Birge ratio) is checked without Monte Carlo against an independent Jacobian.
"""

import numpy as np
import pytest

from beltid.identify.span_ei import fit_ei, fit_ei_time_route
from beltid.io import load_config
from beltid.io.types import FrequencyTable
from tests.calibration import mc

CFG = load_config()
RHO = 0.096          # kg/m, whole belt
L_SP = 0.515         # m, span = centre distance
RIBS = 5
EI_TRUE = 9.6e-3     # N m^2/rib
TENSIONS = np.array([198.0, 297.0, 396.0, 495.0, 594.0, 693.0])
F18 = np.repeat(TENSIONS, 3)
M18 = np.tile([1, 2, 3], TENSIONS.size)
REL_NOISE = 2e-4     # relative 1-sigma of a measured frequency (the hidden-effect example's)
N_DRAWS = 200


def beam(EI_rib, F, mode, dF=0.0):
    """Natural frequencies (Hz) of a pinned-pinned beam under axial force F + dF: the roots of
    the beam equation EI w'''' - F w'' + rho w_tt = 0 with w = sin(i pi x / L) (whole-belt EI)."""
    k = mode * np.pi / L_SP
    return np.sqrt((EI_rib * RIBS * k**4 + (F + dF) * k**2) / RHO) / (2 * np.pi)


def _draws(f_true, stated, seed0, n=N_DRAWS):
    """Noise draws of a frequencies table. Stated noise: relative (2e-4 of each frequency), given
    per point. Unstated: the same size for every point (2e-4 of the mean frequency), which is
    what an unweighted fit assumes -- with relative noise the unweighted std formula is 21 %
    small here (measured), the model being mis-specified, not the formula."""
    sig = REL_NOISE * (f_true if stated is not None else np.full(f_true.size, f_true.mean()))
    for s in range(n):
        rng = np.random.default_rng(seed0 + s)
        f = f_true + sig * rng.standard_normal(f_true.size)
        yield FrequencyTable(F18 if f_true.size == 18 else F18[:f_true.size],
                             M18 if f_true.size == 18 else M18[:f_true.size], f,
                             uncertainty_Hz=None if stated is None else stated * sig)


@pytest.mark.parametrize("c", [1.0, 1.0 / 3.0, None], ids=["honest", "understated-3x", "unstated"])
def test_span_EI_one_sigma_matches_the_scatter_of_EI(c):
    est, std = [], []
    for tab in _draws(beam(EI_TRUE, F18, M18), c, 10_000):
        r = fit_ei(tab, "span", CFG)
        assert r.success
        est.append(r.parameters["EI"].value)
        std.append(r.parameters["EI"].std)
    mc.check(est, std, EI_TRUE, dof=17, c=c or 0.0, label=f"span EI, stated x {c}")


@pytest.mark.parametrize("c", [1.0, 1.0 / 3.0], ids=["honest", "understated-3x"])
def test_string_with_bending_stiffness_is_calibrated_like_the_span(c):
    """``--model string --effect bending-stiffness`` is equation (11): same calibration."""
    est, std = [], []
    for tab in _draws(beam(EI_TRUE, F18, M18), c, 20_000, n=200):
        r = fit_ei(tab, "string", CFG, {"bending-stiffness": {}})
        est.append(r.parameters["EI"].value)
        std.append(r.parameters["EI"].std)
    mc.check(est, std, EI_TRUE, dof=17, c=c, label=f"string+EI, stated x {c}")


def test_string_tension_offset_one_sigma_matches_its_scatter():
    """A string (EI = 0 in the generator) whose span force is 5 N above the measured one: the
    fitted dF_N and its 1-sigma, stated uncertainties 1/3 of the truth (Birge)."""
    est, std = [], []
    for tab in _draws(beam(0.0, F18, M18, dF=5.0), 1.0 / 3.0, 30_000, n=200):
        r = fit_ei(tab, "string", CFG, {"tension-offset": {}})
        p = r.parameters["tension-offset.dF_N"]
        est.append(p.value)
        std.append(p.std)
    mc.check(est, std, 5.0, dof=17, c=1.0 / 3.0, label="string dF_N")


# ------------------------------------------------------------------ exact bookkeeping, no MC
def _fisher_std(f_data, sig):
    """1-sigma of EI from the curvature of chi^2 at the optimum, by an independent route: central
    differences of the closed form above and the weighted normal equation (one parameter)."""
    from scipy.optimize import minimize_scalar

    w = 1.0 / sig
    res = minimize_scalar(lambda e: np.sum(((f_data - beam(e, F18[:f_data.size],
                                                            M18[:f_data.size])) * w) ** 2),
                          bounds=(1e-4, 0.1), method="bounded", options={"xatol": 1e-12})
    e = res.x
    h = 1e-6 * e
    J = (beam(e + h, F18[:f_data.size], M18[:f_data.size])
         - beam(e - h, F18[:f_data.size], M18[:f_data.size])) / (2 * h) * w
    r = (f_data - beam(e, F18[:f_data.size], M18[:f_data.size])) * w
    return e, 1.0 / np.sqrt(J @ J), float(r @ r)


@pytest.mark.parametrize("seed", range(6))
def test_span_std_is_the_jacobian_std_times_the_birge_ratio_floored_at_one(seed):
    """With stated sigmas: std = sqrt((J^T J)^-1) sqrt(max(1, chi2/(n - p))) exactly (docs/model.md
    §4.1-4.2): never below the stated noise's (chi2 < dof in half the draws), and inflated by
    the reduced chi-square (stated = 1/3 of the truth) in the others."""
    f_true = beam(EI_TRUE, F18, M18)
    rng = np.random.default_rng(seed)
    sig = REL_NOISE * f_true
    f = f_true + sig * rng.standard_normal(18) * (1.0 if seed % 2 else 3.0)
    r = fit_ei(FrequencyTable(F18, M18, f, uncertainty_Hz=sig), "span", CFG)
    e, s0, chi2 = _fisher_std(f, sig)
    assert r.parameters["EI"].value == pytest.approx(e, rel=1e-7)
    assert r.extra["fit"]["chi2"] == pytest.approx(chi2, rel=1e-6)
    assert r.extra["fit"]["dof"] == 17
    assert r.parameters["EI"].std == pytest.approx(s0 * np.sqrt(max(1.0, chi2 / 17)), rel=1e-4)


@pytest.mark.parametrize("n", [3, 6, 18])
def test_span_std_without_stated_noise_uses_n_minus_p_degrees_of_freedom(n):
    """No uncertainty column: s^2 = RSS/(n - p). On 3 points (one tension) RSS/n would be 18 %
    low in std."""
    f_true = beam(EI_TRUE, F18[:n], M18[:n])
    rng = np.random.default_rng(n)
    f = f_true + REL_NOISE * f_true.mean() * rng.standard_normal(n)
    r = fit_ei(FrequencyTable(F18[:n], M18[:n], f), "span", CFG)
    e, s0, rss = _fisher_std(f, np.ones(n))
    assert r.parameters["EI"].std == pytest.approx(s0 * np.sqrt(rss / (n - 1)), rel=1e-4)


# ---------------------------------------------------------------------- the time route's books
class _Route:
    """A stand-in for a drive solver: ``(F, mode, EI whole belt, masses) -> Hz`` by the closed
    form above, plus a fixed route difference ``shift`` (relative) for the 'time' route. The
    Gauss-Newton iteration and its uncertainty are what is tested, not the drive."""

    def __init__(self, shift=0.0):
        self.shift = shift

    def __call__(self, F, mode, EI, masses=()):
        return beam(EI / RIBS, np.asarray(F, float), np.asarray(mode)) * (1 + self.shift)

    def close(self):
        pass


def test_time_route_std_matches_the_scatter_of_EI():
    """fit_ei_time_route with both routes replaced by the closed form (the time route 0.1 %
    above the linear one, as the drive's are): over 200 draws of 3 points (one tension, modes
    1-3, no stated noise: dof = 2) the std from RSS_time/(n - p) matches the scatter of EI and
    covers like Student's t with 2 dof (81.6 %); RSS/n would make it 18 % small."""
    F3, M3 = F18[:3], M18[:3]
    lin, tim = _Route(), _Route(1e-3)
    truth = EI_TRUE                            # the time route's own optimum has the same EI
    f_true = beam(EI_TRUE, F3, M3) * (1 + 1e-3)
    est, std = [], []
    for s in range(N_DRAWS):
        rng = np.random.default_rng(40_000 + s)
        f = f_true + 10 * REL_NOISE * f_true.mean() * rng.standard_normal(3)
        r = fit_ei_time_route(FrequencyTable(F3, M3, f), CFG, {}, lin, tim)
        assert r.success, r.message
        est.append(r.parameters["EI"].value)
        std.append(r.parameters["EI"].std)
    mc.check(est, std, truth, dof=2, c=0.0, label="time route EI")


def test_time_route_with_stated_uncertainties_is_calibrated():
    """The 18 points with a stated relative noise (2e-3 of each frequency): the time route should
    weigh by it and scale by the Birge ratio as the linear route does (before it did, unweighted
    Gauss-Newton with s^2 = RSS/(n - p) gave a std 0.8x the scatter, +-2 sigma covering 82-87 %
    over 150-200 draws)."""
    lin, tim = _Route(), _Route(1e-3)
    f_true = beam(EI_TRUE, F18, M18) * (1 + 1e-3)
    sig = 10 * REL_NOISE * f_true
    est, std = [], []
    for s in range(150):
        rng = np.random.default_rng(45_000 + s)
        tab = FrequencyTable(F18, M18, f_true + sig * rng.standard_normal(18), uncertainty_Hz=sig)
        r = fit_ei_time_route(tab, CFG, {}, lin, tim)
        est.append(r.parameters["EI"].value)
        std.append(r.parameters["EI"].std)
    mc.check(est, std, EI_TRUE, dof=17, c=1.0, label="time route, stated")


@pytest.mark.parametrize("n", [3, 18])
def test_time_route_std_is_the_jacobian_std_with_n_minus_p_dof(n):
    """The time route's 1-sigma exactly: sqrt(RSS_time/(n - p) / J^T J), J = d f/d EI of the
    linear route (here the closed form, by hand); on 3 points RSS/n would be 18 % small."""
    F, M = F18[:n], M18[:n]
    f_true = beam(EI_TRUE, F, M) * (1 + 1e-3)
    rng = np.random.default_rng(n + 7)
    f = f_true + 10 * REL_NOISE * f_true.mean() * rng.standard_normal(n)
    r = fit_ei_time_route(FrequencyTable(F, M, f), CFG, {}, _Route(), _Route(1e-3))
    e = r.parameters["EI"].value
    k = np.pi * M / L_SP
    J = RIBS * k**4 / RHO / (8 * np.pi**2 * beam(e, F, M))        # d f/d EI (per rib)
    res = r.main_table.residual
    assert r.parameters["EI"].std == pytest.approx(np.sqrt(res @ res / (n - 1) / (J @ J)), rel=2e-3)
