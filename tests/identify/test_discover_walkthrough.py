"""The README's unlisted-effect walkthrough, exactly as written there: every command line of the
block between the walkthrough markers runs (in a temporary folder holding a copy of
data/unlisted-effect), the catalogue says 'unexplained', discover names the elastic foundation
with its value, `effects new` writes a package that installs and passes its own test, the refit
with it is 'adequate' with EI back within 2 sigma of the truth in data/unlisted-effect/make.py,
and the history shows the RMS fall.

`pip install ./PKG` is run as `pip install --no-deps --no-build-isolation --no-index --target
SITE ./PKG` (no network, and the test's venv is not changed), with SITE on PYTHONPATH for the
commands after it."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import readme_walkthrough

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_readme_walkthrough_discovers_the_foundation_and_installs_it(tmp_path):
    shutil.copytree(ROOT / "data/unlisted-effect", tmp_path / "data/unlisted-effect")
    site = tmp_path / "site"
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"],
               MPLBACKEND="Agg")
    env.pop("PYTHONPATH", None)
    lines = readme_walkthrough("unlisted-effect")
    setup = [ln for ln in lines if "=" in ln.split()[0] and not ln.startswith(("beltid", "pip", "python"))]
    outs = []
    for ln in lines:
        if ln in setup:
            continue
        cmd = ln
        if ln.startswith("pip install"):
            cmd = (f"{sys.executable} -m pip install --no-deps --no-build-isolation --no-index "
                   f"--quiet --target {site} " + ln.split("pip install", 1)[1].strip())
        elif ln.startswith("python "):
            cmd = sys.executable + ln[len("python"):]
        r = subprocess.run(["bash", "-c", "\n".join(setup + [cmd])], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"{ln}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
        outs.append((ln, r.stdout, r.stderr))
        if ln.startswith("pip install"):
            env["PYTHONPATH"] = str(site)
    by = {ln.split()[1] if ln.startswith("beltid") else ln.split()[0]: (ln, o, e) for ln, o, e in outs}
    assert "diagnosis: unexplained" in by["diagnose"][1]
    disc = by["discover"][1]
    assert "discovery: adequate" in disc and "a distributed elastic support under the span" in disc
    assert "foundation" in disc.split("selected terms")[1].split("\n")[2]

    pkg = next(p for p in tmp_path.iterdir() if (p / "pyproject.toml").is_file())
    assert 'beltid.effects' in (pkg / "pyproject.toml").read_text()
    assert list(site.glob("beltid_effect_*.dist-info/entry_points.txt"))
    assert " passed" in by["python"][1] and "failed" not in by["python"][1]
    last_fit = [o for o in outs if o[0].startswith("beltid fit-ei")][-1]
    assert "diagnosis: adequate" in last_fit[1]
    assert (tmp_path / "unlisted-history.png").stat().st_size > 10_000

    sys.path.insert(0, str(ROOT / "data/unlisted-effect"))
    try:
        import make as truth
    finally:
        sys.path.pop(0)
    from beltid.store import list_runs

    runs = list_runs(tmp_path / "unlisted.h5")
    assert [r["effects"] for r in runs] == [[], [pkg.name]]
    rms = [r["rms_residual"] for r in runs]
    assert rms[0] > 2.5 * rms[1]
    p = runs[-1]["parameters"]
    ei = p["EI"]
    assert abs(ei["value"] - truth.EI_PER_RIB) < 2 * ei["std"], ei
    assert abs(runs[0]["parameters"]["EI"]["value"] - truth.EI_PER_RIB) > 2 * ei["std"]
    kf = p[f"{pkg.name}.k_f_N_m2"]
    assert abs(kf["value"] - truth.K_F) < 2 * kf["std"], kf
