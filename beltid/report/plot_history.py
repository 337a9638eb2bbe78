"""``beltid history STORE --plot F``: the RMS residual of each run on a log axis, each step labelled
with the effect it added (or removed) against the previous run of the same command, and, for a
run made with ``--diagnose``, its ranked candidates (RMS each would reach) beside it."""

from __future__ import annotations

import numpy as np

from beltid.report.figures import new_figure, save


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


def plot_history(runs, path, diagnoses=None):
    """``runs`` as from :func:`beltid.store.list_runs`; ``diagnoses`` run_id -> diagnosis object."""
    diagnoses = diagnoses or {}
    fig = new_figure(max(6.0, 1.4 * len(runs) + 2), 4.8)
    ax = fig.subplots()
    x = np.arange(len(runs))
    rms = np.array([r["rms_residual"] for r in runs], dtype=float)
    labels = step_labels(runs)
    for cmd in dict.fromkeys(r["command"] for r in runs):
        sel = [i for i, r in enumerate(runs) if r["command"] == cmd]
        ax.plot(x[sel], rms[sel], "o-", label=f"{cmd} ({runs[sel[0]]['rms_unit']})")
    for i, lab in enumerate(labels):
        ax.annotate(lab, (x[i], rms[i]), textcoords="offset points", xytext=(4, 8), fontsize=7,
                    rotation=20)
        d = diagnoses.get(runs[i]["run_id"])
        if d:
            cands = [c for c in d.get("candidates", []) if c.get("rms_residual")][:4]
            for k, c in enumerate(cands):
                ax.plot(x[i] + 0.15, c["rms_residual"], "x" if not c.get("explains") else "*",
                        color="0.4" if not c.get("explains") else "C3", ms=7)
                ax.annotate(f"{k + 1}. {c['effect']}", (x[i] + 0.15, c["rms_residual"]),
                            textcoords="offset points", xytext=(5, -3), fontsize=6, color="0.3")
            sig = (d.get("noise") or {}).get("sigma_rms")
            if sig:
                ax.hlines(sig, x[i] - 0.3, x[i] + 0.5, colors="C2", linestyles=":")
                ax.annotate(f"noise ({d['noise']['method']})", (x[i] + 0.5, sig), fontsize=6,
                            color="C2")
            ax.annotate(d.get("verdict", ""), (x[i], rms[i]), textcoords="offset points",
                        xytext=(4, -12), fontsize=7, color="C3")
    ax.set_yscale("log")
    ax.set_xticks(x, [r["run_id"][-9:] for r in runs], rotation=30, fontsize=7)
    ax.set_xlabel("run (oldest first)")
    ax.set_ylabel("RMS residual")
    ax.set_title("model error, run by run (x: diagnosed candidates, *: explains the data)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    save(fig, path)
