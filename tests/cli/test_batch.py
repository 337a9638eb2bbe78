"""beltid batch: campaigns on local processes and on a Dask LocalCluster, failing jobs, Ctrl-C
and a killed coordinator, campaign errors before anything runs."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.store import list_runs, read_run
from tests.conftest import DATA

FREQS = DATA / "span_frequencies.csv"


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def write_campaign(folder: Path, jobs) -> Path:
    """jobs: (name, command, args) -> campaign.toml in ``folder`` (paths relative to it)."""
    lines = []
    for name, command, args in jobs:
        lines += ["[[job]]", f"name = {json.dumps(name)}", f"command = {json.dumps(command)}",
                  "args = [" + ", ".join(json.dumps(a) for a in args) + "]", ""]
    p = folder / "campaign.toml"
    p.write_text("\n".join(lines))
    return p


@pytest.fixture
def campaign_dir(tmp_path):
    """A campaign folder with the published table, its 198/396 N subset, and a table with a hole."""
    d = tmp_path / "campaign"
    d.mkdir()
    text = FREQS.read_text()
    (d / "all.csv").write_text(text)
    head = [ln for ln in text.splitlines() if ln.startswith("#") or ln.startswith("tension_N")]
    rows = [ln for ln in text.splitlines() if ln and ln[0].isdigit()]
    low = [r for r in rows if float(r.split(",")[0]) < 500]
    assert 0 < len(low) < len(rows)
    (d / "low.csv").write_text("\n".join(head + low) + "\n")
    (d / "hole.csv").write_text("tension_N,mode,frequency_Hz\n198,1,45.3\n198,2,\n")
    return d


def stored_by_job(store):
    """job name -> (parameters, residual columns) of every run in the store."""
    out = {}
    for r in list_runs(store):
        full = read_run(store, r["run_id"])
        job = full["attrs"]["result_json"]["batch"]["job"]
        out[job] = (full["parameters"], full["residuals"])
    return out


def test_local_cluster_stores_the_same_results_as_jobs_1(campaign_dir, tmp_path):
    distributed = pytest.importorskip("distributed")
    camp = write_campaign(campaign_dir, [
        ("span all", "fit-ei", ["all.csv", "--model", "span"]),
        ("span low", "fit-ei", ["low.csv", "--model", "span"]),
        ("string all", "fit-ei", ["all.csv", "--model", "string"]),
    ])
    s1, s2 = tmp_path / "serial.h5", tmp_path / "dask.h5"
    r = run("batch", camp, "--store", s1, "--jobs", "1", "--format", "json")
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert [x["status"] for x in summary] == [0, 0, 0] and all(x["run_id"] for x in summary)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as cluster:
        r = run("batch", camp, "--store", s2, "--scheduler", cluster.scheduler_address)
    assert r.exit_code == 0, r.output
    assert "3 of 3 jobs stored" in r.stdout
    a, b = stored_by_job(s1), stored_by_job(s2)
    assert set(a) == set(b) == {"span all", "span low", "string all"}
    for job in a:
        pa, pb = a[job][0], b[job][0]
        assert set(pa) == set(pb) and ("EI" in pa or job == "string all")
        for name in pa:
            assert pb[name]["value"] == pytest.approx(pa[name]["value"], rel=1e-12, abs=1e-15)
            assert pb[name]["std"] == pytest.approx(pa[name]["std"], rel=1e-9)
        for tb, cols in a[job][1].items():
            assert b[job][1][tb]["_rms"] == pytest.approx(cols["_rms"], rel=1e-12)
    # the two data sets really are different fits, and each job's run records its own command line
    assert a["span all"][0]["EI"]["value"] != a["span low"][0]["EI"]["value"]
    argv = [read_run(s1, x["run_id"])["attrs"]["argv"] for x in summary]
    assert argv[1] == ["beltid", "fit-ei", "low.csv", "--model", "span"]


def test_a_broken_job_does_not_lose_the_others(campaign_dir, tmp_path):
    store, fig = tmp_path / "s.h5", campaign_dir / "ei.png"
    camp = write_campaign(campaign_dir, [
        ("good 1", "fit-ei", ["all.csv", "--model", "span", "--plot", "ei.png"]),
        ("broken", "fit-ei", ["hole.csv", "--model", "span"]),
        ("good 2", "fit-ei", ["low.csv", "--model", "string"]),
    ])
    r = run("batch", camp, "--store", store, "--jobs", "2", "--format", "json")
    assert r.exit_code == 4, r.output
    summary = {x["name"]: x for x in json.loads(r.stdout)}
    assert summary["good 1"]["status"] == summary["good 2"]["status"] == 0
    assert summary["broken"]["status"] == 2 and summary["broken"]["run_id"] is None
    assert "column 'frequency_Hz', row 3" in summary["broken"]["message"]
    assert "job 2 'broken'" in r.stderr and "1 of 3 job(s) failed" in r.stderr
    assert set(stored_by_job(store)) == {"good 1", "good 2"}
    assert fig.stat().st_size > 10_000  # the coordinator drew the job's figure


@pytest.mark.parametrize("jobs,needle", [
    ([("a", "fit-eii", ["all.csv"])], "job 1 'a': unknown command 'fit-eii'"),
    ([("a", "history", ["s.h5"])], "unknown command 'history'"),
    ([("a", "fit-ei", ["all.csv"]), ("b", "fit-ei", ["missing.csv"])], "job 2 'b': FREQS: input file does not exist"),
    ([("a", "fit-ei", ["all.csv", "--modell", "span"])], "job 1 'a' (fit-ei all.csv --modell span): No such option '--modell'"),
    ([("a", "fit-ei", ["all.csv", "--model", "beam"])], "Invalid value for '--model'"),
    ([("a", "fit-ei", ["all.csv", "--set", "belt.EJ=3"])], "unknown key 'EJ'"),
    ([("a", "fit-ei", ["-"])], "standard input ('-') cannot be read in a batch"),
    ([("a", "fit-ei", ["all.csv", "--plot", "x.gif"])], "figure must end in .png"),
    ([("a", "fit-ei", ["all.csv"]), ("a", "fit-ei", ["low.csv"])], "two jobs are named 'a'"),
])
def test_campaign_errors_exit_2_before_any_job_runs(campaign_dir, tmp_path, jobs, needle):
    store = tmp_path / "s.h5"
    camp = write_campaign(campaign_dir, jobs)
    r = run("batch", camp, "--store", store)
    assert r.exit_code == 2, r.output
    assert needle in r.stderr and "campaign.toml" in r.stderr
    assert not store.exists() and r.stdout == ""


def test_campaign_structure_errors(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('[[job]]\ncommand = "fit-ei"\nargs = "all.csv"\n')
    r = run("batch", p, "--store", tmp_path / "s.h5")
    assert r.exit_code == 2 and "args must be a list of strings" in r.stderr
    p.write_text("[[job]\n")
    r = run("batch", p, "--store", tmp_path / "s.h5")
    assert r.exit_code == 2 and "is not a valid TOML campaign" in r.stderr
    p.write_text('title = "x"\n')
    assert "unknown top-level key(s) title" in run("batch", p).stderr
    camp = write_campaign(tmp_path, [("a", "fit-ei", [str(FREQS)])])
    r = run("batch", camp)
    assert r.exit_code == 2 and "no store" in r.stderr
    r = run("batch", camp, "--store", tmp_path / "s.h5", "--jobs", "0")
    assert r.exit_code == 2 and "--jobs must be at least 1" in r.stderr


@pytest.mark.parametrize("sig,status", [("KILL", -9), ("INT", 130)])
def test_killed_or_interrupted_coordinator_leaves_a_readable_store(campaign_dir, tmp_path, sig, status):
    store = tmp_path / "s.h5"
    camp = write_campaign(campaign_dir, [
        ("first", "fit-ei", ["all.csv", "--model", "span"]),
        ("second", "fit-ei", ["low.csv", "--model", "span"]),
        ("third", "fit-ei", ["all.csv", "--model", "string"]),
    ])
    env = {**os.environ, "BELTID_BATCH_TEST_SIGNAL": sig}
    # the child sets its own SIGINT disposition: started from a background job, pytest (and so
    # the child) would inherit an ignored SIGINT, and Python installs its KeyboardInterrupt
    # handler only where SIGINT is not ignored
    code = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from beltid.cli.main import cli; sys.exit(cli())")
    p = subprocess.run([sys.executable, "-c", code, "batch", str(camp), "--store", str(store)],
                       env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == status, p.stderr
    runs = list_runs(store)
    assert len(runs) == 1 and runs[0]["command"] == "fit-ei"
    assert read_run(store, "last")["parameters"]["EI"]["value"] > 0
    assert not list(tmp_path.glob(".s.h5.*.tmp"))
    if sig == "INT":
        assert "interrupted; the store holds the 1 run(s) that finished" in p.stderr
        assert "first" in p.stdout and "130" in p.stdout  # the summary lists the jobs not run
