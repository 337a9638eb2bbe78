"""``beltid show``: a stored run reads back as the command printed it.

For every fitting command (fit-longitudinal, fit-ei, circle-fit, frequencies): the command's JSON
(parameters, residual rows of every table, groups) equals ``show --format json`` of the stored
run (exactly: float64 in the store, repr in JSON), and the residual tables of ``show``'s table
form carry the same keys and values (to the printed digits); where the command itself prints the
summary table (fit-longitudinal, fit-ei) ``show`` prints that very text.
"""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.signal import damped_sinusoids
from tests.conftest import write_csv

DATA = Path(__file__).resolve().parents[2] / "data" / "paper-5pk1200"


def run(*args, input=None):
    r = CliRunner().invoke(cli, [str(a) for a in args], input=input)
    assert r.exit_code == 0, (r.output, r.exception)
    return r


def two_mode_receptance(path):
    """Receptance of two hysteretically damped modes (the circle fit's own model, equation (12)),
    at 0.02 Hz lines around 40 and 90 Hz, one sensor."""
    f = np.arange(30.0, 100.0, 0.02)
    w = 2 * np.pi * f
    H = np.zeros_like(w, dtype=complex)
    for fr, eta, A in ((40.0, 0.012, 3.0), (90.0, 0.02, 5.0)):
        wr = 2 * np.pi * fr
        H += A / (wr**2 - w**2 + 1j * eta * wr**2)
    return write_csv(path, {"frequency_Hz": f, "re": H.real, "im": H.imag,
                            "tension_N": np.full(f.size, 198.0)})


def free_response(path):
    fs, T = 4000.0, 0.5
    t = np.arange(int(T * fs)) / fs
    F, Z = np.array([45.3, 90.5, 135.7]), np.array([0.007, 0.017, 0.015])
    rng = np.random.default_rng(1)
    q = damped_sinusoids(t, F, Z, [1.4e-3, 7e-4, 4e-4], [0.1, 1.0, -2.0]) + 1e-5 * rng.standard_normal(t.size)
    return write_csv(path, {"time_s": t, "disp_quarter_m": q})


def commands(tmp_path):
    frf = two_mode_receptance(tmp_path / "frf.csv")
    resp = free_response(tmp_path / "resp.csv")
    return {
        "fit-longitudinal": ["fit-longitudinal", DATA / "longitudinal_modal.csv"],
        "fit-longitudinal+clamp": ["fit-longitudinal", DATA / "longitudinal_modal.csv",
                                   "--effect", "clamp-compliance"],
        "fit-ei span": ["fit-ei", DATA / "span_frequencies.csv", "--model", "span"],
        "fit-ei string+EI": ["fit-ei", DATA / "span_frequencies.csv", "--model", "string",
                             "--effect", "bending-stiffness"],
        "circle-fit": ["circle-fit", frf],
        "frequencies": ["frequencies", resp, "--tension-N", "396"],
    }


CASES = ["fit-longitudinal", "fit-longitudinal+clamp", "fit-ei span", "fit-ei string+EI",
         "circle-fit", "frequencies"]


def _table_rows(text: str) -> dict:
    """The residual tables of a summary text: name -> list of {column: cell} rows."""
    out, lines, i = {}, text.splitlines(), 0
    while i < len(lines):
        m = re.match(r"residuals '([^']+)'", lines[i])
        if not m:
            i += 1
            continue
        hdr = lines[i + 1].split()
        rows = []
        i += 2
        while i < len(lines) and lines[i].startswith("  ") and not lines[i].startswith("  ..."):
            cells = lines[i].split()
            if len(cells) != len(hdr):
                break
            rows.append(dict(zip(hdr, cells)))
            i += 1
        out[m.group(1)] = rows
    return out


def _agrees(cell: str, value) -> bool:
    if value is None:
        return cell in ("-", "nan", "")
    if isinstance(value, str):
        return cell == value or (value == "" and cell == "-")
    x = float(cell)
    return math.isclose(x, float(value), rel_tol=5e-3, abs_tol=1e-12) or \
        math.isclose(x, float(value), abs_tol=abs(x) * 5e-3 + 1e-15)


@pytest.mark.parametrize("case", CASES)
def test_fit_json_equals_show_json(tmp_path, case):
    store = tmp_path / "r.h5"
    args = commands(tmp_path)[case]
    fit = json.loads(run(*args, "--format", "json", "--store", store).stdout)
    shown = json.loads(run("show", store, "last", "--format", "json").stdout)
    prov = shown.pop("provenance")
    assert prov["input_files"] and prov["started_utc"] and shown["command"] == args[0]
    assert shown["run_id"] == fit["run_id"]
    assert fit["parameters"] or fit["groups"]
    assert shown["parameters"] == fit["parameters"]
    assert shown["residuals"] == fit["residuals"] and fit["residuals"]
    assert shown.get("tables") == fit.get("tables")
    assert shown["groups"] == fit["groups"]
    assert shown == fit                    # and every other field of the command's JSON


@pytest.mark.parametrize("case", CASES)
def test_show_table_agrees_with_fit(tmp_path, case):
    store = tmp_path / "r.h5"
    args = commands(tmp_path)[case]
    printed = run(*args, "--store", store).stdout
    fit = json.loads(run("show", store, "last", "--format", "json").stdout)
    text = run("show", store, "last").stdout
    if args[0] in ("fit-longitudinal", "fit-ei"):      # they print the summary table themselves
        assert printed in text
    tables = fit.get("tables") or {next(iter(_table_rows(text))): {"residuals": fit["residuals"]}}
    shown = _table_rows(text)
    assert set(shown) == set(tables)
    for name, t in tables.items():
        recs = t["residuals"]
        assert len(shown[name]) == len(recs) > 0
        for row, rec in zip(shown[name], recs):
            assert set(row) == set(rec), (name, row, rec)
            for col, v in rec.items():
                assert _agrees(row[col], v), (name, col, row[col], v)
    for name, p in fit["parameters"].items():
        line = next(ln for ln in text.splitlines() if ln.split()[:1] == [name])
        assert math.isclose(float(line.split()[1]), p["value"], rel_tol=1e-4)


def test_legacy_store_without_table_attributes(tmp_path):
    """A run stored before the quantity/keys/tables attributes existed still shows right (the
    run's result_json names the key columns)."""
    import h5py

    store = tmp_path / "r.h5"
    fit = json.loads(run("fit-longitudinal", DATA / "longitudinal_modal.csv", "--format", "json",
                         "--store", store).stdout)
    with h5py.File(store, "r+") as f:
        (g,) = f["runs"].values()
        del g.attrs["tables"]
        for t in g["residuals"].values():
            del t.attrs["quantity"], t.attrs["keys"]
    shown = json.loads(run("show", store, "last", "--format", "json").stdout)
    assert shown["residuals"] == fit["residuals"] and shown["tables"] == fit["tables"]
