"""``beltid batch`` on 12 span fits: wall time with --jobs 1, --jobs 2 and a Dask LocalCluster.

    python benchmarks/batch.py [--diagnose] [--repeat 3]

The 12 jobs are `fit-ei --model span` on the published table and on eleven noisy copies of it
(frequency noise 0.2 %, different seeds), so no two jobs are the same fit. With ``--diagnose``
each job also refits with every candidate effect (about 10x the work per job).

Printed: best-of-``repeat`` wall time of the whole batch in this process (imports done once
beforehand), the sum of the jobs' own compute times (the summary's elapsed_s), the speed-up of
--jobs 2 over --jobs 1, and the per-job overhead of each path: (wall - compute / workers) / jobs.
--jobs 2 starts its two worker processes (and their imports) inside every batch; the
LocalCluster (2 worker processes, 1 thread each) is started once and warmed up with one batch.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from click.testing import CliRunner

ROOT = Path(__file__).resolve().parent.parent
FREQS = ROOT / "data" / "paper-5pk1200" / "span_frequencies.csv"


def make_campaign(folder: Path, diagnose: bool, n: int = 12) -> Path:
    import pandas as pd

    tb = pd.read_csv(FREQS, comment="#")
    lines = []
    for i in range(n):
        f = folder / f"freqs_{i:02d}.csv"
        t = tb.copy()
        if i:
            rng = np.random.default_rng(i)
            t["frequency_Hz"] = t["frequency_Hz"] * (1 + 0.002 * rng.standard_normal(len(t)))
        t.to_csv(f, index=False)
        args = [f.name, "--model", "span"] + (["--diagnose"] if diagnose else [])
        lines += ["[[job]]", f'name = "span {i:02d}"', 'command = "fit-ei"',
                  "args = [" + ", ".join(json.dumps(a) for a in args) + "]", ""]
    p = folder / "campaign.toml"
    p.write_text("\n".join(lines))
    return p


def run_batch(campaign, store, *extra):
    from beltid.cli.main import cli

    store.unlink(missing_ok=True)
    t0 = time.perf_counter()
    r = CliRunner().invoke(cli, ["batch", str(campaign), "--store", str(store), "--format", "json",
                                 *extra])
    wall = time.perf_counter() - t0
    if r.exit_code != 0:
        sys.exit(f"batch failed ({r.exit_code}): {r.output}")
    rows = json.loads(r.stdout)
    return wall, sum(x["elapsed_s"] for x in rows), len(rows)


def store_write_s(tmp: Path, n: int) -> float:
    """Mean time of one write_run when a batch of n runs goes into a fresh store."""
    from beltid.identify.span_ei import fit_ei
    from beltid.io import load_config, read_frequencies
    from beltid.store import write_run

    result = fit_ei(read_frequencies(str(FREQS)), "span", load_config(), {})
    store = tmp / "w.h5"
    store.unlink(missing_ok=True)
    t0 = time.perf_counter()
    for _ in range(n):
        write_run(store, result, argv=["beltid", "fit-ei"])
    return (time.perf_counter() - t0) / n


def best(fn, repeat):
    runs = [fn() for _ in range(repeat)]
    return min(runs, key=lambda x: x[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--diagnose", action="store_true", help="each job also runs --diagnose")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="beltid-batch-bench-"))
    try:
        camp = make_campaign(tmp, a.diagnose)
        store = tmp / "s.h5"
        run_batch(camp, store)  # imports, first-call costs
        rows = []
        w1, c1, n = best(lambda: run_batch(camp, store, "--jobs", "1"), a.repeat)
        rows.append(("--jobs 1 (in-process)", w1, c1, 1))
        w2, c2, _ = best(lambda: run_batch(camp, store, "--jobs", "2"), a.repeat)
        rows.append(("--jobs 2 (local processes)", w2, c2, 2))
        try:
            from distributed import LocalCluster
        except ImportError:
            LocalCluster = None
        if LocalCluster is not None:
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=":0") as cl:
                addr = ("--scheduler", cl.scheduler_address)
                run_batch(camp, store, *addr)  # warm the workers (imports)
                wd, cd, _ = best(lambda: run_batch(camp, store, *addr), a.repeat)
                rows.append(("Dask LocalCluster, 2 workers", wd, cd, 2))
            with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                              dashboard_address=":0") as cl:
                addr = ("--scheduler", cl.scheduler_address)
                run_batch(camp, store, *addr)
                wd1, cd1, _ = best(lambda: run_batch(camp, store, *addr), a.repeat)
                rows.append(("Dask LocalCluster, 1 worker", wd1, cd1, 1))
        print(f"batch of {n} span fits{' with --diagnose' if a.diagnose else ''}, best of {a.repeat}")
        print(f"{'path':32s} {'wall s':>8s} {'compute s':>10s} {'overhead/job ms':>16s}")
        for name, w, c, k in rows:
            print(f"{name:32s} {w:8.2f} {c:10.2f} {1e3 * (w - c / k) / n:16.1f}")
        print(f"speed-up of --jobs 2 over --jobs 1: {w1 / w2:.2f}")
        print(f"of the overhead, the store's own write per run (12 runs into a fresh store): "
              f"{1e3 * store_write_s(tmp, n):.0f} ms")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
