"""Benchmark of the belt–weight decay fit (issue: 'a 10 s, 2 kHz decay file is fitted in well under
a second'). Prints the measured wall times; run with ``python benchmarks/longitudinal.py``.

Measures (a) the damped-sinusoid fit alone on 20 000 samples, (b) the whole command
``beltid fit-longitudinal FILE`` in-process (CSV read + validation + fit + joint EA/cA), and
(c) the same as a fresh subprocess (includes Python start-up and imports).
"""

import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.signal.decay import fit_decay


def best_of(fn, n=7):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), float(np.median(ts))


def main():
    fs, T = 2000.0, 10.0
    t = np.arange(int(fs * T)) / fs
    w0, z = 2 * np.pi * 13.7, 0.0065
    rng = np.random.default_rng(0)
    y = 2e-4 + 1e-3 * np.exp(-z * w0 * t) * np.cos(w0 * np.sqrt(1 - z * z) * t + 0.3)
    y += 1e-5 * rng.standard_normal(t.size)
    tmp = tempfile.mkdtemp()
    path = os.path.join(tmp, "decay_10s_2kHz.csv")
    np.savetxt(path, np.column_stack([t, y]), delimiter=",", header="time_s,displacement_m",
               comments="", fmt="%.10g")
    fit = fit_decay(t, y)
    b, m = best_of(lambda: fit_decay(t, y))
    print(f"decay fit, {t.size} samples: best {b * 1e3:.1f} ms, median {m * 1e3:.1f} ms "
          f"(f0 = {fit.frequency_Hz:.5f} Hz, delta = {fit.delta:.5f})")
    args = ["fit-longitudinal", path, "--length-m", "0.3", "--mass-kg", "66.4", "--format", "json"]
    b, m = best_of(lambda: CliRunner().invoke(cli, args))
    print(f"fit-longitudinal in-process (read CSV + fit + EA/cA): best {b * 1e3:.1f} ms, "
          f"median {m * 1e3:.1f} ms")
    exe = os.path.join(os.path.dirname(sys.executable), "beltid")
    b, m = best_of(lambda: subprocess.run([exe] + args, capture_output=True, check=True), n=3)
    print(f"beltid fit-longitudinal as a subprocess (incl. interpreter start and imports): "
          f"best {b:.2f} s, median {m:.2f} s")


if __name__ == "__main__":
    main()
