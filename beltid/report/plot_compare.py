"""``beltid compare --plot F``: the residuals of two runs as heat maps (mode x tension) side by side
on one colour scale, with the RMS of each."""

from __future__ import annotations

import numpy as np

from beltid.report.figures import new_figure, save


def _grid(keys, residual):
    F = np.asarray(keys["tension_N"], dtype=float)
    m = np.asarray(keys["mode"], dtype=int)
    Fu, mu = np.unique(F), np.unique(m)
    R = np.full((len(mu), len(Fu)), np.nan)
    n = np.zeros_like(R)
    for i in range(len(F)):
        a, b = np.searchsorted(mu, m[i]), np.searchsorted(Fu, F[i])
        R[a, b] = (0.0 if n[a, b] == 0 else R[a, b]) + residual[i]  # mean over sensors
        n[a, b] += 1
    with np.errstate(invalid="ignore"):
        R = np.where(n > 0, R / np.maximum(n, 1), np.nan)
    return Fu, mu, R


def plot_compare(cmp: dict, path):
    """``cmp`` as built by ``beltid compare``: {"runs": [a, b], "points": {keys..., residual_a,
    residual_b}, "unit"}. Tables without tension and mode keys are drawn as bars per point."""
    pts, unit = cmp["points"], cmp.get("unit", "")
    a, b = cmp["runs"]
    fig = new_figure(11.0, 4.2)
    axes = fig.subplots(1, 2)
    ra, rb = np.asarray(pts["residual_a"], float), np.asarray(pts["residual_b"], float)
    lim = float(np.nanmax(np.abs(np.concatenate([ra, rb])))) or 1.0
    if "tension_N" in pts and "mode" in pts:
        im = None
        for ax, r, run in ((axes[0], ra, a), (axes[1], rb, b)):
            Fu, mu, R = _grid(pts, r)
            im = ax.imshow(R, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto", origin="lower")
            ax.set_xticks(range(len(Fu)), [f"{x:g}" for x in Fu])
            ax.set_yticks(range(len(mu)), [str(x) for x in mu])
            ax.set_xlabel("span tension (N)")
            ax.set_ylabel("mode")
            for (i, j), v in np.ndenumerate(R):
                if np.isfinite(v):
                    ax.text(j, i, f"{v:+.3g}", ha="center", va="center", fontsize=7)
            ax.set_title(f"{run['run_id']}: {', '.join(run['effects']) or 'no effects'}\n"
                         f"RMS {run['rms_residual']:.3g} {unit}", fontsize=8)
        fig.colorbar(im, ax=list(axes), label=f"residual measured - model ({unit})")
    else:
        idx = np.arange(len(ra))
        for ax, r, run in ((axes[0], ra, a), (axes[1], rb, b)):
            ax.bar(idx, r, color=np.where(r >= 0, "C3", "C0"))
            ax.set_ylim(-1.1 * lim, 1.1 * lim)
            ax.set_xlabel("point")
            ax.set_ylabel(f"residual ({unit})")
            ax.set_title(f"{run['run_id']}: RMS {run['rms_residual']:.3g} {unit}", fontsize=8)
    save(fig, path)
