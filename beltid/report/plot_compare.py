"""``beltid compare --plot F``: the residuals of two runs as heat maps (mode x tension) side by side
on one colour scale, with the RMS of each."""

from __future__ import annotations

import numpy as np

from beltid.report.figures import new_figure, save, text_colour_on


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
    ra, rb = np.asarray(pts["residual_a"], float), np.asarray(pts["residual_b"], float)
    lim = (float(np.nanmax(np.abs(np.concatenate([ra, rb])))) if ra.size else 0.0) or 1.0
    if "tension_N" in pts and "mode" in pts:
        fig = new_figure(11.0, 4.2)
        axes = fig.subplots(1, 2)
        im = None
        for ax, r, run in ((axes[0], ra, a), (axes[1], rb, b)):
            Fu, mu, R = _grid(pts, r)
            im = ax.imshow(R, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto", origin="lower")
            ax.set_xticks(range(len(Fu)), [f"{x:g}" for x in Fu])
            ax.set_yticks(range(len(mu)), [str(x) for x in mu])
            ax.set_xlabel("span tension (N)")
            ax.set_ylabel("mode (1)")
            for (i, j), v in np.ndenumerate(R):
                if np.isfinite(v):   # black or white, whichever reads on the cell's colour
                    ax.text(j, i, f"{v:+.3g}", ha="center", va="center", fontsize=7,
                            color=text_colour_on(im.cmap(im.norm(v))))
            ax.set_title(f"{run['run_id']}: {', '.join(run['effects']) or 'no effects'}\n"
                         f"RMS {run['rms_residual']:.3g} {unit}", fontsize=8)
        fig.colorbar(im, ax=list(axes), label=f"residual measured - model ({unit})")
    else:
        # points without a (tension, mode) grid: A and B side by side at each point, each point
        # named by its key columns
        keys = [k for k in pts if k not in ("measured", "residual_a", "residual_b")]
        names = ["\n".join(_short(k, pts[k][i]) for k in keys) for i in range(len(ra))]
        fig = new_figure(min(11.0, max(6.0, 0.9 * len(ra) + 3.0)), 4.6)
        ax = fig.subplots()
        idx = np.arange(len(ra))
        w = 0.38
        for off, r, run, c, tag in ((-w / 2, ra, a, "C0", "A"), (w / 2, rb, b, "C1", "B")):
            ax.bar(idx + off, r, width=w, color=c,
                   label=f"{tag} {run['run_id']} ({', '.join(run['effects']) or 'no effects'}): "
                         f"RMS {run['rms_residual']:.3g} {unit}")
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set_ylim(-1.25 * lim, 1.25 * lim)
        ax.set_xticks(idx, names, fontsize=7)
        ax.set_xlabel(f"point ({', '.join(keys)})" if keys else "point (index)")
        ax.set_ylabel(f"residual measured - model ({unit or '1'})")
        ax.legend(fontsize=7, loc="upper left")
        ax.grid(axis="y", alpha=0.3)
        ax.set_title(f"'{cmp.get('table', '')}' residuals of two runs", fontsize=9)
    save(fig, path)
    return fig


def _short(key, value) -> str:
    """A key column's value as a tick label: numbers with their unit (0.2 m), texts as they
    are (a specimen's file name without its folder)."""
    from pathlib import PurePath

    if isinstance(value, (int, float, np.number)) and not isinstance(value, bool):
        unit = key.rsplit("_", 1)[1] if "_" in key else ""
        return f"{float(value):g} {unit}".strip() if unit in ("m", "kg", "N", "Hz", "s") \
            else f"{key} {value}"
    return PurePath(str(value)).name
