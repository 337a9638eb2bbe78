"""Figures of ``fit-ei``: measured and model frequencies against tension for each mode, and a map
of the residuals over (tension, mode)."""

from __future__ import annotations

import numpy as np

from beltid.report.figures import new_figure, save


def plot_ei(result, path):
    t = result.tables["frequency"]
    F, mode = np.asarray(t.keys["tension_N"], float), np.asarray(t.keys["mode"], int)
    fig, (ax, axm) = new_figure(1, 2, figsize=(11, 4.5))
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
    lim = np.nanmax(np.abs(R)) if np.isfinite(R).any() else 1.0
    im = axm.imshow(R, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto", origin="lower")
    axm.set_xticks(range(len(Fu)), [f"{x:g}" for x in Fu])
    axm.set_yticks(range(len(mu)), [str(x) for x in mu])
    axm.set_xlabel("span tension (N)")
    axm.set_ylabel("mode")
    axm.set_title("residual measured - model (Hz)", fontsize=9)
    for (i, j), v in np.ndenumerate(R):
        if np.isfinite(v):
            axm.text(j, i, f"{v:+.2f}", ha="center", va="center", fontsize=7)
    fig.colorbar(im, ax=axm, label="residual (Hz)")
    fig.tight_layout()
    save(fig, path)
