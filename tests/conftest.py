"""Shared fixtures: paths to the bundled data and writers of synthetic measurement files."""

import os
import re
import sys
from pathlib import Path

# One BLAS thread per process, as the beltid program runs (beltid/threads.py): the suite runs in
# two pytest-xdist workers on two cores, and OpenBLAS's own second thread in each made the dense
# solves of the tests contend for the cores (measured: a test of 5.9 s in the suite, 1.1 s
# alone). Set before numpy loads, here and, inherited, in the workers and every subprocess; a
# numpy loaded already (a plugin) is limited through threadpoolctl.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if "numpy" in sys.modules:
    from threadpoolctl import threadpool_limits

    threadpool_limits(int(os.environ["OPENBLAS_NUM_THREADS"]), user_api="blas")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "paper-5pk1200"

# The published 5PK1200 rig (docs/model.md §4.1)
MASS_KG = 66.4
RIBS = 5
EA_TRUE = 30400.0 * RIBS   # N, whole belt
CA_TRUE = 4.1 * RIBS       # N s, whole belt


def modal_of(EA, cA, m, L):
    """Equation (10) inverted: omega0 (rad/s) and damping ratio of a belt–weight specimen."""
    w0 = np.sqrt(EA / (m * L))
    return w0, cA / (2 * np.sqrt(EA * m * L))


def synth_decay(w0, zeta, *, fs=2000.0, T=10.0, amp=1e-3, offset=2e-4, noise=0.0, phase=0.3,
                seed=0, quantity="displacement_m"):
    """A damped free decay sampled at fs (Hz) for T (s), white noise of std ``noise``."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(T * fs))) / fs
    wd = w0 * np.sqrt(1 - zeta**2)
    y = offset + amp * np.exp(-zeta * w0 * t) * np.cos(wd * t + phase)
    return t, y + noise * rng.standard_normal(t.size)


def write_csv(path, columns: dict, comment="# synthetic"):
    names = list(columns)
    arr = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with open(path, "w") as fh:
        if comment:
            fh.write(comment + "\n")
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, arr, delimiter=",", fmt="%.10g")
    return path


@pytest.fixture
def decay_files(tmp_path):
    """Three synthetic decay CSVs (L = 0.2, 0.3, 0.39 m) from EA_TRUE/CA_TRUE, light noise."""
    out = []
    for i, L in enumerate((0.2, 0.3, 0.39)):
        w0, z = modal_of(EA_TRUE, CA_TRUE, MASS_KG, L)
        t, y = synth_decay(w0, z, noise=2e-6, seed=i)
        out.append((write_csv(tmp_path / f"decay_L{L:.2f}.csv", {"time_s": t, "displacement_m": y}), L))
    return out


def readme_walkthrough(name):
    """The command lines of README.md's ``<!-- walkthrough: NAME ... -->`` sh block, comment
    lines and trailing ``  # ...`` comments left out (tests/cli/test_readme.py leaves these
    blocks to the test the marker names)."""
    text = (ROOT / "README.md").read_text()
    block = re.search(rf"<!-- walkthrough: {re.escape(name)} .*?```sh\n(.*?)```", text, re.S)
    assert block, f"README.md has no {name} walkthrough block"
    return [ln.split("  #")[0].rstrip() for ln in block.group(1).splitlines()
            if ln.strip() and not ln.startswith("#")]
