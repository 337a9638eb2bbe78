"""FRF estimation from force and response time series by Welch averaging (docs/model.md §4.3, docs/data.md §3).

With ``F`` the force and ``X`` the response of one segment (windowed, Fourier transformed) and
``<.>`` the average over overlapping segments (Welch), the spectra are

    S_ff = <|F|^2>,  S_xx = <|X|^2>,  S_fx = <conj(F) X>,  S_xf = conj(S_fx)

and the estimators

    H1 = S_fx / S_ff        (unbiased by noise on the response; the toolkit's default, docs/model.md §4.3)
    H2 = S_xx / S_xf        (unbiased by noise on the force)
    gamma^2 = |S_fx|^2 / (S_ff S_xx)   (ordinary coherence; H1 / H2 = gamma^2 exactly)

``scipy.signal.csd(f, x)`` computes exactly ``<conj(F) X>``, so no sign convention is added here: an
FRF of a passive structure has a negative imaginary part at resonance (e^{+i omega t} convention).

Units: force in N, response in m (receptance, m/N), m/s (mobility, m/s/N) or m/s^2 (accelerance,
m/s^2/N). Frequencies in Hz. The line spacing is ``df = fs / nperseg = 1 / segment_s``; with the
Hann window each line averages over an equivalent noise bandwidth of 1.5 df, which smears a resonance
whose half-power bandwidth is not several lines wide (see :func:`resolution_bias`): the circle fit
warns about it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft
import scipy.signal

from beltid.errors import InputError
from beltid.io.types import FRF, TimeSeries

#: Default number of (overlapping) segments when neither ``segment_s`` nor ``nperseg`` is given.
DEFAULT_N_AVERAGES = 10
#: Default fractional overlap of consecutive segments (50 % is near optimal for the Hann window).
DEFAULT_OVERLAP = 0.5
#: Default window (any name or tuple that scipy.signal.get_window accepts).
DEFAULT_WINDOW = "hann"
#: Fewest segments that still give a meaningful coherence (with 1 segment gamma^2 == 1 always).
MIN_AVERAGES = 2

#: Response channels recognised in a force/response time series: prefix, suffix, FRF kind.
RESPONSE_CHANNELS = (
    ("disp_", "_m", "receptance"),
    ("vel_", "_m_s", "mobility"),
    ("acc_", "_m_s2", "accelerance"),
)


@dataclass
class WelchSettings:
    """Segmenting of a record for Welch averaging, and what it implies for the spectra.

    ``df_Hz`` line spacing (Hz); ``enbw_bins`` the window's equivalent noise bandwidth in lines
    (1.5 for Hann, 1 for rectangular); ``n_effective`` the number of statistically independent
    averages the overlapped segments are worth (Welch 1967), which sets the random error.
    """

    fs_Hz: float
    nperseg: int
    noverlap: int
    window: object
    n_segments: int
    n_effective: float
    enbw_bins: float

    @property
    def df_Hz(self) -> float:
        return self.fs_Hz / self.nperseg

    @property
    def segment_s(self) -> float:
        return self.nperseg / self.fs_Hz

    @property
    def overlap(self) -> float:
        return self.noverlap / self.nperseg

    def to_dict(self) -> dict:
        return {"fs_Hz": self.fs_Hz, "segment_s": self.segment_s, "nperseg": self.nperseg,
                "overlap": self.overlap, "window": str(self.window), "n_segments": self.n_segments,
                "n_effective": self.n_effective, "df_Hz": self.df_Hz, "enbw_bins": self.enbw_bins}


def welch_settings(n_samples: int, fs_Hz: float, *, segment_s: float | None = None,
                   nperseg: int | None = None, overlap: float = DEFAULT_OVERLAP,
                   window=DEFAULT_WINDOW, n_averages: int = DEFAULT_N_AVERAGES,
                   source: str = "") -> WelchSettings:
    """Choose the Welch segmenting of a record of ``n_samples`` samples at ``fs_Hz``.

    ``segment_s`` (s) or ``nperseg`` (samples) fix the segment length, hence the line spacing
    df = 1/segment_s. Without either, the segment is the longest that still gives ``n_averages``
    segments at the given ``overlap`` (rounded down to a fast FFT length). ``overlap`` in [0, 1).
    """
    if not (fs_Hz > 0 and np.isfinite(fs_Hz)):
        raise InputError(f"sampling rate {fs_Hz!r} Hz must be positive", path=source or None)
    if not (0.0 <= overlap < 1.0):
        raise InputError(f"overlap {overlap!r} must be in [0, 1)", path=source or None,
                         column="--overlap")
    if nperseg is None:
        if segment_s is not None:
            if not segment_s > 0:
                raise InputError(f"segment length {segment_s!r} s must be positive",
                                 path=source or None, column="--segment-s")
            nperseg = int(round(segment_s * fs_Hz))
        else:
            k = max(int(n_averages), 1)
            nperseg = int(n_samples / (1.0 + (k - 1) * (1.0 - overlap)))
            if nperseg >= 16:
                nperseg = int(scipy.fft.prev_fast_len(nperseg, real=True))
    nperseg = int(nperseg)
    if nperseg < 8:
        raise InputError(f"segment of {nperseg} samples is too short (need at least 8)",
                         path=source or None, column="--segment-s")
    if nperseg > n_samples:
        raise InputError(f"segment of {nperseg} samples ({nperseg / fs_Hz:g} s) is longer than "
                         f"the record ({n_samples} samples, {n_samples / fs_Hz:g} s): use a shorter "
                         "--segment-s", path=source or None, column="--segment-s")
    noverlap = int(round(overlap * nperseg))
    noverlap = min(noverlap, nperseg - 1)
    step = nperseg - noverlap
    n_seg = 1 + (n_samples - nperseg) // step
    if n_seg < MIN_AVERAGES:
        raise InputError(f"the record ({n_samples / fs_Hz:g} s) holds only {n_seg} segment(s) of "
                         f"{nperseg / fs_Hz:g} s: the coherence and the H1 average need at least "
                         f"{MIN_AVERAGES}; use a shorter --segment-s or a longer record",
                         path=source or None, column="--segment-s")
    w = scipy.signal.get_window(window, nperseg)
    enbw = float(nperseg * np.sum(w**2) / np.sum(w) ** 2)
    return WelchSettings(float(fs_Hz), nperseg, noverlap, window, int(n_seg),
                         _effective_averages(w, step, n_seg), enbw)


def _effective_averages(w: np.ndarray, step: int, n_seg: int) -> float:
    """Number of independent averages K overlapped segments are worth (Welch 1967, eq. 19):

    K_eff = K / (1 + 2 sum_{j=1}^{K-1} (1 - j/K) rho(j)^2),  rho(j) = sum w[n] w[n + j step] / sum w^2
    """
    s = 0.0
    w2 = float(np.sum(w**2))
    for j in range(1, n_seg):
        lag = j * step
        if lag >= len(w):
            break
        rho = float(np.sum(w[:-lag] * w[lag:])) / w2
        s += (1.0 - j / n_seg) * rho**2
    return n_seg / (1.0 + 2.0 * s)


def random_error(coherence, n_effective: float):
    """Normalised random error of |H1| (and std of its phase in rad) for coherence gamma^2 and
    ``n_effective`` independent averages (Bendat & Piersol, eq. 9.73):

        eps = sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_effective))
    """
    g2 = np.clip(np.asarray(coherence, dtype=float), 1e-12, 1.0)
    return np.sqrt(1.0 - g2) / (np.sqrt(g2) * np.sqrt(2.0 * n_effective))


def line_correlation(window=DEFAULT_WINDOW, max_lag: int = 4) -> np.ndarray:
    """Correlation of the H1 error between lines k and k + j of a Welch estimate, j = 0..max_lag
    (dimensionless; entry 0 is 1), for white force and response noise.

    One segment's DFT of white noise N has E[N_k conj(N_{k+j})] / E|N_k|^2 = W2_j / W2_0 with
    W2_j = sum_n w_n^2 exp(-2 pi i j n / M) (w the window of M samples); the H1 error of a line is
    sum_s N_s conj(X_s) / sum_s |X_s|^2 over the segments, and the force X has the same
    correlation, so the error's is |W2_j / W2_0|^2: Hann (2/3)^2 = 4/9 at one line, (1/6)^2 = 1/36
    at two, 0 beyond; a rectangular window 0. Segment overlap correlates the segments, not the
    lines, and leaves this unchanged.
    """
    M = 4096
    w = scipy.signal.get_window(window, M, fftbins=True) ** 2
    W = np.fft.fft(w)[: int(max_lag) + 1]
    rho = np.abs(W / W[0]) ** 2
    return np.where(rho > 1e-12, rho, 0.0)


def resolution_bias(half_power_bandwidth_Hz, df_Hz, enbw_bins: float = 1.5):
    """Relative bias of the FRF magnitude at a resonance from the analysis bandwidth:

        eps_b ~= -4 sigma_W^2 / B_r^2 = -(16/27) (B_e / B_r)^2,   B_e = enbw_bins * df

    with B_r the half-power bandwidth (Hz) and sigma_W^2 the second moment of the window's power
    kernel |W(nu)|^2; for the Hann window sigma_W^2 = df^2/3 and B_e = 1.5 df, so
    eps_b = -(4/3) (df/B_r)^2. The peak is flattened. Checked against the exact expected H1 of a
    single mode (kernel summed by brute force, tests/signal/test_leakage_reference.py): within
    15 % from 5 lines per half-power band on. (Schmidt's rectangular-window value
    -(B_e/B_r)^2/3 is 1.5-1.8 times too small for the Hann window.) Valid for |eps_b| small. See
    :func:`damping_resolution_bias` for what the smoothing does to a damping estimate.
    """
    be = enbw_bins * np.asarray(df_Hz, dtype=float)
    return -(16.0 / 27.0) * (be / np.asarray(half_power_bandwidth_Hz, dtype=float)) ** 2


#: Damping overestimate per (B_e/B_r)^2 of a circle fit to a Welch-averaged FRF (see below).
DAMPING_BIAS_COEFFICIENT = 0.8


def damping_resolution_bias(half_power_bandwidth_Hz, df_Hz, enbw_bins: float = 1.5):
    """Relative overestimate of a damping ratio identified by circle fit from a Welch-averaged FRF:

        b_xi ~= 0.8 (B_e / B_r)^2 = 1.8 (df / B_r)^2 for the Hann window (B_e = 1.5 df)

    It is not twice the magnitude bias of :func:`resolution_bias`: the smoothing widens the circle
    as well as flattening the peak. Coefficient from the circle fit of the exact expected H1 of a
    single mode (kernel summed by brute force): +7.0 % and +1.9 % at 5 and 10 lines per
    half-power band, i.e. 1.75 and 1.9 (df/B_r)^2. Earlier calibration on H1 estimates of a
    simulated 2-DOF system (Hann, 50 % overlap): n = B_r/df = 2.5, 3.3, 4.3, 5.3, 7.7, 10 lines
    gave +26, +11, +7.7, +4.6, +2.4, +1.0 % (this formula: 29, 17, 9.7, 6.4, 3.0, 1.8 %: a
    slightly conservative tolerance). Longer segments (finer df) are the cure: b_xi < 5 % needs
    n > 6 lines with the Hann window.
    """
    be = enbw_bins * np.asarray(df_Hz, dtype=float)
    return DAMPING_BIAS_COEFFICIENT * (be / np.asarray(half_power_bandwidth_Hz, dtype=float)) ** 2


#: The force spectrum's band: lines whose S_ff is within this many dB of its plateau.
FORCE_BAND_DB = 20.0


#: The Hann power kernel of :func:`hann_power_kernel`: +-KERNEL_BINS lines in KERNEL_STEPS per line.
KERNEL_BINS, KERNEL_STEPS = 3, 4


def hann_power_kernel(df_Hz: float):
    """(offsets nu_j in Hz, weights w_j summing to 1) of the expected Welch H1 with the Hann
    window at line spacing ``df_Hz``: E[H1](f) = sum_j w_j H(f + nu_j) (docs/model.md (14)).
    For a white force in its band, E[S_fx]/E[S_ff] is the true H smoothed by the window's
    power kernel |W(nu)|^2 (tests/signal/test_leakage_reference.py sums it by brute force); for
    the Hann window W(x) = sinc(x) / (1 - x^2), x = nu/df in lines, summed over +-3 lines at a
    quarter line (power beyond: 6e-5; second moment 0.332 df^2 against the exact 1/3; within
    5e-4 of the peak of a brute-force average at 2 or more lines per half-power band, 1 % at half
    a line, tests/identify/test_rayleigh_frf_route.py)."""
    x = np.arange(-KERNEL_BINS * KERNEL_STEPS, KERNEL_BINS * KERNEL_STEPS + 1) / KERNEL_STEPS
    with np.errstate(divide="ignore", invalid="ignore"):
        W = np.sinc(x) / (1.0 - x**2)
    W[np.isclose(np.abs(x), 1.0)] = 0.5          # the limit of sinc(x)/(1 - x^2) at x = +-1
    w = W**2
    return x * float(df_Hz), w / w.sum()


def kernel_average(H, kernel, n: int):
    """Equation (14)'s weighted sum over the kernel's offsets: H evaluated at the n lines'
    f + nu_j (in line-major order, (..., n * n_offsets)) -> E[H1] at the lines (..., n)."""
    nu, w = kernel
    return (np.asarray(H).reshape(np.shape(H)[:-1] + (n, nu.size)) * w).sum(axis=-1)


def force_band(frequency_Hz, s_ff, drop_dB: float = FORCE_BAND_DB) -> tuple[float, float]:
    """(lo, hi) in Hz: the lowest and highest line whose force auto-spectrum S_ff is within
    ``drop_dB`` of its plateau (the median of the lines above a tenth of its maximum). Outside
    it a band-limited random force does not excite the structure, so H1 there is noise of low
    coherence whose "peaks" are not modes (docs/model.md §4.3)."""
    f = np.asarray(frequency_Hz, dtype=float)
    s = np.asarray(s_ff, dtype=float)
    if s.size == 0 or not np.any(s > 0):
        return (float(f.min(initial=0.0)), float(f.max(initial=0.0)))
    plateau = float(np.median(s[s >= 0.1 * s.max()]))
    inside = s >= plateau * 10.0 ** (-drop_dB / 10.0)
    return float(f[inside].min()), float(f[inside].max())


def estimate_frf(force, response, fs_Hz: float, *, segment_s: float | None = None,
                 nperseg: int | None = None, overlap: float = DEFAULT_OVERLAP,
                 window=DEFAULT_WINDOW, n_averages: int = DEFAULT_N_AVERAGES,
                 estimator: str = "h1", kind: str = "receptance", detrend="constant",
                 f_min_Hz: float | None = None, f_max_Hz: float | None = None,
                 tension_N: float | None = None, sensor: str | None = None,
                 source: str = "", settings: WelchSettings | None = None) -> FRF:
    """H1 (or H2) FRF and coherence of ``response`` over ``force`` by Welch averaging.

    ``force`` (N) and ``response`` (m, m/s or m/s^2 as ``kind`` says) are equally long, uniformly
    sampled at ``fs_Hz``. Segmenting as :func:`welch_settings`. ``estimator`` 'h1' = S_fx/S_ff,
    'h2' = S_xx/S_xf (module docstring). The DC line is dropped unless ``f_min_Hz`` = 0 is asked
    for; ``f_max_Hz`` cuts the top. Returns an :class:`~beltid.io.types.FRF` with ``coherence``.
    """
    est = str(estimator).lower()
    if est not in ("h1", "h2"):
        raise InputError(f"unknown estimator {estimator!r}: use h1 or h2", column="--estimator")
    if kind not in ("receptance", "mobility", "accelerance"):
        raise InputError(f"unknown FRF kind {kind!r}", path=source or None)
    f_sig = np.asarray(force, dtype=float)
    x_sig = np.asarray(response, dtype=float)
    what = f"response {sensor!r}" if sensor else "response"
    if f_sig.ndim != 1 or x_sig.ndim != 1 or len(f_sig) != len(x_sig):
        raise InputError(f"force ({f_sig.shape}) and {what} ({x_sig.shape}) must be 1-D and "
                         "equally long", path=source or None)
    for name, sig in (("force", f_sig), (what, x_sig)):
        if not np.all(np.isfinite(sig)):
            i = int(np.flatnonzero(~np.isfinite(sig))[0])
            raise InputError(f"{name} has a non-finite value at sample {i}", path=source or None)
    if np.ptp(f_sig) == 0:
        raise InputError("force is constant: nothing excites the structure", path=source or None,
                         column="force_N")
    if settings is None:
        settings = welch_settings(len(f_sig), fs_Hz, segment_s=segment_s, nperseg=nperseg,
                                  overlap=overlap, window=window, n_averages=n_averages,
                                  source=source)
    kw = dict(fs=settings.fs_Hz, window=settings.window, nperseg=settings.nperseg,
              noverlap=settings.noverlap, detrend=detrend, scaling="density")
    freq, s_ff = scipy.signal.welch(f_sig, **kw)
    _, s_xx = scipy.signal.welch(x_sig, **kw)
    _, s_fx = scipy.signal.csd(f_sig, x_sig, **kw)  # <conj(F) X>
    keep = np.ones(len(freq), bool)
    keep &= freq >= (f_min_Hz if f_min_Hz is not None else np.nextafter(0.0, 1.0))
    if f_max_Hz is not None:
        keep &= freq <= f_max_Hz
    freq, s_ff, s_xx, s_fx = freq[keep], s_ff[keep], s_xx[keep], s_fx[keep]
    if len(freq) < 2:
        raise InputError("no frequency lines left in the requested range", path=source or None)
    tiny = np.finfo(float).tiny
    if est == "h1":
        h = s_fx / np.maximum(s_ff, tiny)
    else:
        h = s_xx / np.where(np.abs(s_fx) > tiny, np.conj(s_fx), tiny)
    coh = np.abs(s_fx) ** 2 / np.maximum(s_ff * s_xx, tiny)
    coh = np.clip(coh, 0.0, 1.0)
    return FRF(freq, h, kind=kind, tension_N=tension_N, sensor=sensor, coherence=coh,
               source=source, force_band_Hz=force_band(freq, s_ff),
               window=settings.window if isinstance(settings.window, str) else str(settings.window))


def response_channels(ts: TimeSeries) -> list[tuple[str, str, str]]:
    """(column, sensor, kind) of every response channel of ``ts``: ``disp_<s>_m`` (receptance),
    ``vel_<s>_m_s`` (mobility), ``acc_<s>_m_s2`` (accelerance), in column order."""
    out = []
    for col in ts.channels:
        for prefix, suffix, kind in RESPONSE_CHANNELS:
            if col.startswith(prefix) and col.endswith(suffix) and len(col) > len(prefix) + len(suffix):
                # 'acc_x_m_s2' also ends with neither '_m' nor '_m_s', so the match is unique
                out.append((col, col[len(prefix):-len(suffix)], kind))
                break
    return out


def frf_from_timeseries(ts: TimeSeries, *, force_column: str = "force_N",
                        sensors: list[str] | None = None, tension_N: float | None = None,
                        estimator: str = "h1", segment_s: float | None = None,
                        nperseg: int | None = None, overlap: float = DEFAULT_OVERLAP,
                        window=DEFAULT_WINDOW, n_averages: int = DEFAULT_N_AVERAGES,
                        f_min_Hz: float | None = None, f_max_Hz: float | None = None) -> list[FRF]:
    """One FRF (with coherence) per response channel of a force/response record (docs/data.md §3).

    ``ts`` holds ``force_N`` and ``disp_<sensor>_m`` (or ``vel_<sensor>_m_s``/``acc_<sensor>_m_s2``)
    channels; ``sensors`` selects some of them. ``tension_N`` (N) defaults to ``ts.tension_N``.
    The FRFs are labelled by tension and sensor and carry ``ts.source``.
    """
    source = ts.source or ""
    if force_column not in ts.channels:
        raise InputError(f"required column is missing (columns present: "
                         f"{', '.join(ts.channels) or 'none'})", path=source or None,
                         column=force_column)
    chans = response_channels(ts)
    if sensors is not None:
        known = {s for _, s, _ in chans}
        missing = [s for s in sensors if s not in known]
        if missing:
            raise InputError(f"no response column for sensor(s) {', '.join(missing)} (known: "
                             f"{', '.join(sorted(known)) or 'none'})", path=source or None,
                             column=f"disp_{missing[0]}_m")
        chans = [c for c in chans if c[1] in sensors]
    if not chans:
        raise InputError("no response column disp_<sensor>_m, vel_<sensor>_m_s or "
                         f"acc_<sensor>_m_s2 (columns present: {', '.join(ts.channels)})",
                         path=source or None, column="disp_<sensor>_m")
    fs = ts.fs_Hz
    force = np.asarray(ts.channels[force_column], dtype=float)
    settings = welch_settings(len(force), fs, segment_s=segment_s, nperseg=nperseg,
                              overlap=overlap, window=window, n_averages=n_averages, source=source)
    tension = tension_N if tension_N is not None else ts.tension_N
    out = []
    for col, sensor, kind in chans:
        frf = estimate_frf(force, ts.channels[col], fs, estimator=estimator, kind=kind,
                           f_min_Hz=f_min_Hz, f_max_Hz=f_max_Hz, tension_N=tension, sensor=sensor,
                           source=source, settings=settings)
        frf.provenance = dict(getattr(ts, "provenance", {}) or {})
        out.append(frf)
    return out


__all__ = ["WelchSettings", "welch_settings", "estimate_frf", "frf_from_timeseries",
           "response_channels", "random_error", "force_band", "hann_power_kernel", "kernel_average",
           "FORCE_BAND_DB",
           "resolution_bias", "damping_resolution_bias",
           "DEFAULT_N_AVERAGES",
           "DEFAULT_OVERLAP", "DEFAULT_WINDOW"]
