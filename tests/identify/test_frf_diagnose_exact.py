"""fit-frf --diagnose on FRFs from the exact harmonic solution of a tensioned, Rayleigh-damped beam
with a point mass at the excitation point (issue 21: with the mass between FE nodes the misfit
stood 16 % above the noise over 3486 lines and the verdict was 'unexplained').

The generator is written here and shares no code with beltid: per frequency the beam equation
E w'''' - F w'' - R w = 0 (E = EI (1 + i omega beta), R = rho (omega^2 - i omega alpha): Rayleigh
damping alpha M + beta EI K_b of docs/model.md (7)) is solved exactly on the segments between
the mass and the force, with w, w', w'' continuous and the shear jump E [w'''] = m omega^2 w(p)
+ f at the point p, pinned ends."""

import numpy as np
import pytest

from beltid.identify.diagnose import candidates_for, rank_effects
from beltid.identify.frf_fit import fit_frf
from beltid.io import load_config
from beltid.io.types import FRF

CFG = load_config()
L, RHO, EI, ALPHA, BETA = 0.515, 0.096, 5 * 9.6e-3, 2.8, 1.8e-4
X_F = 0.0258                                   # excitation and mass, from the left pin
SENSORS = {"quarter": L - 0.12875, "sixth": L - 0.08583}   # config: from the right end
MASS = 0.025


def exact_receptance(f_Hz, F, x_s, *, mass=MASS, x_m=X_F, x_f=X_F):
    """w(x_s) for a unit harmonic force at x_f (m/N), e^{+i omega t}, exact (module docstring)."""
    out = np.empty(len(f_Hz), complex)
    pts = sorted({x_m, x_f})
    edges = [0.0] + pts + [L]
    nseg = len(edges) - 1
    for q, fq in enumerate(f_Hz):
        w = 2 * np.pi * fq
        E = EI * (1 + 1j * w * BETA)
        R = RHO * (w * w - 1j * w * ALPHA)
        root = np.sqrt(F * F + 4 * E * R)
        s = [np.sqrt((F + root) / (2 * E)), np.sqrt((F - root) / (2 * E))]
        s = [si if si.real >= 0 else -si for si in s]
        sc = abs(s[0])

        def rows(u, h):
            """[w, w', w'', w'''] (scaled) of the 4 basis functions at local u of a segment h."""
            out_ = np.empty((4, 4), complex)
            for j, si in enumerate(s):
                a, b = np.exp(-si * u), np.exp(si * (u - h))
                for k in range(4):
                    out_[k, 2 * j] = (-si) ** k * a / sc**k
                    out_[k, 2 * j + 1] = si**k * b / sc**k
            return out_

        A = np.zeros((4 * nseg, 4 * nseg), complex)
        rhs = np.zeros(4 * nseg, complex)
        r = 0
        B0 = rows(0.0, edges[1] - edges[0])
        A[r, 0:4], A[r + 1, 0:4] = B0[0], B0[2]        # pinned: w = w'' = 0
        r += 2
        for j in range(1, nseg):
            hl, hr = edges[j] - edges[j - 1], edges[j + 1] - edges[j]
            Bl, Br = rows(hl, hl), rows(0.0, hr)
            cl, cr = slice(4 * (j - 1), 4 * j), slice(4 * j, 4 * j + 4)
            for k in range(3):
                A[r, cl], A[r, cr] = Bl[k], -Br[k]
                r += 1
            p = edges[j]
            # E (w'''+ - w'''-) - m omega^2 w(p) = f at p (unit force at x_f)
            A[r, cr] = E * Br[3] * sc**3
            A[r, cl] = -E * Bl[3] * sc**3 - (mass * w * w if np.isclose(p, x_m) else 0.0) * Bl[0]
            rhs[r] = 1.0 if np.isclose(p, x_f) else 0.0
            A[r] /= abs(E) * sc**3
            rhs[r] /= abs(E) * sc**3
            r += 1
        h = edges[-1] - edges[-2]
        Bn = rows(h, h)
        A[r, -4:], A[r + 1, -4:] = Bn[0], Bn[2]
        c = np.linalg.solve(A, rhs)
        j = int(np.clip(np.searchsorted(edges, x_s, side="right") - 1, 0, nseg - 1))
        out[q] = rows(x_s - edges[j], edges[j + 1] - edges[j])[0] @ c[4 * j:4 * j + 4]
    return out


@pytest.mark.slow
def test_hidden_mass_in_exact_frfs_is_missing_effect_not_unexplained():
    """3 tensions x 2 sensors, 0.5 Hz lines, 1 % complex noise, a hidden 25 g mass at the
    excitation point: the diagnosis names added-mass and the refit reaches the noise (verdict
    'missing-effect'); mass and EI come back within 1 % and 0.5 %, and the fit reports its
    discretisation shift."""
    f = np.arange(20.0, 250.0, 0.5)
    rng = np.random.default_rng(21)
    frfs = []
    for F in (198.0, 396.0, 594.0):
        for name, x in SENSORS.items():
            H = exact_receptance(f, F, x)
            n = 0.01 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
            frfs.append(FRF(f, H * (1 + n), tension_N=F, sensor=name))
    b = fit_frf(frfs, CFG, {})
    d = rank_effects(lambda e: fit_frf(frfs, CFG, e), b, {}, candidates_for("span"),
                     b.n_points, pairs=False)
    assert d["verdict"] == "missing-effect" and d["best"] == "added-mass", d["summary"]
    best = d["candidates"][0]
    assert best["consistent_with_noise"] is True
    p = best["all_parameters"]
    assert abs(p["added-mass.mass_kg"]["value"] / MASS - 1) < 0.01
    assert abs(p["EI"]["value"] * 5 / EI - 1) < 0.005
    r = fit_frf(frfs, CFG, {"added-mass": {}})
    assert r.extra["discretisation"]["finer"] == 48
    assert set(r.extra["discretisation"]["parameters"]) == set(
        k for k, q in r.parameters.items() if q.std > 0)
