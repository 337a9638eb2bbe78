#!/usr/bin/env python
"""Reference upper-span frequencies of the two-pulley belt drive from Exudyn (another ANCF code),
beyond the string limit, for tests/ancf/test_drive_exudyn_reference.py.

    pip install exudyn          # 1.13.6 made the stored table
    python data/reference/exudyn-drive/make.py            # writes frequencies.csv, provenance.json

It builds the drive with ``benchmarks/exudyn_models.py`` (Exudyn's ObjectANCFCable2D elements,
ObjectContactFrictionCircleCable2D penalty contact with Coulomb friction, its own graded mesh,
its own static solver and eigen-solution) and imports nothing of beltid: the numbers share no code
with the simulator they check. For every (pulleys, EI, tension) it solves the statics (belt length
matched to the centre distance), linearises with the belt sticking on the pulleys and takes the
pair-centre ("weighted") upper-span frequencies of modes 1-3 at N_REF elements and at N_CHECK
elements; their difference is the reference's own discretisation estimate (column
``discretisation_rel``).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import exudyn_models as em  # noqa: E402  (the Exudyn harness; no beltid import)

N_REF, N_CHECK = 160, 128
TENSIONS = (198.0, 396.0, 693.0)
#: (pulleys, EI factor on the rig's 5 x 9.6e-3 N m^2): the rig's EI and three times it (bending
#: then lifts mode 3 by ~10 % over the string). Pulleys held: Exudyn's static solve fails with
#: rotating pulleys (the belt and pulleys can turn together, a singular tangent)
CASES = (("fixed", 1.0), ("fixed", 3.0))


def main() -> int:
    import exudyn

    rows = []
    t0 = time.perf_counter()
    for pulleys, k in CASES:
        EI = k * em.RIG["EI"]
        for F in TENSIONS:
            got = {}
            for n in (N_CHECK, N_REF):
                r = em.drive_frequencies(F, n_elements=n, friction="stick", method="weighted",
                                         EI=EI, pulleys=pulleys)
                got[n] = (r["span_hz"], r["static"])
            for mode in (1, 2, 3):
                f_ref, f_chk = got[N_REF][0][mode - 1], got[N_CHECK][0][mode - 1]
                rows.append({"pulleys": pulleys, "EI_Nm2": EI, "tension_N": F, "mode": mode,
                             "frequency_Hz": f_ref, "discretisation_rel": abs(f_chk / f_ref - 1),
                             "center_distance_m": got[N_REF][1]["center_distance_m"]})
            print(f"{pulleys:5s} EI {EI:.4g} F {F:5.0f} N: "
                  + "  ".join(f"{f:9.4f}" for f in got[N_REF][0])
                  + f"   ({N_CHECK} el: " + "  ".join(f"{f:9.4f}" for f in got[N_CHECK][0]) + ")",
                  flush=True)
    cols = ["pulleys", "EI_Nm2", "tension_N", "mode", "frequency_Hz", "discretisation_rel",
            "center_distance_m"]
    lines = ["# upper-span frequencies of the two-pulley drive from Exudyn; made by make.py "
             "(see provenance.json)", ",".join(cols)]
    for r in rows:
        lines.append(",".join(f"{r[c]:.10g}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    text = "\n".join(lines) + "\n"
    (HERE / "frequencies.csv").write_text(text)
    harness = (ROOT / "benchmarks" / "exudyn_models.py").read_bytes()
    prov = {
        "made_by": "data/reference/exudyn-drive/make.py",
        "code": f"Exudyn {exudyn.__version__} (ObjectANCFCable2D, "
                "ObjectContactFrictionCircleCable2D), via benchmarks/exudyn_models.py",
        "harness_sha256": hashlib.sha256(harness).hexdigest(),
        "python": platform.python_version(),
        "elements": N_REF, "check_elements": N_CHECK,
        "rig": {k: v for k, v in em.RIG.items()},
        "friction": "stick (Coulomb mu = 1.2, friction stiffness k_T = k_P, anchors at the equilibrium)",
        "contact": "penalty k_P = F / (1e-4 R^2) per unit length, 8 segments per element",
        "frequencies": "pair centre (weighted by the upper-span kinetic-energy share) of modes 1-3",
        "csv_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
    (HERE / "provenance.json").write_text(json.dumps(prov, indent=1) + "\n")
    print(f"wrote {HERE / 'frequencies.csv'} ({len(rows)} rows) in {prov['wall_time_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
