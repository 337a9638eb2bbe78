"""Damped free decay of a 1-DOF system: natural frequency and damping ratio (docs/model.md §4.1).

The reference estimate is a nonlinear least-squares fit of a damped sinusoid with offset,
y(t) = c + A exp(-delta omega0 t) cos(omega_d t + phi) (:func:`beltid.signal.
fit_damped_sinusoids` with one mode), started from the FFT peak and the logarithmic decrement. The logarithmic
decrement and the Hilbert envelope are independent checks. The same model holds for displacement,
velocity and acceleration records (a derivative of a damped sinusoid is one with the same omega0
and delta), so all three are accepted.

Why by hand: scipy has the least-squares engine but no damped-decay estimator with these checks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from beltid.errors import InputError
from beltid.signal.damped_sinusoids import fit_damped_sinusoids


@dataclass
class DecayFit:
    """Result of :func:`fit_decay` (all SI: rad/s, Hz, 1)."""

    omega0: float
    omega0_std: float
    delta: float
    delta_std: float
    cov_omega0_delta: float
    offset: float
    amplitude: float
    rms_residual: float
    snr_dB: float
    logdec_delta: float
    hilbert_delta: float
    fft_frequency_Hz: float
    success: bool
    message: str
    n_samples: int
    t: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    fitted: np.ndarray = field(repr=False)
    envelope: np.ndarray = field(repr=False)
    warnings: list = field(default_factory=list)

    @property
    def frequency_Hz(self) -> float:
        return self.omega0 / (2 * np.pi)

    @property
    def frequency_std_Hz(self) -> float:
        return self.omega0_std / (2 * np.pi)


def fft_peak(t, y, fmin=0.0):
    """Frequency (Hz) of the largest spectral peak of y above fmin: Hann window, 8x zero padding,
    parabolic interpolation of the log magnitude."""
    dt = float(np.median(np.diff(t)))
    n = len(y)
    nfft = int(2 ** np.ceil(np.log2(8 * n)))
    Y = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(n), nfft))
    f = np.fft.rfftfreq(nfft, dt)
    Y[f <= fmin] = 0.0
    Y[0] = 0.0
    k = int(np.argmax(Y))
    if 0 < k < len(Y) - 1 and Y[k - 1] > 0 and Y[k + 1] > 0:
        a, b, c = np.log(Y[k - 1]), np.log(Y[k]), np.log(Y[k + 1])
        den = a - 2 * b + c
        p = 0.5 * (a - c) / den if den != 0 else 0.0
        return float(f[k] + p * (f[1] - f[0]))
    return float(f[k])


def logarithmic_decrement(t, y, f_Hz):
    """Damping ratio from the logarithmic decrement of successive positive peaks of y - mean:
    a line through log(peak) against peak time gives sigma; delta = sigma/omega0. Peaks are
    taken while they stand above 5 % of the first so that noise does not bias the slope."""
    y0 = y - np.median(y)
    dt = float(np.median(np.diff(t)))
    peaks, _ = signal.find_peaks(y0, distance=max(1, int(0.7 / (f_Hz * dt))))
    peaks = peaks[y0[peaks] > 0]
    if len(peaks) < 3:
        return float("nan")
    amp = y0[peaks]
    keep = amp > 0.05 * amp[: max(1, len(amp) // 10 + 1)].max()
    # only the leading run of peaks above the threshold (later ones are noise-dominated)
    stop = np.argmin(keep) if not keep.all() else len(keep)
    peaks, amp = peaks[:stop], amp[:stop]
    if len(peaks) < 3:
        return float("nan")
    slope = np.polyfit(t[peaks], np.log(amp), 1)[0]
    sigma = -slope
    wd = 2 * np.pi * f_Hz
    return float(sigma / np.hypot(wd, sigma))


def hilbert_envelope(y, offset):
    """|analytic signal| of y - offset (the envelope exp(-sigma t) sqrt(a^2 + b^2))."""
    return np.abs(signal.hilbert(y - offset))


def _envelope_delta(t, env, f_Hz):
    """Damping ratio from a line through log(envelope), trimming 10 % at each end (edge effects of
    the Hilbert transform) and stopping where the envelope falls to 5 % of its start."""
    n = len(t)
    i0, i1 = int(0.1 * n), int(0.9 * n)
    e = env[i0:i1]
    tt = t[i0:i1]
    if len(e) < 8:
        return float("nan")
    stop = np.flatnonzero(e < 0.05 * e[0])
    if stop.size:
        e, tt = e[: stop[0]], tt[: stop[0]]
    if len(e) < 8:
        return float("nan")
    sigma = -np.polyfit(tt, np.log(e), 1)[0]
    return float(sigma / np.hypot(2 * np.pi * f_Hz, sigma))


def fit_decay(t, y, *, source="", fmin_Hz=0.0, rel_check=0.2) -> DecayFit:
    """Fit the damped sinusoid with offset (module docstring) to the record (t in s, y in any SI unit).

    1-sigma uncertainties come from the Jacobian at the optimum: cov = s^2 (J^T J)^-1 with
    s^2 = RSS/(n - 5), propagated to omega0 and delta. A fit whose optimiser fails, or whose
    damping is negative, comes back with ``success=False``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) < 16:
        raise InputError(f"only {len(t)} samples; need at least 16 for a decay fit", path=source)
    t0 = t - t[0]
    f_fft = fft_peak(t0, y, fmin_Hz)
    if not np.isfinite(f_fft) or f_fft <= 0:
        raise InputError("no oscillation found in the spectrum", path=source)
    T = t0[-1]
    if f_fft * T < 2:
        raise InputError(f"record covers {f_fft * T:.2g} periods of the {f_fft:.3g} Hz decay; "
                         "need at least 2", path=source)
    d_log = logarithmic_decrement(t0, y, f_fft)
    zeta0 = d_log if np.isfinite(d_log) and d_log > 0 else 1.0 / (2 * np.pi * f_fft * T)
    fit = fit_damped_sinusoids(t0, y, f_fft, zeta0, offset=True, source=source)
    omega0 = float(2 * np.pi * fit.frequencies_Hz[0])
    delta = float(fit.damping_ratios[0])
    sigma = delta * omega0
    C2 = fit.cov[:2, :2] * np.array([[(2 * np.pi) ** 2, 2 * np.pi], [2 * np.pi, 1.0]])
    fitted = fit.fitted
    offset = float(fit.offset)
    r = y - fitted
    s2 = float(r @ r) / max(len(y) - 5, 1)
    amp = float(fit.amplitudes[0])
    env = hilbert_envelope(y, offset)
    d_hil = _envelope_delta(t0, env, omega0 / (2 * np.pi))
    sig_power = np.mean((fitted - offset) ** 2)
    snr = 10 * np.log10(sig_power / s2) if s2 > 0 else np.inf
    success = bool(fit.success) and sigma > 0 and np.all(np.isfinite(C2))
    msg = fit.message if fit.success else f"least squares did not converge: {fit.message}"
    if sigma <= 0:
        msg = f"fitted decay rate {sigma:.3g} 1/s is not positive: the record does not decay"
    warnings = []
    for name, d in (("logarithmic decrement", d_log), ("Hilbert envelope", d_hil)):
        if not np.isfinite(d):
            warnings.append(f"{source}: the {name} check could not be evaluated (too few peaks)")
        elif abs(d - delta) > rel_check * abs(delta) + 3 * np.sqrt(C2[1, 1]):
            warnings.append(f"{source}: damping ratio by {name} {d:.4g} disagrees with the fit "
                            f"{delta:.4g} by {abs(d / delta - 1) * 100:.0f} % (noise, a beat with "
                            "another mode, or a non-exponential decay)")
    if abs(f_fft - omega0 / (2 * np.pi)) > 0.02 * f_fft:
        warnings.append(f"{source}: FFT peak {f_fft:.4g} Hz and fitted {omega0 / 2 / np.pi:.4g} Hz "
                        "differ by more than 2 %")
    return DecayFit(omega0, float(np.sqrt(C2[0, 0])), delta, float(np.sqrt(C2[1, 1])),
                    float(C2[0, 1]), offset, amp, float(np.sqrt(np.mean(r**2))), float(snr),
                    d_log, d_hil, f_fft, success, msg, len(y), t, y, fitted, env, warnings)
