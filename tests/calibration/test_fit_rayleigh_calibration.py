"""Calibration of the alpha, beta 1-sigma of ``fit-rayleigh`` (modal and frf-time routes) over many
noise draws of damping ratios made here in closed form.

Generator: the pinned tensioned span without point masses has the sine modes of both its
bending and its tension stiffness, so the Rayleigh damping of docs/model.md (7),
C = alpha rho + beta EI d^4/dx^4, is classical and every mode's damping ratio is exactly

    xi_k = (alpha + beta EI k^4/rho) / (2 omega_k),   omega_k^2 = (EI k^4 + F k^2)/rho,  k = i pi/L

(the roots of lambda^2 + (alpha + beta EI k^4/rho) lambda + omega_k^2 = 0). beltid's span FE
reproduces it to 1.3e-4 (16 elements), 200 times below the 3 % noise used here.

- modal route: the span damping model of the fit (rig.transducer_mass_kg = 0, so the closed form
  holds), 2 tensions x 3 modes (dof 4), 80 draws per case (each fit ~40 ms): the std ratio's
  sampling sigma is 8-9 %, tolerance 4 of those (~34 %) -- a missing Birge inflation gives 0.33;
- frf-time route: :func:`beltid.identify.rayleigh.fit_rayleigh_time_route` with the circle-fit
  route replaced by the closed form plus a fixed route difference (the virtual rig costs minutes
  per evaluation; what is tested is the Gauss-Newton step and its uncertainty), 200 draws of the
  18 published (tension, mode) points (dof 16): tolerance 4 x 4.5 %.
The exact bookkeeping (the floor of the Birge ratio, n - p) is checked against the closed-form
Jacobian without Monte Carlo.
"""

import numpy as np
import pytest

from beltid.identify.rayleigh import (fit_rayleigh, fit_rayleigh_time_route, modal_model,
                                      rig_context)
from beltid.io import load_config
from beltid.io.types import DampingTable
from tests.calibration import mc

RHO, L_SP, EI = 0.096, 0.515, 5 * 9.6e-3
ALPHA, BETA = 2.8, 1.8e-4
REL = 0.03
CFG = load_config(None, ["rig.transducer_mass_kg=0.0"])


def xi_closed(alpha, beta, F, mode):
    k = np.asarray(mode) * np.pi / L_SP
    w = np.sqrt((EI * k**4 + np.asarray(F, float) * k**2) / RHO)
    return (alpha + beta * EI * k**4 / RHO) / (2 * w)


def jac_closed(F, mode):
    k = np.asarray(mode) * np.pi / L_SP
    w = np.sqrt((EI * k**4 + np.asarray(F, float) * k**2) / RHO)
    return np.column_stack([1 / (2 * w), EI * k**4 / RHO / (2 * w)])


def _table(F, mode, c, rng, shift=0.0):
    xi = xi_closed(ALPHA, BETA, F, mode) * (1 + shift)
    sig = REL * xi
    return DampingTable(F, mode, xi + sig * rng.standard_normal(xi.size),
                        uncertainty=None if c is None else c * sig)


@pytest.fixture(scope="module")
def span_model():
    ctx = rig_context(CFG, "span")
    mm = modal_model(CFG, "span", ctx)
    yield mm, ctx
    mm.close()


@pytest.mark.slow
@pytest.mark.parametrize("c", [1.0, 1.0 / 3.0], ids=["honest", "understated-3x"])
def test_modal_route_alpha_beta_one_sigma_match_their_scatter(span_model, c):
    mm, ctx = span_model
    F, mode = np.repeat([198.0, 693.0], 3), np.tile([1, 2, 3], 2)
    out = {"alpha": ([], []), "beta": ([], [])}
    for s in range(80):
        tab = _table(F, mode, c, np.random.default_rng(80_000 + s))
        r = fit_rayleigh(tab, lambda v, F_, m_, s_: mm(v, F_, m_), CFG, {}, model="span",
                         excitation_m=ctx["excitation_m"], transducer_kg=0.0,
                         jacobian=getattr(mm, "jacobian", None))
        assert r.success and not r.extra["fit"]["at_bound"]
        for n in out:
            out[n][0].append(r.parameters[n].value)
            out[n][1].append(r.parameters[n].std)
    for n, truth in (("alpha", ALPHA), ("beta", BETA)):
        mc.check(*out[n], truth, dof=4, c=c, label=f"modal {n}, stated x {c:.2f}")


