"""Figures of the fit-rayleigh targets (issue 10): run ``python benchmarks/fit_rayleigh.py
[--frf-time] [--skip-drive]``.

1. ``--model span --method modal`` on the published table: fit time (best of 3, imports and table
   reading excluded) and alpha, beta, RMS.
2. ``--model drive --method modal``: the element count's damping ratios against the converged
   ones (upper-span orders 1-3 at 198 and 693 N, alpha = 2.8 1/s, beta = 1.8e-4 s, the 20 g
   transducer; reference: 160 elements), then the fit's wall time at the chosen count.
3. ``--method frf`` (circle fits of the expected H1, issue 24): the whole fit on the published
   table, span and drive (64 and 96 elements, ``--jobs 2``), with its per-tension evaluation
   times (the first one at a tension solves the statics, later ones reuse them), and one
   evaluation with the frf-time settings below for the ratio between the two routes.
4. ``--frf-time``: wall time per tension of the virtual shaker test (span, 8 elements, 2 s
   segments, 4 averages) and the speed-up of two tensions with ``--jobs 2``.
Prints the machine's load average: the machine is shared, the figures scale with it.
"""

import argparse
import os
import time

import numpy as np

from beltid.identify.rayleigh import modal_model, rig_context, run_fit_rayleigh
from beltid.io import load_config, read_damping

TABLE = os.path.join(os.path.dirname(__file__), "..", "data", "paper-5pk1200", "span_damping.csv")


def load():
    return "load average %.1f %.1f %.1f" % os.getloadavg()


def span(cfg, table):
    best, r = np.inf, None
    for _ in range(3):
        t0 = time.perf_counter()
        r = run_fit_rayleigh(table, cfg, model="span")
        best = min(best, time.perf_counter() - t0)
    p = r.parameters
    print(f"span, modal: fit {best:.3f} s (best of 3; {load()}); alpha {p['alpha'].value:.3g} "
          f"+- {p['alpha'].std:.2g} 1/s, beta {p['beta'].value:.3g} +- {p['beta'].std:.2g} s, "
          f"corr {r.extra['correlation_alpha_beta']:.2f}, RMS {r.rms_residual:.3g}")


def drive(cfg, table, n_fit):
    ctx = rig_context(cfg, "drive")
    v = {"alpha": 2.8, "beta": 1.8e-4}
    F = np.repeat([198.0, 693.0], 3)
    mode = np.tile([1, 2, 3], 2)
    res = {}
    for n in (24, 32, 48, 64, 96, 160):
        m = modal_model(cfg, "drive", ctx, elements=n)
        t0 = time.perf_counter()
        res[n] = m(v, F, mode)
        m.close()
        print(f"drive, {n:3d} elements: xi = {np.array2string(res[n], precision=5)} "
              f"({time.perf_counter() - t0:.1f} s)")
    ref = res[160]
    for n, x in res.items():
        print(f"  {n:3d} elements: largest |xi/xi_160 - 1| = {np.max(np.abs(x / ref - 1)):.2%}")
    t0 = time.perf_counter()
    r = run_fit_rayleigh(table, cfg, model="drive", elements=n_fit)
    wall = time.perf_counter() - t0
    p = r.parameters
    print(f"drive, modal, {n_fit} elements: fit wall time {wall:.1f} s ({load()}); alpha "
          f"{p['alpha'].value:.3g} +- {p['alpha'].std:.2g} 1/s, beta {p['beta'].value:.3g} +- "
          f"{p['beta'].std:.2g} s, corr {r.extra['correlation_alpha_beta']:.2f}, RMS "
          f"{r.rms_residual:.3g}")


def frf_route(cfg, table, drive_elements=(64, 96)):
    from beltid.models.damping_time import ShakerDampingSolver

    for model, n in [("span", None)] + [("drive", k) for k in drive_elements]:
        t0 = time.perf_counter()
        r = run_fit_rayleigh(table, cfg, model=model, method="frf", elements=n, jobs=2)
        wall = time.perf_counter() - t0
        p = r.parameters
        runs = r.extra["frf_runs"]
        first = [x["wall_time_s"] for x in runs[:6]]
        later = [x["wall_time_s"] for x in runs[6:]] or [float("nan")]
        solver = runs[0]["frf_solver"]
        print(f"{model}, frf{'' if n is None else f', {n} elements'}, --jobs 2: fit wall time "
              f"{wall:.1f} s ({load()}); {len(runs)} evaluations, first per tension "
              f"{np.median(first):.2f} s, later {np.median(later):.2f} s (median), FRF solver "
              f"{solver['solver']}{'' if 'n_basis' not in solver else ' basis %d' % solver['n_basis']};"
              f" alpha {p['alpha'].value:.3g} +- {p['alpha'].std:.2g} 1/s, beta "
              f"{p['beta'].value:.3g} +- {p['beta'].std:.2g} s, RMS {r.rms_residual:.3g}; "
              f"{r.message}")
    ctx = rig_context(cfg, "span")
    tr = (ctx["transducer_kg"], ctx["excitation_m"])
    ts = ShakerDampingSolver(cfg, "span", transducer=tr, xi_min={198.0: 0.01, 693.0: 0.01},
                             elements=8, segment_s=2.0, averages=4, route="frequency")
    t0 = time.perf_counter()
    ts({"alpha": 2.8, "beta": 1.8e-4}, [198.0, 693.0], [1, 1], ["quarter", "quarter"])
    wall = time.perf_counter() - t0
    ts.close()
    print(f"frf, span, 8 elements, 2 s segments: two tensions {wall:.2f} s with 1 job (frf-time "
          "the same: see --frf-time)")


def frf_time(cfg):
    from beltid.models.damping_time import ShakerDampingSolver

    ctx = rig_context(cfg, "span")
    v = {"alpha": 2.8, "beta": 1.8e-4}
    tr = (ctx["transducer_kg"], ctx["excitation_m"])
    walls = {}
    for jobs in (1, 2):
        ts = ShakerDampingSolver(cfg, "span", transducer=tr, xi_min={198.0: 0.01, 693.0: 0.01},
                                 elements=8, jobs=jobs, segment_s=2.0, averages=4)
        t0 = time.perf_counter()
        ts(v, [198.0, 693.0], [1, 1], ["quarter", "quarter"])
        walls[jobs] = time.perf_counter() - t0
        per = [f"{r['tension_N']:g} N: {r['wall_time_s']:.1f} s ({r['n_steps']} steps)" for r in ts.runs]
        ts.close()
        print(f"frf-time, span, 8 elements, {jobs} job(s): two tensions {walls[jobs]:.1f} s; "
              + "; ".join(per))
    print(f"frf-time speed-up with --jobs 2: {walls[1] / walls[2]:.2f} ({load()})")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--frf-time", action="store_true")
    ap.add_argument("--skip-drive", action="store_true")
    ap.add_argument("--drive-elements", type=int, default=64)
    a = ap.parse_args()
    cfg = load_config(None)
    table = read_damping(TABLE)
    span(cfg, table)
    if not a.skip_drive:
        drive(cfg, table, a.drive_elements)
    frf_route(cfg, table, () if a.skip_drive else (64, 96))
    if a.frf_time:
        frf_time(cfg)
