"""Circle fit (beltid.signal.circle_fit, docs/model.md §4.3, equation (12)).

Tolerances, and where they come from:

* single mode, exact FRF: the receptance of a hysteretic mode (mobility of a viscous one) is an
  exact circle and its angle obeys the angle law exactly, so eta, f_r and the modal constant are
  recovered to rounding (1e-9 relative).
* viscous mode fitted as hysteretic: the equivalent loss factor 2 xi omega/omega_r varies across
  a band of +-(1.4 eta) f_r around f_r, so the error is below 3 xi (relative).
* several modes, exact: the other modes add a background N(f) that changes by
  |N(hi) - N(lo)| across the band; relative to the circle diameter D this tilts/distorts the
  circle, and the damping error is at most of that order: |err| <= |N(hi) - N(lo)| / D
  (observed 0.14-0.7 of it).
* additive noise of std sigma (complex): each point's angle is off by about delta = sigma/R; one
  pair's eta by about delta/sin(theta); averaged over the n points the std of eta/eta is about
  1.5 delta/sqrt(n) (Monte Carlo, 100 runs); the test allows 4 x 2 delta/sqrt(n) around the
  noise-free estimate.
* H1 FRFs: leakage bias b = 0.8 (1.5 df / B_r)^2 (beltid.signal.h1.damping_resolution_bias)
  plus the random error.
"""

import contextlib
import io
import json
import warnings

import numpy as np
import pytest

from beltid.errors import InputError
from beltid.signal.circle_fit import (ALIKE_DEG, MIN_ANGLE_DEG, circle_fit, circle_fit_mode,
                                        circle_fit_result, damping_records, find_mode_bands,
                                        fit_circle, fit_circle_algebraic, parse_band)
from beltid.signal.h1 import damping_resolution_bias, estimate_frf, random_error, welch_settings
from beltid.io.types import FRF
from tests.signal.test_h1 import exact_continuous, simulate, two_dof

TWO_PI = 2 * np.pi


def hyst(f, modes):
    """Receptance sum_r A_r / (w_r^2 - w^2 + i eta_r w_r^2), modes = [(f_r, eta_r, A_r)]."""
    w = TWO_PI * np.asarray(f)
    return sum(A / ((TWO_PI * fr) ** 2 - w**2 + 1j * eta * (TWO_PI * fr) ** 2)
               for fr, eta, A in modes)


def visc(f, modes):
    """Receptance sum_r A_r / (w_r^2 - w^2 + 2 i xi_r w_r w), modes = [(f_r, xi_r, A_r)]."""
    w = TWO_PI * np.asarray(f)
    return sum(A / ((TWO_PI * fr) ** 2 - w**2 + 2j * xi * (TWO_PI * fr) * w)
               for fr, xi, A in modes)


def neighbour_tolerance(fit, modes, k, form=hyst):
    """|N(hi) - N(lo)| / D: change of the other modes' contribution across the band over the
    diameter of mode k's circle (module docstring), in the form the fit uses (receptance for
    the hysteretic fit, mobility for the viscous one)."""
    lo, hi = fit.band_Hz
    others = [m for j, m in enumerate(modes) if j != k]
    if not others:
        return 0.0
    fr, d, A = modes[k]
    wr = TWO_PI * fr
    if fit.fitted_kind == "mobility":
        N = lambda f: 1j * TWO_PI * f * form([f], others)[0]  # noqa: E731
        D = abs(A) / (2 * d * wr) if form is visc else abs(A) / (d * wr)
    else:
        N = lambda f: form([f], others)[0]  # noqa: E731
        D = abs(A) / ((d if form is hyst else 2 * d) * wr**2)
    return abs(N(hi) - N(lo)) / D


# ------------------------------------------------------------------------------- circle geometry
def test_fit_circle_recovers_a_short_arc_exactly():
    c, R = 3e-4 - 2e-4j, 1.5e-4
    t = np.linspace(0.2, 0.2 + np.pi / 3, 9)  # 60 degree arc
    z = c + R * np.exp(1j * t)
    c1, R1 = fit_circle_algebraic(z)
    assert abs(c1 - c) < 1e-9 * R and abs(R1 - R) < 1e-9 * R
    c2, R2, rms = fit_circle(z)
    assert abs(c2 - c) < 1e-12 * R and abs(R2 - R) < 1e-12 * R and rms < 1e-12 * R
    with pytest.raises(ValueError):
        fit_circle_algebraic(np.array([0, 1 + 1j, 2 + 2j, 3 + 3j]))


