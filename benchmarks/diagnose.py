"""Benchmark of the diagnosis (issue 21): ``fit-ei --diagnose`` on the worked example
(data/hidden-effect, span model), on the tie example (data/tie, span model), and on the published
table with the drive model (``--jobs 2``), each the best of ``--repeats`` runs of the program in a
fresh process (imports included), with the verdict, the number of candidates searched and the
machine's load average printed (the reference machine is shared: figures under load are not
comparable).

``--before REV`` runs the same commands with the package of git revision REV (checked out into a
temporary folder, put first on PYTHONPATH), so the figures before and after a change come from
one run on one machine: ``python benchmarks/diagnose.py --before 50b5fcf`` compares with the
diagnosis before issue 21 (local refits, one form per effect in the pairs, no ties, no plan, no
discretisation check).
Run: ``python benchmarks/diagnose.py [--repeats N] [--before REV] [--no-drive]``.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = [
    ("worked example (hidden effects), span", ROOT / "data/hidden-effect/span_frequencies.csv",
     ["--model", "span"]),
    ("tie example, span", ROOT / "data/tie/span_frequencies.csv", ["--model", "span"]),
    ("published table, drive, 2 jobs", ROOT / "data/paper-5pk1200/span_frequencies.csv",
     ["--model", "drive", "--jobs", "2"]),
]
PROGRAM = [sys.executable, "-c",
           "import sys; sys.argv[0] = 'beltid'; from beltid.cli.main import main; main()"]


def load():
    try:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average n/a"


def run(data, args, pythonpath=None):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    if pythonpath:
        env["PYTHONPATH"] = str(pythonpath) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = PROGRAM + ["fit-ei", str(data), "--format", "json", "--diagnose"] + args
    t0 = time.perf_counter()
    # the working folder is the tree whose package runs (python -c puts it first on sys.path)
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                       cwd=pythonpath or ROOT)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}")
    d = json.loads(r.stdout)["diagnosis"]
    return dt, d


def describe(d) -> str:
    s = d.get("search") or {}
    n = (f"{s.get('singles', len(d['candidates']))} singles, {s.get('pairs', '?')} pairs, "
         f"{s.get('triples', '?')} triples" if s else f"{len(d['candidates'])} candidates")
    amb = f", ambiguous {d['ambiguous']}" if d.get("ambiguous") else ""
    return f"{d['verdict']} (best {d.get('best')}{amb}; {n})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--before", default=None, help="git revision to compare with")
    ap.add_argument("--no-drive", action="store_true", help="leave out the drive case")
    a = ap.parse_args()
    cases = [c for c in CASES if not (a.no_drive and "drive" in c[0])]
    trees = [("now", None)]
    tmp = None
    if a.before:
        tmp = tempfile.mkdtemp(prefix="beltid-before-")
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", tmp, a.before],
                       check=True, capture_output=True)
        trees.insert(0, (f"before ({a.before})", tmp))
    print(f"beltid diagnosis benchmark, best of {a.repeats}; {load()}")
    try:
        for name, data, args in cases:
            if not data.exists():
                continue
            for label, tree in trees:
                if tree is not None and not (Path(tree) / data.relative_to(ROOT)).exists():
                    print(f"  {name:<40} {label:<18} (no such data in that revision)")
                    continue
                times, d = [], None
                for _ in range(a.repeats):
                    dt, d = run(data, args, tree)
                    times.append(dt)
                print(f"  {name:<40} {label:<18} {min(times):7.2f} s   {describe(d)}")
    finally:
        if tmp:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", tmp],
                           capture_output=True)
    print(f"  ({load()} after)")


if __name__ == "__main__":
    main()
