"""Every shell command of README.md runs as written: each ```sh block is run as one bash script
(``set -e -o pipefail``, so a failing command or pipe stage fails the test) in a temporary folder
holding copies of ``data/`` and ``configs/``, with this venv's ``beltid`` first on PATH.

Left out, each for the reason given in ``SKIP``:

* ``pip install ...``: installing is not what is tested (this test runs in the installed venv);
  the command after ``&&`` on such a line is run;
* ``python3 -m pytest``: the test suite itself;
* ``--model drive`` fits: the 96-element drive fit takes 20-30 s on the 2-core reference machine
  (tests/identify/test_drive_ei.py tests that route), which would put this test over a minute;
* ``beltid batch`` and a bare ``pip install``: the campaign shown is an illustration (its
  ``day1/`` files are not shipped; a Dask scheduler is not at hand); tests/cli/test_batch.py
  runs campaigns;
* blocks after a ``<!-- walkthrough: ... -->`` marker: the test named in the marker runs them;
* any line whose comment says ``long-running``.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"

SKIP = [
    (re.compile(r"^\s*python3? -m pytest\b"), "the test suite itself"),
    (re.compile(r"--model drive\b"), "drive fit: 20-30 s on the 2-core machine (tested in tests/identify)"),
    (re.compile(r"#.*long-running"), "marked long-running"),
    (re.compile(r"^\s*beltid batch\b"), "illustrative campaign; tests/cli/test_batch.py runs batch"),
    (re.compile(r"^\s*pip install\b"), "installing is not tested here"),
]
_INSTALL = re.compile(r"^\s*python3? -m pip install [^&]*&&\s*")


def shell_blocks():
    """The ```sh blocks of README.md, each as (first line number, [lines])."""
    out, cur, start, walkthrough = [], None, 0, False
    for i, line in enumerate(README.read_text(encoding="utf-8").splitlines(), start=1):
        if cur is None and line.startswith("<!-- walkthrough:"):
            walkthrough = True          # the next block is run by the test the marker names
        elif cur is None and re.match(r"^```(sh|bash|shell|console)\s*$", line):
            cur, start = [], i + 1
        elif cur is not None and line.startswith("```"):
            if not walkthrough:
                out.append((start, cur))
            cur, walkthrough = None, False
        elif cur is not None:
            cur.append(line)
    return out


def script_of(lines):
    """The block as a bash script: skipped lines left out (with the reason as a comment),
    'pip install ... && cmd' reduced to cmd."""
    out, skipped = [], []
    for line in lines:
        if _INSTALL.search(line):
            line = _INSTALL.sub("", line)
        why = next((w for rx, w in SKIP if rx.search(line)), None)
        if why and line.strip() and not line.lstrip().startswith("#"):
            skipped.append((line.strip(), why))
            out.append(f"# skipped ({why}): {line.strip()}")
        else:
            out.append(line)
    return "\n".join(out) + "\n", skipped


BLOCKS = shell_blocks()


def test_readme_has_shell_blocks_with_pipes():
    text = "\n".join("\n".join(b) for _, b in BLOCKS)
    assert len(BLOCKS) >= 4 and "| beltid fit-ei -" in text and "| beltid circle-fit -" in text
    for rel in re.findall(r"data/examples/\S+\.csv", text):
        assert (ROOT / rel).is_file() and (ROOT / rel).stat().st_size < 2e6, rel


@pytest.mark.parametrize("start,lines", BLOCKS, ids=[f"README.md:{s}" for s, _ in BLOCKS])
def test_readme_block_runs(tmp_path, start, lines):
    script, skipped = script_of(lines)
    for name in ("data", "configs"):
        shutil.copytree(ROOT / name, tmp_path / name)
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    r = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", script], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (f"README.md block at line {start} failed (exit {r.returncode}):\n"
                               f"{script}\n--- stdout\n{r.stdout[-3000:]}\n--- stderr\n"
                               f"{r.stderr[-3000:]}")
    ran = [ln for ln in script.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert ran or skipped
