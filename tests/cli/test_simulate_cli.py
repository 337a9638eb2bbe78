"""beltid simulate through the command line: static, modes (JSON schema, kinds, pinned span vs
equation (11)), free response vs linearised modes, FRFs, store, plots, bad input and a failed
static solve. Coarse models throughout so that the whole file runs in well under a minute."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.ancf import KINDS, one_dof_from_EA, pinned_span_frequencies
from beltid.cli.main import cli
from beltid.store import list_runs, read_run

# rig values written out here on purpose (not read from the package): whole belt of 5 ribs
EI_WHOLE = 5 * 9.6e-3      # N m^2
EA_WHOLE = 5 * 30400.0     # N
CA_WHOLE = 5 * 4.1         # N s
RHO = 0.096                # kg/m
SPAN = 0.515               # m


def run(*args):
    return CliRunner().invoke(cli, ["simulate", *args])


def ok(r):
    assert r.exit_code == 0, (r.output, r.exception)
    return r


def test_static_drive_table_and_csv():
    r = ok(run("static"))
    assert "upper span tension" in r.stdout and "lower span tension" in r.stdout
    assert "centre distance" in r.stdout and "Newton iterations" in r.stdout
    rows = dict(line.split(",")[:2] for line in ok(run("static", "--format", "csv")).stdout.splitlines()[1:])
    assert float(rows["tension_upper_N"]) == pytest.approx(198.0, rel=1e-3)
    assert float(rows["tension_lower_N"]) == pytest.approx(198.0, rel=1e-3)
    assert float(rows["center_distance_m"]) == pytest.approx(SPAN, abs=1e-8)
    assert float(rows["residual_norm_N"]) < 1e-6


def test_modes_json_schema_and_kinds():
    d = json.loads(ok(run("modes", "--format", "json")).stdout)
    assert set(d) == {"span_tension_N", "modes"}
    assert d["span_tension_N"] == pytest.approx(198.0, rel=1e-3)
    assert len(d["modes"]) == 10
    for i, m in enumerate(d["modes"], start=1):
        assert set(m) == {"index", "frequency_Hz", "damping_ratio", "kind"}
        assert m["index"] == i and m["kind"] in KINDS
    f = [m["frequency_Hz"] for m in d["modes"]]
    assert f == sorted(f) and f[0] > 0
    kinds = {m["kind"] for m in d["modes"]}
    assert {"upper-span-transverse", "lower-span-transverse", "pulley"} <= kinds
    # damped (complex) modes: same schema, the span modes barely move
    dd = json.loads(ok(run("modes", "--damped", "--format", "json")).stdout)
    assert set(dd["modes"][0]) == {"index", "frequency_Hz", "damping_ratio", "kind"}
    # light damping: |lambda|/2pi of the complex modes = the undamped frequencies (the pair
    # members' kinds may swap: they are 50/50 mixtures of the two spans); the shipped Rayleigh
    # alpha damps a sub-Hz rigid-body-like mode (slider) strongly, so match each complex mode
    # to the nearest undamped one
    fd = np.array([m["frequency_Hz"] for m in dd["modes"]])
    near = np.array(f)[np.argmin(np.abs(fd[:, None] - np.array(f)[None, :]), axis=1)]
    sel = (fd > 5.0) & (fd < 1.01 * f[-1])
    np.testing.assert_allclose(fd[sel], near[sel], rtol=1e-3)
    assert np.sum(sel) >= 8


G = 9.81                   # m/s^2, the simulator's gravity


def _svk_prestretch(force_N):
    """Stretch lambda of a St Venant-Kirchhoff belt (Green strain) under an axial force F:
    EA (lambda^3 - lambda)/2 = F, by bisection."""
    lo, hi = 1.0, 1.1
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if EA_WHOLE * (mid**3 - mid) / 2 < force_N else (lo, mid)
    return 0.5 * (lo + hi)


def test_belt_weight_longitudinal_mode_vs_one_dof():
    """The specimen hangs under gravity (the weight is its load, whatever simulator.gravity says).
    Reference: the 1-DOF model (10) about the static stretch lambda of the St Venant-Kirchhoff belt
    under the mean force (m + rho L/2) g: k = EA (3 lambda^2 - 1)/(2 L), c = cA lambda^2 / L,
    m_eff = m + rho L / 3; lambda = 1 gives equation (10) itself (one_dof_from_EA)."""
    d = json.loads(ok(run("modes", "--model", "belt-weight", "--elements", "8", "--length-m", "0.2",
                          "--modes", "3", "--format", "json")).stdout)
    m1 = d["modes"][0]
    assert m1["kind"] == "longitudinal"
    L, m = 0.2, 66.4
    lam = _svk_prestretch((m + RHO * L / 2) * G)
    f0, z0 = one_dof_from_EA(EA_WHOLE, CA_WHOLE, L, m, RHO)       # unstretched, equation (10)
    k_ratio = (3 * lam**2 - 1) / 2
    assert m1["frequency_Hz"] == pytest.approx(f0 * np.sqrt(k_ratio), rel=1e-6)
    # + the shipped Rayleigh alpha = 2.8 1/s on the belt's own (modal) mass rho L/3 only: point
    # masses are not Rayleigh-damped (docs/model.md §1)
    m_eff, w = m + RHO * L / 3, 2 * np.pi * m1["frequency_Hz"]
    z_alpha = 2.8 * (RHO * L / 3) / (2 * m_eff * w)
    assert m1["damping_ratio"] == pytest.approx(z0 * lam**2 / np.sqrt(k_ratio) + z_alpha, rel=1e-4)
    assert m1["frequency_Hz"] / f0 - 1 == pytest.approx(0.0064, abs=2e-4)   # the stiffening


def test_belt_weight_static_carries_the_weight():
    """Axial force at mid-length (m + rho L/2) g and the weight's static drop (lambda - 1) L, with
    the config's gravity = false (the belt-weight specimen always hangs under gravity)."""
    d = json.loads(ok(run("static", "--model", "belt-weight", "--elements", "8", "--format",
                          "json")).stdout)
    L, m = 0.3, 66.4
    st = d["static"]
    assert st["tension_upper_N"] == pytest.approx((m + RHO * L / 2) * G, rel=1e-6)
    lam = _svk_prestretch((m + RHO * L / 2) * G)
    assert st["weight_static_displacement_m"] == pytest.approx((lam - 1) * L, rel=1e-3)
    modes = json.loads(ok(run("modes", "--model", "belt-weight", "--elements", "8", "--modes", "1",
                              "--format", "json")).stdout)
    assert modes["span_tension_N"] == pytest.approx((m + RHO * L / 2) * G, rel=1e-6)


