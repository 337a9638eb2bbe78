#!/usr/bin/env python
"""Upper-span frequencies of the two-pulley drive with a point mass on the upper span, from
Exudyn (another ANCF code), for the drive diagnosis (``fit-ei --model drive --diagnose``) and its
benchmark (``benchmarks/drive_loop.py``).

    pip install exudyn          # 1.13.6 made the stored table
    python data/drive-point-mass/make.py      # writes span_frequencies.csv, provenance.json

The drive is built by ``benchmarks/exudyn_models.py`` (Exudyn's ObjectANCFCable2D belt,
ObjectContactFrictionCircleCable2D penalty contact with sticking friction, pulleys held, its own
graded mesh, statics and eigen-solution) with a MassPoint2D tied to the belt by a stiff spring;
it imports nothing of beltid. Hidden in the table: a point mass of MASS_KG at POSITION_M along
the upper span (from its left tangent point), EI = 9.6e-3 N m^2/rib (5 ribs), at six tensions,
modes 1-3 (the member of each order with the largest upper-span share, as beltid takes it with a
point mass), with Gaussian noise of NOISE_REL relative (stated per point in ``uncertainty_Hz``;
seed SEED). Fit it with the rig Exudyn models: ``--set 'simulator.pulleys="fixed"'``.
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import exudyn_models as em  # noqa: E402  (the Exudyn harness; no beltid import)

N_REF = 160
TENSIONS = (198.0, 297.0, 396.0, 495.0, 594.0, 693.0)
MASS_KG = 0.003
POSITION_M = 0.07
NOISE_REL = 1e-3
SEED = 24


def main() -> int:
    import exudyn

    rng = np.random.default_rng(SEED)
    rows = []
    t0 = time.perf_counter()
    for F in TENSIONS:
        r = em.drive_frequencies(F, n_elements=N_REF, friction="stick", method="dominant",
                                 pulleys="fixed", point_masses=[(POSITION_M, MASS_KG)])
        print(f"F {F:5.0f} N: " + "  ".join(f"{f:9.4f}" for f in r["span_hz"]), flush=True)
        for mode, f in enumerate(r["span_hz"], start=1):
            u = NOISE_REL * f
            rows.append((F, mode, f + u * rng.standard_normal(), u, f))
    lines = ["# upper-span frequencies of the drive with a hidden point mass, from Exudyn; made by "
             "make.py (see provenance.json)", "tension_N,mode,frequency_Hz,uncertainty_Hz"]
    lines += [f"{F:g},{m},{f:.6f},{u:.6f}" for F, m, f, u, _ in rows]
    text = "\n".join(lines) + "\n"
    (HERE / "span_frequencies.csv").write_text(text)
    harness = (ROOT / "benchmarks" / "exudyn_models.py").read_bytes()
    prov = {
        "made_by": "data/drive-point-mass/make.py",
        "code": f"Exudyn {exudyn.__version__} (ObjectANCFCable2D, ObjectContactFrictionCircleCable2D, "
                "MassPoint2D on a CartesianSpringDamper tie), via benchmarks/exudyn_models.py",
        "harness_sha256": hashlib.sha256(harness).hexdigest(),
        "python": platform.python_version(),
        "elements": N_REF,
        "hidden": {"mass_kg": MASS_KG, "position_m": POSITION_M, "EI_Nm2_per_rib": 9.6e-3,
                   "ribs": 5, "pulleys": "fixed"},
        "noise": {"relative": NOISE_REL, "seed": SEED},
        "noise_free_Hz": [round(f, 6) for *_, f in rows],
        "rig": {k: v for k, v in em.RIG.items()},
        "friction": "stick (Coulomb mu = 1.2, friction stiffness k_T = k_P, anchors at the equilibrium)",
        "frequencies": "dominant member (largest upper-span kinetic-energy share) of modes 1-3",
        "csv_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
    (HERE / "provenance.json").write_text(json.dumps(prov, indent=1) + "\n")
    print(f"wrote {HERE / 'span_frequencies.csv'} ({len(rows)} rows) in {prov['wall_time_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