def test_geometric_refinement_beats_the_algebraic_fit_on_noisy_arc():
    rng = np.random.default_rng(4)
    c, R = 1.0 + 0.5j, 2.0
    t = np.linspace(0, np.pi / 2, 25)
    z = c + R * np.exp(1j * t) + 0.03 * (rng.standard_normal(25) + 1j * rng.standard_normal(25))
    ca, Ra = fit_circle_algebraic(z)
    cg, Rg, rms = fit_circle(z)
    ga = np.sqrt(np.mean((np.abs(z - ca) - Ra) ** 2))
    assert rms <= ga + 1e-15 and abs(Rg - R) < 0.1 * R


# ---------------------------------------------------------------------------- exact single modes
@pytest.mark.parametrize("eta", [0.004, 0.02, 0.06])
@pytest.mark.parametrize("kind", ["receptance", "mobility", "accelerance"])
@pytest.mark.parametrize("order", [1, -1], ids=["ascending", "descending"])
def test_single_hysteretic_mode_exact(eta, kind, order):
    f = np.arange(40.0, 90.0, 0.05)
    A = 1.3 * np.exp(0.7j)
    H = hyst(f, [(62.5, eta, A)])
    H = {"receptance": H, "mobility": 1j * TWO_PI * f * H, "accelerance": -(TWO_PI * f) ** 2 * H}[kind]
    fits = circle_fit(FRF(f[::order], H[::order], kind=kind, tension_N=396.0, sensor="quarter"))
    assert len(fits) == 1
    ft = fits[0]
    assert ft.loss_factor == pytest.approx(eta, rel=1e-9)
    assert ft.damping_ratio == pytest.approx(eta / 2, rel=1e-9)
    assert ft.loss_factor_std < 1e-9 * eta
    assert ft.frequency_Hz == pytest.approx(62.5, rel=1e-10)
    assert abs(ft.modal_constant - A) < 1e-9 * abs(A)
    assert abs(ft.frequency_peak_Hz - 62.5) < 0.05 * 0.05  # parabolic peak: < 1/20 of a line
    assert ft.frequency_difference_Hz == pytest.approx(ft.frequency_Hz - ft.frequency_peak_Hz)
    assert ft.n_points >= 13 and ft.n_pairs >= 1 and ft.warnings == []
    # all pairs on the diagonal meet the documented thresholds
    A_, B_ = np.meshgrid(ft.theta_above_deg, ft.theta_below_deg, indexing="ij")
    d = ft.diagonal
    assert np.all(A_[d] >= MIN_ANGLE_DEG) and np.all(np.abs(A_[d] - B_[d]) <= ALIKE_DEG)


@pytest.mark.parametrize("xi", [0.003, 0.017])
def test_single_viscous_mode_exact_and_as_hysteretic(xi):
    f = np.arange(100.0, 300.0, 0.05)
    A = 2.0
    frf = FRF(f, visc(f, [(188.1, xi, A)]))
    v = circle_fit_mode(frf, damping="viscous")
    assert v.damping_ratio == pytest.approx(xi, rel=1e-9)
    assert v.frequency_Hz == pytest.approx(188.1, rel=1e-9)
    assert abs(v.modal_constant - A) < 1e-8 * A
    h = circle_fit_mode(frf, damping="hysteretic")
    assert abs(h.damping_ratio / xi - 1) < 3 * xi
    # the viscous receptance's sweep-rate maximum sits at f_r (1 - O(xi^2)) (observed: xi^2)
    assert abs(h.frequency_Hz / 188.1 - 1) < 1.5 * xi**2


# ----------------------------------------------------------------------------- several modes
SPAN_396 = [(62.5, 2 * 0.004, 1.0), (125.4, 2 * 0.013, -0.5), (188.1, 2 * 0.008, 0.3)]


def test_well_separated_modes_span_like():
    """The span at 396 N (span_frequencies.csv / span_damping.csv): modes 1-3 found and fitted."""
    f = np.arange(20.0, 300.0, 0.05)
    fits = circle_fit(FRF(f, hyst(f, SPAN_396), tension_N=396.0, sensor="quarter"))
    assert [ft.mode for ft in fits] == [1, 2, 3]
    for k, (ft, (fr, eta, A)) in enumerate(zip(fits, SPAN_396)):
        tol = neighbour_tolerance(ft, SPAN_396, k) + 1e-6
        assert abs(ft.loss_factor / eta - 1) <= tol, (k, ft.loss_factor / eta - 1, tol)
        assert abs(ft.frequency_Hz - fr) <= tol * eta * fr + 1e-6
        assert abs(ft.modal_constant / A - 1) <= 3 * tol


