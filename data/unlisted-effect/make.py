"""Make the worked example of effects that are not in beltid's catalogue: span natural
frequencies of a 5PK1200 span from this file's own exact formula, with measurement noise
(``python data/unlisted-effect/make.py`` rewrites the CSVs; seeded, reproducible).

This generator does not import beltid. The span is a tensioned, pinned Euler-Bernoulli beam on an
elastic foundation, whose natural frequencies are exact in closed form (the modes are
sin(k pi x/L) whatever the coefficients):

    omega_k^2 = [EI (k pi/L)^4 + F (k pi/L)^2 + k_f] / rho,        f_k = omega_k/(2 pi)

with the span force F = TENSION_SCALE x the written tension and a bending stiffness that may grow
with tension, EI(F) = EI0 (1 + F/F0).

Files (one effect each, modes 1-4 at six tensions: 24 points):

* ``span_frequencies.csv``: a distributed elastic support under the span, k_f = K_F N/m^2 (the
  worked example of the README);
* ``span_frequencies_ei_of_f.csv``: EI(F) = EI0 (1 + F/F0), F0 = F0_N (EI +33 % from 198 N to
  693 N).

Noise: Gaussian, 1-sigma SIGMA_REL of each frequency, written in the ``uncertainty_Hz`` column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

# ---- the rig (as in configs/5pk1200.toml) and the truth ----------------------------------------
L_SPAN = 0.515          # m
RHO = 0.096             # kg/m, whole belt
RIBS = 5
EI_PER_RIB = 9.6e-3     # N m^2/rib (truth)
K_F = 80.0              # N/m^2: the elastic foundation of span_frequencies.csv (truth, hidden)
F0_N = 1300.0           # N: EI(F) = EI0 (1 + F/F0) of span_frequencies_ei_of_f.csv (truth, hidden)
TENSIONS = (198.0, 297.0, 396.0, 495.0, 594.0, 693.0)
MODES = (1, 2, 3, 4)
SIGMA_REL = 2e-4        # 1-sigma of a frequency, relative (0.01 Hz at 50 Hz)
SEED = 20260522


def frequencies(tension_N, mode, *, EI_per_rib=EI_PER_RIB, k_f=0.0, F0=np.inf, scale=1.0,
                rho=RHO, L=L_SPAN, ribs=RIBS):
    """Exact natural frequencies (Hz) of the pinned tensioned beam on an elastic foundation at
    the written tensions (N) and mode numbers, broadcast."""
    F = scale * np.asarray(tension_N, dtype=float)
    EI = EI_per_rib * ribs * (1.0 + F / F0)
    q = np.asarray(mode, dtype=float) * np.pi / L
    return np.sqrt((EI * q**4 + F * q**2 + k_f) / rho) / (2 * np.pi)


def table(rng, *, tensions=TENSIONS, modes=MODES, sigma_rel=SIGMA_REL, **truth):
    """(tension_N, mode, measured frequency_Hz, uncertainty_Hz) arrays: the exact frequencies of
    ``truth`` (keywords of :func:`frequencies`) with Gaussian noise of ``sigma_rel``."""
    F = np.repeat(np.asarray(tensions, dtype=float), len(modes))
    m = np.tile(np.asarray(modes, dtype=int), len(tensions))
    f = frequencies(F, m, **truth)
    s = sigma_rel * f
    return F, m, f + s * rng.standard_normal(f.size), s


def write(path, F, m, f, s, comment):
    with open(path, "w") as fh:
        fh.write(f"# {comment} (data/unlisted-effect/make.py)\n")
        fh.write("tension_N,mode,frequency_Hz,uncertainty_Hz\n")
        for a, b, c, d in zip(F, m, f, s):
            fh.write(f"{a:g},{b},{c:.5f},{d:.5f}\n")


def main():
    rng = np.random.default_rng(SEED)
    write(HERE / "span_frequencies.csv", *table(rng, k_f=K_F),
          "Synthetic span natural frequencies, an unlisted effect hidden in them")
    write(HERE / "span_frequencies_ei_of_f.csv", *table(rng, F0=F0_N),
          "Synthetic span natural frequencies, another unlisted effect hidden in them")


if __name__ == "__main__":
    main()
