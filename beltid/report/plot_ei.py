"""Figures of ``fit-ei``: measured and model frequencies against tension for each mode, and a map
of the residuals over (tension, mode) whose numbers are black on light cells and white on dark
ones (by the cell colour's luminance)."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import Normalize

from beltid.report.figures import new_figure, save, text_colour_on


def plot_ei(result, path=None):
    """Draw (and with ``path`` write) the figure; returns the :class:`~matplotlib.figure.Figure`."""
    t = result.tables["frequency"]
    F, mode = np.asarray(t.keys["tension_N"], float), np.asarray(t.keys["mode"], int)
    fig = new_figure(11.0, 4.5)
    ax, axm = fig.subplots(1, 2)
    for k, m in enumerate(np.unique(mode)):
        sel = mode == m
        o = np.argsort(F[sel])
        ax.plot(F[sel][o], t.measured[sel][o], "o", color=f"C{k}", label=f"mode {m} measured")
        ax.plot(F[sel][o], t.model[sel][o], "-", color=f"C{k}", label=f"mode {m} model")
    eff = f" + {', '.join(result.effects)}" if result.effects else ""
    ax.set_xlabel("span tension (N)")
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_title(f"model '{result.model}'{eff}: RMS {t.rms:.3g} Hz", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    Fu, mu = np.unique(F), np.unique(mode)
    R = np.full((len(mu), len(Fu)), np.nan)
    for i in range(len(F)):
        R[np.searchsorted(mu, mode[i]), np.searchsorted(Fu, F[i])] = t.residual[i]
    lim = float(np.nanmax(np.abs(R))) if np.isfinite(R).any() else 1.0
    lim = lim or 1.0
    cmap, norm = colormaps["RdBu_r"], Normalize(vmin=-lim, vmax=lim)
    im = axm.imshow(R, cmap=cmap, norm=norm, aspect="auto", origin="lower")
    axm.set_xticks(range(len(Fu)), [f"{x:g}" for x in Fu])
    axm.set_yticks(range(len(mu)), [str(x) for x in mu])
    axm.set_xlabel("span tension (N)")
    axm.set_ylabel("mode number (1)")
    axm.set_title("residual measured - model (Hz)", fontsize=9)
    for (i, j), v in np.ndenumerate(R):
        if np.isfinite(v):
            axm.text(j, i, f"{v:+.2f}", ha="center", va="center", fontsize=7,
                     color=text_colour_on(cmap(norm(v))))
    fig.colorbar(im, ax=axm, label="residual (Hz)")
    if path is not None:
        save(fig, path)
    return fig
