"""Figure of ``fit-longitudinal``: each decay (normalised by its fitted amplitude) with its fit,
envelope and residual, then EA and cA per specimen against specimen length in two panels, each with
the per-specimen 1-sigma error bars (where the data give them: decay fits do, a modal table without
uncertainties does not, and the panel says so) and the joint value with its 1-sigma band."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.ticker import MaxNLocator

from beltid.report.figures import new_figure, save


def _trim_ends(t, env, fit):
    """The Hilbert envelope without its end effects: the transform of a finite record is wrong
    over about one oscillation period at each end (the spikes of an analytic signal that starts
    and stops abruptly), so one period -- from the fit's zero crossings -- is left out there."""
    crossings = np.count_nonzero(np.diff(np.signbit(fit)))
    n = len(t)
    per = int(np.ceil(2 * n / crossings)) if crossings >= 2 else max(1, n // 20)
    keep = np.zeros(n, bool)
    keep[per:n - per] = True
    return np.where(keep, env, np.nan)


def _per_specimen_panel(ax, result, name, color):
    L = np.array([g["length_m"] for g in result.groups], float)
    v = np.array([g["parameters"][name].value for g in result.groups], float)
    s = np.array([g["parameters"][name].std for g in result.groups], float)
    p = result.parameters[name]
    has = np.isfinite(s)
    if has.any():
        ax.errorbar(L[has], v[has], yerr=s[has], fmt="o", ms=4, color=color, capsize=5, elinewidth=1.2,
                    label=f"{name} per specimen ± 1σ")
    if (~has).any():
        ax.plot(L[~has], v[~has], "o", mfc="none", color=color,
                label=f"{name} per specimen (no uncertainty in the data)")
    lo, hi = (L.min(), L.max()) if L.size else (0.0, 1.0)
    pad = 0.08 * (hi - lo or 0.1)
    xs = [lo - pad, hi + pad]
    ax.plot(xs, [p.value] * 2, "--", color="0.25", lw=1.0,
            label=f"joint {name} = {p.value:.4g} {p.unit}")
    if np.isfinite(p.std) and p.std > 0:
        ax.fill_between(xs, p.value - p.std, p.value + p.std, color="0.25", alpha=0.15, lw=0,
                        label=f"joint ± 1σ ({p.std:.2g} {p.unit})")
    ax.set_xlim(*xs)
    # plain numbers on both axes: one specimen (or nearly equal values) would otherwise get an
    # offset text such as +2.26e4 that a reader must add to every tick
    ax.ticklabel_format(axis="both", style="plain", useOffset=False)
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.yaxis.set_major_locator(MaxNLocator(6))
    ax.set_xlabel("specimen length (m)")
    ax.set_ylabel(f"{name} ({p.unit})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"{name}: per specimen" + (" ± 1σ" if has.all() else "") + ", and joint fit",
                 fontsize=9)


def plot_longitudinal(result, path=None):
    """Draw (and with ``path`` write) the figure; returns the :class:`~matplotlib.figure.Figure`."""
    decays = [v for k, v in result.series.items() if k.startswith("decay_")]
    nrows = 2 * len(decays) + 1
    fig = new_figure(9.0, 2.2 * 2 * len(decays) + 3.4)
    gs = fig.add_gridspec(nrows, 2, height_ratios=[1.4, 0.8] * len(decays) + [1.6])
    for i, d in enumerate(decays):
        ax = fig.add_subplot(gs[2 * i, :])
        axr = fig.add_subplot(gs[2 * i + 1, :], sharex=ax)
        ax.tick_params(labelbottom=False)
        t = np.asarray(d["time_s"], float) - float(d["time_s"][0])
        offset = float(np.median(d["fit"]))
        env = np.asarray(d["envelope"], float)
        a0 = float(np.max(np.abs(np.asarray(d["fit"], float) - offset))) or 1.0
        y, fit = (np.asarray(d["signal"]) - offset) / a0, (np.asarray(d["fit"]) - offset) / a0
        ax.plot(t, y, ".", ms=1.5, color="0.5", label="measured")
        ax.plot(t, fit, "-", lw=0.8, color="C0", label="damped-sinusoid fit")
        env = _trim_ends(t, env, fit)
        ax.plot(t, env / a0, "-", lw=0.8, color="C1",
                label="Hilbert envelope (one period left out at each end)")
        ax.plot(t, -env / a0, "-", lw=0.8, color="C1")
        ax.set_ylabel("signal / amplitude (1)")
        # the record's file name, not its folder: a long path ran off the canvas
        name = Path(str(d.get("_name", f"decay {i}"))).name
        ax.set_title(f"{name}: signal less its offset, divided by the fit's largest amplitude",
                     fontsize=9, wrap=True)
        ax.legend(fontsize=7, loc="upper right")
        axr.plot(t, y - fit, lw=0.5, color="C3")
        axr.set_ylabel("residual (1)")
        axr.set_xlabel("time (s)")
    for col, (name, color) in enumerate((("EA", "C0"), ("cA", "C2"))):
        _per_specimen_panel(fig.add_subplot(gs[-1, col]), result, name, color)
    if path is not None:
        save(fig, path)
    return fig
