"""Natural frequencies and damping ratios of free responses: sums of exponentially damped sinusoids.

This is the signal-processing core of ``beltid frequencies`` (MODEL.md §4.2: the measured f_1..f_3 at
every tension that equation (11) is fitted to) and of the belt-weight free-decay fit (MODEL.md §4.1:
omega_0 and delta in equation (10)). Pure functions over numpy arrays; nothing here reads files,
prints or knows about the command line.

Signal model (all angular frequencies in rad/s, times in s, amplitudes in the unit of ``y``)::

    y(t) = c + sum_k A_k exp(-zeta_k omega_k tau) cos(omega_dk tau + phi_k),   tau = t - t_ref   (S1)
    omega_dk = omega_k sqrt(1 - zeta_k^2)

``omega_k = 2 pi f_k`` is the **undamped natural** angular frequency, ``omega_dk`` the damped one and
``zeta_k`` the viscous damping ratio, so ``sigma_k = zeta_k omega_k`` is the decay rate (1/s). This is
the free response of a viscously damped linear mode; the frequencies reported everywhere in this module
(``frequencies_Hz``, ``frequency_Hz``) are the undamped natural ones f_k = omega_k / (2 pi), which is
what equation (11) and the eigenvalues of the undamped models predict. (At zeta = 2 % the two differ
by 0.02 %.) Amplitude and phase refer to ``t_ref``, by default the first sample.

Pipeline of :func:`extract_frequencies`, per sensor:

1. zero-padded amplitude spectrum (:func:`amplitude_spectrum`) with a falling half-Hann window
   (keeps the start of the decay, where the information is; see :func:`_window`), peaks
   interpolated by a parabola through the log-magnitude at the three highest bins
   (:func:`interpolate_peaks`);
2. a median-based noise floor (:func:`noise_floor`) and a detection threshold from a false-alarm
   probability (:func:`detection_threshold`): a candidate must stand that far above the floor and
   above the valleys beside it (its prominence, so noise riding on a leakage skirt does not count).
   The same is done on the first 1/2, 1/4 and 1/8 of the record, where a strongly damped mode that
   has died out long before the end stands clearer of the noise;
3. ESPRIT (:func:`esprit`) on the (decimated) record refines each candidate's frequency and gives
   its damping ratio - much better than the spectrum on records only a few periods long;
4. joint nonlinear least squares of (S1) over the whole record (:func:`fit_damped_sinusoids`), which
   gives the final values and their 1-sigma uncertainties s^2 (J^T J)^-1;
5. each fitted mode's own spectral peak is compared with the noise floor of the *residual* spectrum
   (no leakage skirts of the other modes left in it): modes below the threshold are dropped, and the
   residual is searched for peaks the first pass missed; repeat until nothing changes.

Accuracy (tests/identify/test_sinusoids.py): frequency and damping errors are at the Cramer-Rao
bound of white noise and the reported 1-sigma matches it (coverage ~68 %), from 0.1 s records
(4.5 periods of mode 1) to 2 s ones.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sp_fft
from scipy import linalg as sp_linalg
from scipy import signal as sp_signal
from scipy.optimize import OptimizeResult, least_squares
from threadpoolctl import threadpool_limits

from beltid.errors import InputError

__all__ = [
    "amplitude_spectrum",
    "interpolate_peaks",
    "noise_floor",
    "detection_threshold",
    "find_spectral_peaks",
    "SpectralPeaks",
    "esprit",
    "EspritResult",
    "model_order",
    "damped_sinusoids",
    "fit_damped_sinusoids",
    "DampedSinusoidFit",
    "first_estimates",
    "extract_frequencies",
    "FrequencyExtraction",
    "SensorSpectrum",
    "frequencies_result",
    "noise_colour",
]

TWO_PI = 2.0 * np.pi

#: Half-width of the main lobe of each window, in bins of the unpadded record (1/T each); for
#: 'half-hann', which has no nulls, the distance at which two equal peaks are clearly resolved.
MAIN_LOBE_BINS = {"half-hann": 1.5, "boxcar": 1.0, "rect": 1.0, "hann": 2.0, "hamming": 2.0, "blackman": 3.0,
                  "blackmanharris": 4.0, "nuttall": 4.0, "flattop": 5.0}

#: A mode whose spectral peak is below this fraction of the largest one is not reported, whatever the
#: noise floor: no displacement sensor has a dynamic range above 120 dB, and without this limit a
#: noise-free synthetic record would "detect" modes at the level of floating-point round-off.
DYNAMIC_RANGE = 1e-6

_MIN_SAMPLES = 32


def _one_blas_thread(func):
    """Run ``func`` with BLAS limited to one thread. The dense problems here (N x p Jacobians with
    p < 50, Hankel matrices of a few hundred rows) are too small to gain from threads, and on small
    machines thread start-up and spinning made them several times slower (measured: 0.94 s against
    0.34 s for three 20000-sample sensors on 2 cores). Nested calls are harmless."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with threadpool_limits(limits=1, user_api="blas"):
            return func(*args, **kwargs)

    return wrapper

#: Independent looks per 1/T of band when the maximum is taken over a zero-padded (continuous)
#: frequency axis; calibrated on white noise so that the false-alarm rate is the one asked for.
LOOKS_PER_BIN = 3.0


# ---------------------------------------------------------------------------------------------------
# input checks


def _as_signal(y, *, source="", name="signal"):
    y = np.asarray(y, dtype=float)
    where = f"sensor '{name}'" if name else "signal"
    if y.ndim != 1:
        raise InputError(f"{where}: expected a 1-D series, got shape {y.shape}", path=source or None)
    bad = ~np.isfinite(y)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{where}: non-finite value (NaN or inf) at sample {i}",
                         path=source or None, row=i + 1)
    return y


