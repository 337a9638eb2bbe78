"""Calibration of the joint EA and cA 1-sigma of ``fit-longitudinal`` over many noise draws of
belt-weight modal data made here by equation (10) inverted (omega0 = sqrt(EA/(m L)),
delta = cA/(2 sqrt(EA m L)), tests/conftest.py: no beltid model code).

- The rig's three specimens (0.2, 0.3, 0.39 m) without stated uncertainties: each residual group
  (frequency, damping ratio) gets its sigma from its own residuals with n - 1 = 2 degrees of
  freedom, so the error bars scatter like a chi with 2 dof and +-2 sigma covers like Student's t
  with 2 dof (81.6 %). 300 draws: the std ratio's sampling sigma is 5 %, tolerance 4 of those
  (20 %); dividing by n instead of n - 1 (cA's std 18 % small) is caught exactly by
  tests/cli/test_fit_longitudinal_cli.py::test_modal_table_json.
- Eight specimens with stated uncertainties, honest and 3x too small (Birge ratio, dof 7), 200
  draws (sampling sigma of the ratio 5 %, tolerance 20 %: a missing inflation gives 0.33).
Noise is the same size within a group when not stated (what the unweighted fit assumes), and
relative to each value when stated.
"""

import numpy as np
import pytest

from beltid.identify.longitudinal import SpecimenObs, fit_longitudinal
from tests.calibration import mc
from tests.conftest import CA_TRUE, EA_TRUE, MASS_KG, RIBS, modal_of

REL_F, REL_Z = 2e-3, 3e-2


def _run(lengths, c, n_draws, seed0):
    w_true, z_true = modal_of(EA_TRUE, CA_TRUE, MASS_KG, lengths)
    sw = REL_F * (w_true if c else np.full(lengths.size, w_true.mean()))
    sz = REL_Z * (z_true if c else np.full(lengths.size, z_true.mean()))
    out = {"EA": ([], []), "cA": ([], [])}
    for s in range(n_draws):
        rng = np.random.default_rng(seed0 + s)
        w = w_true + sw * rng.standard_normal(lengths.size)
        z = z_true + sz * rng.standard_normal(lengths.size)
        specs = [SpecimenObs(f"L{L:.3f}", L, MASS_KG, wi, zi,
                             *((c * a, c * b) if c else ()))
                 for L, wi, zi, a, b in zip(lengths, w, z, sw, sz)]
        r = fit_longitudinal(specs, RIBS)
        assert r.success, r.message
        for name in out:
            p = r.parameters[name]
            out[name][0].append(p.whole_belt)
            out[name][1].append(p.std * RIBS)
    return out


@pytest.mark.slow
def test_three_specimens_without_stated_uncertainty():
    out = _run(np.array([0.2, 0.3, 0.39]), None, 300, 50_000)
    for name, truth in (("EA", EA_TRUE), ("cA", CA_TRUE)):
        mc.check(*out[name], truth, dof=2, c=0.0, label=f"{name}, 3 specimens, unstated")


@pytest.mark.slow
@pytest.mark.parametrize("c", [1.0, 1.0 / 3.0], ids=["honest", "understated-3x"])
def test_eight_specimens_with_stated_uncertainty(c):
    out = _run(np.linspace(0.15, 0.5, 8), c, 200, 60_000 if c == 1 else 70_000)
    for name, truth in (("EA", EA_TRUE), ("cA", CA_TRUE)):
        mc.check(*out[name], truth, dof=7, c=c, label=f"{name}, 8 specimens, stated x {c:.2f}")
