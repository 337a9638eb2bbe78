"""Screening of the drive diagnosis on the reduced drive (beltid/models/drive_reduced.py,
beltid/identify/span_ei.py DriveScreen, diagnose.rank_effects(screen=...)).

* The reduced drive against exact drive solves (build_drive + upper_span_frequencies, the
  simulator's own path, not the reduction's): exact at the point it was built at, and within the
  documented errors for EI, tension and point-mass changes.
* The diagnosis with screening on a table made by the simulator directly (a 4 g point mass at
  0.11 m hidden, 24 elements, stated noise): names the mass with its position free, recovers it,
  refits it exactly; every candidate it screened out, refitted exactly here, indeed misses the
  noise, and its exact optimum is no better than the screened row says by more than the
  allowance the rule makes (no false dismissal).
"""

import numpy as np
import pandas as pd
import pytest

from beltid import api
from beltid.ancf import build_drive, upper_span_frequencies
from beltid.identify.diagnose import consistency, noise_model
from beltid.identify.span_ei import fit_ei
from beltid.io import load_config, read_frequencies
from beltid.models.drive import DriveFrequencySolver, drive_options
from beltid.models.drive_reduced import ReducedDrive, ReducedDriveSolver, reduce_task

N_EL = 24
CFG = load_config()


def exact(F, EI, masses=()):
    opts = drive_options(CFG, N_EL)
    s = build_drive(F, EI=EI, point_masses=[(x, m) for m, x in masses], **opts)
    return upper_span_frequencies(s, 3, method="dominant" if masses else "weighted")


@pytest.fixture(scope="module")
def reduced():
    opts = drive_options(CFG, N_EL)
    Fs = [198.0, 693.0]
    parts = [reduce_task((F, 0.01, (), opts, None)) for F in Fs]
    return ReducedDriveSolver(ReducedDrive(parts), "weighted"), Fs


@pytest.mark.parametrize("EI, dF, masses, tol", [
    (0.01, 0.0, (), 1e-12),                        # the build point: the exact modes themselves
    (0.013, 0.0, (), 1e-3),                        # EI x 1.3
    (0.01, -8.0, (), 2e-4),                        # span force -8 N
    (0.01, 0.0, ((0.003, 0.07),), 1.5e-3),         # a 3 g point mass (6 % of the span's mass)
    (0.012, 5.0, ((0.002, 0.3),), 2e-3),           # all at once
])
def test_reduced_drive_against_exact_solves(reduced, EI, dF, masses, tol):
    sv, Fs = reduced
    F = np.repeat(Fs, 3)
    mode = np.tile([1, 2, 3], len(Fs))
    sv.for_points(F)
    got = sv(F + dF, mode, EI, masses)
    ref = np.concatenate([exact(Fk + dF, EI, masses) for Fk in Fs])
    rel = np.abs(got / ref - 1)
    assert np.all(rel < tol), rel
    if masses:
        # the mass's own effect is large against the tolerance: the test is not trivially met
        base = np.concatenate([exact(Fk + dF, EI) for Fk in Fs])
        assert np.max(np.abs(ref / base - 1)) > 10 * tol


def hidden_mass_table(mass=0.004, x=0.11, sigma_rel=5e-4, seed=3):
    rng = np.random.default_rng(seed)
    EI = CFG["belt"]["EI_Nm2_per_rib"] * CFG["belt"]["ribs"]
    rows = []
    for F in (198.0, 297.0, 396.0, 495.0, 594.0, 693.0):
        for m, f in enumerate(exact(F, EI, ((mass, x),)), start=1):
            u = sigma_rel * f
            rows.append({"tension_N": F, "mode": m, "frequency_Hz": f + u * rng.standard_normal(),
                         "uncertainty_Hz": u})
    return pd.DataFrame(rows)


@pytest.mark.slow    # ~1 min: the diagnosis and an exact refit of every screened-out candidate
def test_screened_diagnosis_finds_the_mass_and_dismisses_only_what_cannot_pass():
    df = hidden_mass_table()
    r = api.fit_ei(df, model="drive", elements=N_EL, diagnose=True)
    d = r.extra["diagnosis"]
    assert d["verdict"] == "missing-effect", d["summary"]
    best = next(c for c in d["candidates"] if c.get("explains"))
    assert best["effects"] == ["added-mass"] and "position_m" in best["form"]
    assert best["screening"]["exact_refit"] is True and not best.get("screened")
    m, x = best["parameters"]["added-mass.mass_kg"], best["parameters"]["added-mass.position_m"]
    # the drive is nearly mirror-symmetric about mid-span (equal pulleys): a mass at x and at
    # L - x give frequencies that differ by little more than the noise here, and either is found
    L = CFG["rig"]["center_distance_m"]
    assert abs(m["value"] - 0.004) < 3 * m["std"]
    assert min(abs(x["value"] - 0.11), abs(x["value"] - (L - 0.11))) < 3 * x["std"], x
    sc = d["search"]["screening"]
    assert sc["exact_refits"] < sc["reduced_fits"]          # the screening saved refits
    assert "screened out" in d["summary"] or "screening" in d["summary"]
    # every dismissed candidate, refitted exactly here, misses the noise too
    table = read_frequencies(df)
    solver = DriveFrequencySolver(CFG, elements=N_EL)
    noise = noise_model(r)
    try:
        dismissed = [c for c in d["candidates"] if c.get("screened")]
        assert dismissed
        for c in dismissed:
            eff = {n: (dict(c["fixed"]) if len(c["effects"]) == 1 else dict(c["fixed"][n]))
                   for n in c["effects"]}
            ex = fit_ei(table, "drive", CFG, eff, drive_solver=solver)
            assert consistency(ex, noise)["consistent"] is False, c["effect"]
            # the screened row (exact model at the reduced optimum) is an upper bound of the exact
            # optimum's chi^2, and not far above it (the reduced fit found the right valley)
            chi2_row = c["screening"]["exact_chi2"]
            chi2_ex = consistency(ex, noise)["chi2"]
            assert chi2_ex <= chi2_row * (1 + 1e-3) + 1.0
    finally:
        solver.close()


def test_point_mass_reference_table_is_the_one_its_exudyn_script_wrote():
    """data/drive-point-mass/: the table is the one make.py wrote (sha256 in provenance.json),
    made by Exudyn through the harness, which imports nothing of beltid."""
    import hashlib
    import json
    from pathlib import Path

    ref = Path(__file__).resolve().parents[2] / "data" / "drive-point-mass"
    prov = json.loads((ref / "provenance.json").read_text())
    assert hashlib.sha256((ref / "span_frequencies.csv").read_bytes()).hexdigest() == prov["csv_sha256"]
    assert prov["code"].startswith("Exudyn") and prov["hidden"]["mass_kg"] == 0.003
    body = (ref / "make.py").read_text().split('"""', 2)[2]
    assert "import beltid" not in body and "from beltid" not in body
    tb = read_frequencies(ref / "span_frequencies.csv")
    assert len(tb) == 18 and np.all(tb.uncertainty_Hz > 0)