def _check_time(t, *, source=""):
    """Validate the time axis (s): finite, strictly increasing, no gaps (a step over 1.5 median
    steps). Returns ``(t, fs_Hz, jitter)``, jitter the largest relative deviation of a step from
    the median (tolerated: the spectrum and ESPRIT assume uniform steps, the fit uses the times)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise InputError(f"time axis: expected a 1-D series, got shape {t.shape}", path=source or None)
    if t.size < _MIN_SAMPLES:
        raise InputError(f"record too short: {t.size} samples, at least {_MIN_SAMPLES} are needed",
                         path=source or None)
    bad = ~np.isfinite(t)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"time axis: non-finite value at sample {i}", path=source or None,
                         column="time_s")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0)) + 1
        raise InputError(f"time axis is not strictly increasing at sample {i}", path=source or None,
                         column="time_s")
    dt_med = float(np.median(dt))
    dev = np.abs(dt - dt_med) / dt_med
    if (dev > 0.5).any():
        i = int(np.argmax(dev > 0.5)) + 1
        raise InputError(f"time axis is not uniformly sampled (step {dt[i - 1]:.6g} s against "
                         f"median {dt_med:.6g} s at sample {i}): gaps are not allowed",
                         path=source or None, column="time_s")
    return t, 1.0 / dt_med, float(dev.max())


def _check_not_constant(y, *, source="", name="signal"):
    scale = float(np.max(np.abs(y)))
    if np.ptp(y) <= 1e-12 * max(scale, np.finfo(float).tiny) or scale == 0.0:
        where = f"sensor '{name}'" if name else "signal"
        raise InputError(f"{where}: the signal is constant: no free response to analyse",
                         path=source or None)


# ---------------------------------------------------------------------------------------------------
# spectrum, peaks, noise floor


def _window(name, n):
    """Spectral window of ``n`` samples: any scipy window name, or 'half-hann'.

    'half-hann' = (1 + cos(pi n / N)) / 2, the falling half of a Hann window: it keeps the start of a
    free response (where its amplitude, and so its information, is largest) and tapers the end. The
    magnitude of its transform falls monotonically (no sidelobes to take for peaks). A full Hann
    window throws the start away: for a mode that decays within the record it loses most of the
    signal, and weakly damped higher modes then sink below the floor.
    """
    if name == "half-hann":
        return 0.5 * (1.0 + np.cos(np.pi * np.arange(n) / n))
    name = "boxcar" if name in ("rect", "rectangular", None) else name
    return sp_signal.get_window(name, n, fftbins=True)


def amplitude_spectrum(y, fs, *, window="hann", pad=8, detrend="mean"):
    """Single-sided amplitude spectrum of ``y`` (last axis), windowed and zero-padded.

    Scaled so that a stationary sinusoid A cos(2 pi f t) reads A at its peak (amplitude, in the unit
    of ``y``, against frequency in Hz): |X(f)| * 2 / sum(w). ``pad``: the FFT length is at least
    ``pad`` times the record (then rounded up to a fast length), for a smooth curve to interpolate.
    ``detrend``: 'mean', 'linear' or None, removed before windowing. Works on stacked records
    (shape (..., N)). Returns ``(frequency_Hz, amplitude)``.
    """
    y = np.asarray(y, dtype=float)
    n = y.shape[-1]
    if detrend == "mean":
        y = y - y.mean(axis=-1, keepdims=True)
    elif detrend == "linear":
        y = sp_signal.detrend(y, axis=-1, type="linear")
    w = _window(window, n)
    nfft = sp_fft.next_fast_len(int(max(1, pad)) * n, real=True)
    spec = sp_fft.rfft(y * w, n=nfft, axis=-1)
    amp = np.abs(spec) * (2.0 / w.sum())
    f = sp_fft.rfftfreq(nfft, d=1.0 / fs)
    return f, amp


def interpolate_peaks(f, amp, idx):
    """Peak frequency (Hz) and height by a parabola through log|X| at bins ``idx - 1, idx, idx + 1``.

    On a Hann-windowed spectrum padded 8 times the bias of this estimator is well under 1e-3 of a
    bin. ``idx`` (array of local-maximum indices, not at the ends) -> ``(f_peak, amp_peak)``.
    """
    idx = np.atleast_1d(np.asarray(idx, dtype=int))
    tiny = np.finfo(float).tiny
    la, lb, lc = (np.log(np.maximum(amp[idx + j], tiny)) for j in (-1, 0, 1))
    den = la - 2.0 * lb + lc
    safe = np.where(den < 0, den, -1.0)
    delta = np.where(den < 0, 0.5 * (la - lc) / safe, 0.0)
    delta = np.clip(delta, -0.5, 0.5)
    df = f[1] - f[0]
    return f[idx] + delta * df, np.exp(lb - 0.25 * (la - lc) * delta)


def noise_floor(f, amp, *, mask=None, n_blocks=None, record_s=None):
    """Median-based noise floor of an amplitude spectrum, in the unit of ``amp``, at every ``f``.

    The frequency axis is cut into ``n_blocks`` equal blocks; in each, the median of the bins not in
    ``mask`` (bins belonging to peaks) is taken and the floor is interpolated between block centres
    in log amplitude, so a coloured (frequency-dependent) noise floor is followed. The median of white
    noise's amplitude spectrum (Rayleigh distributed) sits 1.6 dB below its RMS: the floor is the
    *typical* noise amplitude, and a peak ``k`` times above it has false-alarm probability 2^(-k^2)
    per independent bin (see :func:`detection_threshold`). Blocks where fewer than a quarter of the
    bins are free take the values of their neighbours. ``n_blocks`` defaults to about one block per
    32 independent (1/T-spaced) bins, at most 32; ``record_s`` is the record length T.
    """
    f = np.asarray(f, dtype=float)
    amp = np.asarray(amp, dtype=float)
    n = amp.size
    free = np.ones(n, bool) if mask is None else ~np.asarray(mask, bool)
    if not free.any():
        free = np.ones(n, bool)
    if n_blocks is None:
        n_indep = n if record_s is None else max(1.0, (f[-1] - f[0]) * record_s)
        n_blocks = int(np.clip(n_indep // 32, 1, 32))
    n_blocks = max(1, min(int(n_blocks), n))
    edges = np.linspace(0, n, n_blocks + 1).astype(int)
    tiny = np.finfo(float).tiny
    centres, levels = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):  # loop over <= 32 blocks, not over samples
        sel = free[lo:hi]
        if hi > lo and sel.sum() >= max(1, 0.25 * (hi - lo)):
            centres.append(0.5 * (f[lo] + f[hi - 1]))
            levels.append(np.log(max(float(np.median(amp[lo:hi][sel])), tiny)))
    if not centres:
        return np.full(n, max(float(np.median(amp[free])), tiny))
    return np.exp(np.interp(f, centres, levels))


def detection_threshold(n_bins, p_false_alarm=0.01):
    """Ratio peak / median noise floor above which a peak is reported (dimensionless).

    For white noise each independent bin of the amplitude spectrum is Rayleigh distributed, with
    P(|X| > k * median) = 2^(-k^2). Requiring at most ``p_false_alarm`` false peaks over ``n_bins``
    bins of width 1/T (the band width times the record length T) gives
    k = sqrt(log2(n_looks * n_bins / p)), where n_looks = LOOKS_PER_BIN = 3 accounts for the
    maximum being taken over a zero-padded, continuous frequency axis (calibrated on white noise:
    1.2, 0.8, 0.4 % false alarms for 500, 5000, 20000 samples at p = 1 %). About 4.4 (13 dB) for
    1000 bins and p = 1 %.
    """
    return float(np.sqrt(np.log2(LOOKS_PER_BIN * max(float(n_bins), 1.0) / p_false_alarm)))


@dataclass
class SpectralPeaks:
    """Peaks of an amplitude spectrum: interpolated frequency (Hz), height, floor there, height/floor."""

    frequency_Hz: np.ndarray
    amplitude: np.ndarray
    floor: np.ndarray
    snr: np.ndarray

    def __len__(self):
        return len(self.frequency_Hz)


def find_spectral_peaks(f, amp, floor, *, threshold, fmin=0.0, fmax=np.inf, min_separation_Hz=0.0,
                        sidelobe_guard_Hz=0.0, sidelobe_level=10 ** (-25 / 20), prominence_window_Hz=None,
                        max_peaks=None):
    """Local maxima of ``amp`` in [fmin, fmax] that exceed ``threshold * floor`` (threshold: scalar or
    per bin).

    With ``prominence_window_Hz`` the peak's prominence (its height above the higher of the lowest
    points on either side, searched up to that distance) must exceed ``threshold * floor`` too.
    Within ``min_separation_Hz`` only the highest local maximum is kept. A maximum within
    ``sidelobe_guard_Hz`` of a higher peak and below ``sidelobe_level`` times it (Hann's first
    sidelobe is at -31 dB) is taken for a sidelobe and dropped; a real weak mode that close to a
    strong one is found later in the residual spectrum, where the strong mode has been subtracted.
    Returns :class:`SpectralPeaks` sorted by frequency (at most ``max_peaks``, the highest).
    """
    f = np.asarray(f)
    amp = np.asarray(amp)
    inner = np.arange(1, amp.size - 1)
    is_max = (amp[inner] > amp[inner - 1]) & (amp[inner] >= amp[inner + 1])
    idx = inner[is_max]
    thr = np.broadcast_to(np.asarray(threshold, dtype=float), amp.shape)
    idx = idx[(f[idx] >= fmin) & (f[idx] <= fmax) & (amp[idx] > thr[idx] * floor[idx])]
    if idx.size and prominence_window_Hz:
        # the peak must also stand threshold * floor above the higher of the valleys on either side
        # (its prominence): a noise ripple riding on the leakage skirt of a strong mode does not
        wlen = 2 * int(np.ceil(prominence_window_Hz / (f[1] - f[0]))) + 1
        prom = sp_signal.peak_prominences(amp, idx, wlen=wlen)[0]
        idx = idx[prom > thr[idx] * floor[idx]]
    if idx.size == 0:
        e = np.empty(0)
        return SpectralPeaks(e, e, e, e)
    fp, ap = interpolate_peaks(f, amp, idx)
    order = np.argsort(ap)[::-1]
    keep = []
    for j in order:  # greedy over the (few) candidate peaks
        close = [i for i in keep if abs(fp[i] - fp[j]) < max(min_separation_Hz, sidelobe_guard_Hz)]
        if any(abs(fp[i] - fp[j]) < min_separation_Hz for i in close):
            continue
        if any(ap[j] < sidelobe_level * ap[i] for i in close):
            continue
        keep.append(j)
        if max_peaks is not None and len(keep) >= max_peaks:
            break
    keep = np.array(sorted(keep, key=lambda i: fp[i]), dtype=int)
    fl = floor[idx[keep]]
    return SpectralPeaks(fp[keep], ap[keep], fl, ap[keep] / fl)


# ---------------------------------------------------------------------------------------------------
# ESPRIT


@dataclass
class EspritResult:
    """Poles of a sum of damped exponentials, by ESPRIT.

    ``poles`` s_k (1/s, complex: x(t) = sum_k h_k exp(s_k t)); for the oscillating ones (Im s > 0)
    ``frequencies_Hz`` = |s|/(2 pi) (undamped natural), ``damped_frequencies_Hz`` = Im s/(2 pi),
    ``damping_ratios`` = -Re s/|s|, sorted by frequency. ``singular_values`` of the Hankel matrix,
    ``order`` the number of exponentials used (two per real mode, one per real pole such as an offset),
    ``fs_Hz`` and ``decimation`` of the data actually analysed.
    """

    frequencies_Hz: np.ndarray
    damped_frequencies_Hz: np.ndarray
    damping_ratios: np.ndarray
    poles: np.ndarray
    singular_values: np.ndarray
    order: int
    fs_Hz: float
    decimation: int


def model_order(singular_values, *, noise_sigma=None, shape=None, max_order=None):
    """Number of exponentials from the singular values of a data Hankel matrix.

    With ``noise_sigma`` (std of white noise in the data) and the Hankel ``shape`` (L, M): the count of
    singular values above 1.2 sigma (sqrt(L) + sqrt(M)), a little above the largest singular value of
    an L x M matrix of such noise. Otherwise: where log singular value drops most (largest gap)
    among the first ``max_order`` + 1.
    """
    sv = np.asarray(singular_values, dtype=float)
    cap = sv.size - 1 if max_order is None else min(int(max_order), sv.size - 1)
    if noise_sigma is not None and shape is not None:
        thr = 1.2 * noise_sigma * (np.sqrt(shape[0]) + np.sqrt(shape[1]))
        return int(np.clip(np.sum(sv > thr), 1, cap))
    s = np.log(np.maximum(sv[: cap + 1], np.finfo(float).tiny * 1e10))
    if s.size < 2:
        return 1
    return int(np.argmax(s[:-1] - s[1:]) + 1)


def _decimate(y, fs, q):
    """Low-pass (linear-phase FIR, 'valid' part only: no edge transients) and keep every q-th sample."""
    if q <= 1:
        return y, fs
    taps = sp_signal.firwin(16 * q + 1, 0.8 / q)
    yf = sp_signal.oaconvolve(y, taps, mode="valid")
    return yf[::q], fs / q


@_one_blas_thread
def esprit(y, fs, order=None, *, fmax=None, n_max=1536, noise_sigma=None, max_order=40):
    """ESPRIT estimate of the poles of a sum of damped exponentials in the uniformly sampled ``y``.

    ``fs`` in Hz. Records longer than ``n_max`` samples are first decimated (when ``fmax``, the highest
    frequency of interest in Hz, allows: down to about 4 fmax) and then cut to their first ``n_max``
    samples, where a free decay is strongest; the poles do not depend on where the record starts.
    The Hankel matrix has L = min(n/3, max(4 order, 128)) rows; its ``order`` leading left singular
    vectors span the signal
    subspace, and the poles are the eigenvalues of the least-squares shift-invariance matrix.
    ``order=None`` picks it by :func:`model_order`. A real mode needs two exponentials and an offset one.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    q = 1
    if fmax is not None and n > n_max:
        q = int(max(1, min(np.floor(fs / (4.0 * fmax)), np.ceil(n / n_max))))
    yd, fsd = _decimate(y, fs, q)
    if noise_sigma is not None and q > 1:
        noise_sigma = noise_sigma * np.sqrt(0.8 / q)  # the FIR keeps 0.8/q of the white-noise band
    yd = yd[:n_max]
    nd = yd.size
    # Hankel rows: n/3 is best for accuracy, but the SVD costs L^2 M; a few times the order is
    # plenty for start values and keeps this fast
    L = max(2, min(nd // 3, max(4 * (order or max_order), 128)))
    H = np.lib.stride_tricks.sliding_window_view(yd, nd - L + 1)  # L x M Hankel (a view)
    # left singular vectors of H = those of R^T, H^T = Q R: as accurate as an SVD of H (no squared
    # condition number as with H H^T) and several times faster for a wide H
    R = sp_linalg.qr(H.T, mode="r", check_finite=False)[0][: H.shape[0]]
    U, sv, _ = sp_linalg.svd(R.T, check_finite=False)
    if order is None:
        order = model_order(sv, noise_sigma=noise_sigma, shape=H.shape, max_order=max_order)
    order = int(np.clip(order, 1, L - 1))
    Us = U[:, :order]
    phi, *_ = np.linalg.lstsq(Us[:-1], Us[1:], rcond=None)
    z = np.linalg.eigvals(phi)
    z = z[np.abs(z) > 0]
    s = np.log(z) * fsd
    osc = s.imag > 0
    so = s[osc]
    wn = np.abs(so)
    order_f = np.argsort(wn)
    so, wn = so[order_f], wn[order_f]
    return EspritResult(
        frequencies_Hz=wn / TWO_PI,
        damped_frequencies_Hz=so.imag / TWO_PI,
        damping_ratios=-so.real / wn,
        poles=s,
        singular_values=sv,
        order=order,
        fs_Hz=fsd,
        decimation=q,
    )


# ---------------------------------------------------------------------------------------------------
# damped sinusoids: model and nonlinear least squares


def damped_sinusoids(t, frequencies_Hz, damping_ratios, amplitudes, phases_rad, offset=0.0, t_ref=None):
    """Evaluate (S1): c + sum_k A_k exp(-zeta_k w_k tau) cos(w_dk tau + phi_k), tau = t - t_ref.

    ``frequencies_Hz`` undamped natural (w_k = 2 pi f_k, w_dk = w_k sqrt(1 - zeta_k^2)); ``t_ref``
    defaults to t[0]. Scalars or arrays of equal length K; returns an array like ``t``.
    """
    t = np.asarray(t, dtype=float)
    f, z, A, ph = (np.atleast_1d(np.asarray(v, dtype=float))
                   for v in (frequencies_Hz, damping_ratios, amplitudes, phases_rad))
    tau = t - (t.flat[0] if t_ref is None else t_ref)
    wn = TWO_PI * f
    wd = wn * np.sqrt(1.0 - z**2)
    arg = np.multiply.outer(tau, wd) + ph
    return offset + (A * np.exp(-np.multiply.outer(tau, z * wn)) * np.cos(arg)).sum(axis=-1)


class DampedSinusoidFit(OptimizeResult):
    """Result of :func:`fit_damped_sinusoids` (an ``OptimizeResult``: a dict with attribute access).

    Per mode k (arrays of length K, sorted as the start values were given):

    ``frequencies_Hz`` / ``frequencies_Hz_std``   undamped natural frequency f_k (Hz) and 1-sigma
    ``damped_frequencies_Hz``                     omega_dk / (2 pi)
    ``damping_ratios`` / ``damping_ratios_std``   zeta_k (1), may come out negative for a growing signal
    ``decay_rates`` / ``decay_rates_std``         sigma_k = zeta_k omega_k (1/s)
    ``amplitudes`` / ``amplitudes_std``           A_k at ``t_ref``, unit of y
    ``phases_rad`` / ``phases_rad_std``           phi_k at ``t_ref`` (rad, in (-pi, pi])

    and ``offset`` / ``offset_std`` (c, unit of y; 0 when not fitted), ``residuals`` y - model,
    ``fitted`` the model at t, ``noise_std`` s = sqrt(RSS / (N - p)), ``cov`` the covariance of
    ``names`` = [f_1, zeta_1, A_1, phi_1, ..., c] (the 1-sigma values are its square-rooted diagonal),
    ``x`` / ``x_cov`` the internal parameters (omega_d, sigma, a, b per mode, c) and their
    covariance, ``t_ref``, ``success``, ``status``, ``message``, ``nfev``, ``at_bound`` (per mode: a
    frequency or decay bound is active, so its std is not meaningful).
    """


def _design(tau, wd, sig):
    """E cos, E sin blocks (N x K) of the linear part of (S1) in the a, b parametrisation."""
    arg = np.multiply.outer(tau, wd)
    E = np.exp(-np.multiply.outer(tau, sig))
    return E * np.cos(arg), E * np.sin(arg)


def _unpack(x, K, offset):
    p = x[: 4 * K].reshape(K, 4)
    return p[:, 0], p[:, 1], p[:, 2], p[:, 3], (x[4 * K] if offset else 0.0)


@_one_blas_thread
def fit_damped_sinusoids(t, y, f0, zeta0=0.01, offset=True, *, t_ref=None, max_shift_Hz=None,
                         max_nfev=None, source="", name=""):
    """Nonlinear least-squares fit of (S1) to ``y(t)``: frequencies, damping ratios, amplitudes, phases.

    ``f0`` (Hz, undamped natural) and ``zeta0`` (scalar or per mode) are the start values; the
    frequencies must be within about 1/(2 T_eff) of the optimum, T_eff = min(T, 1/sigma), as a
    zero-padded spectrum peak or :func:`esprit` gives them (:func:`first_estimates` does both).
    Amplitudes and phases need no start: they are solved linearly for the start frequencies.

    Internally each mode is y_k = exp(-sigma tau) (a cos(omega_d tau) + b sin(omega_d tau)), with
    A = hypot(a, b), phi = atan2(-b, a), omega = hypot(omega_d, sigma), zeta = sigma/omega; this is
    well conditioned (no phase wrap, no singularity at A = 0) and its Jacobian is analytic. The
    problem is solved by scipy.optimize.least_squares (Levenberg-Marquardt, or the trust-region
    reflective method when ``max_shift_Hz`` bounds each damped frequency to start +- shift), scaled by
    the Jacobian's column norms. The covariance is s^2 (J^T J)^-1 with s^2 = RSS/(N - p), computed by
    an SVD of the column-scaled Jacobian and carried to (f, zeta, A, phi) by the delta method: honest
    for white noise; coloured (e.g. low-pass filtered) noise makes it optimistic.

    Does not need uniform sampling. Returns a :class:`DampedSinusoidFit`. Raises
    :class:`~beltid.errors.InputError` for NaN, mismatched lengths, too few samples or a constant y.
    """
    t = np.asarray(t, dtype=float)
    y = _as_signal(y, source=source, name=name)
    if t.shape != y.shape:
        raise InputError(f"time axis ({t.size} samples) and signal ({y.size}) differ in length",
                         path=source or None)
    f0 = np.atleast_1d(np.asarray(f0, dtype=float))
    K = f0.size
    zeta0 = np.broadcast_to(np.asarray(zeta0, dtype=float), (K,)).copy()
    p = 4 * K + int(bool(offset))
    if t.size < max(_MIN_SAMPLES, p + 2):
        raise InputError(f"record too short: {t.size} samples for {p} parameters", path=source or None)
    if not np.all(np.isfinite(t)):
        raise InputError("time axis: non-finite value", path=source or None, column="time_s")
    _check_not_constant(y, source=source, name=name)
    if np.any(f0 <= 0) or not np.all(np.isfinite(f0)):
        raise InputError(f"start frequencies must be positive and finite, got {f0}")

    tr = float(t[0] if t_ref is None else t_ref)
    tau = t - tr
    ys = float(np.max(np.abs(y - np.mean(y)))) or 1.0  # work on y/ys: amplitudes O(1)
    yn = y / ys

    wn0 = TWO_PI * f0
    wd0 = wn0 * np.sqrt(np.clip(1.0 - zeta0**2, 1e-6, None))
    sg0 = zeta0 * wn0
    C, S = _design(tau, wd0, sg0)
    B = np.hstack([C, S] + ([np.ones((tau.size, 1))] if offset else []))
    lin, *_ = np.linalg.lstsq(B, yn, rcond=None)
    x0 = np.empty(p)
    x0[0:4 * K:4], x0[1:4 * K:4], x0[2:4 * K:4], x0[3:4 * K:4] = wd0, sg0, lin[:K], lin[K:2 * K]
    if offset:
        x0[-1] = lin[-1]

    def model_parts(x):
        wd, sg, a, b, c = _unpack(x, K, offset)
        C, S = _design(tau, wd, sg)
        return wd, sg, a, b, c, C, S

    def fun(x):
        _, _, a, b, c, C, S = model_parts(x)
        return C @ a + S @ b + c - yn

    def jac(x):
        wd, sg, a, b, _, C, S = model_parts(x)
        m = C * a + S * b                       # N x K: each mode's contribution
        J = np.empty((tau.size, p))
        J[:, 0:4 * K:4] = tau[:, None] * (S * (-a) + C * b)   # d/d omega_d
        J[:, 1:4 * K:4] = -tau[:, None] * m                    # d/d sigma
        J[:, 2:4 * K:4] = C                                    # d/d a
        J[:, 3:4 * K:4] = S                                    # d/d b
        if offset:
            J[:, -1] = 1.0
        return J

    if max_shift_Hz is not None:
        shift = TWO_PI * np.broadcast_to(np.asarray(max_shift_Hz, dtype=float), (K,))
        lo = np.full(p, -np.inf)
        hi = np.full(p, np.inf)
        lo[0:4 * K:4], hi[0:4 * K:4] = np.maximum(wd0 - shift, 1e-9 * wd0), wd0 + shift
        lo[1:4 * K:4], hi[1:4 * K:4] = -0.1 * wd0, 0.7 * wd0
        span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
        x0 = np.clip(x0, lo + 1e-9 * span, hi - 1e-9 * span)
        res = least_squares(fun, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac",
                            ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=max_nfev or 200 * p)
        tol = 1e-6 * (hi - lo)
        act = (np.abs(res.x - lo) < tol) | (np.abs(hi - res.x) < tol)
        at_bound = (act[0:4 * K:4] | act[1:4 * K:4])
    else:
        res = least_squares(fun, x0, jac=jac, method="lm", x_scale="jac",
                            ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=max_nfev or 100 * (p + 1))
        at_bound = np.zeros(K, bool)

    x = res.x
    r = res.fun
    J = jac(x)
    dof = max(tau.size - p, 1)
    s2 = float(r @ r) / dof
    # covariance of x via an SVD of the column-scaled Jacobian (the scales differ by many decades)
    cn = np.linalg.norm(J, axis=0)
    cn[cn == 0] = 1.0
    _, sv, Vt = np.linalg.svd(J / cn, full_matrices=False)
    sv = np.maximum(sv, sv[0] * 1e-12)
    cov_x = s2 * ((Vt.T / sv**2) @ Vt) / np.outer(cn, cn)

    wd, sg, a, b, c = _unpack(x, K, offset)
    wn = np.hypot(wd, sg)
    A = np.hypot(a, b)
    Asafe = np.where(A > 0, A, np.finfo(float).tiny)
    # delta method: G = d(f, zeta, A, phi, c) / d(omega_d, sigma, a, b, c), block diagonal per mode
    G = np.zeros((p, p))
    for k in range(K):  # loop over modes (a handful), not samples
        i = 4 * k
        G[i, i], G[i, i + 1] = wd[k] / (TWO_PI * wn[k]), sg[k] / (TWO_PI * wn[k])
        G[i + 1, i], G[i + 1, i + 1] = -sg[k] * wd[k] / wn[k] ** 3, wd[k] ** 2 / wn[k] ** 3
        G[i + 2, i + 2], G[i + 2, i + 3] = a[k] / Asafe[k], b[k] / Asafe[k]
        G[i + 3, i + 2], G[i + 3, i + 3] = b[k] / Asafe[k] ** 2, -a[k] / Asafe[k] ** 2
    if offset:
        G[-1, -1] = 1.0
    cov = G @ cov_x @ G.T
    unit = np.ones(p)
    unit[2:4 * K:4] = ys
    if offset:
        unit[-1] = ys
    cov = cov * np.outer(unit, unit)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    unit_x = np.ones(p)
    unit_x[2:4 * K:4] = unit_x[3:4 * K:4] = ys
    if offset:
        unit_x[-1] = ys
    names = [f"{q}_{k + 1}" for k in range(K) for q in ("f", "zeta", "A", "phi")] + (["c"] if offset else [])

    ok = bool(res.success) and np.all(np.isfinite(std))
    return DampedSinusoidFit(
        frequencies_Hz=wn / TWO_PI, frequencies_Hz_std=std[0:4 * K:4],
        damped_frequencies_Hz=wd / TWO_PI,
        damping_ratios=sg / wn, damping_ratios_std=std[1:4 * K:4],
        decay_rates=sg.copy(), decay_rates_std=np.sqrt(np.clip(np.diag(cov_x)[1:4 * K:4], 0, None)),
        amplitudes=A * ys, amplitudes_std=std[2:4 * K:4],
        phases_rad=np.arctan2(-b, a), phases_rad_std=std[3:4 * K:4],
        offset=float(c) * ys if offset else 0.0, offset_std=float(std[-1]) if offset else 0.0,
        residuals=-r * ys, fitted=(yn + r) * ys, noise_std=np.sqrt(s2) * ys,
        cov=cov, names=names, x=x * unit_x, x_cov=cov_x * np.outer(unit_x, unit_x), t_ref=tr,
        at_bound=at_bound,
        success=ok, status=res.status, nfev=res.nfev,
        message=f"{res.message} (covariance not finite)" if res.success and not ok else res.message,
    )


@_one_blas_thread
def first_estimates(t, y, n_modes=1, fmin=None, fmax=None, *, window="half-hann", pad=8):
    """Start values (f0 in Hz, undamped; zeta0) of the ``n_modes`` strongest spectral peaks in
    [fmin, fmax], refined by ESPRIT, sorted by frequency; for :func:`fit_damped_sinusoids`.

    ``t`` uniform (s). Returns ``(f0, zeta0)`` arrays (possibly shorter than ``n_modes`` if fewer
    peaks stand above the noise floor; empty if none).
    """
    t, fs, _ = _check_time(t)
    y = _as_signal(y)
    _check_not_constant(y)
    T = t.size / fs
    fmin = 1.5 / T if fmin is None else fmin
    fmax = 0.45 * fs if fmax is None else fmax
    spec = _spectrum_stage(y, fs, T, fmin, fmax, window=window, pad=pad, p_false_alarm=0.01)
    pk = spec.peaks
    if len(pk) > n_modes:
        sel = np.sort(np.argsort(pk.amplitude)[::-1][:n_modes])
        pk = SpectralPeaks(pk.frequency_Hz[sel], pk.amplitude[sel], pk.floor[sel], pk.snr[sel])
    f0, z0 = _refine_by_esprit(y, fs, T, pk.frequency_Hz, fmax_fit=min(0.45 * fs, 1.5 * fmax),
                               lobe_Hz=spec.lobe_Hz)
    return f0, z0


# ---------------------------------------------------------------------------------------------------
# extraction of span natural frequencies


@dataclass
class SensorSpectrum:
    """What :mod:`beltid.report.plot_spectrum` draws for one sensor.

    ``frequency_Hz``/``amplitude``: the windowed, zero-padded spectrum of the record (unit of the
    signal, m); ``noise_floor``: the median noise floor from the fit residual (same unit);
    ``threshold``: detection ratio over the floor; ``peak_*``: the reported modes (undamped natural
    frequency, spectrum height there, mode number).
    """

    sensor: str
    frequency_Hz: np.ndarray
    amplitude: np.ndarray
    noise_floor: np.ndarray
    threshold: float
    peak_frequency_Hz: np.ndarray
    peak_amplitude: np.ndarray
    peak_mode: np.ndarray
    fmin: float
    fmax: float


@dataclass
class FrequencyExtraction:
    """Natural frequencies per (sensor, mode), long format, from :func:`extract_frequencies`.

    Row arrays: ``sensor``, ``mode`` (span mode number 1, 2, ...), ``frequency_Hz`` (undamped natural)
    and ``uncertainty_Hz`` (1-sigma), ``damping_ratio`` and ``damping_ratio_std``, ``amplitude``
    (initial amplitude at the first sample, unit of the signal: m), ``snr`` (the mode's own spectral
    peak over the residual noise floor). ``warnings``: strings for the caller to show. ``spectra``
    (sensor -> :class:`SensorSpectrum`) and ``fits`` (sensor -> :class:`DampedSinusoidFit`, all the
    modes fitted, including any outside [fmin, fmax]) for plots and checks.
    """

    sensor: np.ndarray
    mode: np.ndarray
    frequency_Hz: np.ndarray
    uncertainty_Hz: np.ndarray
    damping_ratio: np.ndarray
    damping_ratio_std: np.ndarray
    amplitude: np.ndarray
    snr: np.ndarray
    numbering: str = "rank"
    warnings: list = field(default_factory=list)
    spectra: dict = field(default_factory=dict)
    fits: dict = field(default_factory=dict)

    def __len__(self):
        return len(self.frequency_Hz)

    def records(self) -> list[dict]:
        """One dict per row (plain Python scalars)."""
        return [dict(sensor=str(self.sensor[i]), mode=int(self.mode[i]),
                     frequency_Hz=float(self.frequency_Hz[i]), uncertainty_Hz=float(self.uncertainty_Hz[i]),
                     damping_ratio=float(self.damping_ratio[i]),
                     damping_ratio_std=float(self.damping_ratio_std[i]),
                     amplitude=float(self.amplitude[i]), snr=float(self.snr[i]))
                for i in range(len(self))]

    def select(self, sensor) -> "FrequencyExtraction":
        """The rows of one sensor."""
        m = self.sensor == sensor
        return FrequencyExtraction(*(getattr(self, k)[m] for k in _ROW_FIELDS), numbering=self.numbering,
                                   warnings=list(self.warnings), spectra=self.spectra, fits=self.fits)

    def to_frequency_table(self, tension_N, source=""):
        """As a :class:`beltid.io.types.FrequencyTable` (DATA.md §2) at span force ``tension_N`` (N)."""
        from beltid.io.types import FrequencyTable

        n = len(self)
        return FrequencyTable(tension_N=np.full(n, float(tension_N)), mode=self.mode.copy(),
                              frequency_Hz=self.frequency_Hz.copy(), sensor=self.sensor.copy(),
                              uncertainty_Hz=self.uncertainty_Hz.copy(), source=source)


_ROW_FIELDS = ("sensor", "mode", "frequency_Hz", "uncertainty_Hz", "damping_ratio", "damping_ratio_std",
               "amplitude", "snr")


@dataclass
class _SpectrumStage:
    f: np.ndarray
    amp: np.ndarray
    floor: np.ndarray
    threshold: float
    peaks: SpectralPeaks
    lobe_Hz: float


def _spectrum_stage(y, fs, T, fmin, fmax, *, window, pad, p_false_alarm, max_peaks=None):
    """Spectrum, noise floor (masking the peaks' lobes), threshold and candidate peaks in [fmin, fmax]."""
    f, amp = amplitude_spectrum(y, fs, window=window, pad=pad)
    lobe_Hz = MAIN_LOBE_BINS.get(window, 2.0) / T
    thr = detection_threshold((fmax - fmin) * T, p_false_alarm)
    band = (f >= min(fmin, 1.0 / T)) & (f <= fs / 2)
    floor0 = np.full_like(amp, np.median(amp[band]))
    mask = _peak_mask(f, amp > thr * floor0, lobe_Hz)
    floor = noise_floor(f, amp, mask=mask, record_s=T)
    peaks = find_spectral_peaks(f, amp, floor, threshold=thr, fmin=fmin, fmax=fmax,
                                min_separation_Hz=0.75 * lobe_Hz, sidelobe_guard_Hz=6.0 * lobe_Hz,
                                prominence_window_Hz=6.0 * lobe_Hz, max_peaks=max_peaks)
    return _SpectrumStage(f, amp, floor, thr, peaks, lobe_Hz)


def _peak_mask(f, above, lobe_Hz):
    """Bins above a threshold, widened by a main-lobe half-width on each side (vectorised dilation)."""
    if not above.any():
        return above
    df = f[1] - f[0]
    w = max(1, int(np.ceil(lobe_Hz / df)))
    c = np.convolve(above.astype(float), np.ones(2 * w + 1), mode="same")
    return c > 0.5


def _refine_by_esprit(y, fs, T, f_peaks, *, fmax_fit, lobe_Hz, extra_order=4):
    """ESPRIT start values near each spectral peak: (f0, zeta0). Peaks without a nearby ESPRIT pole
    keep their spectral frequency and a damping start from the record length."""
    f_peaks = np.asarray(f_peaks, dtype=float)
    K = f_peaks.size
    zeta_default = np.full(K, 0.01)
    if K == 0:
        return f_peaks, zeta_default
    try:
        es = esprit(y, fs, order=2 * K + 1 + extra_order, fmax=fmax_fit)
    except (np.linalg.LinAlgError, ValueError):
        return f_peaks, zeta_default
    f0, z0 = f_peaks.copy(), zeta_default
    if es.frequencies_Hz.size:
        plausible = (es.damping_ratios > -0.05) & (es.damping_ratios < 0.5)
        fe, ze = es.frequencies_Hz[plausible], es.damping_ratios[plausible]
        if fe.size:
            d = np.abs(np.subtract.outer(f_peaks, fe))
            j = np.argmin(d, axis=1)
            near = d[np.arange(K), j] < lobe_Hz
            f0 = np.where(near, fe[j], f_peaks)
            z0 = np.where(near, np.clip(ze[j], 1e-4, 0.3), zeta_default)
    return f0, z0


@dataclass
class _Segment:
    """The first ``n`` samples of a record, with the detection settings for that length."""

    n: int
    T: float
    lobe: float
    fit_lo: float
    thr_band: float
    thr_fit: float

    def threshold_at(self, f, fmin, fmax):
        return np.where((f >= fmin) & (f <= fmax), self.thr_band, self.thr_fit)


def _segments(N, fs, fmin, fmax, window, p_false_alarm, levels=4, min_samples=128):
    """The record and its first halves: 1, 1/2, 1/4, 1/8 of it (as long as >= ``min_samples``).

    A strongly damped mode has died out long before the end of a long record, while the noise goes
    on: its peak in the spectrum of the whole record can sink below the floor although the mode is
    well determined. In the spectrum of the first part it stands clear. Each length is one more look
    for a false alarm, so the false-alarm probability is shared between them.
    """
    ns = [N // 2**j for j in range(levels) if N // 2**j >= min_samples] or [N]
    p = p_false_alarm / len(ns)
    out = []
    for n in ns:
        T = n / fs
        lo, hi = 1.5 / T, 0.45 * fs
        thr_band = detection_threshold(max(fmax - max(fmin, lo), 1.0 / T) * T, p)
        thr_fit = max(detection_threshold((hi - lo) * T, p), thr_band)
        out.append(_Segment(n, T, MAIN_LOBE_BINS.get(window, 2.0) / T, lo, thr_band, thr_fit))
    return out


def _segment_spectrum(y, fs, seg, *, window, pad):
    """Spectrum of y[:n] and its noise floor, masking bins clearly above a first, global floor."""
    f, amp = amplitude_spectrum(y[: seg.n], fs, window=window, pad=pad)
    band = (f >= seg.fit_lo) & (f <= fs / 2)
    g = np.median(amp[band]) if band.any() else np.median(amp)
    mask = _peak_mask(f, amp > seg.thr_fit * g, seg.lobe)
    return f, amp, noise_floor(f, amp, mask=mask, record_s=seg.T)


def _candidates(f, amp, floor, seg, fmin, fmax, fs):
    return find_spectral_peaks(f, amp, floor, threshold=seg.threshold_at(f, fmin, fmax), fmin=seg.fit_lo,
                               fmax=0.45 * fs, min_separation_Hz=0.75 * seg.lobe,
                               sidelobe_guard_Hz=6.0 * seg.lobe, prominence_window_Hz=6.0 * seg.lobe)


def _union(existing, new_f, new_a, lobe):
    """Add the frequencies of ``new_f`` farther than ``lobe`` from every one in ``existing``."""
    keep = []
    for fk, ak in sorted(zip(new_f, new_a), key=lambda p: -p[1]):
        ref = np.r_[existing, keep]
        if ref.size == 0 or np.min(np.abs(ref - fk)) > lobe:
            keep.append(fk)
    return np.array(keep, dtype=float)


def _mode_snr(fit, y_res, t, fs, segs, fmin, fmax, *, window, pad):
    """Each fitted mode's own spectral peak over the residual noise floor, on every segment.

    Returns ``(snr, ratio, floor_full)``: per mode the snr on the segment where snr / threshold is
    largest, that largest ratio (a mode is significant when it exceeds 1), and the residual floor
    of the whole record (for the plot).
    """
    K = fit.frequencies_Hz.size
    tau = t - fit.t_ref
    wd = TWO_PI * fit.damped_frequencies_Hz
    Y = (fit.amplitudes[:, None] * np.exp(-np.outer(fit.decay_rates, tau))
         * np.cos(np.outer(wd, tau) + fit.phases_rad[:, None]))          # K x N, one row per mode
    fd = fit.damped_frequencies_Hz
    best_snr, best_ratio, floor_full = np.zeros(K), np.zeros(K), None
    for seg in segs:  # <= 4 segment lengths
        fr, famp, floor = _segment_spectrum(y_res, fs, seg, window=window, pad=pad)
        if floor_full is None:
            floor_full = (fr, floor)
        f, amp = amplitude_spectrum(Y[:, : seg.n], fs, window=window, pad=pad)
        near = np.abs(f[None, :] - fd[:, None]) <= seg.lobe
        peak = np.max(np.where(near, amp, 0.0), axis=1)
        fl = np.maximum(np.interp(fd, fr, floor), DYNAMIC_RANGE * max(peak.max(), np.finfo(float).tiny))
        snr = peak / fl
        ratio = np.where(fd >= seg.fit_lo, snr / seg.threshold_at(fd, fmin, fmax), 0.0)
        better = ratio > best_ratio
        best_snr = np.where(better, snr, best_snr)
        best_ratio = np.where(better, ratio, best_ratio)
    return best_snr, best_ratio, floor_full


def _fit_sensor(t, y, fs, fmin, fmax, *, window, pad, p_false_alarm, max_modes, name, source):
    """Candidates -> ESPRIT -> joint NLS -> residual check, iterated, for one sensor.

    Returns ``(fit, snr, spectrum, warnings)``; ``fit`` is None when no mode stands above the floor.
    Every significant peak in [1.5/T, 0.45 fs] is fitted (modes outside [fmin, fmax] too, so they do
    not leak into the residual); a mode in [fmin, fmax] is judged against the threshold of that band,
    one outside against the (higher) threshold of the whole fitted band.
    """
    warns = []
    segs = _segments(t.size, fs, fmin, fmax, window, p_false_alarm)
    full = segs[0]
    lobe = full.lobe
    f_spec, a_spec, floor0 = _segment_spectrum(y, fs, full, window=window, pad=pad)
    cand_f = np.empty(0)
    cand_a = np.empty(0)
    for seg in segs:
        f, amp, floor = (f_spec, a_spec, floor0) if seg is full else _segment_spectrum(
            y, fs, seg, window=window, pad=pad)
        pk = _candidates(f, amp, floor, seg, fmin, fmax, fs)
        add = _union(cand_f, pk.frequency_Hz, pk.amplitude / pk.floor, seg.lobe)
        cand_f = np.r_[cand_f, add]
        cand_a = np.r_[cand_a, np.interp(add, pk.frequency_Hz, pk.snr) if add.size else add]
    if cand_f.size > max_modes:  # keep the in-band peaks first, then the strongest others
        prio = cand_a * np.where((cand_f >= fmin) & (cand_f <= fmax), 1e30, 1.0)
        sel = np.argsort(prio)[::-1][:max_modes]
        warns.append(f"sensor '{name}': {cand_f.size} spectral peaks above the noise floor; "
                     f"only the {max_modes} strongest (in-band first) fitted")
        cand_f = cand_f[sel]
    f0, z0 = _refine_by_esprit(y, fs, full.T, cand_f, fmax_fit=0.45 * fs, lobe_Hz=lobe)
    fit, snr, floor_res = None, np.empty(0), (f_spec, floor0)
    rejected, restarts = np.empty(0), 0
    for _ in range(8):  # passes: fit, drop insignificant modes, add modes found in the residual
        if f0.size == 0:
            fit = None
            break
        order = np.argsort(f0)
        f0, z0 = f0[order], z0[order]
        distinct = np.r_[True, np.diff(f0) > 0.1 * lobe]
        f0, z0 = f0[distinct], z0[distinct]
        gaps = np.diff(f0)
        near = np.minimum(np.r_[np.inf, gaps], np.r_[gaps, np.inf])
        shift = np.minimum(lobe, 0.45 * near)
        fit = fit_damped_sinusoids(t, y, f0, z0, offset=True, max_shift_Hz=shift, source=source, name=name)
        fd = fit.frequencies_Hz
        snr, ratio, floor_res = _mode_snr(fit, fit.residuals, t, fs, segs, fmin, fmax, window=window, pad=pad)
        keep = (ratio > 1.0) & np.isfinite(fd) & (fd > 0)
        keep &= (fit.damping_ratios > -0.1) & (fit.damping_ratios < 0.6)
        if restarts >= 2:  # still at a search bound after two restarts: not a mode
            keep &= ~fit.at_bound
        # two fitted modes closer than half a main lobe are one mode split in two: keep the stronger
        for i in np.argsort(snr)[::-1]:
            if keep[i]:
                dup = keep & (np.abs(fd - fd[i]) < 0.5 * lobe) & (np.arange(fd.size) != i)
                if dup.any():
                    warns.append(f"sensor '{name}': two fitted modes near {fd[i]:.4g} Hz merged into one")
                keep &= ~dup
        if not keep.all():
            rejected = np.r_[rejected, fd[~keep]]
            f0, z0 = fd[keep], np.clip(fit.damping_ratios[keep], 1e-4, 0.3)
            continue
        if fit.at_bound.any() and restarts < 2:  # a poor start value: restart from where the fit went
            restarts += 1
            f0, z0 = fd.copy(), np.clip(fit.damping_ratios, 1e-4, 0.3)
            continue
        new_f = np.empty(0)
        biggest = float(np.max(fit.amplitudes)) if fd.size else 0.0
        for seg in segs:
            fr, famp, fl = _segment_spectrum(fit.residuals, fs, seg, window=window, pad=pad)
            pk = _candidates(fr, famp, fl, seg, fmin, fmax, fs)
            ok = pk.amplitude > DYNAMIC_RANGE * biggest
            add = _union(np.r_[fd, new_f], pk.frequency_Hz[ok], pk.snr[ok], 2.0 * seg.lobe)
            if rejected.size and add.size:  # do not try again what a fit has found insignificant
                add = add[np.min(np.abs(np.subtract.outer(add, rejected)), axis=1) > seg.lobe]
            new_f = np.r_[new_f, add]
        if new_f.size and fd.size + new_f.size <= max_modes:
            fn, zn = _refine_by_esprit(fit.residuals, fs, full.T, new_f, fmax_fit=0.45 * fs, lobe_Hz=lobe)
            f0 = np.r_[fd, fn]
            z0 = np.r_[np.clip(fit.damping_ratios, 1e-4, 0.3), zn]
            continue
        break
    else:
        warns.append(f"sensor '{name}': the set of modes did not settle after 8 passes; last fit reported")
    spec = SensorSpectrum(sensor=name, frequency_Hz=f_spec, amplitude=a_spec,
                          noise_floor=np.interp(f_spec, *floor_res), threshold=full.thr_band,
                          peak_frequency_Hz=np.empty(0), peak_amplitude=np.empty(0),
                          peak_mode=np.empty(0, int), fmin=fmin, fmax=fmax)
    return fit, snr, spec, warns


def noise_colour(residuals, fs, f_Hz, *, smooth_Hz=None):
    """sqrt(S(f) / S_white) of the residual at each ``f_Hz``: the factor by which coloured noise
    scales the white-noise 1-sigma of a mode's frequency and damping there (dimensionless).

    The variance of a sinusoid's frequency estimate is proportional to the noise spectral density
    at its frequency (asymptotically, for any stationary noise), while s^2 (J^T J)^-1 assumes the
    density is flat at S_white = var(r) / (fs / 2). S(f) is Welch's estimate (Hann segments of about
    1/8 of the record, half overlapping), averaged over +- ``smooth_Hz`` (default 4 Welch bins, DC
    and Nyquist left out) to keep its scatter near 7 %. About 1 for white noise; 3 for noise low-passed at a tenth of the
    Nyquist frequency, where the modes lie.
    """
    r = np.asarray(residuals, dtype=float)
    n = r.size
    nper = int(max(32, min(n, n // 8)))
    f, S = sp_signal.welch(r, fs=fs, window="hann", nperseg=nper, noverlap=nper // 2, detrend="constant")
    var = float(np.var(r))
    if var <= 0 or not np.isfinite(var):
        return np.ones(np.size(f_Hz))
    df = f[1] - f[0]
    half = 4.0 * df if smooth_Hz is None else float(smooth_Hz)
    f_Hz = np.atleast_1d(np.asarray(f_Hz, dtype=float))
    near = np.abs(f[None, :] - f_Hz[:, None]) <= half + 1e-12 * df
    near[:, 0] = near[:, -1] = False   # DC (detrended) and Nyquist bins are not like the others
    near[np.arange(f_Hz.size), np.clip(np.rint(f_Hz / df).astype(int), 1, f.size - 2)] = True
    Sk = np.sum(np.where(near, S, 0.0), axis=1) / np.maximum(near.sum(axis=1), 1)
    return np.sqrt(Sk * (fs / 2.0) / var)


def _number_modes(freqs, stds, T, numbering, warns):
    """Mode numbers for pooled peak frequencies (lists of arrays, one per sensor, with 1-sigma).

    Peaks of different sensors closer than max(1/T, 4 sigma_combined) (1/T: the record's frequency
    resolution) are one mode (single-linkage clusters of the pooled, sorted frequencies). ``rank``:
    clusters numbered 1, 2, 3, ... in frequency order. ``harmonic``: cluster c gets round(f_c / f_1),
    f_1 the lowest cluster, if every cluster is within 0.2 of an integer multiple and no two share one; a missing
    multiple (e.g. mode 2 at a mid-span sensor, its node) is warned about; otherwise falls back to
    rank numbering with a warning.
    """
    allf = np.concatenate(freqs) if freqs else np.empty(0)
    if allf.size == 0:
        return [np.empty(0, int) for _ in freqs]
    alls = np.nan_to_num(np.concatenate(stds), nan=0.0, posinf=0.0)
    order = np.argsort(allf)
    fs_sorted, ss = allf[order], alls[order]
    tol = np.maximum(1.0 / T, 4.0 * np.hypot(ss[1:], ss[:-1]))
    cid_sorted = np.r_[0, np.cumsum(np.diff(fs_sorted) > tol)]
    cid = np.empty_like(cid_sorted)
    cid[order] = cid_sorted
    n_cl = int(cid_sorted[-1]) + 1
    fc = np.array([fs_sorted[cid_sorted == c].mean() for c in range(n_cl)])
    mode_of_cluster = np.arange(1, n_cl + 1)
    if numbering == "harmonic":
        ratio = fc / fc[0]
        h = np.rint(ratio).astype(int)
        if np.all(np.abs(ratio - h) < 0.2) and np.unique(h).size == h.size:
            mode_of_cluster = h
            missing = sorted(set(range(1, h.max() + 1)) - set(h.tolist()))
            if missing:
                warns.append("harmonic numbering: no peak found for mode(s) "
                             + ", ".join(map(str, missing)) + f" (f_1 = {fc[0]:.4g} Hz)")
        else:
            bad = fc[np.abs(ratio - h) >= 0.2]
            warns.append("harmonic numbering not possible (peaks at "
                         + ", ".join(f"{v:.4g}" for v in (bad if bad.size else fc))
                         + " Hz are not distinct near-integer multiples of the lowest one, "
                         f"{fc[0]:.4g} Hz); modes numbered by rank in frequency")
    elif numbering != "rank":
        raise InputError(f"numbering must be 'rank' or 'harmonic', got {numbering!r}")
    out, i = [], 0
    for f in freqs:
        out.append(mode_of_cluster[cid[i:i + f.size]])
        i += f.size
    return out


@_one_blas_thread
def extract_frequencies(t, channels, n_modes=None, fmin=None, fmax=None, *, numbering="rank", source="",
                        p_false_alarm=0.01, max_modes=12, window="half-hann", pad=8, t_start=None):
    """Natural frequencies (Hz), damping ratios and amplitudes of a span free response, per sensor.

    ``t``: uniform time axis (s); ``channels``: sensor name -> displacement (m), e.g. the
    ``disp_<sensor>_m`` columns of DATA.md §2 (``TimeSeries.sensors()``). Frequencies are reported in
    [``fmin``, ``fmax``] Hz (defaults 1.5/T and 0.45 fs); every significant peak of the spectrum is
    fitted, so modes just outside the band do not bias those inside or inflate their uncertainty.

    Per sensor (see the module docstring): spectrum peaks above a noise floor set by a false-alarm
    probability ``p_false_alarm`` over the band, refined by ESPRIT and a joint damped-sinusoid fit
    (S1) of the whole record; a fitted mode whose own spectral peak does not stand above the residual
    noise floor is not reported. ``frequency_Hz`` is the undamped natural frequency, as equation (11)
    predicts, and ``uncertainty_Hz`` its 1-sigma from the fit (white-noise assumption).

    Mode numbers (span modes 1, 2, 3, ...): the peaks of all sensors are pooled; peaks closer than
    max(1/T, 4 sigma) Hz are the same mode. ``numbering='rank'`` numbers these in frequency order (so a
    mode seen by one sensor only still gets the same number at every sensor); ``'harmonic'`` numbers
    them by the nearest integer multiple of the lowest, which is right for a taut span, whose
    f_i ~ i f_1, and keeps mode 3 at mode 3 when mode 2 has a node at the only sensor (mid-span).
    ``n_modes``: report modes 1..n_modes only, with a warning for each one not found.

    The whole record must be free response (S1 holds from its first sample): give ``t_start`` (s)
    to analyse only t >= t_start when it starts earlier (a pre-trigger, the span held before
    release); a quiet or static stretch at the start otherwise shows up as spurious modes.

    Returns a :class:`FrequencyExtraction` (rows sorted by sensor, then mode; warnings as strings).
    Raises :class:`~beltid.errors.InputError` naming ``source`` and the sensor for a record that is
    too short, not uniformly sampled, constant or not finite, or for an empty or inconsistent band.
    """
    if not isinstance(channels, dict) or not channels:
        raise InputError("no sensor channels given (expected columns disp_<sensor>_m)", path=source or None)
    if t_start is not None:
        t = np.asarray(t, dtype=float)
        keep = t >= float(t_start)
        if not keep.any() or not np.isfinite(t_start):
            raise InputError(f"t_start = {t_start:g} s is after the end of the record", path=source or None)
        t = t[keep]
        channels = {k: (np.asarray(v)[keep] if np.shape(v) == keep.shape else v) for k, v in channels.items()}
    t, fs, jitter = _check_time(t, source=source)
    T = t.size / fs
    fmin = 1.5 / T if fmin is None else float(fmin)
    fmax = 0.45 * fs if fmax is None else float(fmax)
    if not (0 <= fmin < fmax):
        raise InputError(f"frequency band: need 0 <= fmin < fmax, got fmin={fmin:g} Hz, fmax={fmax:g} Hz",
                         path=source or None)
    if fmax > fs / 2:
        raise InputError(f"fmax = {fmax:g} Hz is above the Nyquist frequency {fs / 2:g} Hz",
                         path=source or None)
    if fmax - fmin < 2.0 / T:
        raise InputError(f"frequency band [{fmin:g}, {fmax:g}] Hz is narrower than the record's "
                         f"resolution 2/T = {2 / T:.3g} Hz", path=source or None)
    if n_modes is not None and int(n_modes) < 1:
        raise InputError(f"n_modes must be a positive integer, got {n_modes!r}")
    if numbering not in ("rank", "harmonic"):
        raise InputError(f"numbering must be 'rank' or 'harmonic', got {numbering!r}")
    ys = {}
    for name, y in channels.items():  # validate everything before the (slower) fitting
        y = _as_signal(y, source=source, name=name)
        if y.shape != t.shape:
            raise InputError(f"sensor '{name}': {y.size} samples, time axis has {t.size}",
                             path=source or None)
        _check_not_constant(y, source=source, name=name)
        ys[name] = y

    warnings, fits, spectra, per, snrs = [], {}, {}, {}, {}
    if jitter > 0.05:
        warnings.append(f"sampling steps deviate up to {100 * jitter:.0f} % from uniform: the spectrum "
                        "and ESPRIT assume uniform steps (the final fit uses the actual times)")
    for name, y in ys.items():
        fit, snr, spec, w = _fit_sensor(t, y, fs, fmin, fmax, window=window, pad=pad,
                                        p_false_alarm=p_false_alarm, max_modes=max_modes,
                                        name=name, source=source)
        warnings += w
        spectra[name] = spec
        if fit is None:
            warnings.append(f"sensor '{name}': no peak above the noise floor in [{fmin:g}, {fmax:g}] Hz")
            per[name] = np.empty(0, int)
            continue
        fits[name] = fit
        if not fit.success:
            warnings.append(f"sensor '{name}': damped-sinusoid fit: {fit.message}")
        inband = np.flatnonzero((fit.frequencies_Hz >= fmin) & (fit.frequencies_Hz <= fmax))
        if inband.size == 0:
            warnings.append(f"sensor '{name}': no peak above the noise floor in [{fmin:g}, {fmax:g}] Hz")
        per[name] = inband
        snrs[name] = snr

    names = list(per)
    modes = _number_modes([fits[n].frequencies_Hz[per[n]] if n in fits else np.empty(0) for n in names],
                          [fits[n].frequencies_Hz_std[per[n]] if n in fits else np.empty(0) for n in names],
                          T, numbering, warnings)
    rows = {k: [] for k in _ROW_FIELDS}
    for name, idx, mode in zip(names, (per[n] for n in names), modes):
        if idx.size == 0:
            continue
        fit, spec = fits[name], spectra[name]
        if n_modes is not None:
            sel = mode <= int(n_modes)
            idx, mode = idx[sel], mode[sel]
        srt = np.argsort(mode)
        idx, mode = idx[srt], mode[srt]
        dup = np.flatnonzero(np.diff(mode) == 0)
        if dup.size:  # two peaks of one sensor in one cluster cannot happen with merging; be safe
            keep = np.ones(idx.size, bool)
            keep[dup + 1] = False
            idx, mode = idx[keep], mode[keep]
        snr = snrs[name]
        rows["sensor"].append(np.full(idx.size, name, dtype=object))
        rows["mode"].append(mode.astype(int))
        rows["frequency_Hz"].append(fit.frequencies_Hz[idx])
        colour = noise_colour(fit.residuals, fs, fit.frequencies_Hz[idx])
        rows["uncertainty_Hz"].append(fit.frequencies_Hz_std[idx] * colour)
        rows["damping_ratio"].append(fit.damping_ratios[idx])
        rows["damping_ratio_std"].append(fit.damping_ratios_std[idx] * colour)
        for k, c in zip(idx, colour):
            if c > 1.5:
                warnings.append(f"sensor '{name}': the residual noise at {fit.frequencies_Hz[k]:.4g} Hz is "
                                f"{c:.2g} times its white-noise level (coloured noise): its uncertainty "
                                "is scaled up by that factor")
        rows["amplitude"].append(fit.amplitudes[idx])
        rows["snr"].append(snr[idx])
        spec.peak_frequency_Hz = fit.frequencies_Hz[idx]
        spec.peak_amplitude = np.interp(fit.frequencies_Hz[idx], spec.frequency_Hz, spec.amplitude)
        spec.peak_mode = mode.astype(int)
        low = fit.frequencies_Hz[idx].min() if idx.size else np.inf
        if low * T < 2.0:
            warnings.append(f"sensor '{name}': the record holds only {low * T:.2g} periods of its lowest "
                            f"mode ({low:.4g} Hz); its frequency is poorly determined")
        for k in idx[fit.at_bound[idx]]:
            warnings.append(f"sensor '{name}': mode at {fit.frequencies_Hz[k]:.4g} Hz hit its search "
                            "bound; its frequency and uncertainty are not reliable")
        for k in idx:
            z, zs = fit.damping_ratios[k], fit.damping_ratios_std[k]
            if z < 0 and z < -2 * zs:
                warnings.append(f"sensor '{name}': mode at {fit.frequencies_Hz[k]:.4g} Hz has negative "
                                f"damping ({z:.3g}): the response grows, not a free decay")
    if n_modes is not None:
        for name in names:
            got = {int(m) for s, ms in zip(rows["sensor"], rows["mode"]) for m in ms
                   if s.size and s[0] == name}
            missing = [m for m in range(1, int(n_modes) + 1) if m not in got]
            if missing:
                warnings.append(f"sensor '{name}': mode(s) {', '.join(map(str, missing))} of the "
                                f"{int(n_modes)} requested not found")
    cat = {k: (np.concatenate(v) if v else np.empty(0, dtype=object if k == "sensor" else
                                                     int if k == "mode" else float))
           for k, v in rows.items()}
    return FrequencyExtraction(**cat, numbering=numbering, warnings=warnings, spectra=spectra, fits=fits)


# ---------------------------------------------------------------------------------------------------
# the result of `beltid frequencies`


def _consensus(keys, value, std):
    """Inverse-variance weighted mean of ``value`` over the rows sharing a key (e.g. the sensors of
    one record and mode); rows without a finite positive std get equal weights."""
    keys = [tuple(k) for k in keys]
    out = np.empty(len(keys))
    groups = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    for rows in groups.values():  # loop over (record, mode) groups, not samples
        rows = np.array(rows)
        s = std[rows]
        w = np.where(np.isfinite(s) & (s > 0), 1.0 / np.where(s > 0, s, 1.0) ** 2, np.nan)
        if np.isnan(w).any():
            w = np.ones(rows.size)
        out[rows] = np.sum(w * value[rows]) / np.sum(w)
    return out


def frequencies_result(records, *, input_files=None, warnings=None, settings=None,
                       command="frequencies", spectrum_step=4):
    """A :class:`~beltid.identify.result.FitResult` of natural frequencies from free responses.

    ``records``: list of ``(tension_N, source, FrequencyExtraction)``, one per record (file).
    ``tables``: 'frequency' (Hz) and 'damping' (1), keyed by tension_N, sensor, mode, with the
    per-sensor estimate as *measured* and the inverse-variance weighted mean over the sensors of the
    same record and mode as *model*, so the residual shows how far the sensors disagree. ``groups``
    one per row (parameters frequency, damping_ratio, amplitude); ``extra['frequencies']`` the rows
    as dicts; ``series`` per (record, sensor) the spectrum (every ``spectrum_step``-th bin of the
    zero-padded one), noise floor and identified peaks. ``success`` is False when no record gave a
    single natural frequency.
    """
    from beltid.identify.result import FitResult, Parameter, Table

    rec_rows, groups, series = [], [], {}
    for j, (tension, source, ex) in enumerate(records):
        for r in ex.records():
            rec_rows.append(dict(tension_N=float(tension), source=str(source), record=j, **r))
        for sensor, sp in ex.spectra.items():
            sl = slice(None, None, max(1, int(spectrum_step)))
            series[f"spectrum_{j + 1:03d}_{sensor}"] = {
                "frequency_Hz": sp.frequency_Hz[sl], "amplitude": sp.amplitude[sl],
                "noise_floor": sp.noise_floor[sl], "threshold": np.array(sp.threshold),
                "peak_frequency_Hz": np.asarray(sp.peak_frequency_Hz, dtype=float),
                "peak_mode": np.asarray(sp.peak_mode, dtype=int),
                "tension_N": np.array(float(tension)), "sensor": np.array([str(sensor)]),
                "source": np.array([str(source)]),
                "_units": {"frequency_Hz": "Hz", "amplitude": "m", "noise_floor": "m", "threshold": "1",
                           "peak_frequency_Hz": "Hz", "tension_N": "N"},
            }
    n = len(rec_rows)
    col = {k: np.array([r[k] for r in rec_rows]) if n else np.empty(0)
           for k in ("tension_N", "sensor", "mode", "frequency_Hz", "uncertainty_Hz", "damping_ratio",
                     "damping_ratio_std", "record")}
    keys = {"tension_N": col["tension_N"].astype(float),
            "sensor": col["sensor"].astype(object) if n else np.empty(0, dtype=object),
            "mode": col["mode"].astype(int)}
    gkeys = list(zip(col["record"], col["mode"])) if n else []
    tables = {
        "frequency": Table("frequency", dict(keys), col["frequency_Hz"],
                           _consensus(gkeys, col["frequency_Hz"].astype(float),
                                      col["uncertainty_Hz"].astype(float)) if n else np.empty(0),
                           "Hz", "frequency_Hz"),
        "damping": Table("damping", dict(keys), col["damping_ratio"],
                         _consensus(gkeys, col["damping_ratio"].astype(float),
                                    col["damping_ratio_std"].astype(float)) if n else np.empty(0),
                         "1", "damping_ratio"),
    }
    for r in rec_rows:
        groups.append({
            "name": f"{r['tension_N']:g} N, {r['sensor']}, mode {r['mode']}",
            "tension_N": r["tension_N"], "sensor": r["sensor"], "mode": r["mode"], "source": r["source"],
            "parameters": {
                "frequency": Parameter("frequency", r["frequency_Hz"], r["uncertainty_Hz"], "Hz"),
                "damping_ratio": Parameter("damping_ratio", r["damping_ratio"], r["damping_ratio_std"], "1"),
                "amplitude": Parameter("amplitude", r["amplitude"], float("nan"), "m"),
            }})
    extra = {"frequencies": [{k: v for k, v in r.items() if k != "record"} for r in rec_rows]}
    if settings:
        extra["settings"] = dict(settings)
    ok = n > 0
    nrec = len(records)
    msg = (f"{n} natural frequenc{'ies' if n != 1 else 'y'} from {nrec} record{'s' if nrec != 1 else ''}"
           if ok else "no natural frequency above the noise floor in any record")
    return FitResult(command=command, model="damped-sinusoids", tables=tables, groups=groups,
                     series=series, success=ok, message=msg, warnings=list(warnings or []),
                     extra=extra, input_files=list(input_files or []))
