"""Calibration of ``fit-ei --model drive`` (linear route): EI's 1-sigma over noise draws on the
drive's frequencies computed by another code -- the Exudyn reference of
data/reference/exudyn-drive/ (3 tensions x modes 1-3 at the rig's EI, pulleys held; made by its
make.py, no beltid code), which beltid's 96-element drive matches to 0.066 %.

Noise 0.2 % of each frequency, stated honestly (c = 1) or 3x too small (c = 1/3; the Birge
ratio must restore the error bars); dof = 9 - 1 = 8. The model difference between the two codes
(<= 0.066 %, a third of the noise at most) adds a little to chi^2. One solver for all draws: after
the first fit its exact solves on the EI lattice are cached, so a draw costs ~35 ms. 80 draws:
the std ratio's sampling sigma is 8.3 %, tolerance 4 of those (33 %; a 3x error bar gives 0.33); the +-2 sigma coverage
within 4 binomial sigmas.
"""

import csv
from pathlib import Path

import numpy as np
import pytest

from beltid.identify.span_ei import fit_ei
from beltid.io import load_config
from beltid.io.types import FrequencyTable
from beltid.models.drive import DriveFrequencySolver
from tests.calibration import mc

REF = Path(__file__).resolve().parents[2] / "data" / "reference" / "exudyn-drive" / "frequencies.csv"
CFG = load_config(None, ['simulator.pulleys="fixed"'])
EI_TRUE = 9.6e-3   # N m^2/rib: the reference's 0.048 N m^2 whole belt over 5 ribs


def _reference():
    with open(REF) as fh:
        rows = [r for r in csv.DictReader(ln for ln in fh if not ln.startswith("#"))
                if float(r["EI_Nm2"]) == pytest.approx(5 * EI_TRUE)]
    return (np.array([float(r["tension_N"]) for r in rows]), np.array([int(r["mode"]) for r in rows]),
            np.array([float(r["frequency_Hz"]) for r in rows]))


@pytest.fixture(scope="module")
def solver():
    s = DriveFrequencySolver(CFG, elements=96)
    yield s
    s.close()


@pytest.mark.slow
@pytest.mark.parametrize("c", [1.0, 1.0 / 3.0], ids=["honest", "understated-3x"])
def test_drive_EI_one_sigma_matches_the_scatter(solver, c):
    F, m, f0 = _reference()
    sig = 2e-3 * f0
    est, std = [], []
    for s in range(80):
        rng = np.random.default_rng(140_000 + s)
        tab = FrequencyTable(F, m, f0 + sig * rng.standard_normal(f0.size), uncertainty_Hz=c * sig)
        r = fit_ei(tab, "drive", CFG, drive_solver=solver)
        assert r.success, r.message
        est.append(r.parameters["EI"].value)
        std.append(r.parameters["EI"].std)
    mc.check(est, std, EI_TRUE, dof=8, c=c, label=f"drive EI, stated x {c:.2f}")
