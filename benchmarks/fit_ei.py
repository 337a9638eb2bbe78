"""Benchmark of ``beltid fit-ei`` on the published 5PK1200 table (6 tensions x 3 modes).

Targets (issue 12): ``--model drive`` (96 elements, linearised route) at most 5 s wall with 1 job
and 3 s with ``--jobs 2`` (was 20.8 s), EI unchanged to 3 significant digits (2.007e-3 N m^2/rib
before the sensitivities); ``--model drive --diagnose`` at most 30 s with ``--jobs 2``. Each
figure is the best of ``--repeats`` (default 3) runs of the CLI in a fresh process (imports
included, as a user sees it), with the machine's load average printed before and after (the
reference machine is shared).
Run: ``python benchmarks/fit_ei.py [--repeats N] [--diagnose] [--time-route] [--elements N]``.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent / "data" / "paper-5pk1200" / "span_frequencies.csv"
EI_BEFORE = 2.00699e-3          # N m^2/rib, 96 elements, before issue 12 (Catmull-Rom lattice)


def load():
    try:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average n/a"


#: the program as installed (the console entry point beltid.cli.main:main)
PROGRAM = [sys.executable, "-c",
           "import sys; sys.argv[0] = 'beltid'; from beltid.cli.main import main; main()"]
#: an installed package has its bytecode cached (pip compiles it); a sandbox that sets
#: PYTHONDONTWRITEBYTECODE would recompile every beltid module in every run (~0.2 s)
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def run(args):
    cmd = PROGRAM + ["fit-ei", str(DATA), "--format", "json"] + args
    t0 = time.perf_counter()
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(args)}\n{r.stderr}")
    summary = [ln for ln in r.stderr.splitlines() if ln.startswith("beltid: drive model:")]
    return dt, json.loads(r.stdout), summary[0] if summary else ""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--diagnose", action="store_true", help="also --diagnose with --jobs 2")
    ap.add_argument("--time-route", action="store_true")
    ap.add_argument("--elements", type=int, default=None)
    a = ap.parse_args()
    el = ["--elements", str(a.elements)] if a.elements else []
    rows = [("span", ["--model", "span"]), ("drive, linearised, 1 job", ["--model", "drive"] + el),
            ("drive, linearised, 2 jobs", ["--model", "drive", "--jobs", "2"] + el)]
    if a.diagnose:
        rows.append(("drive --diagnose, 2 jobs", ["--model", "drive", "--jobs", "2", "--diagnose"] + el))
    if a.time_route:
        rows.append(("drive, time route, 2 jobs",
                     ["--model", "drive", "--method", "time", "--jobs", "2"] + el))
    print(f"{load()} (2-core machine shared with other work: wall times are the best of "
          f"{a.repeats} runs, each a fresh process incl. ~1-2 s of imports)")
    for label, extra in rows:
        best = None
        for _ in range(a.repeats):
            dt, d, summ = run(extra)
            if best is None or dt < best[0]:
                best = (dt, d, summ)
        dt, d, summ = best
        EI = d["parameters"]["EI"]
        note = ""
        if "drive" in label and not a.elements:
            same = format(EI["value"], ".2e") == format(EI_BEFORE, ".2e")
            note = f"  (before: {EI_BEFORE:.5e}; same to 3 digits: {same})"
        print(f"fit-ei {label:<28} {dt:7.2f} s   EI = {EI['value']:.5e} ± {EI['std']:.2g} "
              f"{EI['unit']}   RMS {d['rms_residual']['value']:.3f} Hz{note}"
              + (f"   [{summ[len('beltid: '):]}]" if summ else ""))
    print(load())


if __name__ == "__main__":
    main()
