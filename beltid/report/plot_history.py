"""``beltid history STORE --plot F``: the RMS residual of each fit on a log axis, one panel per
unit (Hz, dB, dimensionless: never one axis for quantities of different units), each step
labelled with the effect it added (or removed) against the previous run of the same command, and,
for a run made with ``--diagnose``, its ranked candidates (the RMS each would reach) beside it,
numbered, with the noise level. Runs without a residual (``simulate``) are not plotted; the
caption says how many. The x axis is the run's number in the store (``beltid history`` lists
the numbers with the run ids)."""

from __future__ import annotations

import math

import numpy as np

from beltid.report.figures import new_figure, save

#: Width of the figure (inches): a page width, whatever the number of runs.
WIDTH_IN = 9.0


def step_labels(runs) -> list:
    """Per run: '+effect' / '-effect' against the previous run of the same command, the model
    when it changed, or the model and effects of the first run."""
    out, last = [], {}
    for r in runs:
        prev = last.get(r["command"])
        eff = list(r.get("effects") or [])
        if prev is None:
            lab = f"{r['model']}" + (f" + {', '.join(eff)}" if eff else "")
        else:
            added = [e for e in eff if e not in prev["effects"]]
            removed = [e for e in prev["effects"] if e not in eff]
            parts = [f"+{e}" for e in added] + [f"-{e}" for e in removed]
            if r["model"] != prev["model"]:
                parts.insert(0, f"model {r['model']}")
            lab = ", ".join(parts) or "same effects"
        out.append(lab)
        last[r["command"]] = {"effects": eff, "model": r["model"]}
    return out


def _unit_label(unit: str) -> str:
    return "dimensionless" if unit in ("1", "") else unit


def _plotted(runs):
    """Indices of the runs that have a finite, positive RMS residual (a log axis)."""
    return [i for i, r in enumerate(runs)
            if math.isfinite(float(r.get("rms_residual", math.nan)))
            and float(r["rms_residual"]) > 0]


def plot_history(runs, path, diagnoses=None):
    """``runs`` as from :func:`beltid.store.list_runs` (oldest first); ``diagnoses`` run_id ->
    diagnosis object. Returns the Figure."""
    diagnoses = diagnoses or {}
    labels = step_labels(runs)
    shown = _plotted(runs)
    units = list(dict.fromkeys(str(runs[i].get("rms_unit", "")) for i in shown)) or ["1"]
    n = len(units)
    longest = max((len(labels[i]) for i in shown), default=10)
    fig = new_figure(WIDTH_IN, 1.4 + 2.2 * n + 0.075 * min(longest, 60))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    number = np.arange(1, len(runs) + 1)
    notes = []
    for ax, unit in zip(axes, units):
        sel = [i for i in shown if str(runs[i].get("rms_unit", "")) == unit]
        lo, hi = math.inf, 0.0
        for k, cmd in enumerate(dict.fromkeys(runs[i]["command"] for i in sel)):
            idx = [i for i in sel if runs[i]["command"] == cmd]
            y = np.array([runs[i]["rms_residual"] for i in idx], float)
            ax.plot(number[idx], y, "o-", color=f"C{k}", label=cmd, ms=5)
            lo, hi = min(lo, y.min()), max(hi, y.max())
        for i in sel:
            d = diagnoses.get(runs[i]["run_id"])
            if not d:
                continue
            cands = [c for c in d.get("candidates", []) if c.get("rms_residual")][:4]
            names = []
            for rank, c in enumerate(cands, start=1):
                good = bool(c.get("explains"))
                xc = number[i] + 0.1 + 0.12 * rank      # side by side: equal RMS do not hide
                ax.plot(xc, c["rms_residual"], "*" if good else "x",
                        color="C3" if good else "0.35", ms=6)
                ax.annotate(str(rank), (xc, c["rms_residual"]),
                            textcoords="offset points", xytext=(0, -5), ha="center",
                            va="top", fontsize=6, color="0.25")
                lo, hi = min(lo, c["rms_residual"]), max(hi, c["rms_residual"])
                names.append(f"{rank} {c['effect']}")
            sig = (d.get("noise") or {}).get("sigma_rms")
            if sig:
                ax.hlines(sig, number[i] - 0.35, number[i] + 0.7, colors="C2", linestyles=":")
                lo = min(lo, sig)
            notes.append(f"run {number[i]} ({d.get('verdict', '')}): candidates "
                         + ", ".join(names)
                         + (f"; dotted: noise ({d['noise']['method']})" if sig else ""))
        ax.set_yscale("log")
        if math.isfinite(lo) and hi > 0:
            ax.set_ylim(lo / 2.0, hi * 2.0)
        ax.set_ylabel(f"RMS residual ({_unit_label(unit)})")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("run in the store, oldest first (number: its place in `beltid history`), and the step it made")
    axes[-1].set_xlim(0.4, len(runs) + 0.8)
    # each run's step (what it added against the previous run of its command) is its tick label
    ticks = shown if len(shown) <= 40 else shown[:: math.ceil(len(shown) / 40)]
    # upright (90 degrees): rotated labels of neighbouring runs never run into each other
    axes[-1].set_xticks(number[ticks], [f"{number[i]}: {labels[i]}" for i in ticks],
                        rotation=90, fontsize=7)
    axes[0].set_title("model error run by run (x: candidate effects of a --diagnose run, "
                      "*: one that explains the data)", fontsize=9)
    skipped = len(runs) - len(shown)
    if skipped:
        kinds = sorted({runs[i]["command"] for i in range(len(runs)) if i not in shown})
        notes.append(f"not plotted: {skipped} run(s) without a residual ({', '.join(kinds)})")
    if notes:
        fig.supxlabel("\n".join(notes), fontsize=7, ha="left", x=0.01, color="0.25")
    save(fig, path)
    return fig