def test_static_json_is_json_only():
    r = ok(run("static", "--model", "span", "--elements", "4", "--format", "json"))
    d = json.loads(r.stdout)                       # the whole of stdout is one JSON object
    assert d["solution"] == "static" and d["model"]["name"] == "span"
    assert d["static"]["tension_upper_N"] == pytest.approx(198.0, rel=1e-9)
    assert d["static"]["tension_lower_N"] is None and d["units"]["center_distance_m"] == "m"


@pytest.mark.parametrize("tension", [198.0, 693.0])
def test_pinned_span_modes_match_equation_11(tension):
    d = json.loads(ok(run("modes", "--model", "span", "--elements", "16", "--modes", "3",
                          "--tension-N", str(tension), "--format", "json")).stdout)
    assert d["span_tension_N"] == pytest.approx(tension, rel=1e-9)
    assert all(m["kind"] == "upper-span-transverse" for m in d["modes"])
    f = np.array([m["frequency_Hz"] for m in d["modes"]])
    ref = pinned_span_frequencies(EI_WHOLE, RHO, tension, SPAN, (1, 2, 3))
    # 16 elements: h^4 convergence to (11), measured < 7e-6 (ancf/NOTES.md)
    np.testing.assert_allclose(f, ref, rtol=2e-5)