@pytest.mark.parametrize("modes, bands", [
    ([(100.0, 0.01, 1.0), (104.0, 0.01, 1.0)], None),    # 4 half-power bandwidths apart
    ([(100.0, 0.01, 1.0), (103.0, 0.01, 0.6)], None),    # 3 apart, unequal
    ([(100.0, 0.02, 1.0), (106.0, 0.02, -1.0)],          # 3 apart, opposite sign: the valley is
     [(99.0, 101.0), (105.0, 107.0)]),                   # only 4 dB deep -> bands given
], ids=["4bw", "3bw-unequal", "3bw-opposite-bands"])
def test_closely_spaced_modes(modes, bands):
    f = np.arange(80.0, 125.0, 0.02)
    frf = FRF(f, hyst(f, modes))
    if bands is not None:
        with pytest.raises(InputError, match=r"2 modes asked for but only 1 peak"):
            circle_fit(frf, n_modes=2)
    fits = circle_fit(frf, bands, n_modes=2)
    for k, ft in enumerate(fits):
        tol = neighbour_tolerance(ft, modes, k)
        err = ft.loss_factor / modes[k][1] - 1
        assert abs(err) <= tol, (k, err, tol)
        assert abs(ft.frequency_Hz - modes[k][0]) < modes[k][1] * modes[k][0] * tol
    # the valley between the peaks bounds both bands
    assert fits[0].band_Hz[1] < fits[1].band_Hz[0]


def test_viscous_two_dof_modal_constants_match_mode_shapes():
    """Proportionally damped 2-DOF: A_r = phi_1r phi_ir (mass-normalised modes), xi_r exact-ish."""
    s = two_dof()
    f = np.arange(5.0, 200.0, 0.01)
    H1, H2 = exact_continuous(s, f)
    phi = s["phi"]
    for i, H in enumerate((H1, H2)):
        modes = [(s["fn"][r], s["xi"][r], phi[0, r] * phi[i, r]) for r in range(2)]
        fits = circle_fit(FRF(f, H, sensor=f"m{i + 1}"), n_modes=2, damping="viscous")
        for r, ft in enumerate(fits):
            tol = neighbour_tolerance(ft, modes, r, form=visc)
            assert abs(ft.damping_ratio / s["xi"][r] - 1) <= tol + 1e-6
            A = modes[r][2]
            assert abs(ft.modal_constant / A - 1) <= 3 * tol + 1e-6, (i, r, ft.modal_constant, A)


def test_noise_robustness_seeded():
    f = np.arange(20.0, 300.0, 0.05)
    H0 = hyst(f, SPAN_396)
    clean = circle_fit(FRF(f, H0), n_modes=3)
    sigma = 0.01 * min(2 * ft.radius for ft in clean)  # 1 % of the smallest diameter
    rng = np.random.default_rng(12)
    errs = []
    for _ in range(5):
        n = sigma / np.sqrt(2) * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
        fits = circle_fit(FRF(f, H0 + n, source="noisy.csv"), n_modes=3)
        assert [ft.mode for ft in fits] == [1, 2, 3]
        for ft, c in zip(fits, clean):
            delta = sigma / c.radius
            tol = 4 * 2 * delta / np.sqrt(c.n_points)
            err = ft.loss_factor / c.loss_factor - 1
            errs.append(err)
            assert abs(err) < tol, (ft.mode, err, tol)
            # the stated 1-sigma covers the error (it is conservative, tests/calibration) and
            # is of the size the noise implies, not a placeholder
            assert abs(ft.loss_factor - c.loss_factor) < 3 * ft.loss_factor_std, ft.mode
            assert 0.1 * tol / 4 < ft.loss_factor_std / c.loss_factor < 10 * tol, ft.mode
            assert ft.damping_ratio_std == pytest.approx(ft.loss_factor_std / 2)
    assert min(abs(e) for e in errs) > 1e-6   # the noise did something to every estimate


# ---------------------------------------------------------------------------------- warnings
def test_coarse_resolution_and_leakage_warnings():
    eta = 0.008
    f_coarse = np.arange(55.0, 70.0, 0.25)  # half-power band 0.5 Hz: 2 lines
    H = hyst(f_coarse, [(62.5, eta, 1.0)])
    ft = circle_fit_mode(FRF(f_coarse, H, tension_N=198.0, sensor="quarter"))
    assert any("half-power band" in w and "finer" in w for w in ft.warnings), ft.warnings
    assert not any("leakage" in w for w in ft.warnings)  # exact FRF: no window
    assert ft.lines_half_power == pytest.approx(2.0, rel=0.05)
    # the same FRF "estimated from time series" (carries a coherence): leakage warning too
    ft2 = circle_fit_mode(FRF(f_coarse, H, coherence=np.ones_like(f_coarse)))
    assert any("leakage" in w and "longer segments" in w for w in ft2.warnings), ft2.warnings
    # a fine grid: silent
    f = np.arange(55.0, 70.0, 0.02)
    assert circle_fit_mode(FRF(f, hyst(f, [(62.5, eta, 1.0)]), coherence=np.ones_like(f))).warnings == []


