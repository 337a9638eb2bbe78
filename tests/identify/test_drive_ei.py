"""EI by the two-pulley ANCF drive model: synthetic recovery, convergence with element count,
parallel runs identical to serial ones."""

import numpy as np
import pytest

from beltid.identify.span_ei import fit_ei
from beltid.io import FrequencyTable, load_config, read_frequencies
from beltid.models.drive import DriveFrequencySolver
from tests.conftest import DATA

CFG = load_config()


def _subset(tb, tensions):
    sel = np.isin(tb.tension_N, tensions)
    return FrequencyTable(tb.tension_N[sel], tb.mode[sel], tb.frequency_Hz[sel])


def test_recovers_EI_from_drive_generated_table():
    EI_rib = 5.0e-3
    F = np.repeat([198.0, 495.0], 3)
    mode = np.tile([1, 2, 3], 2)
    s = DriveFrequencySolver(CFG)
    f = s(F, mode, EI_rib * 5)
    r = fit_ei(FrequencyTable(F, mode, f), "drive", CFG, {}, drive_solver=s)
    assert r.parameters["EI"].value == pytest.approx(EI_rib, rel=1e-4)
    assert r.rms_residual < 1e-3


@pytest.mark.slow
def test_drive_fit_converges_with_element_count():
    """EI fitted to the published table (3 tensions) with 64, 96 and 128 elements: successive
    changes shrink, and 96 -> 128 moves EI by less than 1 % of its own 1-sigma."""
    tb = _subset(read_frequencies(DATA / "span_frequencies.csv"), [198.0, 396.0, 693.0])
    EI = []
    for n in (64, 96, 128):
        s = DriveFrequencySolver(CFG, elements=n)
        r = fit_ei(tb, "drive", CFG, {}, drive_solver=s)
        EI.append((r.parameters["EI"].value, r.parameters["EI"].std))
    d1, d2 = abs(EI[1][0] - EI[0][0]), abs(EI[2][0] - EI[1][0])
    assert d2 < d1
    assert d2 < 0.01 * EI[2][1]


def test_parallel_equals_serial():
    F = np.repeat([198.0, 693.0], 3)
    mode = np.tile([1, 2, 3], 2)
    a = DriveFrequencySolver(CFG, jobs=1)(F, mode, 0.03)
    s2 = DriveFrequencySolver(CFG, jobs=2)
    try:
        b = s2(F, mode, 0.03)
    finally:
        s2.close()
    np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_time_route_agrees_with_linearised_route():
    """The reference route (release, integrate 0.3 s, extract) against the linearised modes of the
    32-element drive at 198 N. Mode 2 agrees to 0.2 %. Modes 1 and 3 come as top/bottom pairs
    split by the longitudinal coupling of the loop (beltid/ancf/NOTES.md); a 0.3 s record does
    not resolve a pair, so the time route's frequency must lie between the two members (to
    0.5 %, the mirror estimate of the second member being approximate): the members are the dominant one and, with the pair's near 50/50 energy shares, the
    mirror of it about the share-weighted centre."""
    from beltid.io import load_config
    from beltid.models.drive_time import free_response_frequencies

    EI, F = 0.02, [198.0] * 3
    cfg = load_config(None, ["simulator.elements=32"])
    dom = DriveFrequencySolver(load_config(None, ['simulator.mode_pairs="dominant"',
                                                  "simulator.elements=32"]))(F, [1, 2, 3], EI)
    ctr = DriveFrequencySolver(cfg)(F, [1, 2, 3], EI)
    f_time = free_response_frequencies(cfg, 198.0, EI, (), 3)
    lo, hi = np.minimum(dom, 2 * ctr - dom), np.maximum(dom, 2 * ctr - dom)
    assert np.all(f_time >= lo * (1 - 5e-3)) and np.all(f_time <= hi * (1 + 5e-3)), (f_time, lo, hi)
    assert f_time[1] == pytest.approx(dom[1], rel=2e-3)