def test_free_span_agrees_with_modes_and_is_stored(tmp_path):
    """A 0.2 s free response of an 8-element span (generalised-alpha, ~1-2 s) against the
    linearised modes of the same model. Tolerance on mode 1: 0.05 % (measured -0.007 %: the
    period error of generalised-alpha at ~190 steps per period; the 0.1 mm pluck's stretching
    adds 2.5e-5)."""
    store = tmp_path / "sim.h5"
    common = ("--model", "span", "--elements", "8")
    modes = json.loads(ok(run("modes", *common, "--format", "json")).stdout)["modes"]
    r = ok(run("free", *common, "--t-end", "0.2", "--store", str(store), "--format", "json",
               "--plot", str(tmp_path / "free.png")))
    d = json.loads(r.stdout)
    rows = [x for x in d["residuals"] if x["mode"] == 1]
    assert {x["sensor"] for x in rows} == {"mid", "quarter"}
    for x in rows:
        assert x["model"] == pytest.approx(modes[0]["frequency_Hz"], rel=1e-9)
        assert x["measured"] == pytest.approx(modes[0]["frequency_Hz"], rel=5e-4)
    # mode 2 has a node at mid-span: reported missing there, found at the quarter sensor
    m2 = {x["sensor"]: x["measured"] for x in d["residuals"] if x["mode"] == 2}
    assert m2["mid"] is None and m2["quarter"] == pytest.approx(modes[1]["frequency_Hz"], rel=2e-3)
    assert "no peak of mode 2" in r.stderr
    run_ = read_run(store, "last")
    assert run_["attrs"]["command"] == "simulate" and run_["attrs"]["model"] == "span"
    ser = run_["series"]["free_response"]
    assert {"time_s", "disp_mid_m", "disp_quarter_m"} <= set(ser)
    t = ser["time_s"]
    assert t[0] == 0.0 and t[-1] >= 0.2 and np.ptp(np.diff(t)) < 1e-9
    # default 0.01 mm pluck at L/5: 0.625 * 0.01 mm at mid-span at t = 0, never above the apex
    assert ser["disp_mid_m"][0] == pytest.approx(0.625e-5, rel=1e-6)
    assert np.max(np.abs(ser["disp_mid_m"])) < 1.05e-5
    assert "frequencies" in run_["measured"] and "frequencies" in run_["model"]
    assert (tmp_path / "free.png").stat().st_size > 10_000
    # the csv is the docs/data.md frequencies table that fit-ei reads
    csv_ = ok(run("free", *common, "--t-end", "0.2", "--format", "csv")).stdout.splitlines()
    assert csv_[0] == "tension_N,mode,frequency_Hz,sensor,uncertainty_Hz"


def test_free_span_round_trip_recovers_EI_within_2_sigma():
    """simulate free --format csv | fit-ei - --model span: the virtual rig's frequencies (pluck,
    generalised-alpha at the default step, ESPRIT/least-squares extraction, the integrator's
    period error corrected) give back the config's EI within the fit's stated 2 sigma (the
    16-element span is within 7e-6 of equation (11), the fit's model)."""
    r = ok(run("free", "--model", "span", "--elements", "16", "--format", "csv"))
    fit = CliRunner().invoke(cli, ["fit-ei", "-", "--model", "span", "--format", "json"],
                             input=r.stdout)
    assert fit.exit_code == 0, fit.output
    p = json.loads(fit.stdout)["parameters"]["EI"]
    assert abs(p["value"] - 9.6e-3) < 2 * p["std"], p
    assert p["std"] < 1e-3 * 9.6e-3          # and the uncertainty is not inflated to say so


