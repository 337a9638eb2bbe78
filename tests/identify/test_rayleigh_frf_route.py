"""The frf route of ``fit-rayleigh`` (docs/model.md §4.4): circle fits of the model's expected
H1 on the virtual rig's lines, and the Gauss-Newton stopping rule it shares with frf-time.

References that share no code with the route:
- the expected Welch H1 against a brute-force average of an explicit 2-DOF receptance over the
  power spectrum of a sampled, zero-padded Hann window (numpy FFT), not the kernel's closed form;
- the route's damping ratios against the complex eigenvalues of the same linearised span
  (scipy.linalg.eig of its first-order form, written out here);
- the stopping rule against the linear least-squares optimum of a closed-form damping law whose
  "route" values are quantised, as circle fits snapping to lines make them.
"""

import copy

import numpy as np
import pytest
import scipy.linalg as sla

from beltid.ancf.linearise import LinearModel
from beltid.identify.rayleigh import fit_rayleigh_time_route
from beltid.io import load_config
from beltid.io.types import DampingTable

CFG = load_config(None, ["rig.transducer_mass_kg=0.0"])


# ------------------------------------------------------------------ the expected H1 of the window
@pytest.mark.parametrize("cK,cM,tol", [(4e-5, 0.8, 5e-4), (1e-5, 0.2, 1e-2)],
                         ids=["1.9-6.7-lines-per-band", "0.5-1.7-lines-per-band"])
def test_expected_h1_is_the_receptance_averaged_over_the_hann_power_spectrum(cK, cM, tol):
    """Within 5e-4 of the peak at 2 or more lines per half-power band; at half a line (the
    kernel's quarter-line steps then sample a peak narrower than a line) within 1 %."""
    from beltid.models.damping_time import expected_h1

    M = np.diag([1.0, 0.5])
    K = np.array([[3.0e5, -1.0e5], [-1.0e5, 1.0e5]])
    C = cK * K + cM * M
    lin = LinearModel(None, None, M, K, C)
    b = np.array([1.0, 0.0])
    rows = {"a": np.array([1.0, 0.0]), "b": np.array([0.3, 0.7])}
    df = 0.4
    frfs, _ = expected_h1(lin, b, rows, tension_N=1.0, df_Hz=df, f_min_Hz=40.0,
                          f_max_Hz=140.0, force_band_Hz=(0.0, 200.0))

    def H(f):
        w = 2 * np.pi * f
        D = K[None] - w[:, None, None] ** 2 * M[None] + 1j * w[:, None, None] * C[None]
        return np.linalg.solve(D, np.broadcast_to(b.astype(complex), (f.size, 2))[..., None])[..., 0]

    # |W(nu)|^2 of a Hann window of 1/df seconds, sampled at 4096 points and padded 64 times
    n, pad = 4096, 64
    W = np.fft.fftshift(np.abs(np.fft.fft(np.hanning(n), n * pad)) ** 2)
    nu = np.fft.fftshift(np.fft.fftfreq(n * pad, d=1.0 / (n * df)))
    keep = np.abs(nu) <= 20 * df
    nu, W = nu[keep], W[keep] / W[keep].sum()
    f = frfs[0].frequency_Hz
    assert np.allclose(np.diff(f), df) and f[0] >= 40.0 and f[-1] <= 140.0
    X = H((f[:, None] + nu[None, :]).ravel()).reshape(f.size, nu.size, 2)
    for fr, row in zip(frfs, rows.values()):
        ref = ((X @ row) * W).sum(axis=1)
        peak = np.abs(ref).max()
        assert np.abs(fr.H - ref).max() <= tol * peak, fr.sensor
        # the smoothing is not negligible here: a plain receptance is far off at the peaks
        assert np.abs(H(f) @ row - ref).max() > 0.05 * peak
        assert fr.window == "hann" and np.all(fr.coherence == 1.0)


# ------------------------------------------------------------------ damping of the route's circles
def test_route_damping_ratios_are_the_complex_eigenvalues_of_the_same_span():
    """ANCF span at 396 N with light damping (the published alpha, beta order): the circle fits
    of the expected H1 (6 lines per half-power band) against the span's own complex modes. The
    difference is the circle fit's error (neighbouring modes, the leakage correction): < 1.5 %."""
    from beltid.io.config import Config
    from beltid.models.build import build_model
    from beltid.models.damping_time import ShakerDampingSolver, _config_with

    v = {"alpha": 3.0, "beta": 1.8e-4}
    ts = ShakerDampingSolver(CFG, "span", transducer=(0.0, 0.0), xi_min={396.0: 0.0035},
                             elements=16, route="frequency")
    got = ts(v, [396.0] * 3, [1, 2, 3], ["quarter"] * 3)
    ts.close()
    c, extra = _config_with(copy.deepcopy(dict(CFG)), v, (0.0, 0.0), frequency_domain=True)
    lin = build_model(Config(c), "span", tension_N=396.0, elements=16, need_force_point=True,
                      point_masses=extra).linear()
    n = lin.n_dof
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(lin.M, lin.K), -np.linalg.solve(lin.M, lin.C)]])
    lam = sla.eigvals(A)
    lam = lam[lam.imag > 0]
    f, xi = np.abs(lam) / (2 * np.pi), -lam.real / np.abs(lam)
    # match by frequency: the route's circle-fit frequencies against the eigenvalues
    recs = {m: r for _, m, *r in ts.cache[next(iter(ts.cache))]["records"][:3]}
    for k, x in enumerate(got, start=1):
        f_fit = recs[k][2]
        j = int(np.argmin(np.abs(f - f_fit)))
        assert abs(f[j] - f_fit) <= 0.01 * f_fit, (k, f[j], f_fit)
        assert x == pytest.approx(xi[j], rel=0.015), (k, x, xi[j])


