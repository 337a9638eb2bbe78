"""Make the worked tie example: span natural frequencies of a 5PK1200 span whose ends are held by
a weak rotational restraint, which a tension offset explains almost as well
(``python data/tie/make.py`` rewrites span_frequencies.csv; seeded, reproducible), and the extra
measurement a diagnosis asks for (``python data/tie/make.py --tension 99 --out more.csv`` writes
the table plus modes 1-4 at 99 N, as the rig would measure them).

The frequencies are the exact roots of the frequency equation of a pre-tensioned Euler-Bernoulli
beam with end springs, from data/hidden-effect/make.py (closed form per segment, no finite
elements): not beltid's model.

Hidden: end springs of ``K_THETA`` N m/rad. Noise: ``SIGMA_HZ`` per point, stated in the
``uncertainty_Hz`` column.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("hidden_make", HERE.parent / "hidden-effect" / "make.py")
exact = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(exact)

K_THETA = 0.6            # N m/rad, both ends (truth, hidden)
EI_PER_RIB = 9.6e-3      # N m^2/rib (truth)
RIBS = 5
TENSIONS = (198.0, 297.0, 396.0, 495.0, 594.0, 693.0)
MODES = (1, 2, 3, 4)
SIGMA_HZ = 0.03
SEED = 20261222


def rows(tensions, seed):
    """(tension_N, mode, noisy frequency_Hz, uncertainty_Hz) rows at the written tensions."""
    rng = np.random.default_rng(seed)
    out = []
    for F, m, f in exact.frequency_table(tensions, EI_PER_RIB * RIBS, K_THETA, modes=MODES):
        out.append((F, m, f + SIGMA_HZ * rng.standard_normal(), SIGMA_HZ))
    return out


def write(path, table):
    with open(path, "w") as fh:
        fh.write("# Synthetic span natural frequencies, weak end restraint hidden (data/tie/make.py)\n")
        fh.write("tension_N,mode,frequency_Hz,uncertainty_Hz\n")
        for F, m, f, s in table:
            fh.write(f"{F:g},{m},{f:.5f},{s:g}\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tension", type=float, action="append", default=[],
                    help="add modes 1-4 measured at this tension (N), repeatable")
    ap.add_argument("--out", default=str(HERE / "span_frequencies.csv"), help="CSV to write")
    a = ap.parse_args(argv)
    table = rows(TENSIONS, SEED)
    for k, F in enumerate(a.tension):
        table += rows([F], SEED + 1 + k)      # a new measurement: its own noise
    write(a.out, table)


if __name__ == "__main__":
    main()