def test_records_are_the_measurement_commands_input(tmp_path):
    """--records writes the virtual rig's time series in the input format; `beltid frequencies`
    gets from it the raw free-response frequencies that simulate itself extracted, `beltid frf`
    reads the shaker records; --records with the linear FRF or to stdout is exit 2."""
    rec = tmp_path / "resp.csv"
    r = ok(run("free", "--model", "span", "--elements", "8", "--t-end", "0.2", "--records", str(rec),
               "--format", "json"))
    d = json.loads(r.stdout)
    lines = rec.read_text().splitlines()
    header = next(ln for ln in lines if not ln.startswith("#"))
    assert header == "time_s,disp_mid_m,disp_quarter_m"
    f = CliRunner().invoke(cli, ["frequencies", str(rec), "--tension-N", "198", "--modes", "3",
                                 "--format", "json"])
    assert f.exit_code == 0, f.output
    got = {(x["sensor"], x["mode"]): x["measured"] for x in json.loads(f.stdout)["residuals"]}
    raw = {(x["sensor"], x["mode"]): fr for x, fr in zip(d["residuals"], d["frequency_raw_Hz"])
           if fr is not None}
    assert got[("quarter", 1)] == pytest.approx(raw[("quarter", 1)], rel=1e-6)
    assert got[("mid", 1)] == pytest.approx(raw[("mid", 1)], rel=1e-6)
    shaker = tmp_path / "shaker.csv"
    ok(run("frf", "--model", "span", "--elements", "4", "--method", "time", "--fmax", "100",
           "--lines", "20", "--t-end", "0.3", "--records", str(shaker)))
    head = next(ln for ln in shaker.read_text().splitlines() if not ln.startswith("#"))
    assert head == "time_s,force_N,disp_quarter_m,disp_sixth_m"
    h = CliRunner().invoke(cli, ["frf", str(shaker), "--tension-N", "198"])
    assert h.exit_code == 0, h.output
    for bad in (["frf", "--model", "span", "--records", str(tmp_path / "x.csv")],
                ["free", "--model", "span", "--records", "-"]):
        b = run(*bad)
        assert b.exit_code == 2 and "--records" in b.stderr
    assert not (tmp_path / "x.csv").exists()


def test_free_belt_weight_release():
    d = json.loads(ok(run("free", "--model", "belt-weight", "--elements", "8", "--format", "json")).stdout)
    (row,) = d["residuals"]
    assert row["sensor"] == "weight" and row["residual"] / row["model"] == pytest.approx(0, abs=2e-4)


def test_frf_linear_csv_default_force_point_and_peak(tmp_path):
    store = tmp_path / "frf.h5"
    r = ok(run("frf", "--model", "span", "--elements", "16", "--format", "csv", "--store", str(store),
               "--plot", str(tmp_path / "frf.png")))
    assert "tangent point" not in r.stderr and "warning" not in r.stderr   # the rig's shaker point
    lines = r.stdout.splitlines()
    assert lines[0] == "frequency_Hz,re,im,tension_N,sensor"
    rows = [x.split(",") for x in lines[1:]]
    assert len(rows) == 2 * 3000 and {x[4] for x in rows} == {"quarter", "sixth"}
    assert {x[3] for x in rows} == {"198"}
    q = np.array([[float(v) for v in x[:3]] for x in rows if x[4] == "quarter"])
    f, H = q[:, 0], q[:, 1] + 1j * q[:, 2]
    assert f[0] == 5.0 and f[-1] == 300.0 and np.all(np.diff(f) > 0)
    f1 = pinned_span_frequencies(EI_WHOLE, RHO, 198.0, SPAN, (1,))[0]
    near = (f > 30) & (f < 60)
    assert abs(f[near][np.argmax(np.abs(H[near]))] - f1) <= (f[1] - f[0])
    assert np.abs(H[0]) > 0
    assert "frf_quarter" in read_run(store, "last")["series"]
    assert (tmp_path / "frf.png").stat().st_size > 10_000