F18 = np.repeat([198.0, 297.0, 396.0, 495.0, 594.0, 693.0], 3)
M18 = np.tile([1, 2, 3], 6)
SHIFT = 0.02        # the frf-time route 2 % above the modal one (circle-fit and leakage bias)


def _modal(v, F, mode, sensor):
    return xi_closed(v["alpha"], v["beta"], F, mode)


def _time(v, F, mode, sensor):
    return xi_closed(v["alpha"], v["beta"], F, mode) * (1 + SHIFT)


def _time_fit(tab):
    return fit_rayleigh_time_route(tab, _modal, _time, CFG, {}, model="span",
                                   excitation_m=0.0258, transducer_kg=0.0)


@pytest.mark.parametrize("c", [1.0, 1.0 / 3.0], ids=["honest", "understated-3x"])
def test_frf_time_route_alpha_beta_one_sigma_match_their_scatter(c):
    """Data made by the 'time' route (2 % above the modal one): the time route's optimum is the
    truth, the modal optimum is biased by the route difference and the Gauss-Newton steps must
    remove it."""
    out = {"alpha": ([], []), "beta": ([], [])}
    for s in range(200):
        r = _time_fit(_table(F18, M18, c, np.random.default_rng(90_000 + s), shift=SHIFT))
        assert r.success, r.message
        for n in out:
            out[n][0].append(r.parameters[n].value)
            out[n][1].append(r.parameters[n].std)
    for n, truth in (("alpha", ALPHA), ("beta", BETA)):
        mc.check(*out[n], truth, dof=16, c=c, label=f"frf-time {n}, stated x {c:.2f}")


@pytest.mark.parametrize("seed,scale", [(1, 1.0), (2, 1.0), (3, 3.0), (4, 3.0), (5, None)])
def test_frf_time_std_is_the_weighted_jacobian_std_times_the_floored_birge_ratio(seed, scale):
    """std = sqrt(diag((J_w^T J_w)^-1) max(1, chi2/(n - p))) with stated sigmas (noise at the
    stated size or 3x it), sqrt(diag((J^T J)^-1) RSS/(n - p)) without, J from the closed form."""
    rng = np.random.default_rng(seed)
    xi = xi_closed(ALPHA, BETA, F18, M18) * (1 + SHIFT)
    sig = REL * xi
    data = xi + (scale or 1.0) * sig * rng.standard_normal(18)
    tab = DampingTable(F18, M18, data, uncertainty=None if scale is None else sig)
    r = _time_fit(tab)
    x = np.array([r.parameters["alpha"].value, r.parameters["beta"].value])
    w = 1 / sig if scale is not None else np.ones(18)
    # the time route's weighted least-squares optimum, by linear algebra (it is linear in x)
    A = jac_closed(F18, M18) * (1 + SHIFT)
    x_ls = np.linalg.lstsq(A * w[:, None], data * w, rcond=None)[0]
    assert x == pytest.approx(x_ls, rel=1e-3)
    res = (data - A @ x_ls) * w
    chi2 = float(res @ res)
    s2 = max(1.0, chi2 / 16) if scale is not None else chi2 / 16
    Jw = jac_closed(F18, M18) * w[:, None]          # the modal route's Jacobian, as documented
    std = np.sqrt(np.diag(np.linalg.inv(Jw.T @ Jw)) * s2)
    got = np.array([r.parameters["alpha"].std, r.parameters["beta"].std])
    assert got == pytest.approx(std, rel=0.02)
