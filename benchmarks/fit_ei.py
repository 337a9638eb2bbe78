"""Benchmark of ``beltid fit-ei`` on the published 5PK1200 table (6 tensions x 3 modes).

Targets (issue 4): ``--model span`` well under 1 s; ``--model drive`` (32 elements, linearised
route) under 60 s on a 2-core machine; the time-domain route's figure reported too.
Run: ``python benchmarks/fit_ei.py [--time-route]``.
"""

import json
import sys
import time
from pathlib import Path

from click.testing import CliRunner

from beltid.cli.main import cli

DATA = Path(__file__).resolve().parent.parent / "data" / "paper-5pk1200" / "span_frequencies.csv"


def timed(args):
    t0 = time.perf_counter()
    r = CliRunner().invoke(cli, args)
    dt = time.perf_counter() - t0
    if r.exit_code != 0:
        raise SystemExit(f"failed ({r.exit_code}): {' '.join(args)}\n{r.output}")
    d = json.loads(r.stdout)
    return dt, d


def main():
    # imports and first-call set-up (scipy, pandas, h5py) measured apart from the fits
    t0 = time.perf_counter()
    timed(["fit-ei", str(DATA), "--format", "json", "--model", "string"])
    print(f"first command in this process (imports + set-up): {time.perf_counter() - t0:.2f} s")
    rows = [("span", ["--model", "span"]), ("drive, linearised, 1 job", ["--model", "drive"]),
            ("drive, linearised, 2 jobs", ["--model", "drive", "--jobs", "2"])]
    if "--time-route" in sys.argv:
        rows.append(("drive, time route, 2 jobs", ["--model", "drive", "--method", "time", "--jobs", "2"]))
    for label, extra in rows:
        dt, d = timed(["fit-ei", str(DATA), "--format", "json"] + extra)
        EI = d["parameters"]["EI"]
        print(f"fit-ei {label:<28} {dt:7.2f} s   EI = {EI['value']:.4g} ± {EI['std']:.2g} "
              f"{EI['unit']}   RMS {d['rms_residual']['value']:.3f} Hz")


if __name__ == "__main__":
    main()