def _circle_fit_rows(csv_text):
    r = CliRunner().invoke(cli, ["circle-fit", "-", "--format", "csv"], input=csv_text)
    assert r.exit_code == 0, (r.output, r.exception)
    lines = r.stdout.splitlines()
    assert lines[0] == "tension_N,sensor,mode,frequency_Hz,damping_ratio,damping_ratio_std,loss_factor"
    return [dict(zip(lines[0].split(","), x.split(","))) for x in lines[1:]]


def test_span_frf_pipe_circle_fit_recovers_the_rayleigh_damping():
    """simulate frf | circle-fit - on the shipped config (published alpha = 2.8 1/s, beta =
    1.8e-4 s on the bending stiffness, docs/model.md (7)): each mode's damping ratio is the
    closed form of Rayleigh bending damping on a pinned span, xi = alpha/(2 w) + beta w_b^2/(2 w),
    w_b^2 = EI (k pi/L)^4 / rho (docs/model.md §4.4), and its frequency equation (11)."""
    r = ok(run("frf", "--model", "span", "--elements", "16", "--format", "csv"))
    assert "warning" not in r.stderr
    rows = [x for x in _circle_fit_rows(r.stdout) if x["sensor"] == "sixth"]
    ref_f = pinned_span_frequencies(EI_WHOLE, RHO, 198.0, SPAN, (1, 2, 3))
    for k in (1, 2, 3):
        (x,) = [x for x in rows if abs(float(x["frequency_Hz"]) - ref_f[k - 1]) < 1.0]
        w = 2 * np.pi * float(x["frequency_Hz"])
        wb2 = EI_WHOLE * (k * np.pi / SPAN) ** 4 / RHO
        xi = 2.8 / (2 * w) + 1.8e-4 * wb2 / (2 * w)
        assert float(x["damping_ratio"]) == pytest.approx(xi, rel=0.01)
        assert float(x["frequency_Hz"]) == pytest.approx(ref_f[k - 1], rel=2e-4)


def test_drive_frf_pipe_circle_fit_matches_the_complex_modes():
    """simulate frf (16-element drive) | circle-fit -: every mode fitted below 100 Hz is a
    complex mode of the linearised drive (within 0.5 Hz; above, close triples such as 189/193/195
    Hz merge into one circle), and the damping ratios of the three lowest modes (the pulley mode
    and the first span pair) are those of the complex modes within 3 %."""
    common = ("--elements", "16")
    r = ok(run("frf", *common, "--format", "csv"))
    assert "warning" not in r.stderr
    rows = _circle_fit_rows(r.stdout)
    modes = json.loads(ok(run("modes", *common, "--damped", "--modes", "12", "--format",
                              "json")).stdout)["modes"]
    f_m = np.array([m["frequency_Hz"] for m in modes])
    z_m = np.array([m["damping_ratio"] for m in modes])
    low = [x for x in rows if float(x["frequency_Hz"]) < 100.0]
    assert len(low) >= 6
    for x in low:
        f = float(x["frequency_Hz"])
        k = int(np.argmin(np.abs(f_m - f)))
        assert abs(f_m[k] - f) < 0.5, (f, f_m)
        if k < 3:
            assert float(x["damping_ratio"]) == pytest.approx(z_m[k], rel=0.03)


