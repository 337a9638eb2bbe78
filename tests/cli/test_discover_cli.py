"""`beltid discover` and `beltid effects new` on the command line: the discovery from a stored
run equals the one made within the fit, bad input is exit 2 with nothing written."""

import json
from pathlib import Path

from click.testing import CliRunner

from beltid.cli.main import cli

ROOT = Path(__file__).resolve().parents[2]
UNLISTED = ROOT / "data" / "unlisted-effect" / "span_frequencies.csv"
PAPER = ROOT / "data" / "paper-5pk1200"


def _run(args):
    """As from a shell: the fitting commands store sys.argv as the run's command line."""
    import sys

    old = sys.argv
    sys.argv = ["beltid", *[str(a) for a in args]]
    try:
        return CliRunner().invoke(cli, [str(a) for a in args])
    finally:
        sys.argv = old


def test_discover_from_the_store_equals_fit_ei_discover(tmp_path):
    store = tmp_path / "s.h5"
    r = _run(["fit-ei", UNLISTED, "--model", "span", "--discover", "--format", "json",
              "--store", store])
    assert r.exit_code == 0, r.output
    within = json.loads(r.stdout)["discovery"]
    assert "beltid: discovery: adequate" in r.stderr
    r = _run(["fit-ei", UNLISTED, "--model", "span", "--store", store])
    assert r.exit_code == 0, r.output
    r = _run(["discover", store, "--format", "json"])
    assert r.exit_code == 0, r.output
    again = json.loads(r.stdout)
    assert again["selected"][0]["name"] == within["selected"][0]["name"] == "foundation"
    assert again["selected"][0]["value"] == within["selected"][0]["value"]
    r = _run(["discover", store, "--format", "table"])
    assert r.exit_code == 0 and "discovery: adequate" in r.stdout and "selected terms" in r.stdout


def test_effects_new_writes_a_package_and_refuses_bad_input(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    store = tmp_path / "s.h5"
    assert _run(["fit-ei", UNLISTED, "--model", "span", "--discover", "--store", store]).exit_code == 0
    r = _run(["effects", "new", "my-support", "--from", store, "last"])
    assert r.exit_code == 0, r.output
    pkg = tmp_path / "my-support"
    text = (pkg / "pyproject.toml").read_text()
    assert '[project.entry-points."beltid.effects"]' in text
    assert 'my-support = "beltid_effect_my_support:EFFECT"' in text
    mod = (pkg / "beltid_effect_my_support" / "__init__.py").read_text()
    compile(mod, "module", "exec")
    assert "def foundation_matrices(parts, p, ctx):" in mod and "matrices=foundation_matrices" in mod
    assert (pkg / "tests" / "test_effect.py").is_file()
    for args, what in ((["my-support"], "exists already"),                       # folder exists
                       (["added-mass"], "already registered"),                   # a built-in name
                       (["Bad_Name"], "lower-case"),
                       (["other", "--term", "EI-mode"], "was not selected")):
        before = sorted(p.name for p in tmp_path.iterdir())
        r = _run(["effects", "new", *args, "--from", store, "last"])
        assert r.exit_code == 2 and what in r.stderr, (args, r.output)
        assert sorted(p.name for p in tmp_path.iterdir()) == before       # nothing written


def test_discover_refuses_other_runs_and_the_drive(tmp_path):
    store = tmp_path / "s.h5"
    assert _run(["fit-longitudinal", PAPER / "longitudinal_modal.csv", "--store", store]).exit_code == 0
    r = _run(["discover", store])
    assert r.exit_code == 2 and "discover runs on fit-ei runs" in r.stderr
    r = _run(["fit-ei", PAPER / "span_frequencies.csv", "--model", "drive", "--discover"])
    assert r.exit_code == 2 and "--discover is defined for --model string and span" in r.stderr


def test_nothing_found_leaves_nothing_to_write(tmp_path, monkeypatch):
    """Exact span frequencies without any effect (written to 5 decimals): discover selects
    nothing, and effects new says so (exit 2)."""
    import numpy as np

    monkeypatch.chdir(tmp_path)
    F = np.repeat([198.0, 297, 396, 495, 594, 693], 4)
    i = np.tile([1, 2, 3, 4], 6)
    L, rho, EI = 0.515, 0.096, 5 * 9.6e-3
    f = np.sqrt(EI / rho * (np.pi * i**2 / (2 * L**2)) ** 2 + F / rho * (i / (2 * L)) ** 2)
    s = 2e-4 * f
    f = f + s * np.random.default_rng(11).standard_normal(f.size)
    (tmp_path / "f.csv").write_text("tension_N,mode,frequency_Hz,uncertainty_Hz\n" + "".join(
        f"{a:g},{b},{c:.5f},{d:.5f}\n" for a, b, c, d in zip(F, i, f, s)))
    store = tmp_path / "s.h5"
    r = _run(["fit-ei", tmp_path / "f.csv", "--model", "span", "--discover", "--store", store,
              "--format", "json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["discovery"]["verdict"] == "nothing-found"
    r = _run(["effects", "new", "nothing", "--from", store, "last"])
    assert r.exit_code == 2 and "selected no term" in r.stderr
    assert not (tmp_path / "nothing").exists()
