"""Figures of FRFs and circle fits (docs/model.md §4.3): magnitude/phase/coherence, Nyquist plot with the
fitted circle, and the damping surface of equation (12) as a heat map.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, no GUI, no
global state), so they work in batch jobs and tests. Every function returns the Figure; those with a
``path`` also write it (PNG, PDF or SVG by extension).
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

_UNITS = {"receptance": "m/N", "mobility": "m/s/N", "accelerance": "m/s$^2$/N"}
_NAMES = {"receptance": "receptance", "mobility": "mobility", "accelerance": "accelerance"}


def _new_figure(w=7.0, h=6.0) -> Figure:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path) -> None:
    """Write ``fig`` to ``path`` with the Agg canvas (format from the extension)."""
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.savefig(str(path), dpi=120)


def _frf_label(frf) -> str:
    lab = getattr(frf, "label", "") or ""
    return lab or "FRF"


def plot_frf(frfs, path=None, *, coherence: bool = True, title: str | None = None) -> Figure:
    """Magnitude (log scale), phase (deg) and, when present, coherence of one or more FRFs.

    ``frfs``: an :class:`~beltid.io.types.FRF` or a list. The magnitude axis is labelled with the
    FRF kind's unit (m/N receptance, m/s/N mobility, m/s^2/N accelerance); frequency in Hz.
    """
    if not isinstance(frfs, (list, tuple)):
        frfs = [frfs]
    has_coh = coherence and any(getattr(fr, "coherence", None) is not None for fr in frfs)
    n_ax = 3 if has_coh else 2
    fig = _new_figure(7.5, 2.4 * n_ax + 0.6)
    axes = fig.subplots(n_ax, 1, sharex=True,
                        gridspec_kw={"height_ratios": [2, 1, 1][:n_ax]})
    kinds = sorted({fr.kind for fr in frfs})
    for fr in frfs:
        f = np.asarray(fr.frequency_Hz, float)
        H = np.asarray(fr.H, complex)
        order = np.argsort(f)
        f, H = f[order], H[order]
        line, = axes[0].semilogy(f, np.abs(H), lw=1.0, label=_frf_label(fr))
        axes[1].plot(f, np.degrees(np.angle(H)), lw=0.8, color=line.get_color())
        if has_coh and fr.coherence is not None:
            axes[2].plot(f, np.asarray(fr.coherence, float)[order], lw=0.8,
                         color=line.get_color())
    unit = " / ".join(_UNITS.get(k, "?") for k in kinds)
    name = " / ".join(_NAMES.get(k, k) for k in kinds)
    axes[0].set_ylabel(f"|H| {name} ({unit})")
    axes[1].set_ylabel("phase (deg)")
    axes[1].set_ylim(-185, 185)
    axes[1].set_yticks([-180, -90, 0, 90, 180])
    if has_coh:
        axes[2].set_ylabel("coherence $\\gamma^2$ (1)")
        axes[2].set_ylim(-0.02, 1.02)
    axes[-1].set_xlabel("frequency (Hz)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    if len(frfs) > 1 or _frf_label(frfs[0]) != "FRF":
        axes[0].legend(fontsize="small", loc="best")
    if title:
        fig.suptitle(title)
    if path is not None:
        save_figure(fig, path)
    return fig


def _fit_unit(fit) -> str:
    return _UNITS.get(getattr(fit, "fitted_kind", "receptance"), "m/N")


def plot_nyquist(fit, ax=None, *, frf=None, margin: float = 1.5):
    """Nyquist plot of a :class:`~beltid.signal.circle_fit.CircleFit`: the points used, the
    fitted circle and centre, the natural-frequency point and (with ``frf``) the FRF around the
    band in the fitted form. Real and imaginary parts in m/N (receptance) or m/s/N (mobility)."""
    from beltid.signal.circle_fit import convert_frf

    if ax is None:
        fig = _new_figure(5.0, 5.0)
        ax = fig.subplots()
    from beltid.report.figures import scaled

    c, R = complex(fit.centre), float(fit.radius)
    z = np.asarray(fit.H_points)
    # one SI prefix for both axes, in the labels (no '1e-3' offset text over the next row's title)
    _, unit, k = scaled([abs(c) + R, *np.abs(z)], _fit_unit(fit))
    c, R, z = c / k, R / k, z / k
    if frf is not None:
        f = np.asarray(frf.frequency_Hz, float)
        lo, hi = fit.band_Hz
        w = margin * (hi - lo)
        sel = (f >= lo - w) & (f <= hi + w) & (f > 0)
        Hc = convert_frf(f[sel], np.asarray(frf.H)[sel], frf.kind, fit.fitted_kind) / k
        order = np.argsort(f[sel])
        ax.plot(Hc.real[order], Hc.imag[order], "-", color="0.7", lw=0.8, label="FRF")
    t = np.linspace(0, 2 * np.pi, 361)
    ax.plot(c.real + R * np.cos(t), c.imag + R * np.sin(t), "-", color="C1", lw=1.2,
            label="fitted circle")
    ax.plot(z.real, z.imag, "o", ms=3.5, color="C0", label=f"points used ({len(z)})")
    ax.plot([c.real], [c.imag], "+", color="C1", ms=8)
    zr = complex(fit.resonance_point) / k
    ax.plot([c.real, zr.real], [c.imag, zr.imag], ":", color="C3", lw=1.0)
    ax.plot([zr.real], [zr.imag], "*", color="C3", ms=10,
            label=f"f$_r$ = {fit.frequency_Hz:.4g} Hz")
    ax.set_xlabel(f"Re H ({unit})")
    ax.set_ylabel(f"Im H ({unit})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.ticklabel_format(style="plain", useOffset=False)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"mode {fit.mode}: $\\xi$ = {fit.damping_ratio:.4g} ± "
                 f"{fit.damping_ratio_std:.2g}", fontsize="medium")
    ax.legend(fontsize="x-small", loc="best")
    return ax.figure


def plot_damping_surface(fit, ax=None):
    """Heat map of the damping surface, equation (12): loss factor eta(a, b) over the frequencies
    of the points above (y) and below (x) the natural frequency, in Hz; the pairs averaged (the
    diagonal, angles alike and not small) are marked. The colour range is centred on the estimate
    (the surface grows without bound where the angles are small) and starts at 0 at the lowest:
    a loss factor is not negative, so no colour stands for a negative one."""
    if ax is None:
        fig = _new_figure(5.5, 4.5)
        ax = fig.subplots()
    fig = ax.figure
    S = np.asarray(fit.eta_surface, float)
    fa, fb = np.asarray(fit.f_above, float), np.asarray(fit.f_below, float)
    diag = np.asarray(fit.diagonal, bool)
    eta = float(fit.loss_factor)
    spread = max(float(fit.loss_factor_std), 0.05 * abs(eta), 1e-12)
    vmin, vmax = max(0.0, eta - 4 * spread), eta + 4 * spread
    if S.size and fa.size > 0 and fb.size > 0:
        mesh = ax.pcolormesh(fb, fa, np.ma.masked_invalid(S), shading="nearest", cmap="viridis",
                             vmin=vmin, vmax=vmax)
        cb = fig.colorbar(mesh, ax=ax)
        cb.set_label("loss factor $\\eta$ (1), eq. (12)")
        ia, ib = np.nonzero(diag)
        # white discs with a black edge: visible on every colour of the map
        ax.plot(fb[ib], fa[ia], "o", color="w", ms=5, mec="k", mew=0.9,
                label=f"pairs averaged ({diag.sum()})")
        ax.legend(fontsize="x-small", loc="upper right")
    ax.set_xlabel("frequency of the point below $f_r$ (Hz)")
    ax.set_ylabel("frequency of the point above $f_r$ (Hz)")
    ax.set_title(f"mode {fit.mode}: $\\eta$ = {eta:.4g} ± {fit.loss_factor_std:.2g}",
                 fontsize="medium")
    return fig


def plot_circle_fits(fits, path=None, *, frfs=None, max_rows: int = 12) -> Figure:
    """One row per circle fit: Nyquist plot with the circle, and the damping surface.

    ``fits``: list of :class:`~beltid.signal.circle_fit.CircleFit`, or a
    :class:`~beltid.result.FitResult` of ``circle-fit`` (rebuilt from its ``series``, so
    a stored run can be plotted again). ``frfs`` (optional) adds the FRF around each band.
    """
    from beltid.result import FitResult

    if isinstance(fits, FitResult):
        fits = fits_from_series(fits.series)
    fits = list(fits)[:max_rows]
    if not fits:
        raise ValueError("no circle fit to plot")
    fig = _new_figure(10.0, 4.2 * len(fits))
    axes = np.atleast_2d(fig.subplots(len(fits), 2, gridspec_kw={"width_ratios": [1, 1.15]}))
    by_key = {}
    for fr in frfs or []:
        by_key[(fr.tension_N, fr.sensor, fr.source)] = fr
    for row, ft in zip(axes, fits):
        frf = by_key.get((ft.tension_N, ft.sensor, ft.source))
        plot_nyquist(ft, row[0], frf=frf)
        plot_damping_surface(ft, row[1])
        lab = ", ".join(x for x in (f"{ft.tension_N:g} N" if ft.tension_N is not None else "",
                                    str(ft.sensor or "")) if x)
        if lab:
            row[0].set_title(f"{lab}, " + row[0].get_title(), fontsize="medium")
    if path is not None:
        save_figure(fig, path)
    return fig


class _SeriesFit:
    """Just what the plots need of a CircleFit, rebuilt from a FitResult ``series`` entry."""

    def __init__(self, d):
        def scalar(key, default=float("nan")):
            return np.asarray(d[key]).item() if key in d else default

        self.H_points = np.asarray(d["H"])
        self.centre = complex(scalar("centre"))
        self.radius = float(scalar("radius"))
        self.resonance_point = complex(scalar("resonance_point"))
        self.f_above = np.asarray(d["f_above_Hz"])
        self.f_below = np.asarray(d["f_below_Hz"])
        self.eta_surface = np.asarray(d["eta_surface"])
        self.diagonal = np.asarray(d["diagonal"]).astype(bool)
        self.loss_factor = float(scalar("loss_factor"))
        self.loss_factor_std = float(scalar("loss_factor_std"))
        self.damping_ratio, self.damping_ratio_std = self.loss_factor / 2, self.loss_factor_std / 2
        self.mode = int(scalar("mode", 0))
        t = float(scalar("tension_N"))
        self.tension_N = None if not np.isfinite(t) else t
        s = np.asarray(d.get("sensor", [""])).ravel()
        s = s[0] if s.size else ""
        self.sensor = (s.decode() if isinstance(s, bytes) else str(s)) or None
        self.source = ""
        self.fitted_kind = "mobility" if d.get("_units", {}).get("H") == "m/s/N" else "receptance"
        self.frequency_Hz = float(scalar("natural_frequency_Hz"))
        f = np.asarray(d["frequency_Hz"])
        self.band_Hz = (float(f.min()), float(f.max()))


def fits_from_series(series: dict) -> list:
    """Circle fits (enough of them to plot) from the ``series`` of a circle-fit FitResult."""
    return [_SeriesFit(d) for name, d in series.items() if name.startswith("circle_")]


__all__ = ["plot_frf", "plot_nyquist", "plot_damping_surface", "plot_circle_fits",
           "fits_from_series", "save_figure"]