# ---------------------------------------------------------------------------------- bad FRFs
def test_no_peak_is_an_input_error_naming_the_frf():
    f = np.linspace(10, 100, 500)
    flat = FRF(f, 1e-5 / (1 + 1j * f / 1e3), tension_N=297.0, sensor="sixth", source="flat.csv")
    with pytest.raises(InputError) as e:
        circle_fit(flat)
    msg = str(e.value)
    assert "flat.csv" in msg and "297 N" in msg and "sixth" in msg and "no resonance peak" in msg


def test_too_few_points_and_band_without_peak():
    f = np.arange(20.0, 300.0, 0.05)
    frf = FRF(f, hyst(f, SPAN_396), tension_N=396.0, sensor="quarter", source="span.csv")
    with pytest.raises(InputError, match=r"span.csv.*mode 2: only 2 point\(s\) in the band"):
        circle_fit(frf, bands=[(55, 70), (125.35, 125.45)])
    with pytest.raises(InputError, match=r"mode 1: no usable peak in the band 70:100 Hz"):
        circle_fit(frf, bands=[(70, 100)])
    with pytest.raises(InputError, match=r"4 modes asked for but only 3 peak\(s\)"):
        circle_fit(frf, n_modes=4)
    with pytest.raises(InputError, match="frequencies repeat"):
        circle_fit(FRF(np.r_[f, f[-1]], np.r_[frf.H, frf.H[-1]], source="dup.csv"))


def test_bands_dict_and_parse_band():
    f = np.arange(20.0, 300.0, 0.05)
    frf = FRF(f, hyst(f, SPAN_396))
    bands = find_mode_bands(frf)
    assert len(bands) == 3
    fits = circle_fit(frf, bands={3: bands[2], 1: bands[0]})
    assert [ft.mode for ft in fits] == [1, 3]
    assert parse_band(" 40:50 ") == (40.0, 50.0)
    for bad in ("40-50", "50:40", "a:b", ":3"):
        with pytest.raises(InputError, match="band"):
            parse_band(bad)


# ---------------------------------------------------------------------------- FitResult, store
def test_fit_result_for_writers_and_store(tmp_path):
    from beltid.report.writers import render
    from beltid.store import write_run

    f = np.arange(20.0, 300.0, 0.05)
    frfs = [FRF(f, hyst(f, SPAN_396), tension_N=396.0, sensor=s, source="span.csv")
            for s in ("quarter", "sixth")]
    fits = circle_fit(frfs)
    res = circle_fit_result(fits, input_files=[{"path": "span.csv", "sha256": "0", "rows": 1}])
    assert res.command == "circle-fit" and res.model == "circle" and res.parameters == {}
    assert len(res.groups) == 6 and len(res.extra["circle_fits"]) == 6
    assert set(res.tables) == {"damping", "frequency"}
    d = json.loads(render(res, "json"))
    rec = d["circle_fits"][4]
    assert (rec["sensor"], rec["mode"]) == ("sixth", 2)
    assert rec["damping_ratio"] == pytest.approx(0.013, rel=0.02)
    assert d["residuals"][0]["measured"] == pytest.approx(fits[0].damping_ratio)
    assert damping_records(fits)[0]["frequency_Hz"] == fits[0].frequency_Hz
    for fmt in ("table", "csv"):
        assert render(res, fmt)
    run = write_run(tmp_path / "res.h5", res, argv=["beltid", "circle-fit"])
    import h5py

    with h5py.File(tmp_path / "res.h5", "r") as h:
        g = h[f"runs/{run}"]
        assert "damping" in g["measured"] and len(g["series"]) == 6
        s0 = g["series"][sorted(g["series"])[0]]
        assert s0["eta_surface"].ndim == 2 and "H_re" in s0


# ------------------------------------------------------------------- independent check: sdypy-EMA
def _lscf(f, H, lower, upper, approx, order=30):
    """sdypy-EMA LSCF poles + LSFD constants (receptance), non-interactive, output silenced."""
    from sdypy import EMA

    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = EMA.Model(frf=np.atleast_2d(H), freq=f, lower=lower, upper=upper,
                      pol_order_high=order, frf_form="receptance")
        m.get_poles(show_progress=False)
        m.select_closest_poles(list(approx))
        _, A = m.get_constants(whose_poles="own", FRF_ind="all")
    return np.asarray(m.nat_freq), np.asarray(m.nat_xi), A[0]


