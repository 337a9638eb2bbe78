"""Natural frequencies and damping ratios of free responses: sums of exponentially damped sinusoids.

This is the signal-processing core of ``beltid frequencies`` (docs/model.md §4.2: the measured f_1..f_3 at
every tension that equation (11) is fitted to) and of the belt-weight free-decay fit (docs/model.md §4.1:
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

Why one module of this length: it is the one pipeline above, per sensor and then per record
(mode numbering across sensors, the consensus of sensors, the result table of ``beltid
frequencies``). Its building blocks, the spectrum, ESPRIT and the damped-sinusoid fit, are
modules of their own (:mod:`~beltid.signal.spectrum`, :mod:`~beltid.signal.esprit`,
:mod:`~beltid.signal.damped_sinusoids`); what is left here is the orchestration that ties them.

Accuracy (tests/signal/test_sinusoids.py): frequency and damping errors are at the Cramer-Rao
bound of white noise and the reported 1-sigma matches it (coverage ~68 %), from 0.1 s records
(4.5 periods of mode 1) to 2 s ones.
"""

from __future__ import annotations

import logging

from dataclasses import dataclass, field

import numpy as np

from beltid.errors import InputError
from beltid.signal.damped_sinusoids import fit_damped_sinusoids
from beltid.signal.esprit import esprit
from beltid.signal.mode_numbers import NUMBERINGS, number_modes
from beltid.signal.spectrum import (DYNAMIC_RANGE, MAIN_LOBE_BINS, TWO_PI, SpectralPeaks, _as_signal,
                                    _check_not_constant, _check_time, _one_blas_thread,
                                    amplitude_spectrum, detection_threshold, find_spectral_peaks,
                                    noise_colour, noise_floor)

_log = logging.getLogger(__name__)

#: Main lobes on each side of a fitted mode left out of the residual's noise floor
#: (:func:`_segment_spectrum`).
NOTCH_LOBES = 2.0

# ---------------------------------------------------------------------------------------------------
# extraction of span natural frequencies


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
        """As a :class:`beltid.io.types.FrequencyTable` (docs/data.md §2) at span force ``tension_N`` (N)."""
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


def _segment_spectrum(y, fs, seg, *, window, pad, fitted_Hz=None):
    """Spectrum of y[:n] and its noise floor, masking bins clearly above a first, global floor.

    ``fitted_Hz``: for a fit's residual, the frequencies of the fitted modes. The fit has taken
    the noise's projection on each mode (its frequency, damping, amplitude, phase) out of the
    residual, which leaves a notch in the residual's spectrum there; counted in the median floor
    it lowers the floor of the whole block, and a threshold over a floor a few % low lets noise
    through at twice the stated rate (the rate goes as 2^(-k^2): 2 % on the floor is a factor
    1.7 at k = 4.4). The bins within :data:`NOTCH_LOBES` main lobes of a fitted mode are left
    out of the floor (the floor there is interpolated from the neighbouring blocks), and so are
    the lines below the lowest fitted frequency 1.5/T, where removing the mean (and fitting the
    offset) leaves less than the noise: with the modes masked they were most of the first block
    of a short segment, whose floor then fell to 0.6 of the noise's (measured)."""
    f, amp = amplitude_spectrum(y[: seg.n], fs, window=window, pad=pad)
    band = (f >= seg.fit_lo) & (f <= fs / 2)
    g = np.median(amp[band]) if band.any() else np.median(amp)
    # the lines below 1.5/T (the mean removed, the offset fitted) are no noise level either
    above = (amp > seg.thr_fit * g) | (f < seg.fit_lo)
    if fitted_Hz is not None and np.size(fitted_Hz):
        near = np.abs(f[:, None] - np.asarray(fitted_Hz, float)[None, :]) <= NOTCH_LOBES * seg.lobe
        above |= near.any(axis=1)
    mask = _peak_mask(f, above, seg.lobe)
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
        fr, famp, floor = _segment_spectrum(y_res, fs, seg, window=window, pad=pad,
                                            fitted_Hz=fd)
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
            fr, famp, fl = _segment_spectrum(fit.residuals, fs, seg, window=window, pad=pad,
                                             fitted_Hz=fd)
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


