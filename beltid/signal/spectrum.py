"""Amplitude spectra of records, interpolated peaks, the noise floor and a detection threshold
(the first stage of frequency extraction, docs/model.md §4.1-§4.2), and the colour of residual
noise. Pure functions over arrays.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import fft as sp_fft
from beltid.errors import InputError
from beltid.threads import one_blas_thread


def _signal():
    """scipy.signal, imported on first use: it costs 1.1 s to import on the reference machine,
    and every fit imports this package (mode numbering) without ever filtering a record."""
    import scipy.signal

    return scipy.signal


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
    0.34 s for three 20000-sample sensors on 2 cores). Nested calls are harmless; through
    :func:`beltid.threads.one_blas_thread` (a threadpool_limits built per call found the BLAS
    libraries anew each time: 2 ms a call, 0.2 s of a 1.5 s extraction of 20 records)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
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
    return _signal().get_window(name, n, fftbins=True)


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
        y = _signal().detrend(y, axis=-1, type="linear")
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
        prom = _signal().peak_prominences(amp, idx, wlen=wlen)[0]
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
    f, S = _signal().welch(r, fs=fs, window="hann", nperseg=nper, noverlap=nper // 2, detrend="constant")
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
