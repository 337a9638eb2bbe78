"""Make the worked hidden-effect example: span natural frequencies and modal damping ratios of a
5PK1200 span as a rig would measure them, from this file's own model, with hidden effects and
measurement noise (``python data/hidden-effect/make.py`` rewrites the CSVs; seeded, reproducible).

The model here is *not* beltid's: the natural frequencies are the exact roots of the frequency
equation of a pre-tensioned Euler–Bernoulli beam, EI w'''' - F w'' = rho omega^2 w, in closed form
per segment (w = a e^{-l1 u} + b e^{l1 (u - h)} + c cos l2 u + d sin l2 u), pinned at both ends,
with rotational springs k at the ends (EI w''(0) = k w'(0), EI w''(L) = -k w'(L)) and point
masses m (w, w', w'' continuous, EI [w'''] = m omega^2 w); the roots of the 4 (n + 1) x 4 (n + 1)
determinant are bracketed on a fine grid and refined by Brent's method. beltid's span models use
a finite-element discretisation instead.

Hidden in the frequencies (what the walkthrough in the README finds):

* the belt's wrap on the pulleys, as rotational end springs of ``K_THETA`` N m/rad, and
* a force transducer that reads ``1 / TENSION_SCALE`` too high: the span force is
  ``TENSION_SCALE`` times the tension written in the table.

The damping table stands alone: modal damping ratios of the plain pinned span (equation (11) at
the written tension, no hidden frequency effect) with Rayleigh damping plus a hidden
frequency-independent loss factor ``ETA``: zeta = alpha/(2 omega) + beta omega_b^2/(2 omega)
+ eta/2, beta acting on the bending stiffness only (omega_b^2 = EI/rho (i pi/L)^4; docs/model.md §4.4).
Every value has the 1-sigma a measurement would carry, in its uncertainty column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import optimize

HERE = Path(__file__).resolve().parent

# ---- the rig (as in configs/5pk1200.toml) and the truth ---------------------------------------------
L_SPAN = 0.515          # m
RHO = 0.096             # kg/m, whole belt
RIBS = 5
EI_PER_RIB = 9.6e-3     # N m^2/rib (truth)
K_THETA = 1.5           # N m/rad, end springs (truth, hidden)
TENSION_SCALE = 0.96    # span force / written tension (truth, hidden)
TENSIONS = (198.0, 297.0, 396.0, 495.0, 594.0, 693.0)
MODES = (1, 2, 3)
SIGMA_REL = 2e-4        # 1-sigma of a frequency, relative (0.01 Hz at 50 Hz)
ALPHA, BETA, ETA = 2.0, 1e-3, 0.01   # Rayleigh (1/s, s; beta on the bending stiffness) and loss factor (truth)
SIGMA_ZETA = 2e-4       # 1-sigma of a damping ratio
SEED = 20261216


def _basis(l1, l2, u, h):
    """Rows [w, w', w'', w'''] of the four basis functions at local coordinate u of a segment of
    length h: e^{-l1 u}, e^{l1 (u - h)}, cos l2 u, sin l2 u."""
    e1, e2 = np.exp(-l1 * u), np.exp(l1 * (u - h))
    c, s = np.cos(l2 * u), np.sin(l2 * u)
    return np.array([
        [e1, e2, c, s],
        [-l1 * e1, l1 * e2, -l2 * s, l2 * c],
        [l1**2 * e1, l1**2 * e2, -l2**2 * c, -l2**2 * s],
        [-l1**3 * e1, l1**3 * e2, l2**3 * s, -l2**3 * c],
    ])


def determinant(omega, F, EI, rho, L, k_theta=0.0, masses=()):
    """The frequency determinant (scaled to order one) of the pinned tensioned beam with end
    springs and point masses [(m_kg, x_m)] at angular frequency omega."""
    root = np.sqrt(F * F + 4 * EI * rho * omega * omega)
    l1 = np.sqrt((F + root) / (2 * EI))
    l2 = np.sqrt((root - F) / (2 * EI))
    xs = [0.0] + sorted(x for m, x in masses) + [L]
    ms = [m for m, x in sorted(masses, key=lambda t: t[1])]
    nseg = len(xs) - 1
    A = np.zeros((4 * nseg, 4 * nseg))
    scale = np.array([1.0, 1 / l1, 1 / l1**2, 1 / l1**3])  # make the rows of order one
    row = 0
    B0 = _basis(l1, l2, 0.0, xs[1] - xs[0]) * scale[:, None]
    A[row, 0:4] = B0[0]                                  # w(0) = 0
    A[row + 1, 0:4] = EI * B0[2] - k_theta * B0[1] / l1  # EI w'' = k w'
    row += 2
    for j in range(1, nseg):
        h_left, h_right = xs[j] - xs[j - 1], xs[j + 1] - xs[j]
        Bl = _basis(l1, l2, h_left, h_left) * scale[:, None]
        Br = _basis(l1, l2, 0.0, h_right) * scale[:, None]
        cl, cr = slice(4 * (j - 1), 4 * j), slice(4 * j, 4 * j + 4)
        for q in range(3):                                # w, w', w'' continuous
            A[row, cl], A[row, cr] = Bl[q], -Br[q]
            row += 1
        # EI (w'''+ - w'''-) = m omega^2 w
        A[row, cr] = EI * Br[3] * l1**3
        A[row, cl] = -EI * Bl[3] * l1**3 - ms[j - 1] * omega**2 * Bl[0]
        A[row] /= EI * l1**3
        row += 1
    h = xs[-1] - xs[-2]
    Bn = _basis(l1, l2, h, h) * scale[:, None]
    cl = slice(4 * (nseg - 1), 4 * nseg)
    A[row, cl] = Bn[0]                                    # w(L) = 0
    A[row + 1, cl] = EI * Bn[2] + k_theta * Bn[1] / l1    # EI w'' = -k w'
    A[row + 1] /= max(EI, k_theta / l1)
    A[1] /= max(EI, k_theta / l1)
    return np.linalg.det(A)


def frequencies(F, EI, rho, L, k_theta=0.0, masses=(), n_modes=3):
    """The first n_modes natural frequencies (Hz) of the exact model (whole-belt EI, N m^2)."""
    f_str = np.sqrt(F / rho) / (2 * L)
    fmax = 1.6 * np.sqrt((n_modes * f_str) ** 2 + EI / rho * (np.pi * n_modes**2 / (2 * L**2)) ** 2
                         * 4)
    grid = np.linspace(0.3 * f_str, fmax, 800) * 2 * np.pi
    d = np.array([determinant(w, F, EI, rho, L, k_theta, masses) for w in grid])
    out = []
    for i in range(len(grid) - 1):
        if np.sign(d[i]) != np.sign(d[i + 1]) and np.isfinite(d[i]) and np.isfinite(d[i + 1]):
            w = optimize.brentq(determinant, grid[i], grid[i + 1],
                                args=(F, EI, rho, L, k_theta, masses), xtol=1e-12, rtol=1e-14)
            out.append(w / (2 * np.pi))
            if len(out) == n_modes:
                break
    if len(out) < n_modes:
        raise RuntimeError(f"found {len(out)} of {n_modes} roots at F = {F:g} N")
    return np.array(out)


def frequency_table(F_written, EI_whole, k_theta=0.0, scale=1.0, masses=(), rho=RHO, L=L_SPAN,
                    modes=MODES):
    """(tension_N, mode, exact frequency_Hz) rows for written tensions; the span force is
    scale * written tension."""
    rows = []
    for F in F_written:
        f = frequencies(scale * F, EI_whole, rho, L, k_theta, masses, max(modes))
        rows += [(F, m, f[m - 1]) for m in modes]
    return rows


def main():
    rng = np.random.default_rng(SEED)
    rows = frequency_table(TENSIONS, EI_PER_RIB * RIBS, K_THETA, TENSION_SCALE)
    with open(HERE / "span_frequencies.csv", "w") as fh:
        fh.write("# Synthetic span natural frequencies with hidden effects (data/hidden-effect/make.py)\n")
        fh.write("tension_N,mode,frequency_Hz,uncertainty_Hz\n")
        for F, m, f in rows:
            s = SIGMA_REL * f
            fh.write(f"{F:g},{m},{f + s * rng.standard_normal():.5f},{s:.5f}\n")
    with open(HERE / "span_damping.csv", "w") as fh:
        fh.write("# Synthetic modal damping ratios, Rayleigh plus a hidden loss factor (make.py)\n")
        fh.write("tension_N,mode,damping_ratio,uncertainty\n")
        for F, m, f in rows:
            # the damping example stands alone: modes of the plain pinned span at the written
            # tension (equation (11) in closed form), Rayleigh damping and the hidden loss factor
            w = 2 * np.pi * np.sqrt(EI_PER_RIB * RIBS / RHO * (np.pi * m**2 / (2 * L_SPAN**2)) ** 2
                                    + F / RHO * (m / (2 * L_SPAN)) ** 2)
            wb2 = EI_PER_RIB * RIBS / RHO * (m * np.pi / L_SPAN) ** 4   # bending part of w^2
            z = ALPHA / (2 * w) + BETA * wb2 / (2 * w) + ETA / 2
            fh.write(f"{F:g},{m},{z + SIGMA_ZETA * rng.standard_normal():.6f},{SIGMA_ZETA:g}\n")


if __name__ == "__main__":
    main()
