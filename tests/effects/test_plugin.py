"""examples/effect-plugin from a fresh install: pip installs it (no network, no dependencies)
into a temporary folder; beltid in a subprocess with that folder on PYTHONPATH finds it through
the entry-point group beltid.effects. On data made with that effect (closed-form equation (11)
with the span length L + 2 c F, written out here) the built-in catalogue says 'unexplained';
with the plugin, --diagnose ranks it first and the residuals fall to the noise."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
BELTID = [sys.executable, "-c", "from beltid.cli.main import cli; cli()"]


def _table(path, c=2.5e-6, seed=3):
    rng = np.random.default_rng(seed)
    L, rho, EI = 0.515, 0.096, 5 * 9.6e-3
    F = np.repeat([198.0, 297, 396, 495, 594, 693], 3)
    i = np.tile([1, 2, 3], 6)
    Le = L + 2 * c * F
    f = np.sqrt(EI / rho * (np.pi * i**2 / (2 * Le**2)) ** 2 + F / rho * (i / (2 * Le)) ** 2)
    s = 2e-4 * f
    rows = ["tension_N,mode,frequency_Hz,uncertainty_Hz"]
    rows += [f"{a:g},{b},{v:.5f},{u:.5f}" for a, b, v, u in zip(F, i, f + s * rng.standard_normal(f.size), s)]
    path.write_text("\n".join(rows) + "\n")
    return s


def _run(args, env_extra=None):
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    env.update(env_extra or {})
    return subprocess.run(BELTID + args, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)


@pytest.mark.slow
def test_plugin_installs_registers_and_explains_its_data(tmp_path):
    target = tmp_path / "site"
    pip = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
                          "--no-index", "--quiet", "--target", str(target),
                          str(ROOT / "examples/effect-plugin")], capture_output=True, text=True)
    assert pip.returncode == 0, pip.stderr
    assert list(target.glob("beltid_support_compliance-*.dist-info/entry_points.txt"))
    with_plugin = {"PYTHONPATH": str(target)}

    r = _run(["effects", "--format", "json"], with_plugin)
    assert r.returncode == 0, r.stderr
    eff = {e["name"]: e for e in json.loads(r.stdout)["effects"]}
    assert eff["support-compliance"]["source"].startswith("plugin beltid-support-compliance")
    assert eff["support-compliance"]["hooks"] == ["effective_length"]

    data = tmp_path / "f.csv"
    sigma = _table(data)
    r = _run(["fit-ei", str(data), "--model", "span", "--diagnose", "--format", "json"])
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)["diagnosis"]
    assert d["verdict"] == "unexplained"
    assert "support-compliance" not in [c["effect"] for c in d["candidates"]]
    assert d["partial_improvements"] and not any(c["explains"] for c in d["candidates"])

    r = _run(["fit-ei", str(data), "--model", "span", "--diagnose", "--format", "json"], with_plugin)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)["diagnosis"]
    assert d["verdict"] == "missing-effect" and d["best"] == "support-compliance"
    top = d["candidates"][0]
    assert top["effect"] == "support-compliance" and top["consistent_with_noise"]
    assert top["rms_residual"] < 1.5 * np.sqrt(np.mean(sigma**2))

    r = _run(["fit-ei", str(data), "--model", "span", "--effect", "support-compliance",
              "--format", "json"], with_plugin)
    assert r.returncode == 0, r.stderr
    p = json.loads(r.stdout)["parameters"]["support-compliance.compliance_m_per_N"]
    assert abs(p["value"] - 2.5e-6) < 3 * p["std"]
