"""Benchmark of ``beltid discover`` on the 24-point unlisted-effect table (modes 1-4 at six
tensions, data/unlisted-effect/span_frequencies.csv).

Target (issue 22): at most 5 s on the 2-core reference machine. The library's sensitivities cost
one eigen-solve of the span FE per tension and step (not per term). Printed: the whole command
(``beltid discover STORE`` in a fresh process, re-running the stored fit with --discover: imports
included, as a user sees it), best of ``--repeats``; and the discovery alone in this process
(baseline fit excluded), split into its steps' linearisation, the pure-noise threshold, the
bootstrap and the exact refits, with the machine's load average.
Run: ``python benchmarks/discover.py [--repeats N]``.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "unlisted-effect" / "span_frequencies.csv"
PROGRAM = [sys.executable, "-c",
           "import sys; sys.argv[0] = 'beltid'; from beltid.cli.main import main; main()"]
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def load():
    try:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average n/a"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(load())
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "s.h5"
        subprocess.run(PROGRAM + ["fit-ei", str(DATA), "--model", "span", "--store", str(store)],
                       check=True, capture_output=True, env=ENV, cwd=ROOT)
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            subprocess.run(PROGRAM + ["discover", str(store)], check=True, capture_output=True,
                           env=ENV, cwd=ROOT)
            times.append(time.perf_counter() - t0)
        print(f"beltid discover (whole command, fresh process): best {min(times):.2f} s "
              f"of {args.repeats} ({', '.join(f'{t:.2f}' for t in times)})")

    import beltid
    from beltid.identify import discover as disc

    fit = beltid.fit_ei(str(DATA), model="span")
    beltid.api.discover(fit)                      # warm: scipy, caches
    counts = {"lin": [0, 0.0], "refit": [0, 0.0]}
    lin0, fit0 = disc._linearise, disc.span_ei.fit_ei

    def timed(key, f):
        def g(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                counts[key][0] += 1
                counts[key][1] += time.perf_counter() - t
        return g

    disc._linearise = timed("lin", lin0)
    disc.span_ei.fit_ei = timed("refit", fit0)
    try:
        t0 = time.perf_counter()
        d = beltid.api.discover(fit)
        total = time.perf_counter() - t0
    finally:
        disc._linearise, disc.span_ei.fit_ei = lin0, fit0
    print(f"discovery alone (in process, warm): {total:.2f} s; {counts['lin'][0]} linearisations "
          f"(one eigen-solve per tension each, {len(d['library'])} terms) {counts['lin'][1]:.2f} s, "
          f"{counts['refit'][0]} exact refits {counts['refit'][1]:.2f} s, threshold and "
          f"bootstrap ({disc.N_NULL} noise draws, {disc.N_BOOT} resamples per step) "
          f"{total - counts['lin'][1] - counts['refit'][1]:.2f} s")
    print("selected:", ", ".join(f"{s['term']} {s['value']:.4g} ± {s['std']:.2g} {s['unit']}"
                                 for s in d["selected"]) or "nothing", "|", d["verdict"])
    print(load())


if __name__ == "__main__":
    main()
