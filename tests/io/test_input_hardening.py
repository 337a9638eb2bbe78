"""Inputs outside the physically meaningful range, and numbers from nothing (issue 15): exit 2 (or 3)
naming file, column and row, never an overflow traceback, never a result with NaN."""

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.ancf.analytic import stretch_from_tension
from beltid.cli.main import cli
from beltid.errors import InputError
from beltid.io import read_decay, read_frequencies, read_modal
from beltid.io.readers import read_damping, read_force_response, read_frf
from beltid.models.belt_weight import ea_ca_from_modal
from tests.conftest import DATA, write_csv


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def _text(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


MODAL = "length_m,mass_kg,frequency_Hz,damping_ratio\n0.2,66.4,16.9,0.007\n0.3,66.4,{f},{z}\n"


@pytest.mark.parametrize("f,z,col", [("1e300", "0.0065", "frequency_Hz"), ("13.7", "2", "damping_ratio"),
                                     ("13.7", "0", "damping_ratio"), ("13.7", "1", "damping_ratio")])
def test_modal_table_out_of_range_names_the_row(tmp_path, f, z, col):
    p = _text(tmp_path, "m.csv", MODAL.format(f=f, z=z))
    with pytest.raises(InputError, match=rf"m.csv', column '{col}', row 3"):
        read_modal(p)
    r = run("fit-longitudinal", p)
    assert r.exit_code == 2 and f"column '{col}', row 3" in r.stderr and "Traceback" not in r.output


def test_frequencies_1e300_is_exit_2_not_3(tmp_path):
    p = _text(tmp_path, "f.csv", "tension_N,mode,frequency_Hz\n198,1,45.3\n198,2,1e300\n297,1,55\n")
    with pytest.raises(InputError, match="column 'frequency_Hz', row 3: value 1e\\+300 is outside"):
        read_frequencies(p)
    r = run("fit-ei", p)
    assert r.exit_code == 2 and "row 3" in r.stderr
    p = _text(tmp_path, "t.csv", "tension_N,mode,frequency_Hz\n1e300,1,45.3\n198,2,90\n")
    assert run("fit-ei", p).exit_code == 2
    p = _text(tmp_path, "mode.csv", "tension_N,mode,frequency_Hz\n198,1e300,45.3\n198,2,90\n")
    with pytest.raises(InputError, match="column 'mode', row 2: value '1e300' is too large"):
        read_frequencies(p)


def test_fit_ei_on_one_row_is_exit_2_not_nan(tmp_path):
    p = _text(tmp_path, "one.csv", "tension_N,mode,frequency_Hz\n198,1,45.3\n")
    r = run("fit-ei", p, "--model", "span")
    assert r.exit_code == 2, r.output
    assert "1 data point(s) for 1 fitted parameter(s)" in r.stderr and "nan" not in r.stdout


def test_decay_and_response_1e300_name_the_row(tmp_path):
    t = np.arange(2000) / 2000.0
    y = 1e-3 * np.exp(-t) * np.cos(50 * t)
    y[500] = 1e300
    p = write_csv(tmp_path / "d.csv", {"time_s": t, "displacement_m": y})
    with pytest.raises(InputError, match="column 'displacement_m', row 503: value 1e\\+300"):
        read_decay(p, length_m=0.2, mass_kg=66.4)   # row 503: comment, header, then sample 500
    r = run("fit-longitudinal", p, "--length-m", "0.2", "--mass-kg", "66.4")
    assert r.exit_code == 2 and "row 503" in r.stderr
    q = write_csv(tmp_path / "r.csv", {"time_s": t, "disp_mid_m": y})
    r = run("frequencies", q, "--tension-N", "396")
    assert r.exit_code == 2 and "column 'disp_mid_m', row 503" in r.stderr


@pytest.mark.parametrize("spike", [1e300, 1.0])
def test_force_dominated_by_one_sample_is_exit_2(tmp_path, spike):
    t = np.arange(2000) / 2000.0
    f = np.zeros_like(t)
    f[100] = spike
    p = write_csv(tmp_path / "fr.csv", {"time_s": t, "force_N": f,
                                         "disp_mid_m": 1e-3 * np.sin(2 * np.pi * 40 * t)})
    with pytest.raises(InputError, match="column 'force_N', row 103"):
        read_force_response(p)
    r = run("frf", p, "--tension-N", "396")
    assert r.exit_code == 2 and "row 103" in r.stderr and "nan" not in r.stdout


def test_a_random_force_passes_the_spike_check(tmp_path):
    t = np.arange(4000) / 2000.0
    f = np.random.default_rng(1).standard_normal(t.size)
    p = write_csv(tmp_path / "fr.csv", {"time_s": t, "force_N": f, "disp_mid_m": 1e-6 * f})
    assert read_force_response(p).channels["force_N"].size == t.size


def test_frf_and_damping_tables_out_of_range(tmp_path):
    p = _text(tmp_path, "h.csv", "frequency_Hz,re,im,coherence\n1,0.1,0.1,0.9\n2,0.1,0.1,1.5\n")
    with pytest.raises(InputError, match="column 'coherence', row 3"):
        read_frf(p)
    p = _text(tmp_path, "h2.csv", "frequency_Hz,re,im\n1,0.1,0.1\n2,1e300,0.1\n")
    with pytest.raises(InputError, match="column 're', row 3"):
        read_frf(p)
    p = _text(tmp_path, "z.csv", "tension_N,mode,damping_ratio\n198,1,0.01\n198,2,1.2\n")
    with pytest.raises(InputError, match="column 'damping_ratio', row 3"):
        read_damping(p)


def test_simulate_static_with_absurd_tension_is_exit_2():
    r = run("simulate", "static", "--model", "span", "--tension-N", "1e300")
    assert r.exit_code == 2, r.output
    assert "option '--tension-N': 1e+300 is outside its range [0.001, 1e6] N" in r.stderr
    with pytest.raises(InputError, match="outside the physically meaningful range"):
        stretch_from_tension(1e300, 152000.0)
    # a real tension is unaffected: F = EA (lambda^3 - lambda) / 2 holds at the solution
    lam = stretch_from_tension(396.0, 152000.0)
    assert 0.5 * 152000.0 * (lam**3 - lam) == pytest.approx(396.0, rel=1e-12)


def test_eq10_inversion_refuses_out_of_range_values():
    with pytest.raises(InputError, match="damping ratio 2 is not that of a vibrating specimen"):
        ea_ca_from_modal(100.0, 2.0, 66.4, 0.2)
    with pytest.raises(InputError, match="overflow"):
        ea_ca_from_modal(1e300, 0.01, 66.4, 0.2)
    EA, _, cA, _ = ea_ca_from_modal(100.0, 0.01, 66.4, 0.2)   # omega0^2 m L, 2 delta m L omega0
    assert EA == pytest.approx(100.0**2 * 66.4 * 0.2) and cA == pytest.approx(2 * 0.01 * 66.4 * 0.2 * 100)


def test_published_tables_still_read():
    assert len(read_modal(DATA / "longitudinal_modal.csv").length_m) >= 3
    assert len(read_frequencies(DATA / "span_frequencies.csv")) >= 3
    assert len(read_damping(DATA / "span_damping.csv").damping_ratio) >= 3
