"""Benchmark of the whole loop on the drive model (issue 24): fit, diagnose, add, refit.

Prints, each the best of ``--repeats`` (default 3) runs of the CLI in a fresh process (imports
included, as a user sees it), with the machine's load average before and after (the reference
machine is shared: measure when it is below ~1.2), beside the figures measured on main before
issue 24 (``BEFORE``):

* ``fit-ei --model drive --jobs 2 --diagnose`` on the published table (96 elements) and on
  ``data/drive-point-mass/`` (Exudyn's frequencies with a hidden 3 g point mass; pulleys held,
  as Exudyn has them) at 96 and 192 elements (targets 10 s, 10 s, 20 s);
* the refit after adding the effect the diagnosis names (target 5 s);
* a fresh process's first drive solve (imports and numba's cached kernels; target 2 s after
  the first ever);
* ``beltid simulate frf --model drive --elements 32 --lines 500`` (target 20 ms for the FRF), by
  the default solver and by the complete complex-mode expansion, and the same at 96 elements;
* static + eigen solution (upper-span modes 1-3) of the drive at 96 and 192 elements, beltid
  and Exudyn side by side in one process (``--exudyn``; pulleys held, same rig), best of 3.

Run: ``python benchmarks/drive_loop.py [--repeats N] [--quick] [--exudyn] [--frf-only]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ROOT / "data" / "paper-5pk1200" / "span_frequencies.csv"
POINT_MASS = ROOT / "data" / "drive-point-mass" / "span_frequencies.csv"
HELD = ["--set", 'simulator.pulleys="fixed"']
PROGRAM = [sys.executable, "-c",
           "import sys; sys.argv[0] = 'beltid'; from beltid.cli.main import main; main()"]
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

#: measured on main before issue 24 (commit 4742cde), this machine, load average 3-4 (s)
BEFORE = {"diagnose, published, 96": 101.4, "diagnose, point mass, 96": None,
          "baseline, point mass, 96": 24.2, "first drive solve in a process": 0.66,
          "simulate frf, 32 el., 500 lines": 0.41}


def load():
    try:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average n/a"


def cli(args, repeats):
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = subprocess.run(PROGRAM + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, env=ENV)
        dt = time.perf_counter() - t0
        if r.returncode != 0:
            raise SystemExit(f"failed ({r.returncode}): {' '.join(args)}\n{r.stderr}")
        if best is None or dt < best[0]:
            best = (dt, r.stdout, r.stderr)
    return best


def diagnose_row(label, args, repeats):
    dt, out, err = cli(["fit-ei"] + args + ["--model", "drive", "--jobs", "2", "--diagnose",
                                            "--format", "json"], repeats)
    d = json.loads(out)["diagnosis"]
    sc = d["search"].get("screening", {})
    runs = next((ln for ln in err.splitlines() if "drive model:" in ln), "")
    print(f"{label:<34} {dt:7.2f} s  (before: {BEFORE.get(label) or 'n/a'})  verdict {d['verdict']}"
          f", best {d['best']}; {sc.get('reduced_fits', 0)} screened, {sc.get('exact_refits', 0)} "
          f"refitted exactly; {runs.replace('beltid: ', '')}")
    return d


def first_solve():
    code = ("import time; t = time.perf_counter()\n"
            "from beltid.ancf import build_drive, upper_span_frequencies\n"
            "from beltid.io import load_config\n"
            "from beltid.models.drive import drive_options\n"
            "o = drive_options(load_config(), 96)\n"
            "upper_span_frequencies(build_drive(300.0, EI=0.05, **o), 3)\n"
            "print(time.perf_counter() - t)")
    best = min(float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    env=ENV).stdout) for _ in range(3))
    print(f"{'first drive solve in a process':<34} {best:7.2f} s  (imports + cached kernels + "
          f"one 96-element solve; before: {BEFORE['first drive solve in a process']})")


def frf_row(repeats):
    """The FRF figure by the default solver (the reduced sweep) and by the complete complex-mode
    expansion (the solver before), both in this run, at 32 and 96 elements."""
    for el in ("32", "96"):
        t = {}
        for solver in ("auto", "modal"):
            best = None
            for _ in range(repeats):
                _, out, _ = cli(["simulate", "frf", "--model", "drive", "--elements", el,
                                 "--lines", "500", "--frf-solver", solver, "--format", "json"], 1)
                d = json.loads(out)
                if best is None or d["timings_s"]["frf"] < best[0]:
                    best = (d["timings_s"]["frf"], d.get("frf_solver", {}))
            t[solver] = best
        info = t["auto"][1]
        label = f"simulate frf, {el} el., 500 lines"
        print(f"{label:<34} FRF {t['auto'][0] * 1e3:6.1f} ms ({info.get('solver')}, basis "
              f"{info.get('n_basis')} of {info.get('n_dof')}, measured error "
              f"{info.get('max_measured_error', float('nan')):.1e}); complete expansion "
              f"{t['modal'][0] * 1e3:6.1f} ms; ratio {t['auto'][0] / t['modal'][0]:.2f}"
              + (f" (before: {BEFORE['simulate frf, 32 el., 500 lines'] * 1e3:.0f} ms)"
                 if el == "32" else ""))


def exudyn_side(elements=(96, 192), F=396.0):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import exudyn_models as em

    from beltid.ancf import build_drive, upper_span_frequencies
    from beltid.io import load_config
    from beltid.models.drive import drive_options

    cfg = load_config(None, ['simulator.pulleys="fixed"'])
    for n in elements:
        o = drive_options(cfg, n)
        upper_span_frequencies(build_drive(F, EI=0.048, **o), 3)          # warm
        tb, fb = [], None
        for _ in range(3):
            t0 = time.perf_counter()
            fb = upper_span_frequencies(build_drive(F, EI=0.048, **o), 3)
            tb.append(time.perf_counter() - t0)
        te, fe = [], None
        for _ in range(3):
            t0 = time.perf_counter()
            fe = em.drive_frequencies(F, n_elements=n, friction="stick", method="weighted",
                                      EI=0.048, pulleys="fixed")["span_hz"]
            te.append(time.perf_counter() - t0)
        print(f"static + eigen, {n:3d} el., {F:g} N: beltid {min(tb):.3f} s, Exudyn {min(te):.3f} s, "
              f"ratio {min(tb) / min(te):.2f}; f1-f3 beltid "
              + " ".join(f"{v:.3f}" for v in fb) + " Hz, Exudyn " + " ".join(f"{v:.3f}" for v in fe))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="one run each, no 192-element row")
    ap.add_argument("--exudyn", action="store_true", help="also the Exudyn side-by-side")
    ap.add_argument("--frf-only", action="store_true", help="the FRF rows only")
    a = ap.parse_args()
    rep = 1 if a.quick else a.repeats
    print(f"{load()} (2-core machine; best of {rep} fresh processes each)")
    if a.frf_only:
        frf_row(rep)
        print(load())
        return
    diagnose_row("diagnose, published, 96", [str(PUBLISHED)], rep)
    diagnose_row("diagnose, point mass, 96", [str(POINT_MASS)] + HELD, rep)
    if not a.quick:
        diagnose_row("diagnose, point mass, 192", [str(POINT_MASS), "--elements", "192"] + HELD, rep)
    dt, out, _ = cli(["fit-ei", str(POINT_MASS), "--model", "drive", "--jobs", "2", "--format", "json",
                      "--set", 'effects.added-mass={position_m="free"}'] + HELD, rep)
    p = json.loads(out)["parameters"]
    print(f"{'refit with added-mass, point mass':<34} {dt:7.2f} s  mass "
          f"{p['added-mass.mass_kg']['value'] * 1e3:.3f} +- {p['added-mass.mass_kg']['std'] * 1e3:.3f} g"
          f" at {p['added-mass.position_m']['value']:.4f} +- {p['added-mass.position_m']['std']:.4f} m"
          " (truth 3 g at 0.07 m)")
    dt, _, _ = cli(["fit-ei", str(POINT_MASS), "--model", "drive", "--jobs", "2", "--format", "json"]
                   + HELD, rep)
    print(f"{'baseline, point mass, 96':<34} {dt:7.2f} s  (before: {BEFORE['baseline, point mass, 96']})")
    first_solve()
    frf_row(rep)
    if a.exudyn:
        exudyn_side()
    print(load())


if __name__ == "__main__":
    main()
