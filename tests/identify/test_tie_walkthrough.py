"""The README's tie walkthrough, exactly as written there: every command of the block between the
walkthrough markers runs (in a temporary folder holding a copy of data/tie and of the generator it
uses), the first diagnosis is an honest tie, the plan asks for the tension the README names, and
with that measurement (made by data/tie/make.py, the exact frequency equation) the tie is
resolved for the truth and the hidden spring comes back within its uncertainty."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import readme_walkthrough

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_readme_tie_walkthrough_resolves_the_tie_with_the_planned_measurement(tmp_path):
    for d in ("tie", "hidden-effect"):
        shutil.copytree(ROOT / "data" / d, tmp_path / "data" / d)
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ["PATH"])
    lines = readme_walkthrough("tie")
    setup = [ln for ln in lines if ln.startswith("F=")]
    outs = {}
    for ln in lines:
        if ln.startswith("F="):
            continue
        cmd = ln.replace("python ", f"{sys.executable} ", 1) if ln.startswith("python ") else ln
        r = subprocess.run(["bash", "-c", "\n".join(setup + [cmd])], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"{ln}\n{r.stderr}"
        outs[ln] = r
    diag = next(r for ln, r in outs.items() if ln.startswith("beltid diagnose"))
    assert "these data cannot tell end-restraint from tension-offset" in diag.stdout
    plan = next(r for ln, r in outs.items() if ln.startswith("beltid plan"))
    first = next(ln for ln in plan.stdout.splitlines() if ln.strip().startswith("1. measure"))
    tension = float(re.search(r"at ([\d.]+) N", first).group(1))
    made = next(ln for ln in lines if "make.py --tension" in ln)
    assert float(re.search(r"--tension ([\d.]+)", made).group(1)) == pytest.approx(tension, rel=1e-3)
    fits = [r for ln, r in outs.items() if ln.startswith("beltid fit-ei tie-more.csv")]
    assert "missing effect: 'end-restraint'" in fits[0].stderr
    assert "ambiguous" not in fits[0].stderr
    assert "diagnosis: adequate" in fits[1].stdout

    from beltid.store import list_runs

    runs = list_runs(tmp_path / "tie.h5")
    p = runs[-1]["parameters"]
    for name, truth in (("end-restraint.k_theta_Nm_per_rad", 0.6), ("EI", 9.6e-3)):
        assert abs(p[name]["value"] - truth) < 3 * p[name]["std"], (name, p[name])
    # the plan, as JSON, is the diagnosis' next_measurement
    r = subprocess.run(["beltid", "plan", "tie.h5", runs[0]["run_id"], "--format", "json"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    assert got["ambiguous"] == ["end-restraint", "tension-offset"]
    assert got["next_measurement"]["suggestions"][0]["tension_N"] == pytest.approx(tension, rel=1e-3)
