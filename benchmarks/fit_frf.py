"""``fit-frf --model span`` on three tensions x two sensors x 400 lines (target: under 5 s).

    python benchmarks/fit_frf.py [--repeat 3] [--lines 400]

The FRFs are made by the exact modal sum of the pinned tensioned beam (tests/identify/
test_frf_fit.py), EI = 9.6e-3 N m^2/rib, alpha = 6 1/s, beta = 4e-4 s, with 2 % complex-log noise.
Printed: best-of-``repeat`` wall time of the fit in this process (circle-fit starts included),
the model evaluations it took, the recovered parameters, and the wall time of the whole command
in a fresh process (imports included).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--lines", type=int, default=400)
    a = ap.parse_args()
    from tests.identify.test_frf_fit import CFG, synthetic, write_table

    from beltid.identify.frf_fit import fit_frf
    from beltid.io import load_config

    frfs = synthetic(noise=0.02, lines=a.lines)
    cfg = load_config(None, CFG)
    fit_frf(frfs, cfg, {})  # first call: imports, caches
    times, r = [], None
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        r = fit_frf(frfs, cfg, {})
        times.append(time.perf_counter() - t0)
    print(f"fit-frf --model span, {len(frfs)} FRFs x {a.lines} lines "
          f"({len({f.tension_N for f in frfs})} tensions, 2 sensors)")
    print(f"fit (in process, best of {a.repeat}): {min(times):.2f} s "
          f"(all: {', '.join(f'{t:.2f}' for t in times)}); {r.extra['fit']['nfev']} evaluations")
    for n, p in r.parameters.items():
        print(f"  {n} = {p.value:.5g} +- {p.std:.2g} {p.unit}")
    with tempfile.TemporaryDirectory() as tmp:
        path = write_table(Path(tmp) / "frf.csv", frfs)
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", "import sys; from beltid.cli.main import cli; "
                            "sys.exit(cli())", "fit-frf", str(path), "--set", CFG[0]],
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(p.stderr)
    print(f"beltid fit-frf, whole command in a fresh process: {wall:.2f} s")


if __name__ == "__main__":
    main()
