"""Figure of ``beltid fit-frf``: measured and fitted receptance, magnitude (dB re 1 m/N) and
phase (deg), one column per tension, one colour per sensor, the RMS misfit of each FRF in the
legend."""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from beltid.report.figures import new_figure, save


def _phase(H):
    """Phase in degrees with the line broken (NaN) at each +-180 wrap, so that no vertical line
    joins -180 and 180."""
    ph = np.degrees(np.angle(H))
    jump = np.flatnonzero(np.abs(np.diff(ph)) > 180.0)
    return np.insert(ph, jump + 1, np.nan)


def _freq_at_wraps(f, H):
    ph = np.degrees(np.angle(H))
    jump = np.flatnonzero(np.abs(np.diff(ph)) > 180.0)
    return np.insert(np.asarray(f, float), jump + 1, np.nan)


def plot_fit_frf(result, path=None):
    """Draw (and with ``path`` write) the measured and fitted FRFs of a fit-frf ``result``."""
    groups = result.groups
    if not groups:
        raise ValueError("the result holds no FRFs to plot")
    tensions = sorted({g["tension_N"] for g in groups})
    sensors = sorted({g["sensor"] for g in groups})
    colours = {s: f"C{i % 10}" for i, s in enumerate(sensors)}
    width = max(6.0, 3.6 * len(tensions))
    fig = new_figure(width, 6.4)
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
        # the model as a thin dark line under the measured points, so that the measured peaks
        # stay visible where the two agree
        am.plot(f, 20 * np.log10(np.abs(Hf)), "-", lw=0.8, color="0.15", zorder=2)
        am.plot(f, 20 * np.log10(np.abs(Hm)), "o", ms=2.2, mew=0, color=c, alpha=0.8, zorder=3,
                label=f"{g['sensor']}: {g['rms_dB']:.2f} dB rms")
        ap.plot(_freq_at_wraps(f, Hf), _phase(Hf), "-", lw=0.8, color="0.15", zorder=2)
        ap.plot(f, np.degrees(np.angle(Hm)), "o", ms=2.2, mew=0, color=c, alpha=0.8, zorder=3)
    for j, F in enumerate(tensions):
        axes[0, j].set_title(f"{F:g} N")
        if j == 0:          # one legend for all columns, outside the data
            h, lab = axes[0, j].get_legend_handles_labels()
            h.append(Line2D([], [], color="0.15", lw=0.8))
            lab.append("model (fit)")
            fig.legend(h, [f"measured at {x}" for x in lab[:-1]] + lab[-1:], fontsize=7,
                       loc="outside lower center", ncols=min(len(h), 4), frameon=False)
        axes[1, j].set_xlabel("frequency (Hz)")
        axes[1, j].set_ylim(-185, 185)
        axes[1, j].set_yticks([-180, -90, 0, 90, 180])
    axes[0, 0].set_ylabel("|H| (dB re 1 m/N)")
    axes[1, 0].set_ylabel("phase (deg)")
    p = result.parameters
    parts = [f"{n} = {p[n].value:.4g} ± {p[n].std:.2g} {p[n].unit}"
             for n in ("EI", "alpha", "beta") if n in p]
    parts += [f"{n} = {q.value:.4g} {q.unit}" for n, q in p.items() if "." in n]
    # wrapped between parameters to the figure's width: a title wider than the figure is
    # clipped on both sides
    lines, line = [], "fit-frf:"
    for part in parts:
        if len(line) + len(part) + 2 > width * 11 and line != "fit-frf:":
            lines.append(line.rstrip(","))
            line = ""
        line = f"{line} {part},".strip()
    lines.append(line.rstrip(","))
    fig.suptitle("\n".join(lines), fontsize=9)
    if path is not None:
        save(fig, path)
    return fig


__all__ = ["plot_fit_frf"]