def test_cached_undamped_linearisation_is_the_damped_build():
    from beltid.io.config import Config
    from beltid.models.build import build_model
    from beltid.models.damping_time import _config_with, _damped_linearisation

    for values in ({"alpha": 20.0, "beta": 5e-4}, {"alpha": 0.5, "beta": 0.0}):
        c, extra = _config_with(copy.deepcopy(dict(CFG)), values, (0.02, 0.0258),
                                frequency_domain=True)
        ref = build_model(Config(c), "span", tension_N=297.0, elements=8, need_force_point=True,
                          point_masses=extra).linear()
        _, lin, _ = _damped_linearisation(c, extra, "span", 297.0, 8)
        for nm in "MKC":
            A, B = getattr(ref, nm), getattr(lin, nm)
            assert np.abs(A - B).max() <= 1e-12 * np.abs(A).max(), nm


# ------------------------------------------------------------------ the stopping rule
RHO, L_SP, EI = 0.096, 0.515, 5 * 9.6e-3
F18 = np.repeat([198.0, 297.0, 396.0, 495.0, 594.0, 693.0], 3)
M18 = np.tile([1, 2, 3], 6)


def xi_closed(alpha, beta, F, mode):
    k = np.asarray(mode) * np.pi / L_SP
    w = np.sqrt((EI * k**4 + np.asarray(F, float) * k**2) / RHO)
    return (alpha + beta * EI * k**4 / RHO) / (2 * w)


def _modal(v, F, mode, sensor):
    return xi_closed(v["alpha"], v["beta"], F, mode)


def _quantised(q):
    """The 'route': 3 % above the modal law, rounded to a multiple of q (circle fits snapping)."""
    def route(v, F, mode, sensor):
        return np.round(1.03 * xi_closed(v["alpha"], v["beta"], F, mode) / q) * q
    return route


def test_gauss_newton_settles_at_a_quantised_routes_optimum_within_half_its_stated_sigma():
    """Over 30 noise draws and quanta of 1e-5 to 5e-5 (0.1-1.3 % of the damping ratios, against 3 % noise):
    every fit succeeds; where Gauss-Newton circles instead of converging it says so, keeps an
    iterate it evaluated (the table's model column is the route at the reported parameters), and
    that iterate lies within half its stated 1-sigma of the unquantised optimum (linear
    algebra; measured: at most 0.34 sigma)."""
    settled = 0
    for s in range(30):
        rng = np.random.default_rng(70_000 + s)
        q = [1e-5, 2e-5, 5e-5][s % 3]
        xi = 1.03 * xi_closed(2.8, 1.8e-4, F18, M18) * (1 + 0.03 * rng.standard_normal(18))
        route = _quantised(q)
        r = fit_rayleigh_time_route(DampingTable(F18, M18, xi), _modal, route, CFG, {},
                                    model="span", excitation_m=0.0258, transducer_kg=0.0,
                                    method="frf")
        assert r.success, r.message
        x = {n: r.parameters[n].value for n in ("alpha", "beta")}
        assert np.array_equal(r.tables["damping"].model, route(x, F18, M18, None))
        A = 1.03 * np.column_stack([xi_closed(1.0, 0.0, F18, M18), xi_closed(0.0, 1.0, F18, M18)])
        x_ls = np.linalg.lstsq(A, xi, rcond=None)[0]
        for n, ref in zip(("alpha", "beta"), x_ls):
            assert abs(x[n] - ref) <= 0.5 * r.parameters[n].std, (s, n, x[n], ref, r.message)
        if "jitter" in r.message:
            settled += 1
            assert "within" in r.message and "sigma" in r.message
            # 1-sigma^2 = s^2 (J^T J)^-1 at the kept iterate (J: the modal law's columns, s^2
            # from its residuals) + the last 3 iterates' spread as a uniform one, spread^2/12
            res = xi - r.tables["damping"].model
            cov = np.linalg.inv(A.T @ A / 1.03**2) * float(res @ res) / (18 - 2)
            it = np.array([[h["alpha"], h["beta"]] for h in r.extra["fit"]["iterations"][-3:]])
            want = np.sqrt(np.diag(cov) + (np.ptp(it, axis=0) / np.sqrt(12.0)) ** 2)
            got = [r.parameters["alpha"].std, r.parameters["beta"].std]
            assert got == pytest.approx(want, rel=1e-6), (s, got, want)
    assert settled >= 3, settled      # the rule was exercised, not only plain convergence


