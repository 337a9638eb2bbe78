"""``fit-ei --model drive --diagnose`` on frequencies of a drive whose span force is 4 % below
the nominal one (a hidden tension scale), made with the simulator directly (build_drive +
upper_span_frequencies at the true forces, not through the fit's solver), with noise of a
stated uncertainty: the diagnosis names the tension offset, its scale comes back, and no nested
refit ends above the baseline (the refits' start rules of beltid/api.py and span_ei.fit_ei)."""

import numpy as np
import pandas as pd
import pytest

from beltid import api
from beltid.ancf import build_drive, upper_span_frequencies
from beltid.io import load_config
from beltid.models.drive import drive_options

N_EL = 24


@pytest.mark.slow   # 13-19 s: a full drive refit per candidate
def test_drive_diagnosis_finds_a_hidden_tension_scale():
    cfg = load_config()
    opts = drive_options(cfg, N_EL)
    EI_rib, scale, ribs = 2.0e-3, 0.96, int(cfg["belt"]["ribs"])
    F = np.array([198.0, 396.0, 594.0, 792.0])
    rows = []
    rng = np.random.default_rng(7)
    sigma = 0.01                                   # Hz
    for Fk in F:
        system = build_drive(scale * Fk, EI=EI_rib * ribs, **opts)
        f = upper_span_frequencies(system, 3, method=str(cfg["simulator"]["mode_pairs"]))
        for m, fm in enumerate(f, start=1):
            rows.append({"tension_N": Fk, "mode": m, "frequency_Hz": fm + sigma * rng.standard_normal(),
                         "uncertainty_Hz": sigma})
    table = pd.DataFrame(rows)
    r = api.fit_ei(table, model="drive", elements=N_EL, diagnose=True)
    d = r.extra["diagnosis"]
    assert d["verdict"] == "missing-effect", d["summary"]
    assert d["add"][0]["effect"] == "tension-offset"
    assert d["best"] == "tension-offset"
    best = next(c for c in d["candidates"] if c.get("explains"))
    assert best["effects"] == ["tension-offset"]
    # equal uncertainties: chi^2 is proportional to the squared RMS. Not above the baseline to
    # the solves' round-off: the baseline sees the EI lattice's interpolant, the nested refits
    # exact solves, whose frequencies carry ~5e-9 relative round-off, i.e. ~3e-7 of this RMS
    # (residuals ~1.7 Hz on ~100 Hz); a refit stuck in a local minimum is ~1e-3 above or more
    for row in d["candidates"]:
        if "error" not in row:
            assert row["rms_residual"] <= r.rms_residual * (1 + 1e-6), row
    sc = best["parameters"]["tension-offset.scale"]
    assert sc["value"] == pytest.approx(scale, abs=3 * sc["std"] + 1e-4)
    assert best["rms_residual"] < 2 * sigma
