"""Figure of ``fit-longitudinal``: each decay with its fit, envelope and residual, then EA and cA
per specimen against specimen length with 1-sigma error bars and the joint values."""

from __future__ import annotations

import numpy as np

from beltid.report.figures import new_figure, save


def plot_longitudinal(result, path):
    decays = [v for k, v in result.series.items() if k.startswith("decay_")]
    nrows = 2 * len(decays) + 1
    fig, axes = new_figure(nrows, 1, figsize=(8, 2.2 * nrows + 1), squeeze=False)
    axes = axes[:, 0]
    for i, d in enumerate(decays):
        ax, axr = axes[2 * i], axes[2 * i + 1]
        t = d["time_s"] - d["time_s"][0]
        offset = float(np.median(d["fit"]))
        ax.plot(t, d["signal"], ".", ms=1.5, color="0.5", label="measured")
        ax.plot(t, d["fit"], "-", lw=0.8, color="C0", label="damped-sinusoid fit")
        ax.plot(t, offset + d["envelope"], "-", lw=0.8, color="C1", label="Hilbert envelope")
        ax.plot(t, offset - d["envelope"], "-", lw=0.8, color="C1")
        ax.set_ylabel("signal (SI)")
        ax.set_title(str(d.get("_name", f"decay {i}")), fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        axr.plot(t, d["signal"] - d["fit"], lw=0.5, color="C3")
        axr.set_ylabel("residual (SI)")
        axr.set_xlabel("time (s)")
    ax = axes[-1]
    L = np.array([g["length_m"] for g in result.groups])
    for name, color, axis in (("EA", "C0", ax), ("cA", "C2", ax.twinx())):
        v = np.array([g["parameters"][name].value for g in result.groups])
        s = np.array([g["parameters"][name].std for g in result.groups])
        p = result.parameters[name]
        axis.errorbar(L, v, yerr=np.where(np.isfinite(s), s, 0), fmt="o", color=color, capsize=3,
                      label=f"{name} per specimen")
        axis.axhline(p.value, color=color, ls="--", lw=1, label=f"joint {name} = {p.value:.4g} {p.unit}")
        if np.isfinite(p.std):
            axis.axhspan(p.value - p.std, p.value + p.std, color=color, alpha=0.1)
        axis.set_ylabel(f"{name} ({p.unit})", color=color)
        axis.legend(fontsize=7, loc="upper left" if name == "EA" else "lower right")
    ax.set_xlabel("specimen length (m)")
    ax.set_title("EA and cA per specimen (1-sigma error bars)", fontsize=9)
    fig.tight_layout()
    save(fig, path)
