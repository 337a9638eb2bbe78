"""Figures of ``beltid simulate`` results (:mod:`beltid.models.simulate`), drawn from the result's
``series`` only (the same arrays the HDF5 store keeps, so a stored run can be plotted again):

* ``static``: the equilibrium belt geometry with the pulleys (x, y in m);
* ``modes``: mode shapes -- transverse and longitudinal displacement (normalised) against the path
  coordinate along the belt (m from the left tangent point), with the span/arc boundaries;
* ``free``: sensor displacements against time (s) and their amplitude spectra against Hz, in the
  same length unit, with the linearised frequencies and the extracted peaks marked;
* ``frf``: receptance magnitude (m/N) and phase (deg) per sensor (with the linearised FRF and the
  coherence for a time-domain H1 estimate), by :func:`beltid.report.plot_frf.plot_frf`.

Matplotlib's Agg canvas is used directly (no pyplot state, no display).
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

_MAX_SHAPES = 8


def _figure(w, h) -> Figure:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _title(result) -> str:
    e = result.extra
    t = e.get("tension_N")
    parts = [f"simulate {e.get('solution', '')}: model '{result.model}'"]
    if t is not None:
        parts.append(f"F = {t:g} N")
    parts.append(f"{e.get('n_elements')} elements")
    return ", ".join(parts)


def plot_static(result, path=None) -> Figure:
    eq = result.series["equilibrium"]
    fig = _figure(8.0, 3.6)
    ax = fig.subplots()
    x, y = np.asarray(eq["x_m"]), np.asarray(eq["y_m"])
    closed = "pulleys" in result.series
    xs, ys = (np.r_[x, x[:1]], np.r_[y, y[:1]]) if closed else (x, y)
    curve = result.series.get("belt_curve")
    if curve is not None:
        ax.plot(curve["x_m"], curve["y_m"], "-", lw=1.2, color="C0", label="belt at equilibrium")
        ax.plot(x, y, ".", ms=4, color="C0", label="nodes")
    else:
        ax.plot(xs, ys, ".-", lw=1.0, ms=3, color="C0", label="belt nodes at equilibrium")
    if closed:
        pl = result.series["pulleys"]
        t = np.linspace(0, 2 * np.pi, 181)
        for k, (cx, cy, R) in enumerate(zip(pl["x_m"], pl["y_m"], pl["radius_m"])):
            ax.plot(cx + R * np.cos(t), cy + R * np.sin(t), "-", color="0.5", lw=1.0,
                    label="pulleys" if k == 0 else None)
        ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    st = result.extra.get("static", {})
    up, lo = st.get("tension_upper_N"), st.get("tension_lower_N")
    sub = f"span tension {up:.6g} N" if up is not None else ""
    if lo is not None:
        sub += f" (upper), {lo:.6g} N (lower)"
    ax.set_title(sub, fontsize="medium")
    fig.suptitle(_title(result))
    if path is not None:
        fig.savefig(str(path), dpi=120)
    return fig


def plot_modes(result, path=None) -> Figure:
    ms = result.series["mode_shapes"]
    md = result.series["modes"]
    n = min(len(md["frequency_Hz"]), _MAX_SHAPES)
    s = np.asarray(ms["s_m"])
    bounds = np.asarray(ms.get("region_bounds_m", []), float)
    fig = _figure(8.0, 1.55 * n + 1.2)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    regions = _regions(bounds, float(s[-1]) if s.size else 0.0)
    for k, ax in enumerate(axes):
        for name, a, b in regions:
            if "pulley" in name:      # the wrap on a pulley, shaded in every panel
                ax.axvspan(a, b, color="0.9", lw=0, zorder=0)
        ax.plot(s, ms[f"transverse_{k + 1}"], lw=1.1, color="C0", label="transverse")
        ax.plot(s, ms[f"longitudinal_{k + 1}"], lw=1.0, ls="--", color="C1", label="longitudinal")
        for b in bounds:
            ax.axvline(b, color="0.6", lw=0.7, ls=":")
        ax.set_ylim(-1.15, 1.15)
        ax.set_ylabel("shape (1)")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"mode {k + 1}: {md['frequency_Hz'][k]:.5g} Hz, "
                     f"$\\xi$ = {md['damping_ratio'][k]:.3g}, {md['kind'][k]}",
                     fontsize="small", loc="left")
    axes[0].legend(fontsize="x-small", loc="upper right", ncol=2)
    if regions:       # the spans and pulleys named along the top of the first panel
        top = axes[0].secondary_xaxis("top")
        top.set_xticks([(a + b) / 2 for _, a, b in regions], [r[0] for r in regions],
                       fontsize="small")
        top.tick_params(length=0)
    label = ("path coordinate along the belt from the left tangent point (m); shaded: wrap "
             "on a pulley" if bounds.size > 2 else
             "position along the span from its left end (m); pinned at both ends")
    axes[-1].set_xlabel(label)
    more = len(md["frequency_Hz"]) - n
    fig.suptitle(_title(result) + (f" (first {n} of {n + more} modes)" if more > 0 else ""))
    if path is not None:
        fig.savefig(str(path), dpi=120)
    return fig


def _regions(bounds, end) -> list:
    """(name, start, end) of the belt's regions along the path coordinate of a drive (bounds:
    upper span start/end, lower span start/end, m); [] for a span."""
    b = list(bounds)
    if len(b) != 4:
        return []
    out = []
    if b[0] > 1e-9:
        out.append(("left pulley", 0.0, b[0]))
    out += [("upper span", b[0], b[1]), ("right pulley", b[1], b[2]), ("lower span", b[2], b[3])]
    if end - b[3] > 1e-9:
        out.append(("left pulley", b[3], end))
    return out


def plot_free(result, path=None) -> Figure:
    """Sensor displacements against time and their amplitude spectra, both in the same length
    unit (an SI prefix of m chosen from the trace); the linearised frequencies dashed, and the
    natural frequencies extracted from the free response marked on each sensor's spectrum."""
    from beltid.report.figures import scaled

    fr = result.series["free_response"]
    t = np.asarray(fr["time_s"])
    chans = [k for k in fr if k.startswith("disp_") and not k.startswith("_")]
    _, unit, k_len = scaled(np.concatenate([np.asarray(fr[c], float) for c in chans])
                            if chans else [], "m")
    fig = _figure(8.0, 6.6)
    ax_t, ax_f = fig.subplots(2, 1)
    for k, c in enumerate(chans):
        ax_t.plot(t, np.asarray(fr[c]) / k_len, lw=0.8, color=f"C{k}", label=c[5:-2])
    ax_t.set_xlabel("time (s)")
    ax_t.set_ylabel(f"displacement ({unit})")
    ax_t.grid(True, alpha=0.3)
    ax_t.legend(fontsize="small", loc="upper right", title="sensor", title_fontsize="small")
    sp = result.series.get("free_spectrum")
    if sp is not None:
        f = np.asarray(sp["frequency_Hz"])
        tiny = np.finfo(float).tiny
        curves = {}
        for k, c in enumerate(chans):
            key = f"amplitude_{c[5:-2]}_m"
            if key in sp:
                a = np.maximum(np.asarray(sp[key], float) / k_len, tiny)
                curves[c[5:-2]] = (a, f"C{k}")
                ax_f.semilogy(f, a, lw=0.9, color=f"C{k}", label=c[5:-2])
        for j, fl in enumerate(np.asarray(sp.get("linearised_Hz", []), float)):
            ax_f.axvline(fl, color="0.3", ls="--", lw=0.8,
                         label="linearised" if j == 0 else None)
        tab = result.tables.get("frequencies")
        if tab is not None and curves:
            sensors = np.asarray(tab.keys.get("sensor", [None] * len(tab.measured)), dtype=object)
            modes = np.asarray(tab.keys.get("mode", np.arange(1, len(tab.measured) + 1)))
            best = {}  # mode -> (amplitude, frequency): the label goes at the highest peak
            first = True
            for fk, sn, mk in zip(tab.measured, sensors, modes):
                curve = curves.get(str(sn)) if sn is not None else next(iter(curves.values()))
                if not np.isfinite(fk) or curve is None:
                    continue
                a, color = curve
                i = int(np.argmin(np.abs(f - fk)))
                lo, hi = max(i - 2, 0), min(i + 3, f.size)  # the peak line near fk
                ak = float(np.max(a[lo:hi]))
                ax_f.plot([fk], [ak * 1.25], "v", color=color, mec="k", mew=0.5, ms=7,
                          label="extracted from the free response" if first else None)
                first = False
                if ak > best.get(int(mk), (0.0, 0.0))[0]:
                    best[int(mk)] = (ak, float(fk))
            for mk, (ak, fk) in sorted(best.items()):
                ax_f.annotate(f"{mk}: {fk:.5g} Hz", (fk, ak * 1.25), xytext=(5, 6),
                              textcoords="offset points", fontsize=8)
            top = max(float(np.max(a)) for a, _ in curves.values())
            ax_f.set_ylim(top=top * 4.0)
        ax_f.set_xlim(0, float(f[-1]))
        ax_f.legend(fontsize="small", loc="upper right")
    ax_f.set_xlabel("frequency (Hz)")
    ax_f.set_ylabel(f"amplitude spectrum ({unit})")
    ax_f.grid(True, which="both", alpha=0.3)
    fig.suptitle(_title(result))
    if path is not None:
        fig.savefig(str(path), dpi=120)
    return fig