def test_gauss_newton_that_keeps_jumping_is_not_called_converged():
    """A route whose values jump by 20 % between calls never settles: no success, and the
    parameters reported are those of the last evaluation, not an untried step."""
    calls = {"n": 0}

    def jumping(v, F, mode, sensor):
        calls["n"] += 1
        return 1.03 * xi_closed(v["alpha"], v["beta"], F, mode) * (1 + 0.2 * (-1) ** calls["n"])

    rng = np.random.default_rng(5)
    xi = 1.03 * xi_closed(2.8, 1.8e-4, F18, M18) * (1 + 0.03 * rng.standard_normal(18))
    r = fit_rayleigh_time_route(DampingTable(F18, M18, xi), _modal, jumping, CFG, {},
                                model="span", excitation_m=0.0258, transducer_kg=0.0,
                                method="frf")
    assert not r.success and "did not converge" in r.message
    last = r.extra["fit"]["iterations"][-1]
    assert r.parameters["alpha"].value == last["alpha"]
    assert r.parameters["beta"].value == last["beta"]


def test_route_includes_a_loss_factor_as_half_eta_on_every_mode():
    """The frequency-domain route keeps the hysteretic loss factor the time route cannot
    integrate: for light damping, K (1 + i eta) adds eta/2 to every mode's damping ratio."""
    from beltid.models.damping_time import ShakerDampingSolver

    v = {"alpha": 3.0, "beta": 1.8e-4}
    ts = ShakerDampingSolver(CFG, "span", transducer=(0.0, 0.0), xi_min={297.0: 0.0035},
                             elements=16, route="frequency")
    x0 = ts(v, [297.0] * 3, [1, 2, 3], ["sixth"] * 3)
    x1 = ts({**v, "hysteretic-damping.eta": 0.004}, [297.0] * 3, [1, 2, 3], ["sixth"] * 3)
    ts.close()
    np.testing.assert_allclose(x1 - x0, 0.002, rtol=0.05)
    assert not any("frequency domain only" in w for w in ts.warnings)


def test_route_points_far_from_the_modal_damping_are_named():
    """Where the route's circle fit is more than 10 % from the modal damping at the optimum
    (here one (tension, mode) made 60 % high, as a merged pair of modes reads on the drive) the
    result names that point and no other."""
    def route(v, F, mode, sensor):
        bump = np.where((np.asarray(F) == 396.0) & (np.asarray(mode) == 3), 1.6, 1.0)
        return 1.03 * xi_closed(v["alpha"], v["beta"], F, mode) * bump

    rng = np.random.default_rng(11)
    xi = route({"alpha": 2.8, "beta": 1.8e-4}, F18, M18, None) * (1 + 0.01 * rng.standard_normal(18))
    r = fit_rayleigh_time_route(DampingTable(F18, M18, xi), _modal, route, CFG, {}, model="span",
                                excitation_m=0.0258, transducer_kg=0.0, method="frf")
    named = [w for w in r.warnings if "the point measures the route, not the belt" in w]
    assert len(named) == 1 and named[0].startswith("396 N, mode 3"), named
    assert "(+6" in named[0]                       # +60 % (to rounding, at the fitted values)


def test_drive_route_uses_the_reduced_sweep_and_matches_its_complex_modes():
    """The linearised ANCF drive (32 elements, 20 g transducer) at 396 N: the route runs the
    reduced FRF sweep, and its circle fits of modes 1 and 2 lie within 5 % of the drive's own
    complex-mode damping ratios (measured -3.3 % and +0.2 %)."""
    from beltid.identify.rayleigh import modal_model, rig_context
    from beltid.models.damping_time import ShakerDampingSolver

    cfg = load_config(None)
    ctx = rig_context(cfg, "drive")
    v = {"alpha": 3.0, "beta": 1.5e-4}
    mm = modal_model(cfg, "drive", ctx, elements=32)
    xm = mm(v, [396.0, 396.0], [1, 2])
    mm.close()
    ts = ShakerDampingSolver(cfg, "drive", transducer=(ctx["transducer_kg"], ctx["excitation_m"]),
                             xi_min={396.0: 0.004}, elements=32, route="frequency")
    got = ts(v, [396.0, 396.0], [1, 2], ["quarter", "quarter"])
    ts.close()
    assert ts.runs[0]["frf_solver"]["solver"] == "reduced"
    np.testing.assert_allclose(got, xm, rtol=0.05)