def test_agrees_with_sdypy_ema_on_exact_viscous_frf():
    pytest.importorskip("sdypy.EMA")
    modes = [(62.5, 0.004, 1.0), (125.4, 0.013, -0.5), (188.1, 0.008, 0.3)]
    f = np.arange(0.0, 300.0, 0.05)
    H = visc(f, modes)
    fits = circle_fit(FRF(f[1:], H[1:]), n_modes=3, damping="viscous")
    fn, xi, A_ema = _lscf(f, H, 20.0, 280.0, [ft.frequency_Hz for ft in fits])
    for k, ft in enumerate(fits):
        tol = neighbour_tolerance(ft, modes, k, form=visc)
        assert abs(xi[k] / modes[k][1] - 1) < 1e-3  # LSCF on exact rational data (observed 2e-4)
        assert abs(ft.damping_ratio / xi[k] - 1) <= tol + 1e-3, (k, ft.damping_ratio, xi[k], tol)
        assert abs(ft.frequency_Hz / fn[k] - 1) < 1e-4
        # receptance modal constant A_r = 2 i omega_d A_lsfd (residue of A/(i w - p) + c.c.)
        wd = TWO_PI * fn[k] * np.sqrt(1 - xi[k] ** 2)
        assert abs(ft.modal_constant / (2j * wd * A_ema[k]) - 1) <= 3 * tol + 1e-3


def test_agrees_with_sdypy_ema_on_h1_of_simulated_system():
    """H1 FRFs of the noisy 2-DOF simulation: circle fit and LSCF agree within the leakage bias
    (which the two methods feel differently) plus four random errors."""
    pytest.importorskip("sdypy.EMA")
    s = two_dof()
    fs = 512.0
    force, xs, _ = simulate(s, fs, 400.0, output_noise=0.05, seed=5)
    st = welch_settings(len(force), fs, segment_s=25.0)
    for i in range(2):
        frf = estimate_frf(force, xs[i], fs, settings=st, sensor=f"m{i + 1}")
        fits = circle_fit(frf, n_modes=2, damping="viscous")
        sel = frf.frequency_Hz <= 200.0
        fn, xi, _ = _lscf(frf.frequency_Hz[sel], frf.H[sel], 10.0, 150.0,
                          [ft.frequency_Hz for ft in fits], order=40)
        for r, ft in enumerate(fits):
            b = damping_resolution_bias(2 * s["xi"][r] * s["fn"][r], st.df_Hz)
            k = int(np.argmin(np.abs(frf.frequency_Hz - ft.frequency_Hz)))
            sig = 2 * random_error(frf.coherence[k], st.n_effective) / np.sqrt(ft.n_points)
            tol = b + 4 * sig + 0.02  # + LSCF's own scatter on noisy data (~1-2 %)
            assert abs(ft.damping_ratio / xi[r] - 1) < tol, (i, r, ft.damping_ratio, xi[r], tol)
            # and both are close to the truth (the circle fit's leakage bias b is corrected
            # since issue 23, so its error is no longer one-sided)
            assert abs(ft.damping_ratio / s["xi"][r] - 1) < b + 4 * sig + 0.005
            assert abs(xi[r] / s["xi"][r] - 1) < 0.03


# ------------------------------------------------------------------------------------ plots
def test_plots(tmp_path):
    from beltid.report.plot_frf import (plot_circle_fits, plot_damping_surface, plot_frf,
                                        plot_nyquist)

    f = np.arange(20.0, 300.0, 0.05)
    frf = FRF(f, hyst(f, SPAN_396), tension_N=396.0, sensor="quarter", coherence=np.ones_like(f))
    fits = circle_fit(frf)
    plot_frf(frf, tmp_path / "frf.png")
    fig = plot_nyquist(fits[0], frf=frf)
    ax = fig.axes[0]
    assert "m/N" in ax.get_xlabel() and "m/N" in ax.get_ylabel()
    fig = plot_damping_surface(fits[1])
    assert "Hz" in fig.axes[0].get_xlabel()
    plot_circle_fits(fits, tmp_path / "cf.png", frfs=[frf])
    plot_circle_fits(circle_fit_result(fits), tmp_path / "again.svg")
    for name in ("frf.png", "cf.png", "again.svg"):
        assert (tmp_path / name).stat().st_size > 10_000