def test_excitation_point_one_rule_and_support_warnings():
    """The force and a default added mass sit at rig.excitation_position_m (never moved); near a
    support that is warned about; exactly on the pin of the pinned span the FRF is refused."""
    from beltid.io import load_config
    from beltid.models.build import build_model, default_force_point

    cfg = load_config()
    x0 = cfg["rig"]["excitation_position_m"]
    assert x0 == pytest.approx(SPAN / 20, abs=1e-4)
    sm = build_model(cfg, "span", elements=4, effects=("added-mass",))
    assert sm.settings["effects"]["added-mass"]["position_m"] == x0 == default_force_point(cfg, SPAN, [])
    assert not sm.warnings
    d = json.loads(ok(run("frf", "--model", "span", "--elements", "4", "--lines", "20",
                          "--format", "json")).stdout)
    assert d["excitation"]["force_at_m"] == x0
    near = run("frf", "--model", "span", "--elements", "4", "--lines", "20", "--set",
               "rig.excitation_position_m=0.005")
    assert near.exit_code == 0 and "tangent point" in near.stderr and "0.005" in near.stderr
    pin = run("frf", "--model", "span", "--elements", "4", "--set", "rig.excitation_position_m=0.0")
    assert pin.exit_code == 2 and "rig.excitation_position_m" in pin.stderr and "pin" in pin.stderr
    m = run("modes", "--model", "span", "--elements", "4", "--set",
            "effects.added-mass={position_m=0.001}")
    assert m.exit_code == 0 and "sits at a support" in m.stderr
    bw = ok(run("frf", "--model", "belt-weight", "--elements", "4", "--lines", "20"))
    assert "warning" not in bw.stderr


def test_frf_time_method_h1_matches_linearised():
    """Random force, 0.5 s of generalised-alpha (~2 s), H1 against the linearised FRF off the
    (under-resolved) resonances: coherent lines agree within a dB (measured 0.2-0.4 dB rms)."""
    d = json.loads(ok(run("frf", "--model", "span", "--elements", "8", "--method", "time",
                          "--fmax", "150", "--lines", "30", "--t-end", "0.5",
                          "--set", "belt.alpha_1_s=3.0", "--format", "json")).stdout)
    comps = d["h1_vs_linearised"]
    assert len(comps) == 2       # one per FRF sensor of the config (quarter, sixth)
    for c in comps:
        assert c["lines_coherence_ge_0.9"] >= 15 and abs(c["median_dB"]) < 1.0


def test_modes_plot_and_effect(tmp_path):
    png = tmp_path / "modes.png"
    r = ok(run("modes", "--model", "span", "--elements", "8", "--modes", "4", "--plot", str(png),
               "--effect", "added-mass", "--format", "json"))
    assert png.stat().st_size > 10_000
    # a 20 g transducer mass at L_sp/20 lowers the span modes
    f_mass = [m["frequency_Hz"] for m in json.loads(r.stdout)["modes"]]
    f0 = [m["frequency_Hz"] for m in json.loads(ok(run(
        "modes", "--model", "span", "--elements", "8", "--modes", "4", "--format", "json")).stdout)["modes"]]
    assert all(a < b for a, b in zip(f_mass, f0))


@pytest.mark.parametrize("args,needle", [
    (["static", "--tension-N", "-5"], "option '--tension-N': -5.0 is outside its range"),
    (["modes", "--elements", "0"], "option '--elements': 0 is outside its range [1, 2000]"),
    (["modes", "--model", "string"], "Invalid value for '--model'"),
    (["static", "--set", "simulator.pulleys=wobbly"], "simulator.pulleys = 'wobbly' is not one of \"free\" or \"fixed\""),
    (["frf", "--model", "span", "--force-at", "0.0"], "pin of the pinned span"),
    (["frf", "--force-at", "0.9"], "outside the upper span"),
    (["frf", "--set", "rig.sensor_positions_m={far=0.6}"], "outside its range (0, 0.515) m"),
    (["free", "--integrator", "euler"], "Invalid value for '--integrator'"),
    (["modes", "--effect", "end-restraint"], "does not apply to model 'drive'"),
    (["modes", "--plot", "x.txt"], "figure must end in"),
])
def test_bad_input_exits_2_and_stores_nothing(tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)  # a regressed check would write x.txt here, not into the tree
    store = tmp_path / "s.h5"
    r = run(*args, "--store", str(store))
    assert r.exit_code == 2, r.output
    assert needle in r.stderr
    assert not store.exists()


