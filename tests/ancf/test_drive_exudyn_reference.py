"""The drive model's upper-span frequencies beyond the string limit against an independent ANCF
code: Exudyn 1.13.6 (its ObjectANCFCable2D belt, ObjectContactFrictionCircleCable2D penalty
contact with sticking friction, its own mesh, statics and eigen-solution), stored in
data/reference/exudyn-drive/ with the script that made it (make.py: it imports no beltid code)
and its provenance.

At the rig's EI the bending and the wrap lift mode 1 by 7 % over the string f_i = i/(2 C)
sqrt(F/rho) at 198 N, at 3 x EI by 20 % (mode 3: 12-33 %), so these points test the bending and
contact physics, not the string. Tolerance per point: 0.1 % plus the reference's own
discretisation estimate (its 128- against 160-element values, up to 0.094 %); measured: beltid's
96-element drive lies within 0.066 % of every one of the 18 points (192 elements: 0.061 %).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from beltid.io import load_config
from beltid.models.drive import DriveFrequencySolver

REF = Path(__file__).resolve().parents[2] / "data" / "reference" / "exudyn-drive"


def _reference():
    import csv

    with open(REF / "frequencies.csv") as fh:
        rows = list(csv.DictReader(ln for ln in fh if not ln.startswith("#")))
    return rows


def test_reference_provenance_matches_the_stored_table():
    """The table is the one make.py wrote (its sha256 in provenance.json), made by Exudyn."""
    import hashlib

    prov = json.loads((REF / "provenance.json").read_text())
    assert hashlib.sha256((REF / "frequencies.csv").read_bytes()).hexdigest() == prov["csv_sha256"]
    assert prov["code"].startswith("Exudyn") and prov["elements"] == 160
    assert "beltid" not in (REF / "make.py").read_text().split('"""', 2)[2].replace(
        "no beltid import", "")
    harness = (REF.parents[2] / "benchmarks" / "exudyn_models.py").read_text()
    assert "import beltid" not in harness and "from beltid" not in harness


@pytest.fixture(scope="module")
def compared():
    rows = _reference()
    cfg = load_config(None, ['simulator.pulleys="fixed"'])   # Exudyn holds the pulley angles
    s = DriveFrequencySolver(cfg, elements=96, lattice=0)
    out = {}
    try:
        for EI in sorted({float(r["EI_Nm2"]) for r in rows}):
            sel = [r for r in rows if float(r["EI_Nm2"]) == EI]
            F = np.array([float(r["tension_N"]) for r in sel])
            m = np.array([int(r["mode"]) for r in sel])
            ref = np.array([float(r["frequency_Hz"]) for r in sel])
            disc = np.array([float(r["discretisation_rel"]) for r in sel])
            out[EI] = (F, m, ref, disc, np.asarray(s(F, m, EI)))
    finally:
        s.close()
    return out


def test_drive_frequencies_match_exudyn_beyond_the_string_limit(compared):
    rho, C = 0.096, 0.515
    for EI, (F, m, ref, disc, got) in compared.items():
        string = m / (2 * C) * np.sqrt(F / rho)
        assert np.all(ref / string - 1 > 0.003), "reference points must be off the string limit"
        rel = got / ref - 1
        assert np.all(np.abs(rel) < 1e-3 + disc), (EI, rel)


def test_drive_EI_effect_matches_exudyn(compared):
    """Tripling EI lifts the symmetric modes 1 and 3 by 3.3-18.6 % in Exudyn; beltid's lift
    agrees within 5 % of it at every tension (measured: within 1 %)."""
    (e1, (F, m, r1, _, g1)), (e3, (_, _, r3, _, g3)) = sorted(compared.items())
    assert e3 == pytest.approx(3 * e1)
    odd = m % 2 == 1
    lift_ref, lift = r3[odd] / r1[odd] - 1, g3[odd] / g1[odd] - 1
    assert np.all(lift_ref > 0.03)
    assert np.all(np.abs(lift / lift_ref - 1) < 0.05), (lift, lift_ref)
