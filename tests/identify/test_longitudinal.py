"""EA and cA by equation (10): the published table, synthetic decays with known EA/cA, the joint
least-squares optimum and the clamp-compliance effect."""

import numpy as np
import pytest
from scipy import optimize

from beltid.signal.decay import fit_decay
from beltid.identify.longitudinal import SpecimenObs, fit_longitudinal
from beltid.io import read_modal
from tests.conftest import CA_TRUE, DATA, EA_TRUE, MASS_KG, RIBS, modal_of, synth_decay


def _from_table():
    mt = read_modal(DATA / "longitudinal_modal.csv")
    return mt, [SpecimenObs(f"L{L}", L, m, 2 * np.pi * f, z)
                for L, m, f, z in zip(mt.length_m, mt.mass_kg, mt.frequency_Hz, mt.damping_ratio)]


def test_published_table_reproduces_equation_10_per_specimen():
    mt, specs = _from_table()
    r = fit_longitudinal(specs, RIBS)
    for g, L, f, z in zip(r.groups, mt.length_m, mt.frequency_Hz, mt.damping_ratio):
        w = 2 * np.pi * f
        # independent hand evaluation of (10), per rib
        assert g["parameters"]["EA"].value == pytest.approx(w**2 * 66.4 * L / 5, rel=1e-12)
        assert g["parameters"]["cA"].value == pytest.approx(2 * z * 66.4 * L * w / 5, rel=1e-12)
        assert g["parameters"]["EA"].whole_belt == pytest.approx(w**2 * 66.4 * L, rel=1e-12)
    # the published averages: EA ~ 3e4 N/rib, cA ~ 4.1 N s/rib
    assert r.parameters["EA"].value == pytest.approx(3.0e4, rel=0.03)
    assert r.parameters["cA"].value == pytest.approx(4.1, rel=0.05)
    assert np.isfinite(r.parameters["EA"].std) and r.parameters["EA"].std > 0


def test_joint_fit_is_least_squares_optimum():
    """Zero gradient of the frequency residual w.r.t. EA: independent 1-D minimisation agrees."""
    mt, specs = _from_table()
    r = fit_longitudinal(specs, RIBS)
    L, m, f = mt.length_m, mt.mass_kg, mt.frequency_Hz

    def ssq(EA):
        return np.sum((f - np.sqrt(EA / (m * L)) / (2 * np.pi)) ** 2)

    best = optimize.minimize_scalar(ssq, bounds=(1e5, 2e5), method="bounded",
                                    options={"xatol": 1e-6}).x
    assert r.parameters["EA"].whole_belt == pytest.approx(best, rel=1e-7)


def test_synthetic_decays_recover_EA_cA():
    specs = []
    for i, L in enumerate((0.2, 0.3, 0.39)):
        w0, z = modal_of(EA_TRUE, CA_TRUE, MASS_KG, L)
        t, y = synth_decay(w0, z, noise=5e-5, seed=10 + i)
        d = fit_decay(t, y)
        specs.append(SpecimenObs(f"L{L}", L, MASS_KG, d.omega0, d.delta, d.omega0_std, d.delta_std,
                                 d.cov_omega0_delta, d))
    r = fit_longitudinal(specs, RIBS)
    EA, cA = r.parameters["EA"], r.parameters["cA"]
    assert abs(EA.whole_belt - EA_TRUE) < 4 * EA.whole_belt_std
    assert abs(cA.whole_belt - CA_TRUE) < 4 * cA.whole_belt_std
    assert EA.value == pytest.approx(30400, rel=2e-3)
    assert cA.value == pytest.approx(4.1, rel=0.03)
    for g in r.groups:
        assert np.isfinite(g["parameters"]["EA"].std)


def test_clamp_compliance_recovers_dL_and_removes_length_trend():
    dL = 0.02
    specs = []
    for L in (0.2, 0.3, 0.39, 0.5):
        w0, z = modal_of(EA_TRUE, CA_TRUE, MASS_KG, L + dL)
        specs.append(SpecimenObs(f"L{L}", L, MASS_KG, w0, z, 1e-4 * w0, 1e-3 * z))
    base = fit_longitudinal(specs, RIBS)
    assert any("clamp-compliance" in w for w in base.warnings)
    with_cc = fit_longitudinal(specs, RIBS, {"clamp-compliance": {}})
    assert with_cc.parameters["clamp-compliance.dL_m"].value == pytest.approx(dL, rel=1e-6)
    assert with_cc.parameters["EA"].whole_belt == pytest.approx(EA_TRUE, rel=1e-6)
    assert with_cc.rms_residual < 1e-3 * base.rms_residual
