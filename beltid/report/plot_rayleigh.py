"""Figure of ``fit-rayleigh``: measured and model damping ratio against span tension, one panel per
mode, one marker per sensor, the measured 1-sigma (``damping_ratio_std``) as error bars."""

from __future__ import annotations

import numpy as np

from beltid.report.figures import new_figure, save

MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def plot_rayleigh(result, path=None):
    """Draw (and with ``path`` write) the figure; returns the :class:`~matplotlib.figure.Figure`."""
    t = result.tables["damping"]
    F = np.asarray(t.keys["tension_N"], float)
    mode = np.asarray(t.keys["mode"], int)
    sensor = (np.asarray(t.keys["sensor"], dtype=object) if "sensor" in t.keys
              else np.full(F.shape, "", dtype=object))
    std = (result.series.get("measured") or {}).get("damping_ratio_std")
    std = np.asarray(std, float) if std is not None else None
    modes = np.unique(mode)
    fig = new_figure(3.6 * len(modes) + 0.8, 3.8)
    axes = np.atleast_1d(fig.subplots(1, len(modes), sharey=False))
    sensors = list(dict.fromkeys(sensor.tolist()))
    for ax, m in zip(axes, modes):
        sel_m = mode == m
        for j, s in enumerate(sensors):
            sel = sel_m & (sensor == s)
            if not sel.any():
                continue
            o = np.argsort(F[sel])
            yerr = std[sel][o] if std is not None else None
            ax.errorbar(F[sel][o], t.measured[sel][o], yerr=yerr, fmt=MARKERS[j % len(MARKERS)],
                        color=f"C{j}", ms=5, capsize=2, ls="none",
                        label=f"measured, sensor {s}" if s else "measured")
        Fm = np.unique(F[sel_m])
        # the model: one value per (tension, mode) on the modal route, per sensor on frf-time
        for j, s in enumerate(sensors):
            sel = sel_m & (sensor == s)
            if not sel.any():
                continue
            o = np.argsort(F[sel])
            ax.plot(F[sel][o], t.model[sel][o], "-", color="k" if j == 0 else f"C{j}",
                    lw=1.2, alpha=0.8 if j == 0 else 0.5,
                    label="model" if j == 0 else f"model, sensor {s}")
            if result.extra.get("method") == "modal":
                break
        ax.set_xticks(Fm)
        ax.set_xticklabels([f"{x:g}" for x in Fm], fontsize=7)
        ax.set_xlabel("span tension (N)")
        ax.set_ylabel("damping ratio (1)")
        ax.set_title(f"mode {m}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    p = result.parameters
    eff = f" + {', '.join(result.effects)}" if result.effects else ""
    fig.suptitle(f"fit-rayleigh, model '{result.model}'{eff}, {result.extra.get('method', '')}: "
                 f"alpha = {p['alpha'].value:.3g} 1/s, beta = {p['beta'].value:.3g} s, "
                 f"RMS {t.rms:.3g}", fontsize=9)
    if path:
        save(fig, path)
    return fig


__all__ = ["plot_rayleigh"]
