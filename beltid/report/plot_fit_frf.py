"""Figure of ``beltid fit-frf``: measured and fitted receptance, magnitude (dB re 1 m/N) and
phase (deg), one column per tension, one colour per sensor, the RMS misfit of each FRF in the
legend."""

from __future__ import annotations

import numpy as np

from beltid.report.figures import new_figure, save


def plot_fit_frf(result, path=None):
    """Draw (and with ``path`` write) the measured and fitted FRFs of a fit-frf ``result``."""
    groups = result.groups
    if not groups:
        raise ValueError("the result holds no FRFs to plot")
    tensions = sorted({g["tension_N"] for g in groups})
    sensors = sorted({g["sensor"] for g in groups})
    colours = {s: f"C{i % 10}" for i, s in enumerate(sensors)}
    fig = new_figure(max(4.5, 3.6 * len(tensions)), 6.0)
    axes = np.asarray(fig.subplots(2, len(tensions), sharex="col", squeeze=False))
    for k, g in enumerate(groups):
        s = result.series.get(f"frf_{k + 1}")
        if s is None:
            continue
        j = tensions.index(g["tension_N"])
        f = np.asarray(s["frequency_Hz"])
        Hm, Hf = np.asarray(s["H_measured"]), np.asarray(s["H_model"])
        c = colours[g["sensor"]]
        am, ap = axes[0, j], axes[1, j]
        am.plot(f, 20 * np.log10(np.abs(Hm)), ".", ms=2.5, color=c, alpha=0.6)
        am.plot(f, 20 * np.log10(np.abs(Hf)), "-", lw=1.2, color=c,
                label=f"{g['sensor']}: {g['rms_dB']:.2f} dB rms")
        ap.plot(f, np.degrees(np.angle(Hm)), ".", ms=2.5, color=c, alpha=0.6)
        ap.plot(f, np.degrees(np.angle(Hf)), "-", lw=1.2, color=c)
    for j, F in enumerate(tensions):
        axes[0, j].set_title(f"{F:g} N")
        axes[0, j].legend(fontsize=7, title="dots measured, line fit", title_fontsize=7)
        axes[1, j].set_xlabel("frequency (Hz)")
        axes[1, j].set_ylim(-185, 185)
        axes[1, j].set_yticks([-180, -90, 0, 90, 180])
    axes[0, 0].set_ylabel("|H| (dB re 1 m/N)")
    axes[1, 0].set_ylabel("phase (deg)")
    p = result.parameters
    fig.suptitle("fit-frf: " + ", ".join(f"{n} = {p[n].value:.4g} {p[n].unit}"
                                         for n in ("EI", "alpha", "beta") if n in p), fontsize=9)
    if path is not None:
        save(fig, path)
    return fig


__all__ = ["plot_fit_frf"]
