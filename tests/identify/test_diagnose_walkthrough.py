"""The README's hidden-effect walkthrough, exactly as written there: every command line of the
block between the walkthrough markers runs (in a temporary folder holding a copy of
data/hidden-effect), the verdicts are the ones the README states, and the hidden values come back
within their uncertainty of the truth in data/hidden-effect/make.py."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import readme_walkthrough

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_readme_walkthrough_finds_both_hidden_effects(tmp_path):
    shutil.copytree(ROOT / "data/hidden-effect", tmp_path / "data/hidden-effect")
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"])
    lines = readme_walkthrough("hidden-effect")
    setup = [ln for ln in lines if not ln.startswith("beltid")]
    outs = []
    for ln in lines:
        if not ln.startswith("beltid"):
            continue
        r = subprocess.run(["bash", "-c", "\n".join(setup + [ln])], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"{ln}\n{r.stderr}"
        outs.append((ln, r.stdout, r.stderr))
    diags = [o for o in outs if o[0].startswith("beltid diagnose")]
    assert len(diags) == 2
    assert "diagnosis: missing-effect" in diags[0][1]
    assert "add 'tension-offset' first" in diags[0][1]
    assert "diagnosis: missing-effect" in diags[1][1]
    assert "missing effect: 'end-restraint'" in diags[1][1]
    last_fit = [o for o in outs if o[0].startswith("beltid fit-ei")][-1]
    assert "diagnosis: adequate" in last_fit[1]
    for f in ("hidden-0.png", "hidden-2.png", "hidden-history.png", "hidden-compare.png"):
        assert (tmp_path / f).stat().st_size > 10_000, f

    from beltid.store import list_runs

    runs = list_runs(tmp_path / "hidden.h5")
    assert [r["effects"] for r in runs] == [[], ["tension-offset"], ["tension-offset", "end-restraint"]]
    rms = [r["rms_residual"] for r in runs]
    assert rms[0] > rms[1] > rms[2] and rms[2] < 0.05
    p = runs[-1]["parameters"]
    for name, truth in (("EI", 9.6e-3), ("end-restraint.k_theta_Nm_per_rad", 1.5),
                        ("tension-offset.scale", 0.96)):
        assert abs(p[name]["value"] - truth) < 3 * p[name]["std"], (name, p[name])
