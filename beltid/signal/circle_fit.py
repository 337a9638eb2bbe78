"""Modal damping by circle fit of FRFs (docs/model.md §4.3, equation (12)).

Why one module of this length: it is one method, the circle fit of a mode, from its input (the
FRF form and the trusted lines) through the peak search, the circle, the natural-frequency sweep
and the damping surface of equation (12) to the uncertainty and the result. The steps share the
per-mode state and its warnings; split apart, each part would need the others' internals. The
generic pieces it builds on (Welch H1 and its bias, spectra) live in their own modules.

For every FRF and every mode (peaks found automatically, or bands ``lo:hi`` in Hz given per mode):

1. **FRF form.** Near an isolated mode with *hysteretic* (structural) damping the receptance

       H(f) = A_r / (omega_r^2 - omega^2 + i eta omega_r^2) + (nearly constant residual)

   traces an exact circle; with *viscous* damping the mobility iomega H does. ``damping='hysteretic'``
   (default, the form of equation (12)) converts the FRF to receptance; ``damping='viscous'`` to
   mobility and uses the viscous form of (12). Receptance, mobility and accelerance inputs are all
   accepted (H = Y/(i omega) = -A/omega^2), in ascending or descending frequency order.
2. **Circle.** Algebraic fit (Pratt 1987: minimise the algebraic distance subject to the
   normalisation B^2 + C^2 - 4AD = 1, which is unbiased for short arcs unlike Kasa's) gives the
   start of a geometric fit: least squares on the distances |z_i - c| - R
   (:func:`scipy.optimize.least_squares`, Levenberg-Marquardt).
3. **Natural frequency** f_r: where the angle swept at the centre per unit f^2 is largest. The
   discrete maximum of dtheta/d(f^2) between neighbouring lines is located to sub-line accuracy by
   fitting the single-mode angle law of the circle,

       hysteretic: theta(f) = theta_r + 2 atan((f^2 - f_r^2) / (eta f_r^2)),
       viscous:    theta(f) = theta_r + 2 atan((f^2 - f_r^2) / (2 xi f_r f)),

   whose sweep rate d theta/d(f^2) peaks at f_r (hysteretic exactly, viscous to O(xi^2)), to the
   measured angles; theta_r fixes the natural-frequency point on the circle. The frequency of the
   largest |H| (parabolic interpolation) is reported beside it, and their difference.
4. **Damping surface**, equation (12), for every pair of points a above and b below f_r with
   theta_a, theta_b the angles at the centre between each point and the natural-frequency point:

       hysteretic: eta(a, b) = (f_a^2 - f_b^2) / (f_r^2 (tan(theta_a/2) + tan(theta_b/2)))      (12)
       viscous:    xi(a, b)  = (f_a^2 - f_b^2) / (2 f_r (f_a tan(theta_a/2) + f_b tan(theta_b/2)))

   (both exact for a single mode; the viscous surface is stored as eta = 2 xi). The estimate is the
   mean over the "diagonal": pairs whose two angles are alike, |theta_a - theta_b| <= ``alike_deg``
   (default 20 deg), and not small nor near half a turn, ``min_angle_deg`` <= theta <=
   ``max_angle_deg`` (defaults 20 and 160 deg). Why: with an angle error delta the relative error of
   tan(theta/2) is delta / sin(theta), which is more than 3 delta below 20 deg (and above 160 deg);
   an error delta_r of the natural-frequency point changes tan(theta_a/2) + tan(theta_b/2) by
   (sec^2(theta_a/2) - sec^2(theta_b/2)) delta_r / 2, which vanishes for theta_a = theta_b and is
   small for alike angles. The uncertainty is the FRF's noise propagated to first order through
   steps 2-4 (:func:`_noise_std`, docs/model.md §4.3), not the spread of the diagonal values,
   whose pairs share their points. The viscous damping ratio is xi = eta / 2 (docs/data.md §4).
5. **Modal constant** from the diameter D = 2R: hysteretic |A_r| = D eta omega_r^2, arg A_r =
   arg(z_r - c) + 90 deg; viscous |A_r| = 2 D xi omega_r, arg A_r = arg(z_r - c) (z_r the natural-
   frequency point, c the centre). A_r is the receptance modal constant of
   H = A_r / (omega_r^2 - omega^2 + i eta omega_r^2), unit 1/kg = m/(N s^2).

Warnings (strings, returned, never printed) when fewer than ``min_lines_half_power`` (3) lines lie
inside the half-power band, when the analysis window's resolution bias on the damping is likely above
5 % (FRFs estimated from time series, :func:`beltid.signal.h1.damping_resolution_bias`), when the surface
is not flat along its diagonal, or the points lie poorly on a circle. A mode without a usable peak,
or with too few points, is an :class:`~beltid.errors.InputError` naming the FRF and the mode.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
import scipy.signal

from beltid.errors import InputError
from beltid.signal.h1 import (DAMPING_BIAS_COEFFICIENT, damping_resolution_bias,
                              line_correlation)
from beltid.result import FitResult, Parameter, Table
from beltid.io.types import FRF

#: Angle thresholds of the damping-surface diagonal (degrees); see module docstring, step 4.
MIN_ANGLE_DEG = 20.0
MAX_ANGLE_DEG = 160.0
ALIKE_DEG = 20.0
#: Automatic band: contiguous points with |H| >= BAND_FRACTION * peak (0.35 <-> theta <~ 140 deg).
BAND_FRACTION = 0.35
#: Fewest points a circle is fitted to (3 unknowns, 2 left to judge the fit by).
MIN_POINTS = 5
#: Coherence below which FRF lines are not searched for peaks (FRFs estimated from time series).
TRUST_COHERENCE = 0.5
#: An automatically found peak whose points lie this far off their circle (relative to the
#: radius), or sweep it backwards this often, is noise and skipped (see :func:`circle_fit`).
NOISE_CIRCLE_RMS = 0.10
NOISE_BACKWARD_STEPS = 0.25
#: Peak detection: prominence (dB) and height over the noise floor (multiples of its std).
MIN_PROMINENCE_DB = 6.0
NOISE_SNR = 10.0
#: Warning thresholds: lines per half-power band; resolution bias on the damping; relative spread
#: of the diagonal; rms distance of the points from the circle relative to its radius.
MIN_LINES_HALF_POWER = 3.0
MAX_RESOLUTION_BIAS = 0.05
MAX_DIAGONAL_SPREAD = 0.10
MAX_CIRCLE_RMS = 0.05
#: Equivalent noise bandwidth (lines) of the Hann window used by :mod:`beltid.signal.h1`.
HANN_ENBW_BINS = 1.5
#: Fraction of the leakage correction of the damping kept as its 1-sigma (see :func:`_uncertainty`).
#: The bias law itself is better than that (against the brute-force expected Welch H1 of
#: tests/signal/test_leakage_reference.py it leaves -12 % of the correction at 3 lines per
#: half-power band, -8 % at 4, 3 % or less from 5), but an H1 of few averages smears each
#: record differently: on the rig records of tests/signal/test_rig_records.py (5.5 lines, a 7 %
#: correction) the uncorrected damping scatters by 0.43 of the correction from seed to seed.
LEAKAGE_CORRECTION_UNCERTAINTY = 0.3
#: Median coherence of a peak's lines above which it is a coherent response, never "noise".
COHERENT = 0.8
#: The FRF's local noise (:func:`_local_noise`): lines within this many band widths of the band,
#: second differences of the single-mode residual at a lag of NOISE_LAG lines (past the
#: correlation of neighbouring Welch lines), at least NOISE_MIN_DIFFERENCES of them.
NOISE_WINDOW_BANDS = 4.0
NOISE_LAG = 3
NOISE_MIN_DIFFERENCES = 12

MODAL_CONSTANT_UNIT = "1/kg"
_KINDS = ("receptance", "mobility", "accelerance")


# --------------------------------------------------------------------------------------- circles
def fit_circle_algebraic(z) -> tuple[complex, float]:
    """Pratt's algebraic circle fit of complex points ``z``: (centre, radius).

    Minimises sum (A|z|^2 + B x + C y + D)^2 subject to B^2 + C^2 - 4 A D = 1 (a generalised
    eigenproblem), on centred and scaled points for conditioning. Falls back to Kasa's linear
    least squares when the eigenproblem fails. Raises ValueError for collinear points.
    """
    z = np.asarray(z, dtype=complex)
    if z.size < 3:
        raise ValueError("a circle needs at least 3 points")
    z0 = z.mean()
    s = float(np.sqrt(np.mean(np.abs(z - z0) ** 2)))
    if not s > 0:
        raise ValueError("all points coincide")
    w = (z - z0) / s
    x, y = w.real, w.imag
    Z = np.column_stack([x * x + y * y, x, y, np.ones_like(x)])
    M = Z.T @ Z / len(x)
    Binv = np.array([[0, 0, 0, -0.5], [0, 1, 0, 0], [0, 0, 1, 0], [-0.5, 0, 0, 0]])
    A = None
    try:
        lam, vec = np.linalg.eig(Binv @ M)
        lam = lam.real
        vec = vec.real
        tol = 1e-10 * max(1.0, float(np.max(np.abs(lam))))
        ok = np.flatnonzero(lam >= -tol)
        if ok.size:
            A = vec[:, ok[np.argmin(lam[ok])]]
    except np.linalg.LinAlgError:
        A = None
    if A is None:
        # Kasa: x^2 + y^2 + B x + C y + D = 0 by linear least squares
        sol, _, rank, _ = np.linalg.lstsq(Z[:, 1:], -Z[:, 0], rcond=None)
        if rank < 3:
            raise ValueError("the points are collinear: no circle")
        A = np.concatenate([[1.0], sol])
    a0, b, c, d = A
    if abs(a0) < 1e-10 * max(1.0, float(np.max(np.abs(A)))):
        # Pratt's best conic is a line (radius > 1e10 times the spread of the points)
        raise ValueError("the points are collinear: no circle")
    cx, cy = -b / (2 * a0), -c / (2 * a0)
    r2 = (b * b + c * c - 4 * a0 * d) / (4 * a0 * a0)
    if not r2 > 0:
        raise ValueError("the algebraic circle fit failed (negative radius^2)")
    return z0 + s * complex(cx, cy), s * math.sqrt(r2)


def fit_circle_geometric(z, centre0: complex, radius0: float) -> tuple[complex, float, float]:
    """Geometric circle fit: least squares on the distances |z_i - c| - R from a start (c0, R0).

    Returns (centre, radius, rms distance of the points from the circle).
    """
    z = np.asarray(z, dtype=complex)
    s = float(radius0) if radius0 > 0 else 1.0
    w = (z - centre0) / s

    def res(p):
        return np.abs(w - complex(p[0], p[1])) - p[2]

    def jac(p):
        d = w - complex(p[0], p[1])
        r = np.maximum(np.abs(d), 1e-300)
        return np.column_stack([-d.real / r, -d.imag / r, -np.ones_like(r)])

    sol = scipy.optimize.least_squares(res, [0.0, 0.0, 1.0], jac=jac, method="lm",
                                       xtol=1e-14, ftol=1e-14, gtol=1e-14)
    cx, cy, r = sol.x
    r = abs(r)  # |z - c| - R with R < 0 cannot be a minimum, but keep the radius positive anyway
    rms = float(np.sqrt(np.mean((np.abs(w - complex(cx, cy)) - r) ** 2))) * s
    return centre0 + s * complex(cx, cy), s * r, rms


def fit_circle(z) -> tuple[complex, float, float]:
    """Algebraic (Pratt) then geometric circle fit of complex points: (centre, radius, rms)."""
    c0, r0 = fit_circle_algebraic(z)
    return fit_circle_geometric(z, c0, r0)


# ------------------------------------------------------------------------------------ FRF forms
def convert_frf(frequency_Hz, H, from_kind: str, to_kind: str) -> np.ndarray:
    """Convert an FRF between receptance (m/N), mobility (m/s/N) and accelerance (m/s^2/N):
    Y = i omega H, A = -omega^2 H (e^{+i omega t} convention). Lines at f = 0 give NaN when a
    division by omega is needed."""
    if from_kind not in _KINDS or to_kind not in _KINDS:
        raise ValueError(f"FRF kinds are {', '.join(_KINDS)}")
    if from_kind == to_kind:
        return np.asarray(H, dtype=complex).copy()
    iw = 2j * np.pi * np.asarray(frequency_Hz, dtype=float)
    order = {"receptance": 0, "mobility": 1, "accelerance": 2}
    p = order[to_kind] - order[from_kind]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.asarray(H, dtype=complex) * iw**p
    return np.where(np.isfinite(out), out, np.nan + 0j)


# ---------------------------------------------------------------------------------- the result
@dataclass
class CircleFit:
    """Circle fit of one mode of one FRF (module docstring). Frequencies in Hz, angles in degrees.

    ``H_points`` are the fitted points in ``fitted_kind`` (receptance m/N for hysteretic damping,
    mobility m/s/N for viscous); ``centre``/``radius`` in the same unit. ``eta_surface[i, j]`` is
    equation (12) for the i-th point above and the j-th point below f_r (loss factor; 2 xi for the
    viscous form), ``diagonal`` marks the pairs averaged.
    """

    mode: int
    tension_N: float | None
    sensor: str | None
    source: str
    damping_model: str
    fitted_kind: str
    frequency_Hz: float
    frequency_sweep_discrete_Hz: float
    frequency_peak_Hz: float
    frequency_std_Hz: float
    loss_factor: float
    loss_factor_std: float
    loss_factor_angle_fit: float
    modal_constant: complex
    n_points: int
    n_pairs: int
    band_Hz: tuple
    centre: complex
    radius: float
    circle_rms: float
    f_points: np.ndarray
    H_points: np.ndarray
    theta_deg: np.ndarray
    f_above: np.ndarray
    f_below: np.ndarray
    theta_above_deg: np.ndarray
    theta_below_deg: np.ndarray
    eta_surface: np.ndarray
    diagonal: np.ndarray
    resonance_point: complex
    lines_half_power: float
    leakage_correction: float = 0.0
    warnings: list = field(default_factory=list)

    @property
    def damping_ratio(self) -> float:
        """Viscous damping ratio xi = eta / 2 (docs/data.md §4)."""
        return self.loss_factor / 2.0

    @property
    def damping_ratio_std(self) -> float:
        return self.loss_factor_std / 2.0

    @property
    def frequency_difference_Hz(self) -> float:
        """Sweep-rate natural frequency minus peak-magnitude frequency (Hz)."""
        return self.frequency_Hz - self.frequency_peak_Hz

    @property
    def modal_constant_abs(self) -> float:
        return float(abs(self.modal_constant))

    @property
    def modal_constant_phase_deg(self) -> float:
        return float(np.degrees(np.angle(self.modal_constant)))

    @property
    def label(self) -> str:
        return _frf_label(self.tension_N, self.sensor, self.source)

    def to_record(self) -> dict:
        """Scalars of the fit (JSON-ready; NaN stays NaN, the JSON writer turns it into null)."""
        return {
            "tension_N": self.tension_N, "sensor": self.sensor, "mode": int(self.mode),
            "frequency_Hz": self.frequency_Hz, "frequency_peak_Hz": self.frequency_peak_Hz,
            "frequency_difference_Hz": self.frequency_difference_Hz,
            "frequency_sweep_discrete_Hz": self.frequency_sweep_discrete_Hz,
            "damping_ratio": self.damping_ratio, "damping_ratio_std": self.damping_ratio_std,
            "loss_factor": self.loss_factor, "loss_factor_std": self.loss_factor_std,
            "loss_factor_angle_fit": self.loss_factor_angle_fit,
            "modal_constant_abs": self.modal_constant_abs,
            "modal_constant_phase_deg": self.modal_constant_phase_deg,
            "modal_constant_unit": MODAL_CONSTANT_UNIT,
            "n_points": int(self.n_points), "n_pairs": int(self.n_pairs),
            "band_Hz": [float(self.band_Hz[0]), float(self.band_Hz[1])],
            "lines_half_power": self.lines_half_power,
            "leakage_correction": self.leakage_correction,
            "circle_rms_relative": self.circle_rms / self.radius if self.radius > 0 else float("nan"),
            "damping_model": self.damping_model, "fitted_kind": self.fitted_kind,
            "source": self.source, "warnings": list(self.warnings),
        }

    def arrays(self) -> dict:
        """Arrays for plotting again (a ``series`` entry of :class:`FitResult`), with units."""
        unit = {"receptance": "m/N", "mobility": "m/s/N"}[self.fitted_kind]
        return {
            "frequency_Hz": self.f_points, "H": self.H_points, "theta_deg": self.theta_deg,
            "centre": np.array(self.centre), "radius": np.array(self.radius),
            "resonance_point": np.array(self.resonance_point),
            "f_above_Hz": self.f_above, "f_below_Hz": self.f_below,
            "theta_above_deg": self.theta_above_deg, "theta_below_deg": self.theta_below_deg,
            "eta_surface": self.eta_surface, "diagonal": self.diagonal.astype(np.int8),
            "mode": np.array(int(self.mode)),
            "tension_N": np.array(np.nan if self.tension_N is None else float(self.tension_N)),
            "sensor": np.array([str(self.sensor or "")]),
            "natural_frequency_Hz": np.array(self.frequency_Hz),
            "loss_factor": np.array(self.loss_factor),
            "loss_factor_std": np.array(self.loss_factor_std),
            "_units": {"natural_frequency_Hz": "Hz", "tension_N": "N", "loss_factor": "1",
                       "loss_factor_std": "1", "frequency_Hz": "Hz", "H": unit, "centre": unit, "radius": unit,
                       "resonance_point": unit, "theta_deg": "deg", "f_above_Hz": "Hz",
                       "f_below_Hz": "Hz", "theta_above_deg": "deg", "theta_below_deg": "deg",
                       "eta_surface": "1", "diagonal": "1"},
        }


def _frf_label(tension_N, sensor, source) -> str:
    parts = []
    if tension_N is not None:
        parts.append(f"tension {tension_N:g} N")
    if sensor:
        parts.append(f"sensor {sensor}")
    if source:
        parts.append(f"file {source}")
    return ", ".join(parts) or "FRF"


def _err(frf: FRF, mode, msg) -> InputError:
    what = f"FRF ({_frf_label(frf.tension_N, frf.sensor, '')})" if (
        frf.tension_N is not None or frf.sensor) else "FRF"
    m = f" mode {mode}" if mode is not None else ""
    return InputError(f"{what}{m}: {msg}", path=frf.source or None)


# --------------------------------------------------------------------------------- peak finding
def noise_floor(H, lag: int = 3) -> float:
    """Std of the additive noise on a complex FRF, from the median of its second differences at
    a lag of ``lag`` lines, H[k+L] - 2 H[k] + H[k-L].

    For noise n independent at that lag (E|n|^2 = sigma^2) the difference has |.| Rayleigh
    distributed with median sqrt(6 ln 2) sigma; a smooth FRF contributes little to the median. The
    lag of 3 lines steps over the correlation of neighbouring lines of a Welch estimate (Hann:
    H1 noise correlated 0.44 at one line, 0.03 at two), which would make lag-1 differences
    underestimate the noise by a factor of about 1.5.
    """
    H = np.asarray(H, dtype=complex)
    L = int(lag)
    if H.size < 2 * L + 5:
        return 0.0
    d2 = H[2 * L:] - 2 * H[L:-L] + H[:-2 * L]
    return float(np.median(np.abs(d2)) / math.sqrt(6 * math.log(2)))


def _peak_noise(H, mag, p, skirt: float = 0.1, width: int | None = None) -> float:
    """Noise std near peak ``p``: :func:`noise_floor` of the lines just outside the peak's skirt
    (where |H| < ``skirt`` * peak), ``width`` lines on each side. Outside the skirt a resonance is
    smooth, so what roughness is left there is noise; a noise spike in a noisy region has noisy
    neighbours and fails the test."""
    n = len(mag)
    w = width if width is not None else int(np.clip(n // 20, 10, 100))
    lo = p
    while lo > 0 and mag[lo] >= skirt * mag[p] and p - lo < 4 * w:
        lo -= 1
    hi = p
    while hi < n - 1 and mag[hi] >= skirt * mag[p] and hi - p < 4 * w:
        hi += 1
    parts = [H[max(0, lo - w):lo + 1], H[hi:hi + w + 1]]
    sig = [noise_floor(x) for x in parts if len(x) >= 5]
    return float(np.median(sig)) if sig else noise_floor(H)


def find_mode_bands(frf: FRF, n_modes: int | None = None, *, damping: str = "hysteretic",
                    min_prominence_dB: float = MIN_PROMINENCE_DB, snr: float = NOISE_SNR,
                    band_fraction: float = BAND_FRACTION, min_points: int = MIN_POINTS,
                    f_range_Hz: tuple | None = None, min_coherence: float | None = None,
                    all_candidates: bool = False) -> list[tuple[float, float]]:
    """Bands (lo, hi) in Hz around the resonance peaks of ``frf``, in ascending frequency.

    A peak of |H| (of the form the fit uses: receptance for hysteretic, mobility for viscous
    damping) counts when it stands ``min_prominence_dB`` above its surroundings and its (linear)
    prominence is ``snr`` times the local noise floor (:func:`noise_floor` of the lines just
    outside the peak's -20 dB skirt). Modes are numbered by frequency: with ``n_modes`` the lowest ``n_modes`` peaks are
    kept. Each band holds the contiguous points with |H| >= ``band_fraction`` * peak, never past
    the valley towards a neighbouring peak, widened to ``min_points`` if needed (keeping at least
    two lines on each side of the peak where there are any, so that coarse lines still put points
    on both sides of the resonance).

    Only lines where the measurement can be trusted are searched: with a coherence (FRFs estimated
    from time series), lines of coherence >= ``min_coherence`` (default :data:`TRUST_COHERENCE`).
    Outside the excitation band of a band-limited random force H1 is noise of low coherence, and
    its "peaks" are not modes. ``all_candidates``: return every peak that qualifies, without the
    ``n_modes`` check (for :func:`circle_fit`, which skips peaks that cannot be fitted).
    """
    f, H = _prepared(frf, damping)
    mag = np.abs(H)
    sel = np.ones(len(f), bool)
    if f_range_Hz is not None:
        sel = (f >= f_range_Hz[0]) & (f <= f_range_Hz[1])
    trusted = np.ones(len(f), bool)
    coh = _coherence_sorted(frf, f)
    if coh is not None:
        thr = TRUST_COHERENCE if min_coherence is None else float(min_coherence)
        trusted = coh >= thr
        if not (sel & trusted).any():
            raise _err(frf, None, f"no line has a coherence of {thr:g} or more in the frequency "
                       f"range (median {np.median(coh):.2g}): the record does not show the "
                       "structure's response; check the force and response channels")
    idx_all = np.flatnonzero(sel & trusted & np.isfinite(mag) & (mag > 0))
    if idx_all.size < min_points:
        raise _err(frf, None, f"has only {idx_all.size} usable lines in the frequency range"
                   + (" with a trusted coherence" if coh is not None else ""))
    f_s, m_s, H_s = f[idx_all], mag[idx_all], H[idx_all]
    db = 20 * np.log10(m_s)
    pk, _ = scipy.signal.find_peaks(db, prominence=min_prominence_dB)
    sigma = np.array([_peak_noise(H_s, m_s, int(p)) for p in pk])
    # linear prominence: how far the peak stands above the higher of its two bases
    prom = scipy.signal.peak_prominences(m_s, pk)[0] if pk.size else np.zeros(0)
    score = prom / np.maximum(sigma, np.finfo(float).tiny)
    keep = score > snr
    if not keep.any():
        best = f" (best candidate {f_s[pk[np.argmax(score)]]:.4g} Hz at " \
            f"{np.max(score):.2g}x)" if pk.size else ""
        raise _err(frf, None, f"no resonance peak stands {min_prominence_dB:g} dB above its "
                   f"surroundings and {snr:g}x above the noise floor{best}; give the mode bands "
                   "explicitly (--band LO:HI)")
    pk = pk[keep]
    if n_modes is not None and not all_candidates:
        if pk.size < n_modes:
            found = ", ".join(f"{f_s[p]:.4g} Hz" for p in pk)
            raise _err(frf, None, f"{n_modes} modes asked for but only {pk.size} peak(s) found "
                       f"({found}); give the bands explicitly (--band LO:HI)")
        pk = pk[:n_modes]
    bands = []
    for j, p in enumerate(pk):
        left_lim = 0 if j == 0 else pk[j - 1] + int(np.argmin(m_s[pk[j - 1]:p + 1]))
        right_lim = len(m_s) - 1 if j == len(pk) - 1 else p + int(np.argmin(m_s[p:pk[j + 1] + 1]))
        lo = p
        while lo - 1 >= left_lim and m_s[lo - 1] >= band_fraction * m_s[p]:
            lo -= 1
        hi = p
        while hi + 1 <= right_lim and m_s[hi + 1] >= band_fraction * m_s[p]:
            hi += 1
        while hi - lo + 1 < min_points and (lo > left_lim or hi < right_lim):
            # widen towards the side with fewer than two lines, else towards more magnitude
            # (closer to the circle)
            left_ok, right_ok = lo > left_lim, hi < right_lim
            if left_ok and right_ok and (p - lo < 2) != (hi - p < 2):
                go_left = p - lo < 2
            else:
                go_left = left_ok and (not right_ok or m_s[lo - 1] >= m_s[hi + 1])
            if go_left:
                lo -= 1
            else:
                hi += 1
        bands.append((float(f_s[lo]), float(f_s[hi])))
    return bands


def _prepared(frf: FRF, damping: str) -> tuple[np.ndarray, np.ndarray]:
    """Ascending frequencies and the FRF in the form the damping model's circle needs."""
    if damping not in ("hysteretic", "viscous"):
        raise ValueError(f"damping must be 'hysteretic' or 'viscous', not {damping!r}")
    if frf.kind not in _KINDS:
        raise _err(frf, None, f"unknown FRF kind {frf.kind!r}")
    f = np.asarray(frf.frequency_Hz, dtype=float)
    H = np.asarray(frf.H, dtype=complex)
    if f.ndim != 1 or f.shape != H.shape:
        raise _err(frf, None, f"frequency ({f.shape}) and FRF ({H.shape}) arrays differ in shape")
    order = np.argsort(f, kind="stable")
    f, H = f[order], H[order]
    if np.any(np.diff(f) <= 0):
        raise _err(frf, None, "frequencies repeat")
    target = "receptance" if damping == "hysteretic" else "mobility"
    Hc = convert_frf(f, H, frf.kind, target)
    ok = np.isfinite(f) & np.isfinite(Hc) & (f > 0)
    return f[ok], Hc[ok]


def _coherence_sorted(frf: FRF, f_kept: np.ndarray):
    if frf.coherence is None:
        return None
    f = np.asarray(frf.frequency_Hz, dtype=float)
    c = np.asarray(frf.coherence, dtype=float)
    order = np.argsort(f, kind="stable")
    f, c = f[order], c[order]
    return np.interp(f_kept, f, c)


# ------------------------------------------------------------------------------- one mode, fit
def circle_fit_mode(frf: FRF, band: tuple | None = None, *, mode: int = 1,
                    damping: str = "hysteretic", min_points: int = MIN_POINTS,
                    min_angle_deg: float = MIN_ANGLE_DEG, max_angle_deg: float = MAX_ANGLE_DEG,
                    alike_deg: float = ALIKE_DEG, min_coherence: float | None = None,
                    enbw_bins: float | str | None = "auto",
                    min_lines_half_power: float = MIN_LINES_HALF_POWER) -> CircleFit:
    """Circle fit of one mode of ``frf`` over ``band`` = (lo, hi) Hz (module docstring, eq. (12)).

    Without ``band`` the most prominent peak's automatic band (:func:`find_mode_bands`) is used.
    ``min_coherence`` drops points of lower coherence. ``enbw_bins`` is the analysis window's
    equivalent noise bandwidth in lines for the leakage warning: 'auto' = 1.5 (Hann) when the FRF
    carries a coherence (so was estimated from time series), else no leakage check; None = never.

    The steps of the module docstring, one function each: :func:`_band_points` (1, the band's
    points), :func:`_circle_and_angles` (2), :func:`_natural_frequency` (3),
    :func:`_damping_surface` (4), :func:`_modal_constant` (5) and :func:`_uncertainty` (the
    resolution and leakage terms of the damping's 1-sigma, and their warnings).
    """
    if band is None:
        band = find_mode_bands(frf, 1, damping=damping, min_points=min_points)[0]
    f, z, lo, hi = _band_points(frf, band, mode, damping, min_points, min_coherence)
    warns: list[str] = []
    where = f"{_frf_label(frf.tension_N, frf.sensor, frf.source)}, mode {mode}"
    ip = int(np.argmax(np.abs(z)))
    centre, radius, rms, psi, dpsi, sgn = _circle_and_angles(frf, mode, f, z, lo, hi, where, warns)
    nat = _natural_frequency(f, psi, dpsi, damping, where, warns)
    surf = _damping_surface(frf, mode, f, psi, nat, damping, lo, hi, min_angle_deg,
                            max_angle_deg, alike_deg, where, warns)
    f_peak = _peak_frequency(f, np.abs(z), ip)
    z_r, modal_constant = _modal_constant(centre, radius, sgn, nat.psi_r, nat.fr, surf.eta,
                                          damping)
    noise_std = _noise_std(frf, f, z, centre, radius, rms, sgn, nat, surf, damping,
                           min_coherence)
    eta, eta_std, lines_hp, leak = _uncertainty(frf, f, nat, surf, noise_std, damping, enbw_bins,
                                                min_lines_half_power, where, warns)
    if rms > MAX_CIRCLE_RMS * radius:
        warns.append(f"{where}: the points lie poorly on a circle (rms distance "
                     f"{100 * rms / radius:.0f} % of the radius): noise or a neighbouring mode")
    return CircleFit(
        mode=int(mode), tension_N=frf.tension_N, sensor=frf.sensor, source=frf.source or "",
        damping_model=damping, fitted_kind="receptance" if damping == "hysteretic" else "mobility",
        frequency_Hz=float(nat.fr), frequency_sweep_discrete_Hz=float(nat.f_disc),
        frequency_peak_Hz=f_peak, frequency_std_Hz=nat.fr_std, loss_factor=eta,
        loss_factor_std=eta_std, loss_factor_angle_fit=float(nat.eta_ang),
        modal_constant=modal_constant, n_points=int(len(f)), n_pairs=int(surf.vals.size),
        band_Hz=(lo, hi), centre=complex(centre), radius=float(radius), circle_rms=float(rms),
        f_points=f, H_points=z, theta_deg=np.degrees(psi - nat.psi_r), f_above=surf.fa,
        f_below=surf.fb, theta_above_deg=surf.ta_deg, theta_below_deg=surf.tb_deg,
        eta_surface=surf.surface, diagonal=surf.diagonal, resonance_point=complex(z_r),
        lines_half_power=float(lines_hp), leakage_correction=float(leak), warnings=warns)


def _band_points(frf, band, mode, damping, min_points, min_coherence):
    """Step 1: the band's lines (ascending f in Hz, the FRF in the damping model's form), with
    enough points and the peak inside. Returns (f, z, lo, hi)."""
    lo, hi = float(min(band)), float(max(band))
    if not hi > lo:
        raise _err(frf, mode, f"band {lo:g}:{hi:g} Hz is empty")
    f_all, H_all = _prepared(frf, damping)
    sel = (f_all >= lo) & (f_all <= hi)
    if min_coherence is not None:
        coh = _coherence_sorted(frf, f_all)
        if coh is not None:
            sel &= coh >= min_coherence
    f, z = f_all[sel], H_all[sel]
    n = len(f)
    if n < min_points:
        raise _err(frf, mode, f"only {n} point(s) in the band {lo:g}:{hi:g} Hz; a circle fit "
                   f"needs at least {min_points}: widen the band or use a finer frequency "
                   "resolution")
    mag = np.abs(z)
    ip = int(np.argmax(mag))
    if ip == 0 or ip == n - 1:
        raise _err(frf, mode, f"no usable peak in the band {lo:g}:{hi:g} Hz: |H| is largest at "
                   f"the band edge ({f[ip]:g} Hz); move the band over the resonance")
    return f, z, lo, hi


def _circle_and_angles(frf, mode, f, z, lo, hi, where, warns):
    """Step 2: the circle (algebraic, then geometric) and the angles at its centre, unwrapped to
    increase with frequency. Returns (centre, radius, rms, psi, dpsi, sgn): psi the angles (rad),
    dpsi their steps, sgn the sweep direction (-1 clockwise, as passive FRFs sweep)."""
    try:
        centre, radius, rms = fit_circle(z)
    except ValueError as exc:
        raise _err(frf, mode, f"the points in {lo:g}:{hi:g} Hz do not form a circle ({exc})")
    if not (np.isfinite(radius) and radius > 0):
        raise _err(frf, mode, f"circle fit failed in {lo:g}:{hi:g} Hz")
    # Steps between neighbouring points in (-pi, pi]. The sweep direction is that of most steps
    # (passive FRFs sweep clockwise, sgn = -1). On coarse lines the step across the resonance can
    # exceed half a turn and then looks like a step backwards: a backward step of more than a
    # quarter turn is taken as the long way round (noise moves points backwards by small angles).
    raw = np.angle((z[1:] - centre) / (z[:-1] - centre))
    n_neg, n_pos = int(np.sum(raw < 0)), int(np.sum(raw > 0))
    sgn = -1.0 if (n_neg > n_pos or (n_neg == n_pos and np.sum(raw) < 0)) else 1.0
    dpsi = sgn * raw
    dpsi = np.where(dpsi < -0.5 * np.pi, dpsi + 2 * np.pi, dpsi)
    psi = sgn * float(np.angle(z[0] - centre)) + np.concatenate([[0.0], np.cumsum(dpsi)])
    if np.mean(dpsi < 0) > 0.1:
        warns.append(f"{where}: the points do not sweep the circle monotonically "
                     f"({int(np.sum(dpsi < 0))} of {len(dpsi)} steps go backwards): noise or a "
                     "neighbouring mode; narrow the band or average more")
    if sgn > 0:
        warns.append(f"{where}: the FRF sweeps its circle counter-clockwise (an e^(-i omega t) "
                     "sign convention?); the damping is unaffected, the modal-constant phase is "
                     "that of the conjugate")
    if psi[-1] - psi[0] > 2 * np.pi:
        warns.append(f"{where}: the points in the band sweep more than one turn: the band holds "
                     "more than one mode; give narrower bands")
    return centre, radius, rms, psi, dpsi, sgn


@dataclass
class _NaturalFrequency:
    """Step 3's result: f_r (Hz) of the angle law and its 1-sigma, the discrete sweep-rate
    maximum f_disc, the angle psi_r of the natural-frequency point, the law's loss factor eta_ang
    (2 xi for the viscous form), the least-squares solution ``sol`` and whether it converged."""

    fr: float
    fr_std: float
    f_disc: float
    psi_r: float
    eta_ang: float
    sol: object
    ok: bool


def _natural_frequency(f, psi, dpsi, damping, where, warns) -> _NaturalFrequency:
    """Step 3: the discrete maximum of d(psi)/d(f^2), refined by fitting the angle law."""
    n = len(f)
    u = f**2
    rate = dpsi / np.diff(u)
    k = int(np.argmax(rate))
    um = 0.5 * (u[1:] + u[:-1])
    u_star = um[k]
    if 0 < k < len(rate) - 1:
        y0, y1, y2 = rate[k - 1], rate[k], rate[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            du = 0.5 * (um[k + 1] - um[k - 1])
            u_star = um[k] + 0.5 * (y0 - y2) / den * du
            u_star = float(np.clip(u_star, um[k - 1], um[k + 1]))
    f_disc = math.sqrt(u_star)
    rmax = max(float(rate[k]), 1e-300)
    psi_r0 = float(np.interp(f_disc, f, psi))
    if damping == "hysteretic":
        d0 = 2.0 / (u_star * rmax)  # max d psi / d u = 2 / (eta f_r^2)

        def g(p, ff):
            return (ff**2 - p[1] ** 2) / (p[2] * p[1] ** 2)
    else:
        d0 = 1.0 / (u_star * rmax)  # max d psi / d u = 1 / (xi f_r^2)

        def g(p, ff):
            return (ff**2 - p[1] ** 2) / (2.0 * p[2] * p[1] * ff)

    def ang_res(p):
        return psi - p[0] - 2.0 * np.arctan(g(p, f))

    d0 = float(np.clip(d0, 1e-7, 5.0))
    p0 = [psi_r0, float(np.clip(f_disc, f[0], f[-1])), d0]
    sol = None
    try:
        sol = scipy.optimize.least_squares(
            ang_res, p0, bounds=([-np.inf, f[0], 1e-9], [np.inf, f[-1], 10.0]),
            x_scale=[1.0, max(f_disc * d0, (f[-1] - f[0]) / n), d0], method="trf",
            xtol=1e-12, ftol=1e-12, gtol=1e-12)
        psi_r, fr, d_ang = (float(v) for v in sol.x)
        ok = bool(sol.success) and np.isfinite(fr)
    except (ValueError, np.linalg.LinAlgError):
        ok = False
    if not ok:
        psi_r, fr, d_ang = psi_r0, f_disc, d0
        fr_std = float("nan")
        warns.append(f"{where}: the angle law did not fit the points; natural frequency from the "
                     "discrete sweep-rate maximum")
    else:
        fr_std = _param_std(sol, 1)
    eta_ang = d_ang if damping == "hysteretic" else 2.0 * d_ang
    return _NaturalFrequency(float(fr), fr_std, float(f_disc), float(psi_r), float(eta_ang),
                             sol, ok)


@dataclass
class _Surface:
    """Step 4's result: the loss factor eta (2 xi viscous) and its spread eta_std, the diagonal
    values ``vals``, the surface of equation (12) over the points above (fa, ta_deg) and below
    (fb, tb_deg) f_r, and the mask of the pairs averaged."""

    eta: float
    eta_std: float
    vals: np.ndarray
    surface: np.ndarray
    diagonal: np.ndarray
    fa: np.ndarray
    fb: np.ndarray
    ta_deg: np.ndarray
    tb_deg: np.ndarray


def _damping_surface(frf, mode, f, psi, nat, damping, lo, hi, min_angle_deg, max_angle_deg,
                     alike_deg, where, warns) -> _Surface:
    """Step 4: equation (12) over every pair of points across f_r, and its diagonal mean."""
    fr = nat.fr
    theta = psi - nat.psi_r  # signed, + above f_r
    above, below = f > fr, f < fr
    fa, fb = f[above], f[below]
    ta, tb = theta[above], -theta[below]
    if fa.size == 0 or fb.size == 0:
        raise _err(frf, mode, f"all points of the band {lo:g}:{hi:g} Hz lie on one side of the "
                   f"natural frequency {fr:.5g} Hz: widen the band")
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_a = np.tan(ta / 2.0)[:, None]
        tan_b = np.tan(tb / 2.0)[None, :]
        if damping == "hysteretic":
            surf = (fa[:, None] ** 2 - fb[None, :] ** 2) / (fr**2 * (tan_a + tan_b))
        else:
            surf = 2.0 * (fa[:, None] ** 2 - fb[None, :] ** 2) / (
                2.0 * fr * (fa[:, None] * tan_a + fb[None, :] * tan_b))
    ta_d, tb_d = np.degrees(ta), np.degrees(tb)
    A_, B_ = np.meshgrid(ta_d, tb_d, indexing="ij")
    finite = np.isfinite(surf) & (surf > 0)
    in_range = (A_ >= min_angle_deg) & (B_ >= min_angle_deg) & (A_ <= max_angle_deg) & \
        (B_ <= max_angle_deg)
    diag = finite & in_range & (np.abs(A_ - B_) <= alike_deg)
    if not diag.any():
        diag = _nearest_pairs(finite, in_range, A_, B_, nat.ok, frf, mode, fr, lo, hi,
                              min_angle_deg, max_angle_deg, alike_deg, where, warns)
    if diag.any():
        vals = surf[diag]
        eta = float(np.mean(vals))
        eta_std = float(np.std(vals, ddof=1)) if vals.size > 1 else 0.0
    else:
        # no pair of points gives a positive value of (12): the damping of the angle law fitted to
        # all points of the circle, with its 1-sigma from that fit
        vals = np.zeros(0)
        eta = float(nat.eta_ang)
        sd = _param_std(nat.sol, 2)
        eta_std = float(sd if damping == "hysteretic" else 2 * sd)
        warns.append(f"{where}: no pair of points on both sides of the natural frequency "
                     f"{fr:.5g} Hz gives a damping value of equation (12); the damping is that of "
                     "the angle law fitted to the points of the circle (resolution-limited)")
    if vals.size == 1:
        warns.append(f"{where}: the damping rests on a single pair of points; its spread is "
                     "unknown (reported as 0)")
    if vals.size > 1 and eta_std > MAX_DIAGONAL_SPREAD * eta:
        warns.append(f"{where}: the damping surface is not flat along its diagonal (spread "
                     f"{100 * eta_std / eta:.0f} %): noise, a neighbouring mode or leakage; check "
                     "the band and the FRF")
    return _Surface(eta, eta_std, vals, surf, diag, fa, fb, ta_d, tb_d)


def _nearest_pairs(finite, in_range, A_, B_, ok, frf, mode, fr, lo, hi, min_angle_deg,
                   max_angle_deg, alike_deg, where, warns):
    """Step 4 when no pair has alike angles: the nearest-angle partner of every point above
    among the usable angles, else every pair with positive angles (each with its warning)."""
    diag = np.zeros_like(finite)
    cand = finite & in_range
    for i in range(A_.shape[0]):   # one row per point above f_r: a handful
        js = np.flatnonzero(cand[i])
        if js.size:
            diag[i, js[np.argmin(np.abs(B_[i, js] - A_[i, js]))]] = True
    if diag.any():
        warns.append(f"{where}: no pair of points has angles within {alike_deg:g} deg of each "
                     "other; the damping averages the nearest pairs (use a finer frequency "
                     "resolution)")
        return diag
    diag = finite & (A_ > 0) & (B_ > 0)
    if not diag.any() and not ok:
        raise _err(frf, mode, f"no pair of points on both sides of the natural frequency "
                   f"{fr:.5g} Hz gives a damping value in {lo:g}:{hi:g} Hz")
    if diag.any():
        warns.append(f"{where}: no pair of points has both angles between "
                     f"{min_angle_deg:g} and {max_angle_deg:g} deg; the damping uses all "
                     "pairs and is uncertain (widen the band or use a finer resolution)")
    return diag


def _peak_frequency(f, mag, ip) -> float:
    """Frequency (Hz) of the largest |H|, by the vertex of the parabola through the peak line and
    its neighbours (possibly unevenly spaced)."""
    f_peak = float(f[ip])
    y0, y1, y2 = mag[ip - 1], mag[ip], mag[ip + 1]
    den = y0 - 2 * y1 + y2
    if den < 0:
        x0, x1, x2 = f[ip - 1], f[ip], f[ip + 1]
        a = ((y2 - y1) / (x2 - x1) - (y1 - y0) / (x1 - x0)) / (x2 - x0)
        b = (y1 - y0) / (x1 - x0) - a * (x0 + x1)
        if a < 0:
            f_peak = float(np.clip(-b / (2 * a), x0, x2))
    return f_peak


def _modal_constant(centre, radius, sgn, psi_r, fr, eta, damping):
    """Step 5: the natural-frequency point z_r on the circle and the modal constant A_r (1/kg)
    from the diameter (module docstring)."""
    phi_r = sgn * psi_r
    z_r = centre + radius * np.exp(1j * phi_r)
    wr = 2 * np.pi * fr
    if damping == "hysteretic":
        A_mag = 2 * radius * eta * wr**2
        A_ph = phi_r - sgn * np.pi / 2
    else:
        A_mag = 2 * radius * eta * wr  # 2 D xi omega_r with eta = 2 xi, D = 2R
        A_ph = phi_r
    return z_r, complex(A_mag * np.exp(1j * A_ph))


def _noise_std(frf, f, z, centre, radius, rms, sgn, nat, surf, damping, min_coherence) -> float:
    """1-sigma of the loss factor (the diagonal mean of (12)) from the FRF's noise, to first order.

    The estimate is a function of the band's points z_i only: the circle (step 2), the angles
    psi_i = arg(z_i - c) at its centre, the angle law's f_r and psi_r fitted to them (step 3) and
    the mean of (12) over the diagonal pairs (step 4). :func:`_loss_factor_gradient` gives its
    gradient g with respect to the 2n real components of the points, so var = g^T C g with C the
    noise covariance sigma^2 (R kron I_2): independent lines (R = I) unless the FRF is a Welch
    estimate, whose neighbouring lines are correlated (:func:`beltid.signal.h1.line_correlation`;
    the window recorded with the FRF, Hann when it only carries a coherence).

    Why not the spread of the diagonal values: the pairs share their points, so the spread is that
    of single pair values (3x the error of their mean at 24 lines per half-power band, 1.5x at 6,
    tests/calibration/test_circle_fit_calibration.py), and dividing it by sqrt(n_pairs) would make
    it 6x too small. The gradient counts each point once, with its weight in the mean.

    sigma^2 is the larger of the circle's residual variance sum r_i^2 / (n - 3) and the FRF's
    local noise (:func:`_local_noise`, many more lines): the Birge-ratio rule of docs/model.md
    §4.1 with the local noise as the stated noise. A band of few points (a light mode on coarse
    lines: 7 points, 4 degrees of freedom at 2.4 lines per half-power band) alone would give a
    1-sigma whose +-2 sigma covers only 88 % (Student's t); where the circle is distorted beyond
    the noise (a neighbouring mode, leakage) its residuals take over. NaN when the gradient
    cannot be formed (the angle law did not fit)."""
    n = len(f)
    if not nat.ok or n <= 3 or not surf.diagonal.any():
        return float("nan")
    G = _loss_factor_gradient(f, z, centre, sgn, nat, surf, damping)
    if G is None:
        return float("nan")
    s2 = n * rms**2 / (n - 3)
    local = _local_noise(frf, f, centre, radius, sgn, nat, damping, min_coherence)
    if np.isfinite(local):
        s2 = max(s2, local)
    window = frf.window or ("hann" if frf.coherence is not None else None)
    R = np.eye(n)
    if window is not None:
        try:
            rho = line_correlation(window)
        except (ValueError, TypeError):
            rho = line_correlation("hann")
        df = float(np.median(np.diff(f)))
        k = np.rint(f / df).astype(int)
        lag = np.abs(k[:, None] - k[None, :])
        R = np.where(lag < rho.size, rho[np.minimum(lag, rho.size - 1)], 0.0)
    Gx, Gy = G[:, 0::2], G[:, 1::2]
    # Cv = s2 (Gx R Gx^T + Gy R Gy^T), the covariance of the diagonal values, is m x m with m
    # ~ n^2/4 pairs (10^8 entries at 200 lines in the band): only its sum and trace are needed
    m = Gx.shape[0]
    gx, gy = Gx.sum(axis=0), Gy.sum(axis=0)
    cv_sum = s2 * float(gx @ R @ gx + gy @ R @ gy)
    var = cv_sum / m**2                              # of their mean
    if window is not None and m > 1:
        # A Welch H1 (of few averages above all) has errors the additive-noise model does not
        # describe: each record's leakage smears its circle differently, a smooth distortion
        # that neither the circle's residuals nor the local noise see. The diagonal's flatness
        # does: the spread the noise model predicts against the observed one (the Birge ratio
        # of the surface) widens the 1-sigma (rig records of tests/signal/test_rig_records.py:
        # rms z 1.37 without it, 0.99 with it over 12 seeds). Not for FRFs of additive noise,
        # where the model holds and this ratio of few pairs would only inflate (1.43x at 2.4
        # lines per half-power band).
        cv_trace = s2 * float(np.einsum("ij,ij->", Gx @ R, Gx) + np.einsum("ij,ij->", Gy @ R, Gy))
        expected = (cv_trace - cv_sum / m) / (m - 1)
        observed = float(np.var(surf.vals, ddof=1))
        if expected > 0 and observed > expected:
            var *= observed / expected
    return float(math.sqrt(max(var, 0.0)))


def _loss_factor_gradient(f, z, centre, sgn, nat, surf, damping):
    """Gradients (one row per diagonal pair, 2n columns: d/d Re z_i, d/d Im z_i) of the diagonal
    values of (12) with respect to the band's points, through steps 2-4, by the chain rule at the
    fitted values (their mean over the rows is the loss factor's gradient):

    * circle: residuals r_i = |z_i - c| - R with Jacobian A = -[u_x, u_y, 1] (u_i the radial unit
      vectors); at the optimum d(c, R) = -(A^T A)^-1 A^T (u_i . dz_i);
    * angles: d psi_i = sgn (v_i . (dz_i - dc)) / |z_i - c|, v_i = i u_i the tangential unit;
    * angle law: d(psi_r, f_r, d) = (J^T J)^-1 J^T d psi, J the law's Jacobian at the solution
      (Gauss-Newton; the residuals' curvature term is second order);
    * (12): theta_a = psi_a - psi_r, theta_b = psi_r - psi_b; hysteretic eta = (f_a^2 - f_b^2) /
      (f_r^2 S), S = tan(theta_a/2) + tan(theta_b/2), so d eta / d theta_a = -eta sec^2(theta_a/2)
      / (2 S) (likewise b) and d eta / d f_r = -2 eta / f_r; viscous 2 xi = (f_a^2 - f_b^2) /
      (f_r (f_a tan(theta_a/2) + f_b tan(theta_b/2))), the tangents weighted by f_a, f_b and
      d / d f_r = -eta / f_r.

    The pairs on the diagonal and which points lie above f_r are held fixed (a small change of
    the data does not move them). None when the angle law's Jacobian is singular."""
    n = len(f)
    d = z - centre
    rho = np.abs(d)
    u = d / np.maximum(rho, np.finfo(float).tiny)
    v = 1j * u
    rows = np.arange(n)
    Ur = np.zeros((n, 2 * n))
    Ur[rows, 2 * rows], Ur[rows, 2 * rows + 1] = u.real, u.imag
    Vt = np.zeros((n, 2 * n))
    Vt[rows, 2 * rows], Vt[rows, 2 * rows + 1] = v.real, v.imag
    A = np.column_stack([-u.real, -u.imag, -np.ones(n)])
    try:
        dq = -np.linalg.solve(A.T @ A, A.T @ Ur)                      # d(cx, cy, R), 3 x 2n
        J = -np.asarray(nat.sol.jac, dtype=float)                     # d(law) / d(psi_r, f_r, d)
        dpsi = sgn * (Vt - np.outer(v.real, dq[0]) - np.outer(v.imag, dq[1])) / rho[:, None]
        dp = np.linalg.lstsq(J, dpsi, rcond=None)[0]                  # d(psi_r, f_r, d), 3 x 2n
    except (np.linalg.LinAlgError, ValueError, AttributeError):
        return None
    fr = nat.fr
    ia, ib = np.flatnonzero(f > fr), np.flatnonzero(f < fr)
    a, b = np.nonzero(surf.diagonal)
    ta, tb = np.radians(surf.ta_deg[a]), np.radians(surf.tb_deg[b])
    Ta, Tb = np.tan(ta / 2), np.tan(tb / 2)
    sa, sb = 0.5 / np.cos(ta / 2) ** 2, 0.5 / np.cos(tb / 2) ** 2
    fa, fb = surf.fa[a], surf.fb[b]
    if damping == "hysteretic":
        den = Ta + Tb
        e = (fa**2 - fb**2) / (fr**2 * den)
        de_a, de_b, de_f = -e * sa / den, -e * sb / den, -2.0 * e / fr
    else:
        den = fa * Ta + fb * Tb
        e = (fa**2 - fb**2) / (fr * den)
        de_a, de_b, de_f = -e * fa * sa / den, -e * fb * sb / den, -e / fr
    G = (de_a[:, None] * (dpsi[ia[a]] - dp[0]) + de_b[:, None] * (dp[0] - dpsi[ib[b]])
         + de_f[:, None] * dp[1])                                     # one row per diagonal pair
    return G if np.all(np.isfinite(G)) else None


def _local_noise(frf, f, centre, radius, sgn, nat, damping, min_coherence) -> float:
    """Variance (per real component, in the fitted form's unit squared) of the FRF's noise near
    the mode, from the lines within :data:`NOISE_WINDOW_BANDS` band widths of the band.

    The single-mode circle of steps 2-3, z(f) = c + R exp(i sgn (psi_r + 2 atan(x(f)))) with x
    the angle law's argument, is subtracted; what the other modes add is smooth over a few lines
    and cancels in second differences at a lag of :data:`NOISE_LAG` lines, e_k = r_{k+L} - 2 r_k
    + r_{k-L}. For independent complex noise of variance s^2 per component |e_k| is Rayleigh
    with median sqrt(12 ln 2) s (the median: a neighbouring mode's peak in the window is a few
    outliers). Lines of untrusted coherence (as in :func:`find_mode_bands`) are left out. NaN
    with fewer than :data:`NOISE_MIN_DIFFERENCES` differences."""
    f_all, H_all = _prepared(frf, damping)
    lo, hi = float(f[0]), float(f[-1])
    w = NOISE_WINDOW_BANDS * (hi - lo)
    sel = (f_all >= lo - w) & (f_all <= hi + w)
    coh = _coherence_sorted(frf, f_all)
    trusted = np.ones(f_all.size, bool)
    if coh is not None:
        trusted = coh >= (TRUST_COHERENCE if min_coherence is None else float(min_coherence))
    idx = np.flatnonzero(sel)
    L = NOISE_LAG
    if idx.size < 2 * L + NOISE_MIN_DIFFERENCES:
        return float("nan")
    ff, zz, ok = f_all[idx], H_all[idx], trusted[idx]
    p = np.array([nat.psi_r, nat.fr, nat.eta_ang if damping == "hysteretic" else nat.eta_ang / 2])
    if damping == "hysteretic":
        x = (ff**2 - p[1] ** 2) / (p[2] * p[1] ** 2)
    else:
        x = (ff**2 - p[1] ** 2) / (2.0 * p[2] * p[1] * ff)
    r = zz - (centre + radius * np.exp(1j * sgn * (p[0] + 2.0 * np.arctan(x))))
    e = r[2 * L:] - 2.0 * r[L:-L] + r[:-2 * L]
    good = ok[2 * L:] & ok[L:-L] & ok[:-2 * L] & np.isfinite(e)
    if good.sum() < NOISE_MIN_DIFFERENCES:
        return float("nan")
    med = float(np.median(np.abs(e[good])))
    return med**2 / (12.0 * math.log(2.0))


def _uncertainty(frf, f, nat, surf, noise_std, damping, enbw_bins, min_lines_half_power, where,
                 warns):
    """The damping and its 1-sigma after the analysis window's resolution (leakage) bias.

    ``noise_std`` is the 1-sigma from the FRF's noise (:func:`_noise_std`); where it cannot be
    formed, the spread of the diagonal values (conservative) stands in. For an FRF estimated
    from time series (``enbw_bins`` known) a circle fit overestimates the damping by b = 0.8
    (B_e/B)^2 (:func:`beltid.signal.h1.damping_resolution_bias`, B the true half-power
    bandwidth, B_e the window's analysis bandwidth). The measured bandwidth is B_m = B (1 + b) =
    B + 0.8 B_e^2 / B, so B = (B_m + sqrt(B_m^2 - 3.2 B_e^2)) / 2: the damping is divided by 1 + b,
    and :data:`LEAKAGE_CORRECTION_UNCERTAINTY` of the correction joins the 1-sigma. The correction needs at least ``min_lines_half_power`` lines in the band
    and B_m >= 1.8 B_e; below that the fit is resolution-limited and the uncorrected damping is
    reported with the whole bias in its uncertainty. Where f_r falls between the lines is part of
    ``noise_std`` (the angle law's f_r is a function of the points). Returns (eta, eta_std,
    lines in the half-power band, the correction b applied)."""
    eta, vals, fr = surf.eta, surf.vals, nat.fr
    eta_std = noise_std if np.isfinite(noise_std) else surf.eta_std
    df = float(np.median(np.diff(f)))
    bw = eta * fr  # half-power bandwidth (Hz): eta f_r (hysteretic), 2 xi f_r (viscous)
    lines_hp = bw / df if df > 0 else float("inf")
    enbw = enbw_bins
    if isinstance(enbw, str):
        enbw = HANN_ENBW_BINS if frf.coherence is not None else None
    bias = damping_resolution_bias(bw, df, enbw) if enbw is not None else 0.0
    leak = 0.0
    if lines_hp < min_lines_half_power:
        # resolution-limited: (12) holds for any pair of points, so the lines around the peak
        # still give the damping, but for FRFs from time series the window's resolution bias
        # cannot be corrected: all of it joins the uncertainty.
        eta_std = float(np.hypot(eta_std, bias * eta))
        df_need = bw / min_lines_half_power
        warns.append(f"{where}: only {lines_hp:.1f} frequency lines lie inside the half-power "
                     f"band ({bw:.3g} Hz wide at {fr:.4g} Hz): the circle is coarsely sampled and "
                     f"the fit is resolution-limited (damping from {max(vals.size, 1)} pair(s) of "
                     f"points around the peak, uncertainty +-{100 * eta_std / eta:.0f} % including "
                     "the natural frequency's place between the lines"
                     + (" and the window's resolution bias, not corrected" if bias else "")
                     + f"); use a line spacing of {df_need:.3g} Hz or finer (segments of at least "
                     f"{1.0 / df_need:.3g} s)")
        if bias > MAX_RESOLUTION_BIAS:
            t_need = enbw * math.sqrt(DAMPING_BIAS_COEFFICIENT / MAX_RESOLUTION_BIAS) / bw
            warns.append(f"{where}: window leakage probably biases the damping high by about "
                         f"{100 * bias:.0f} % (analysis bandwidth {enbw * df:.3g} Hz against a "
                         f"half-power bandwidth of {bw:.3g} Hz), too coarse to correct: "
                         "included in the uncertainty; estimate the FRF with longer segments "
                         f"(at least {t_need:.3g} s, i.e. a finer resolution)")
    elif enbw is not None:
        be = enbw * df
        disc = bw * bw - 4.0 * DAMPING_BIAS_COEFFICIENT * be * be
        if disc >= 0:
            b_true = 0.5 * (bw + math.sqrt(disc))
            leak = bw / b_true - 1.0
            eta = eta / (1.0 + leak)
            share = LEAKAGE_CORRECTION_UNCERTAINTY
            eta_std = float(np.hypot(eta_std / (1.0 + leak), share * leak * eta))
            if leak > MAX_RESOLUTION_BIAS:
                t_need = enbw * math.sqrt(DAMPING_BIAS_COEFFICIENT / MAX_RESOLUTION_BIAS) / b_true
                warns.append(f"{where}: window leakage biased the damping high by about "
                             f"{100 * leak:.0f} % (analysis bandwidth {be:.3g} Hz against a "
                             f"half-power bandwidth of {b_true:.3g} Hz): corrected, with "
                             f"{100 * LEAKAGE_CORRECTION_UNCERTAINTY:.0f} % of the correction "
                             "in the uncertainty; for a smaller correction estimate the FRF with "
                             f"longer segments (at least {t_need:.3g} s)")
        else:
            # the measured band is too narrow for the bias law: not corrected, all of it in
            # the uncertainty
            eta_std = float(np.hypot(eta_std, bias * eta))
            t_need = enbw * math.sqrt(DAMPING_BIAS_COEFFICIENT / MAX_RESOLUTION_BIAS) / bw
            warns.append(f"{where}: window leakage probably biases the damping high by about "
                         f"{100 * bias:.0f} % (analysis bandwidth {be:.3g} Hz against a "
                         f"half-power bandwidth of {bw:.3g} Hz), too much to correct: included "
                         "in the uncertainty; estimate the FRF with longer segments (at least "
                         f"{t_need:.3g} s, i.e. a finer resolution)")
    return eta, eta_std, lines_hp, leak


def _param_std(sol, i) -> float:
    """1-sigma standard error of parameter i of a least-squares solution (residual variance)."""
    J = sol.jac
    dof = J.shape[0] - J.shape[1]
    if dof <= 0:
        return float("nan")
    s2 = 2 * sol.cost / dof
    try:
        cov = np.linalg.pinv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        return float("nan")
    return float(np.sqrt(max(cov[i, i], 0.0)))


# ------------------------------------------------------------------------------- many FRFs/modes
def parse_band(text: str) -> tuple[float, float]:
    """'LO:HI' (Hz) -> (lo, hi). Raises InputError for anything else."""
    m = re.fullmatch(r"\s*([-+0-9.eE]+)\s*:\s*([-+0-9.eE]+)\s*", str(text))
    try:
        lo, hi = float(m.group(1)), float(m.group(2))
    except (AttributeError, ValueError):
        raise InputError(f"band {text!r} is not LO:HI in Hz (e.g. 40:50)", column="--band")
    if not (0 <= lo < hi) or not np.isfinite(hi):
        raise InputError(f"band {text!r}: need 0 <= LO < HI", column="--band")
    return lo, hi


def circle_fit(frfs, bands=None, n_modes: int | None = None, *, numbering: str = "harmonic",
               predict=None, **kw) -> list[CircleFit]:
    """Circle fits of every mode of every FRF (module docstring).

    ``frfs`` an FRF or a list of them. ``bands``: None (peaks found automatically), a list of
    (lo, hi) in Hz for modes 1, 2, ..., or a dict mode -> (lo, hi). Further keywords go to
    :func:`circle_fit_mode`. Results are ordered by FRF, then mode, in a :class:`CircleFits`
    list whose ``warnings`` name the peaks that were skipped.

    Bands given by the user are fitted or fail: the first bad one raises InputError, and they
    keep the user's mode numbers. Peaks found automatically (only where the coherence can be
    trusted, :func:`find_mode_bands`) that cannot be fitted are skipped with a warning naming the
    FRF and the peak's frequency; an automatic peak also counts as unfittable when its points are
    noise (:func:`_looks_like_noise`). The fitted peaks of all FRFs of one tension (the sensors of
    one record) are then numbered together by ``numbering`` (:mod:`beltid.signal.mode_numbers`):
    ``model`` by ``predict(tension_N, f_max_Hz)`` -> the model's f_1, f_2, ... (Hz),
    ``harmonic`` by the harmonic order of a string-like span, ``rank`` in frequency order; a peak
    the model cannot place is left out with a warning, a missing mode leaves a gap. ``n_modes``:
    report modes 1..n_modes only, with a warning per mode not found. No fit at all over every
    FRF is a :class:`~beltid.errors.ConvergenceError` (exit status 3).
    """
    from beltid.errors import ConvergenceError
    from beltid.signal.mode_numbers import number_modes

    if isinstance(frfs, FRF):
        frfs = [frfs]
    frfs = list(frfs)
    if not frfs:
        raise InputError("no FRF to fit")
    damping = kw.get("damping", "hysteretic")
    min_points = kw.get("min_points", MIN_POINTS)
    if isinstance(bands, dict):
        band_items = sorted((int(m), tuple(b)) for m, b in bands.items())
    elif bands is not None:
        band_items = [(i + 1, tuple(b)) for i, b in enumerate(bands)]
    else:
        band_items = None
    out = CircleFits()
    if band_items is not None:
        for frf in frfs:
            for m, b in band_items:
                ft = circle_fit_mode(frf, b, mode=m, **kw)
                fb = frf.force_band_Hz
                if fb is not None and (b[0] < fb[0] or b[1] > fb[1]):
                    ft.warnings.append(f"{ft.label}, mode {m}: the band {b[0]:g}:{b[1]:g} Hz "
                                       f"reaches outside the force spectrum's band {fb[0]:.4g} to "
                                       f"{fb[1]:.4g} Hz, where the force did not excite the "
                                       "structure (H1 there is noise)")
                out.append(ft)
        return out
    per_frf, skipped, n_found = [], 0, []
    for frf in frfs:
        label = _frf_label(frf.tension_N, frf.sensor, frf.source)
        fb = frf.force_band_Hz
        if fb is not None and fb[1] > fb[0]:
            f_all = np.asarray(frf.frequency_Hz, float)
            n_out = int(np.sum((f_all < fb[0]) | (f_all > fb[1])))
            if n_out:
                out.warnings.append(f"{label}: peaks searched only inside the force spectrum's "
                                    f"band {fb[0]:.4g} to {fb[1]:.4g} Hz ({n_out} line(s) "
                                    "outside it, where H1 is noise, left out)")
        found = find_mode_bands(frf, None, damping=damping, min_points=min_points,
                                min_coherence=kw.get("min_coherence"), all_candidates=True,
                                f_range_Hz=fb if fb is not None and fb[1] > fb[0] else None)
        n_found.append(len(found))
        got = []
        for b in found:
            try:
                ft = circle_fit_mode(frf, b, mode=0, **kw)
                noise = _looks_like_noise(ft, frf)
                if noise:
                    raise InputError(noise)
            except InputError as exc:
                skipped += 1
                reason = str(exc).split(": ", 1)[-1]
                out.warnings.append(f"{label}: skipped the peak at {0.5 * (b[0] + b[1]):.4g} Hz "
                                    f"(band {b[0]:g}:{b[1]:g} Hz), which cannot be fitted: {reason}"
                                    "; give its band with --band LO:HI to fit it or see why")
                continue
            got.append(ft)
        per_frf.append(got)
    # number the peaks of each tension's FRFs together: one record, one set of mode numbers
    groups: dict = {}
    for i, frf in enumerate(frfs):
        groups.setdefault(frf.tension_N, []).append(i)
    for F, idx in groups.items():
        if n_modes is not None and max(n_found[i] for i in idx) < n_modes:
            # fewer peaks than asked for at every sensor: find_mode_bands' own message
            i = max(idx, key=lambda j: n_found[j])
            find_mode_bands(frfs[i], n_modes, damping=damping, min_points=min_points,
                            min_coherence=kw.get("min_coherence"))
        lists = [np.array([ft.frequency_Hz for ft in per_frf[i]]) for i in idx]
        stds = [np.array([ft.frequency_std_Hz for ft in per_frf[i]]) for i in idx]
        res = max((_resolution(frfs[i]) for i in idx), default=0.0)
        predicted = None
        if numbering == "model":
            if predict is None or F is None:
                raise InputError("model numbering needs the FRF's tension and a config"
                                 + ("" if F is not None else ": give --tension-N"),
                                 column="tension_N")
            top = max(float(np.max(frfs[i].frequency_Hz)) for i in idx)
            predicted = predict(float(F), top)
        modes, used, w = number_modes(lists, stds, resolution_Hz=res, numbering=numbering,
                                      predicted_Hz=predicted)
        where = f"tension {F:g} N" if F is not None else "FRF"
        out.warnings += [f"{where}: {x}" for x in w]
        for i, ms in zip(idx, modes):
            for ft, m in zip(per_frf[i], ms):
                ft.warnings = [x.replace(", mode 0:", f", mode {int(m)}:") for x in ft.warnings]
                ft.mode = int(m)
    for i, frf in enumerate(frfs):
        label = _frf_label(frf.tension_N, frf.sensor, frf.source)
        kept = sorted((ft for ft in per_frf[i] if ft.mode >= 1
                       and (n_modes is None or ft.mode <= n_modes)), key=lambda ft: ft.mode)
        out.extend(kept)
        if n_modes is not None:
            missing = sorted(set(range(1, n_modes + 1)) - {ft.mode for ft in kept})
            if missing:
                out.warnings.append(f"{label}: mode(s) {', '.join(map(str, missing))} of the "
                                    f"{n_modes} asked for were not found or could not be fitted")
    if not out:
        raise ConvergenceError(f"no peak of the {len(frfs)} FRF(s) could be fitted ({skipped} "
                               "skipped): " + " | ".join(out.warnings))
    return out


def _resolution(frf) -> float:
    """Line spacing of an FRF (Hz): peaks of two sensors closer than it are one mode."""
    f = np.asarray(frf.frequency_Hz, float)
    return float(np.median(np.abs(np.diff(f)))) if f.size > 1 else 0.0


def _looks_like_noise(ft, frf=None) -> str:
    """Why an automatically found peak is noise rather than a mode ('' if it is not): its points
    lie far from any circle or sweep it back and forth. A mode's points, even on coarse lines or
    with leakage, lie within a few % of the radius on a monotonic sweep (the noise "peaks" of H1
    outside an excitation band: 12-23 % and a quarter of the steps backwards).

    A peak of an FRF with a coherence whose band lines have a median coherence of at least
    :data:`COHERENT` is a coherent response of the structure, never noise: a light mode on a few
    lines per half-power band, smeared by the window, can lie 13 % off its circle (issue 23: the
    first mode of a shaker record, 62.45 Hz, 4 lines, was dropped as noise); it is fitted, and
    the circle's misfit is warned about."""
    if frf is not None and frf.coherence is not None:
        f = np.asarray(frf.frequency_Hz, float)
        c = np.asarray(frf.coherence, float)
        lo, hi = ft.band_Hz
        inb = (f >= lo) & (f <= hi)
        if inb.any() and float(np.median(c[inb])) >= COHERENT:
            return ""
    rel = ft.circle_rms / ft.radius if ft.radius > 0 else np.inf
    back = float(np.mean(np.diff(ft.theta_deg) < 0)) if ft.theta_deg.size > 1 else 0.0
    if rel > NOISE_CIRCLE_RMS:
        return (f"its points lie {100 * rel:.0f} % of the radius off a circle (noise, not a mode; "
                f"more than {100 * NOISE_CIRCLE_RMS:.0f} %)")
    if back > NOISE_BACKWARD_STEPS:
        return (f"{100 * back:.0f} % of its points sweep the circle backwards (noise, not a mode)")
    return ""


class CircleFits(list):
    """A list of :class:`CircleFit` with the ``warnings`` of :func:`circle_fit` itself (peaks
    skipped), which :func:`circle_fit_result` passes on."""

    def __init__(self, *args):
        super().__init__(*args)
        self.warnings: list = []


def _series_name(fit: CircleFit, i: int) -> str:
    parts = [f"circle_{i:03d}"]
    if fit.tension_N is not None:
        parts.append(f"T{fit.tension_N:g}N")
    if fit.sensor:
        parts.append(re.sub(r"[^\w.+-]", "_", str(fit.sensor)))
    parts.append(f"mode{fit.mode}")
    return "_".join(parts)


def damping_records(fits) -> list[dict]:
    """One dict per (tension, sensor, mode): the columns of the damping table (docs/data.md §4)."""
    return [{"tension_N": ft.tension_N, "sensor": ft.sensor, "mode": ft.mode,
             "frequency_Hz": ft.frequency_Hz, "damping_ratio": ft.damping_ratio,
             "damping_ratio_std": ft.damping_ratio_std, "loss_factor": ft.loss_factor}
            for ft in fits]


def circle_fit_result(fits, *, input_files=None, warnings=None, settings: dict | None = None,
                      command: str = "circle-fit") -> FitResult:
    """A :class:`FitResult` of circle fits, for the writers and the store.

    ``tables``: 'damping' (per tension, sensor, mode: the damping ratio of the surface's diagonal
    mean, equation (12), as measured; the damping ratio of the single-mode angle law fitted to all
    points as the circle model: their difference shows how flat the surface is) and 'frequency'
    (peak-magnitude frequency measured, sweep-rate natural frequency as model: their difference).
    ``groups`` one per fit with parameters frequency, damping_ratio, loss_factor and
    modal_constant_abs; ``extra['circle_fits']`` the records; ``series`` the plotting arrays.
    """
    own = list(getattr(fits, "warnings", []))
    fits = list(fits)
    T = np.array([np.nan if ft.tension_N is None else float(ft.tension_N) for ft in fits])
    S = np.array(["" if ft.sensor is None else str(ft.sensor) for ft in fits], dtype=object)
    M = np.array([int(ft.mode) for ft in fits], dtype=int)
    keys = {"tension_N": T, "sensor": S, "mode": M}
    tables = {
        "damping": Table("damping", dict(keys), [ft.damping_ratio for ft in fits],
                         [ft.loss_factor_angle_fit / 2.0 for ft in fits], "1", "damping_ratio"),
        "frequency": Table("frequency", dict(keys), [ft.frequency_peak_Hz for ft in fits],
                           [ft.frequency_Hz for ft in fits], "Hz", "frequency_Hz"),
    }
    groups = []
    for ft in fits:
        g = {"name": _frf_label(ft.tension_N, ft.sensor, "") + f", mode {ft.mode}",
             "tension_N": ft.tension_N, "sensor": ft.sensor, "mode": ft.mode,
             "source": ft.source,
             "parameters": {
                 "frequency": Parameter("frequency", ft.frequency_Hz, ft.frequency_std_Hz, "Hz"),
                 "damping_ratio": Parameter("damping_ratio", ft.damping_ratio,
                                            ft.damping_ratio_std, "1"),
                 "loss_factor": Parameter("loss_factor", ft.loss_factor, ft.loss_factor_std, "1"),
                 "modal_constant_abs": Parameter("modal_constant_abs", ft.modal_constant_abs,
                                                 float("nan"), MODAL_CONSTANT_UNIT),
             }}
        groups.append(g)
    all_warn = list(warnings or []) + [w for w in own if w not in (warnings or [])]
    for ft in fits:
        all_warn.extend(w for w in ft.warnings if w not in all_warn)
    extra = {"circle_fits": [ft.to_record() for ft in fits]}
    if settings:
        extra["settings"] = dict(settings)
    series = {_series_name(ft, i): ft.arrays() for i, ft in enumerate(fits)}
    n = len(fits)
    return FitResult(command=command, model="circle", tables=tables, groups=groups,
                     series=series, warnings=all_warn, extra=extra,
                     input_files=list(input_files or []),
                     message=f"{n} mode fit{'s' if n != 1 else ''}")


__all__ = ["CircleFit", "CircleFits", "TRUST_COHERENCE", "circle_fit", "circle_fit_mode", "circle_fit_result", "damping_records",
           "find_mode_bands", "fit_circle", "fit_circle_algebraic", "fit_circle_geometric",
           "convert_frf", "noise_floor", "parse_band", "MIN_ANGLE_DEG", "MAX_ANGLE_DEG",
           "ALIKE_DEG", "BAND_FRACTION", "MIN_POINTS"]