def test_failed_static_solve_exits_3_nothing_stored(tmp_path):
    store = tmp_path / "s.h5"
    ok(run("static", "--model", "span", "--elements", "4", "--store", str(store)))
    r = run("modes", "--elements", "16", "--set", "simulator.penetration_ratio=1e-8", "--store", str(store))
    assert r.exit_code == 3 and "not converged" in r.stderr and "Nothing was stored" in r.stderr
    assert len(list_runs(store)) == 1


def test_free_step_check_predicts_the_time_step_error():
    """--step-check: Richardson's estimate (f(h) - f(h/2)) 4/3 of generalised-alpha's frequency
    error, checked against the true error of the raw free-response frequencies (minus the
    linearised ones; the 0.01 mm pluck's stretching is 2.5e-7 of f1) on a deliberately coarse
    step; and the period-error correction of the reported frequencies removes that error (the
    corrected frequencies agree with the linearised ones within 2 % of the correction)."""
    r = ok(run("free", "--model", "span", "--elements", "8", "--t-end", "0.2", "--dt", "5e-4",
               "--step-check", "--format", "json"))
    d = json.loads(r.stdout)
    chk = d["step_check"]
    assert chk["order"] == 2 and chk["dt_half_s"] == pytest.approx(chk["dt_s"] / 2)
    rows = d["residuals"]
    est = chk["step_error_Hz"]
    checked = 0
    for x, raw, corr, e in zip(rows, d["frequency_raw_Hz"], d["period_error_correction_Hz"], est):
        if x["measured"] is None:
            continue
        true_err = raw - x["model"]
        assert x["measured"] == pytest.approx(raw + corr, rel=1e-12)
        if abs(true_err) > 0.01:          # modes 2-3: errors of 0.5-2 %
            assert e == pytest.approx(true_err, rel=0.1)
            assert abs(x["measured"] - x["model"]) < 0.02 * abs(true_err)
            checked += 1
    assert checked >= 3
    # and the flag is refused where the error is controlled by the solver itself
    bad = run("free", "--model", "span", "--integrator", "lsoda", "--step-check")
    assert bad.exit_code == 2 and "fixed-step integrator" in bad.output


def test_drive_frf_solvers_agree_and_the_result_says_which_ran(tmp_path):
    """--frf-solver: the default (the reduced sweep on the 131-DOF drive) and the complete
    complex-mode expansion give the same receptances; the JSON and the store say which solver ran
    and, for the sweep, its basis and measured error; an unknown solver is exit 2."""
    H = {}
    for solver in ("auto", "modal"):
        r = ok(run("frf", "--model", "drive", "--elements", "32", "--lines", "300",
                   "--frf-solver", solver, "--format", "csv"))
        rows = [x.split(",") for x in r.stdout.splitlines()[1:]]
        H[solver] = np.array([float(x[1]) + 1j * float(x[2]) for x in rows])
    assert np.abs(H["auto"] - H["modal"]).max() < 1e-7 * np.abs(H["modal"]).max()
    store = tmp_path / "frf.h5"
    r = ok(run("frf", "--model", "drive", "--elements", "32", "--lines", "300", "--format", "json",
               "--store", str(store)))
    info = json.loads(r.stdout)["frf_solver"]
    assert info["solver"] == "reduced" and info["n_basis"] < info["n_dof"] == 131
    assert info["max_measured_error"] < info["tol"] <= 1e-8
    assert "measured error" in json.loads(r.stdout)["message"]
    stored = read_run(store, "last")["attrs"]["result_json"]
    assert stored["frf_solver"]["solver"] == "reduced"
    bad = run("frf", "--model", "drive", "--elements", "32", "--frf-solver", "krylov")
    assert bad.exit_code == 2 and "--frf-solver" in bad.output
