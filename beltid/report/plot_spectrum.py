"""Figure: amplitude spectra of span free responses with the identified natural frequencies.

One panel per sensor: the windowed, zero-padded amplitude spectrum (m against Hz, log amplitude),
the median noise floor of the fit residual and the detection threshold above it, and a marker with
the mode number at every reported natural frequency (docs/model.md §4.2, the f_i that equation (11) is
fitted to). Drawn with matplotlib's Agg canvas directly (no pyplot state, no display needed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def plot_spectrum(spectra, path, *, title=None, unit="m", dpi=120, fmax_plot=None):
    """Write the spectrum figure (:func:`spectrum_figure`) to ``path`` (format from the suffix,
    e.g. .png, .pdf, .svg). Returns the path written."""
    fig = spectrum_figure(spectra, title=title, unit=unit, dpi=dpi, fmax_plot=fmax_plot)
    path = Path(path)
    fig.savefig(path)
    return path


def spectrum_figure(spectra, *, title=None, unit="m", dpi=120, fmax_plot=None) -> Figure:
    """The spectrum figure as a :class:`~matplotlib.figure.Figure`.

    ``spectra``: a :class:`beltid.signal.FrequencyExtraction` (its ``spectra``) or a
    dict label -> :class:`~beltid.signal.SensorSpectrum` (one panel each, titled
    "sensor <name>" when the label is the sensor's name, else the label). ``unit``: the signal's unit
    for the amplitude axis label. The frequency axis runs from 0 to ``fmax_plot`` (default: the
    analysis band's upper limit or twice the highest mode found, whichever is lower; outside the
    band is shaded).
    """
    spectra = getattr(spectra, "spectra", spectra)
    if not spectra:
        raise ValueError("nothing to plot: no sensor spectra")
    items = list(spectra.items())
    fig = Figure(figsize=(8.0, 2.6 * len(items) + 0.8), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(items), 1, sharex=True, squeeze=False)[:, 0]
    tiny = np.finfo(float).tiny
    for ax, (name, sp) in zip(axes, items):
        f = np.asarray(sp.frequency_Hz)
        pf = np.asarray(sp.peak_frequency_Hz)
        if fmax_plot is not None:
            hi = float(fmax_plot)
        else:  # the analysis band, or twice the highest mode found if that is less
            hi = min(float(f[-1]), 1.1 * sp.fmax)
            if pf.size:
                hi = min(hi, 2.0 * float(pf.max()))
        sel = f <= hi
        amp = np.maximum(np.asarray(sp.amplitude)[sel], tiny)
        floor = np.maximum(np.asarray(sp.noise_floor)[sel], tiny)
        ax.semilogy(f[sel], amp, lw=0.9, color="C0", label="amplitude spectrum")
        ax.semilogy(f[sel], floor, lw=1.0, ls="--", color="0.45",
                    label="noise floor (median, of the fit residual)")
        ax.semilogy(f[sel], floor * sp.threshold, lw=0.8, ls=":", color="0.3",
                    label=f"detection threshold (x{sp.threshold:.1f})")
        for lo, hi_ in ((0.0, sp.fmin), (sp.fmax, hi)):
            if hi_ > lo:
                ax.axvspan(lo, hi_, color="0.9", zorder=0, lw=0)
        if pf.size:
            pa = np.maximum(np.asarray(sp.peak_amplitude), tiny)
            ax.plot(pf, pa, "v", color="C3", ms=7, label="identified modes")
            for fk, ak, mk in zip(pf, pa, np.asarray(sp.peak_mode)):
                ax.annotate(f"{int(mk)}: {fk:.4g} Hz", (fk, ak), xytext=(4, 6), textcoords="offset points",
                            fontsize=8, color="C3")
        lo_y = max(float(np.min(floor)) / 10.0, float(np.max(amp)) * 1e-8)
        ax.set_ylim(lo_y, float(np.max(amp)) * 5.0)
        ax.set_xlim(0.0, hi)
        ax.set_ylabel(f"amplitude ({unit})")
        ax.set_title(f"sensor {name}" if name == sp.sensor else str(name), fontsize=10, loc="left")
        ax.grid(True, which="major", alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("frequency (Hz)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
