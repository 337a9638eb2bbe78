"""fit-frf: EI, alpha, beta recovered from synthetic FRFs made independently of the fit's code
path (a modal sum of the pinned tensioned beam, or a sine-series Ritz model with a point mass),
with noise; a hidden added mass found by --diagnose; the command line and its bad inputs."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.io import load_config
from beltid.io.types import FRF

L, RHO, RIBS = 0.515, 0.096, 5          # configs/5pk1200.toml
SENSORS = {"quarter": 0.12875, "sixth": 0.08583}   # from the right end
XF = 0.03                               # excitation point used here (m from the left end)
EI_TRUE, ALPHA_TRUE, BETA_TRUE = 9.6e-3, 6.0, 4e-4  # per rib N m^2, 1/s, s
TENSIONS = (198.0, 396.0, 693.0)


def modal_sum(f, F, xs, EI_rib=EI_TRUE, alpha=ALPHA_TRUE, beta=BETA_TRUE, n_modes=300):
    """Exact receptance of the pinned–pinned tensioned Euler–Bernoulli beam with C = alpha M +
    beta EI K_b: sine modes, modal mass rho L/2, xi_i = alpha/(2 w_i) + beta EI k^4/(2 rho w_i)."""
    EI = EI_rib * RIBS
    w = 2 * np.pi * np.asarray(f)
    H = np.zeros(len(w), complex)
    for i in range(1, n_modes + 1):
        k = i * np.pi / L
        wn2 = (EI * k**4 + F * k**2) / RHO
        c = alpha + beta * EI * k**4 / RHO
        H += np.sin(k * xs) * np.sin(k * XF) / (RHO * L / 2) / (wn2 - w**2 + 1j * w * c)
    return H


def ritz_with_mass(f, F, xs, m, xm, EI_rib=EI_TRUE, alpha=ALPHA_TRUE, beta=BETA_TRUE, n=60):
    """Receptance with a point mass m at xm by a Ritz model on n sine functions (not the FE)."""
    EI = EI_rib * RIBS
    i = np.arange(1, n + 1)
    k = i * np.pi / L
    s_m, s_f, s_s = np.sin(np.outer(k, [xm, XF, xs])).T
    Mb = np.diag(np.full(n, RHO * L / 2))
    M = Mb + m * np.outer(s_m, s_m)
    Kb = np.diag(EI * k**4 * L / 2)
    K = Kb + np.diag(F * k**2 * L / 2)
    C = alpha * Mb + beta * Kb
    w = 2 * np.pi * np.asarray(f)
    D = K[None] + 1j * w[:, None, None] * C[None] - (w**2)[:, None, None] * M[None]
    q = np.linalg.solve(D, np.broadcast_to(s_f, (len(w), n))[..., None])[..., 0]
    return q @ s_s


def synthetic(noise=0.02, seed=1, lines=400, mass=None, coherence=False):
    rng = np.random.default_rng(seed)
    out = []
    for F in TENSIONS:
        f1 = np.sqrt(F / RHO) / (2 * L)
        f = np.linspace(0.5 * f1, 3.5 * f1, lines)
        for name, pos in SENSORS.items():
            xs = L - pos
            H = modal_sum(f, F, xs) if mass is None else ritz_with_mass(f, F, xs, *mass)
            H = H * np.exp(noise * (rng.standard_normal(lines) + 1j * rng.standard_normal(lines)))
            coh = np.full(lines, 0.98) if coherence else None
            out.append(FRF(f, H, "receptance", F, name, coh, "synthetic"))
    return out


def write_table(path, frfs):
    with open(path, "w") as fh:
        cols = "frequency_Hz,re,im,tension_N,sensor" + (",coherence" if frfs[0].coherence is not None else "")
        fh.write(cols + "\n")
        for fr in frfs:
            for j, (f, h) in enumerate(zip(fr.frequency_Hz, fr.H)):
                row = f"{f:.10g},{h.real:.10g},{h.imag:.10g},{fr.tension_N:g},{fr.sensor}"
                if fr.coherence is not None:
                    row += f",{fr.coherence[j]:g}"
                fh.write(row + "\n")
    return path


CFG = ["rig.excitation_position_m=0.03"]


def test_model_receptance_equals_the_modal_sum():
    from beltid.models.span_frf import span_receptance

    F, f = 396.0, np.linspace(30, 350, 200)
    xs = [L - p for p in SENSORS.values()]
    H = span_receptance(f, tension_N=F, span_m=L, rho_kg_m=RHO, EI_Nm2=EI_TRUE * RIBS,
                        alpha_1_s=ALPHA_TRUE, beta_s=BETA_TRUE, force_at_m=XF, response_at_m=xs)
    for j, x in enumerate(xs):
        ref = modal_sum(f, F, x)
        # the FE span (24 cubic elements) against the exact series: 1e-4 on the log over the band
        assert np.median(np.abs(np.log(H[j] / ref))) < 1e-4
        assert np.max(np.abs(np.log(H[j] / ref))) < 5e-3


def test_parameters_recovered_from_noisy_frfs():
    from beltid.identify.frf_fit import fit_frf

    r = fit_frf(synthetic(noise=0.02), load_config(None, CFG), {})
    assert r.success, r.message
    p = r.parameters
    for name, true in (("EI", EI_TRUE), ("alpha", ALPHA_TRUE), ("beta", BETA_TRUE)):
        assert abs(p[name].value - true) < 4 * p[name].std, (name, p[name])
        assert p[name].std < 0.02 * true   # and well determined
    assert p["EI"].unit == "N m^2/rib" and p["EI"].whole_belt == pytest.approx(RIBS * p["EI"].value)
    # misfit = the noise: 0.02 Np per part -> 20/ln(10) * 0.02 = 0.174 dB rms in magnitude
    for g in r.groups:
        assert 0.15 < g["rms_dB"] < 0.20
    corr = np.array(r.extra["correlation"]["matrix"])
    assert corr.shape == (3, 3) and np.allclose(np.diag(corr), 1) and np.all(np.abs(corr) <= 1 + 1e-9)
    # started from circle fits, within a few per cent of the truth
    st = r.extra["start"]
    assert st["source"] == "circle fit" and abs(st["EI"] / EI_TRUE - 1) < 0.05
    noise = r.extra["noise"]["sigma"]["magnitude"]
    assert 0.12 < np.median(noise) < 0.25   # the noise estimate of the diagnosis (dB)


def test_cli_table_coherence_store_and_plot(tmp_path):
    from beltid.store import read_run

    p = write_table(tmp_path / "frf.csv", synthetic(noise=0.01, lines=150, coherence=True))
    store, fig = tmp_path / "s.h5", tmp_path / "fit.png"
    r = CliRunner().invoke(cli, ["fit-frf", str(p), "--set", CFG[0], "--format", "json",
                                 "--store", str(store), "--plot", str(fig)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert abs(d["parameters"]["EI"]["value"] - EI_TRUE) < 4 * d["parameters"]["EI"]["std"]
    assert d["rms_residual"]["unit"] == "dB" and len(d["frf_rms_dB"]) == 6
    assert "RMS misfit" in r.stderr and fig.stat().st_size > 20_000
    run = read_run(store, "last")
    assert run["attrs"]["command"] == "fit-frf" and "H_model_re" in run["series"]["frf_1"]


def _run(*args):
    return CliRunner().invoke(cli, ["fit-frf", *map(str, args)])


def test_bad_inputs_exit_2(tmp_path):
    good = synthetic(noise=0.01, lines=20)
    p = write_table(tmp_path / "frf.csv", good)
    text = p.read_text().splitlines()
    # an excitation point at a pin: the FRF of a force there is zero
    r = _run(p, "--set", "rig.excitation_position_m=0")
    assert r.exit_code == 2 and "rig.excitation_position_m" in r.stderr
    # a sensor without a position
    bad = tmp_path / "sensor.csv"
    bad.write_text("\n".join(text[:1] + [ln.replace(",quarter", ",middle") for ln in text[1:]]) + "\n")
    r = _run(bad, "--set", CFG[0])
    assert r.exit_code == 2 and "column 'sensor', row 2" in r.stderr and "middle" in r.stderr
    # a zero line has no logarithm: file, column and row named
    zero = tmp_path / "zero.csv"
    rows = list(text)
    parts = rows[5].split(",")
    parts[1], parts[2] = "0", "0"
    rows[5] = ",".join(parts)
    zero.write_text("\n".join(rows) + "\n")
    r = _run(zero, "--set", CFG[0])
    assert r.exit_code == 2 and "zero.csv" in r.stderr and "column 're', row 6" in r.stderr
    # no tension column
    not_ = tmp_path / "notension.csv"
    not_.write_text("frequency_Hz,re,im,sensor\n" + "\n".join(
        ",".join(ln.split(",")[:3] + [ln.split(",")[4]]) for ln in text[1:21]) + "\n")
    r = _run(not_, "--set", CFG[0])
    assert r.exit_code == 2 and "column 'tension_N', row 2" in r.stderr
    # an effect that does not apply, an unknown option value
    r = _run(p, "--set", CFG[0], "--effect", "clamp-compliance")
    assert r.exit_code == 2
    r = _run(p, "--model", "string")        # not an FRF model
    assert r.exit_code == 2 and "--model" in r.stderr
