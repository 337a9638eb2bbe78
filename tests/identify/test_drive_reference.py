"""The drive model the fits call gets the belt the config describes (fast, 16 elements): whole-belt
EA, cA and rho from the per-rib config values written out here, and its upper-span frequencies at
a tiny EI near the string limit f_i = i/(2 C) sqrt(F/rho) (a rho 5 % off moves them by 2.4 %)."""

import numpy as np
import pytest

from beltid.io import load_config
from beltid.models.drive import DriveFrequencySolver

CFG = load_config()


def test_drive_options_carry_the_configured_whole_belt_material():
    s = DriveFrequencySolver(CFG, elements=16)
    ribs = CFG["belt"]["ribs"]
    assert s.options["n_elements"] == 16
    assert s.options["EA"] == pytest.approx(CFG["belt"]["EA_N_per_rib"] * ribs, rel=1e-12)
    assert s.options["cA"] == pytest.approx(CFG["belt"]["cA_Ns_per_rib"] * ribs, rel=1e-12)
    assert s.options["rho"] == pytest.approx(CFG["belt"]["mass_per_length_kg_m"], rel=1e-12)


@pytest.mark.parametrize("F", [198.0, 693.0])
def test_drive_upper_span_near_string_limit(F):
    """EI = 1e-4 N m^2 (whole belt): bending adds < 0.01 %; the 16-element drive is 1.5-2.3 %
    below the string (measured: mesh and the coupling with pulleys and slider)."""
    C, rho = CFG["rig"]["center_distance_m"], CFG["belt"]["mass_per_length_kg_m"]
    s = DriveFrequencySolver(CFG, elements=16, lattice=0)
    f = s([F] * 3, [1, 2, 3], 1e-4)
    string = np.arange(1, 4) / (2 * C) * np.sqrt(F / rho)
    rel = f / string - 1
    assert np.all(rel > -0.03) and np.all(rel < 0.005), rel