def _number_modes(freqs, stds, T, numbering, warns, predicted_Hz=None):
    """Mode numbers for pooled peak frequencies (lists of arrays, one per sensor, with 1-sigma):
    :func:`beltid.signal.mode_numbers.number_modes` with the record's resolution 1/T; 0 = a peak
    the model numbering could not place (not reported)."""
    modes, used, w = number_modes(freqs, stds, resolution_Hz=1.0 / T, numbering=numbering,
                                  predicted_Hz=predicted_Hz)
    warns.extend(w)
    return modes


@_one_blas_thread
def extract_frequencies(t, channels, n_modes=None, fmin=None, fmax=None, *, numbering="harmonic",
                        source="", p_false_alarm=0.01, max_modes=12, window="half-hann", pad=8,
                        t_start=None, predicted_Hz=None):
    """Natural frequencies (Hz), damping ratios and amplitudes of a span free response, per sensor.

    ``t``: uniform time axis (s); ``channels``: sensor name -> displacement (m), e.g. the
    ``disp_<sensor>_m`` columns of docs/data.md §2 (``TimeSeries.sensors()``). Frequencies are reported in
    [``fmin``, ``fmax``] Hz (defaults 1.5/T and 0.45 fs); every significant peak of the spectrum is
    fitted, so modes just outside the band do not bias those inside or inflate their uncertainty.

    Per sensor (see the module docstring): spectrum peaks above a noise floor set by a false-alarm
    probability ``p_false_alarm`` over the band, refined by ESPRIT and a joint damped-sinusoid fit
    (S1) of the whole record; a fitted mode whose own spectral peak does not stand above the residual
    noise floor is not reported. ``frequency_Hz`` is the undamped natural frequency, as equation (11)
    predicts, and ``uncertainty_Hz`` its 1-sigma from the fit (white-noise assumption).

    Mode numbers (span modes 1, 2, 3, ...; :mod:`beltid.signal.mode_numbers`): the peaks of all
    sensors are pooled; peaks closer than max(1/T, 4 sigma) Hz are the same mode, with the same
    number at every sensor. ``numbering='model'`` numbers them by the nearest of the model's
    ``predicted_Hz`` (f_1, f_2, ... in Hz, within 10 %; a peak farther from every mode is not
    reported, with a warning); ``'harmonic'`` (default) by the harmonic order of a string-like
    span, f_k^2 = a k^2 + b k^4, which keeps mode 3 at mode 3 when mode 2 has a node at the only
    sensor (mid-span), falling back to rank with a warning; ``'rank'`` in frequency order.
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
    if numbering not in NUMBERINGS:
        raise InputError(f"numbering must be one of {', '.join(NUMBERINGS)}, got {numbering!r}")
    if numbering == "model" and predicted_Hz is None:
        raise InputError("model numbering needs the model's predicted frequencies (a config)",
                         column="--numbering")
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
                          T, numbering, warnings, predicted_Hz)
    rows = {k: [] for k in _ROW_FIELDS}
    for name, idx, mode in zip(names, (per[n] for n in names), modes):
        if idx.size == 0:
            continue
        fit, spec = fits[name], spectra[name]
        sel = mode >= 1 if n_modes is None else (mode >= 1) & (mode <= int(n_modes))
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
    _log.info("%s: %d frequencies from %d sensor(s), %d warning(s)", source or "record",
              len(cat["frequency_Hz"]), len(channels), len(warnings))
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
    """A :class:`~beltid.result.FitResult` of natural frequencies from free responses.

    ``records``: list of ``(tension_N, source, FrequencyExtraction)``, one per record (file).
    ``tables``: 'frequency' (Hz) and 'damping' (1), keyed by tension_N, sensor, mode, with the
    per-sensor estimate as *measured* and the inverse-variance weighted mean over the sensors of the
    same record and mode as *model*, so the residual shows how far the sensors disagree. ``groups``
    one per row (parameters frequency, damping_ratio, amplitude); ``extra['frequencies']`` the rows
    as dicts; ``series`` per (record, sensor) the spectrum (every ``spectrum_step``-th bin of the
    zero-padded one), noise floor and identified peaks. ``success`` is False when no record gave a
    single natural frequency.
    """
    from beltid.result import FitResult, Parameter, Table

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
