"""``fit-frf --model span`` on three tensions x two sensors x 400 lines (target: under 5 s), and
``fit-frf --model drive`` on three tensions x two sensors x ``--drive-lines`` lines.

    python benchmarks/fit_frf.py [--repeat 3] [--lines 400] [--drive-elements 96]
                                 [--drive-lines 200] [--no-drive]

Span: the FRFs are made by the exact modal sum of the pinned tensioned beam (tests/identify/
test_frf_fit.py), EI = 9.6e-3 N m^2/rib, alpha = 6 1/s, beta = 4e-4 s, with 2 % complex-log noise.
Printed: best-of-``repeat`` wall time of the fit in this process (circle-fit starts included),
the model evaluations it took, the recovered parameters, and the wall time of the whole command
in a fresh process (imports included).

Drive: the FRFs are ``beltid simulate frf --model drive`` at EI = 1.1e-2 N m^2/rib, alpha =
5 1/s, beta = 3e-4 s (tests/identify/test_frf_fit_drive.py) with ``--drive-elements`` belt
elements and 2 % noise, fitted from the circle-fit starts with ``--jobs 1`` and ``--jobs 2``
(one run each: a drive fit takes tens of seconds). Printed: wall time, static equilibria and
model evaluations, the recovered parameters against the truth.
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
    ap.add_argument("--drive-elements", type=int, default=96)
    ap.add_argument("--drive-lines", type=int, default=200)
    ap.add_argument("--no-drive", action="store_true", help="the span figure only")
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
    if not a.no_drive:
        drive(a.drive_elements, a.drive_lines)


def drive(elements, lines):
    """The drive figure (module docstring)."""
    from tests.identify import test_frf_fit_drive as T

    from beltid.identify.frf_fit import fit_frf
    from beltid.io import load_config

    tensions = (198.0, 396.0, 693.0)
    t0 = time.perf_counter()
    frfs = T.simulated(lines=lines, noise=0.02, tensions=tensions, elements=elements)
    t_data = time.perf_counter() - t0
    true = {"EI": T.EI_TRUE, "alpha": T.ALPHA_TRUE, "beta": T.BETA_TRUE}
    print(f"\nfit-frf --model drive, {len(frfs)} FRFs x {lines} lines ({len(tensions)} tensions, "
          f"2 sensors), {elements} belt elements (synthetic data: {t_data:.1f} s)")
    cfg = load_config(None, [])
    for jobs in (1, 2):
        t0 = time.perf_counter()
        r = fit_frf(frfs, cfg, {}, model="drive", elements=elements, jobs=jobs)
        wall = time.perf_counter() - t0
        fit = r.extra["fit"]
        print(f"--jobs {jobs}: {wall:.1f} s, {fit['statics']} static equilibria "
              f"({fit['statics_s']:.1f} s of CPU), {fit['evaluations']} model evaluations, "
              f"success {r.success}")
    st = r.extra["start"]
    for n, p in r.parameters.items():
        print(f"  {n} = {p.value:.5g} +- {p.std:.2g} {p.unit}  (true {true[n]:.5g}, "
              f"{(p.value - true[n]) / p.std:+.2f} sigma; start {st[n]:.4g})")
    print("  RMS misfit per FRF (dB): " + ", ".join(f"{g['rms_dB']:.3f}" for g in r.groups))


if __name__ == "__main__":
    main()