def plot_frf_result(result, path=None) -> Figure:
    from beltid.io.types import FRF
    from beltid.report.plot_frf import plot_frf

    frfs = []
    for name, ser in result.series.items():
        if not name.startswith("frf_"):
            continue
        sensor = name[4:]
        t = result.extra.get("tension_N")
        frfs.append(FRF(np.asarray(ser["frequency_Hz"]), np.asarray(ser["H"]), "receptance", t,
                        sensor + (" (H1)" if "coherence" in ser else ""), ser.get("coherence")))
        if "H_linearised" in ser:
            frfs.append(FRF(np.asarray(ser["frequency_Hz"]), np.asarray(ser["H_linearised"]),
                            "receptance", t, sensor + " (linearised)", None))
    ex = result.extra.get("excitation", {})
    title = _title(result)
    if ex.get("force_at_m") is not None:
        title += f", force at {ex['force_at_m']:.4g} m"
    return plot_frf(frfs, path, title=title)


def plot_simulate(result, path=None) -> Figure:
    """The figure of a simulate result, by its solution (see the module docstring)."""
    solution = result.extra.get("solution")
    plotters = {"static": plot_static, "modes": plot_modes, "free": plot_free,
                "frf": plot_frf_result}
    if solution not in plotters:
        raise ValueError(f"no figure for simulate solution {solution!r}")
    return plotters[solution](result, path)


__all__ = ["plot_simulate", "plot_static", "plot_modes", "plot_free", "plot_frf_result"]
