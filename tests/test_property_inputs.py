"""Property-based test (hypothesis): every reader and every data command, fed random malformed tables
and records, ends with exit status 0, 2 or 3 only -- never a traceback (exit 1), never a NaN or an
infinity in a result that exits 0, and a result store unchanged by any run that fails.

The tables are built from the columns each input has (docs/data.md), then broken: columns dropped
or renamed, rows of the wrong length, cells replaced by '', 'nan', 'inf', '1e300', '-1', words,
huge or tiny numbers; the records (time series) are a plausible damped vibration with random cells
broken, truncated, or with a jittered time axis. Examples are bounded and derandomised (the same
examples on every run) so that the whole file takes well under a minute.
"""

import hashlib
import itertools
import json
import math
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from beltid.cli.main import cli
from beltid.errors import InputError
from beltid.io import read_decay, read_frequencies, read_modal
from beltid.io.readers import read_damping, read_force_response, read_frf, read_timeseries
from beltid.store import list_runs, write_run
from tests.store.test_store import _result

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])

BAD_CELLS = ["", "nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "abc", "0", "-1", "2", " 3 ",
             "1e308", "0x10", "1_000", "--", "1e", "True"]

cell = st.one_of(
    st.sampled_from(BAD_CELLS),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=1e-3, max_value=500.0).map(lambda x: f"{x:.6g}"),
    st.integers(-5, 400).map(str),
)

TABLE_COLUMNS = {
    "modal": ["length_m", "mass_kg", "frequency_Hz", "damping_ratio", "ribs"],
    "frequencies": ["tension_N", "mode", "frequency_Hz", "uncertainty_Hz", "sensor"],
    "damping": ["tension_N", "mode", "damping_ratio", "sensor"],
    "frf": ["frequency_Hz", "re", "im", "tension_N", "sensor", "coherence"],
}


REQUIRED = {"modal": 4, "frequencies": 3, "damping": 3, "frf": 3}


def _plausible_rows(kind, n):
    """n rows of plausible values for each column of ``kind`` (so that a lightly broken table
    can still fit, and the property also covers exit 0)."""
    rows = []
    for i in range(n):
        if kind == "frf":   # one lightly damped mode at 45 Hz, receptance in m/N
            f = 30.0 + 30.0 * i / max(n - 1, 1)
            h = 1.0 / (4e3 * ((45.0 ** 2 - f ** 2) + 2j * 0.01 * 45.0 * f))
            rows.append({"frequency_Hz": f"{f:.6g}", "re": f"{h.real:.6g}", "im": f"{h.imag:.6g}",
                         "tension_N": "198", "sensor": "mid", "coherence": "0.95"})
            continue
        F = 198 + 99 * (i // 3)
        k = 1 + i % 3
        rows.append({"length_m": f"{0.2 + 0.05 * i:.3g}", "mass_kg": "66.4",
                     "frequency_Hz": f"{45.3 * k * (F / 198) ** 0.5 * (1 + 0.01 * k):.5g}"
                     if kind != "modal" else f"{16.9 * (0.2 / (0.2 + 0.05 * i)) ** 0.5:.4g}",
                     "damping_ratio": f"{0.007 + 0.0005 * (i % 2):.4g}", "ribs": "5",
                     "tension_N": str(F), "mode": str(k), "uncertainty_Hz": "0.1", "sensor": "mid"})
    return rows


@st.composite
def tables(draw, kind):
    """A table of ``kind`` broken at a random level: intact, one bad cell, or many bad cells;
    sometimes a required column missing, a stray column, a row of the wrong length."""
    allc = TABLE_COLUMNS[kind]
    req = REQUIRED[kind]
    cols = allc[:req] + [c for c in allc[req:] if draw(st.booleans())]
    if draw(st.integers(0, 9)) == 0:                                    # a required one missing
        cols.pop(draw(st.integers(0, req - 1)))
    if draw(st.integers(0, 14)) == 0:
        cols.append(draw(st.sampled_from(["", cols[0] if cols else "x", "extra_s"])))
    n = draw(st.sampled_from([0, 1, 2, 4, 9, 9] if kind != "frf" else [0, 1, 5, 60, 60, 60]))
    rows = [[r.get(c, "1") for c in cols] for r in _plausible_rows(kind, n)]
    level = draw(st.sampled_from([0, 0, 1, 1, 2]))
    if rows and level == 1:
        i, j = draw(st.integers(0, n - 1)), draw(st.integers(0, max(len(cols) - 1, 0)))
        if cols:
            rows[i][j] = draw(cell)
    elif rows and level == 2:
        for row in rows:
            for j in range(len(row)):
                if draw(st.integers(0, 3)) == 0:
                    row[j] = draw(cell)
    if rows and draw(st.integers(0, 14)) == 0:
        rows[draw(st.integers(0, n - 1))].pop()
    return "\n".join([",".join(cols)] + [",".join(r) for r in rows]) + "\n"


@st.composite
def records(draw, kind):
    """time_s + channels of a damped vibration (decay / response / force-response), then broken."""
    n = draw(st.sampled_from([0, 3, 9, 64, 2000, 2000, 2000]))
    fs = 200.0
    t = np.arange(n) / fs
    w = 2 * np.pi * draw(st.sampled_from([5.5, 12.5]))
    y = 1e-3 * np.exp(-0.1 * t) * np.cos(w * t) + 1e-7 * np.random.default_rng(n).standard_normal(n)
    if kind == "decay":
        cols = {"time_s": t, draw(st.sampled_from(["displacement_m", "velocity_m_s"])): y}
    elif kind == "response":
        cols = {"time_s": t, "disp_mid_m": y}
    else:
        f = np.random.default_rng(draw(st.integers(0, 3))).standard_normal(n)
        cols = {"time_s": t, "force_N": f, "disp_mid_m": np.convolve(f, np.exp(-t[:50] * 40) * 1e-4,
                                                                     "same") if n else f}
    names = list(cols)
    text = [[repr(float(v)) for v in cols[c]] for c in names]
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2, 4]))):
        if n:
            c, i = draw(st.integers(0, len(names) - 1)), draw(st.integers(0, n - 1))
            text[c][i] = draw(cell)
    if draw(st.integers(0, 7)) == 0 and len(names) > 1:
        k = draw(st.integers(0, len(names) - 1))
        names.pop(k)
        text.pop(k)
    if n and draw(st.integers(0, 7)) == 0:        # a repeated time step
        i = draw(st.integers(1, n - 1))
        text[0][i] = text[0][i - 1]
    lines = [",".join(names)] + [",".join(col[i] for col in text) for i in range(n)]
    return "\n".join(lines) + "\n"


_counter = itertools.count()


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("prop")
    store = d / "store.h5"
    write_run(store, _result(), argv=["beltid", "seed"])
    return d, store


def _file(folder, text, suffix=".csv"):
    p = folder / f"in{next(_counter)}{suffix}"
    p.write_text(text)
    return p


def _digest(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _finite_result(doc):
    """No NaN/inf (null in strict JSON) in a result that exits 0: parameters (value and std), the
    residual table (measured, model)."""
    for name, p in doc.get("parameters", {}).items():
        for k in ("value", "std"):
            v = p.get(k)
            assert v is not None and math.isfinite(v), (name, k, v)
    for rec in doc.get("residuals", []):
        for k in ("measured", "model"):
            assert rec.get(k) is not None and math.isfinite(rec[k]), rec


def _check_run(args, seed_store, *, output_json=True):
    store = seed_store.parent / f"store{next(_counter)}.h5"   # a fresh copy: one seed run
    shutil.copyfile(seed_store, store)
    before = _digest(store)
    n_before = len(list_runs(store))
    r = CliRunner().invoke(cli, [str(a) for a in args] + ["--store", str(store)])
    assert r.exit_code in (0, 2, 3), (args, r.exit_code, r.output, r.exception)
    assert "Traceback" not in r.output and (r.exception is None or isinstance(r.exception, SystemExit)), \
        (args, repr(r.exception))
    if r.exit_code == 0:
        if output_json:
            _finite_result(json.loads(r.stdout))
        assert len(list_runs(store)) == n_before + 1
    else:
        assert r.stderr.strip(), args                     # a reason is given
        assert _digest(store) == before, args             # the store is unchanged
    return r


# --- readers: InputError or a valid, finite structure ------------------------------------------

READERS = {
    "modal": lambda p: read_modal(p).frequency_Hz,
    "frequencies": lambda p: read_frequencies(p).frequency_Hz,
    "damping": lambda p: read_damping(p).damping_ratio,
    "frf": lambda p: np.concatenate([np.abs(h.H) for h in read_frf(p)]),
}


@pytest.mark.parametrize("kind", sorted(READERS))
def test_table_readers(work, kind):
    folder, _ = work

    @settings(max_examples=50, **SETTINGS)
    @given(tables(kind))
    def prop(text):
        p = _file(folder, text)
        try:
            values = READERS[kind](p)
        except InputError as exc:
            assert str(p) in str(exc)
            return
        assert np.all(np.isfinite(values))

    prop()


RECORD_READERS = {
    "decay": lambda p: read_decay(p, length_m=0.2, mass_kg=66.4).signal,
    "response": lambda p: read_timeseries(p).channels["disp_mid_m"],
    "force": lambda p: read_force_response(p).channels["force_N"],
}


@pytest.mark.parametrize("kind", sorted(RECORD_READERS))
def test_record_readers(work, kind):
    folder, _ = work

    @settings(max_examples=30, **SETTINGS)
    @given(records(kind))
    def prop(text):
        p = _file(folder, text)
        try:
            values = RECORD_READERS[kind](p)
        except InputError as exc:
            assert str(p) in str(exc)
            return
        assert np.all(np.isfinite(values))

    prop()


# --- commands: exit 0/2/3, no traceback, finite results, the store unchanged on failure ---------

TABLE_COMMANDS = [
    ("fit-longitudinal", "modal", []),
    ("fit-ei", "frequencies", ["--model", "span"]),
    ("fit-ei", "frequencies", ["--model", "string"]),
    ("circle-fit", "frf", []),
]


@pytest.mark.parametrize("command,kind,extra", TABLE_COMMANDS, ids=lambda x: str(x))
def test_table_commands(work, command, kind, extra):
    folder, store = work

    @settings(max_examples=30, **SETTINGS)
    @given(tables(kind))
    def prop(text):
        p = _file(folder, text)
        _check_run([command, p, *extra, "--format", "json"], store)

    prop()


RECORD_COMMANDS = [
    ("fit-longitudinal", "decay", ["--length-m", "0.2", "--mass-kg", "66.4"], True),
    ("frequencies", "response", ["--tension-N", "396"], True),
    ("frf", "force", ["--tension-N", "396"], False),
]


@pytest.mark.parametrize("command,kind,extra,js", RECORD_COMMANDS, ids=lambda x: str(x))
def test_record_commands(work, command, kind, extra, js):
    folder, store = work

    @settings(max_examples=20, **SETTINGS)
    @given(records(kind))
    def prop(text):
        p = _file(folder, text)
        if command == "frf":   # frf prints its FRF table: no nan/inf in it when it exits 0
            r = CliRunner().invoke(cli, ["frf", str(p), *extra])
            assert r.exit_code in (0, 2, 3), (r.output, r.exception)
            assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
            if r.exit_code == 0:
                assert "nan" not in r.stdout.lower() and "inf" not in r.stdout.lower()
            return
        _check_run([command, p, *extra, "--format", "json"], store, output_json=js)

    prop()


@settings(max_examples=25, **SETTINGS)
@given(st.binary(min_size=0, max_size=4096), st.integers(0, 3))
def test_history_and_show_on_random_or_damaged_stores(tmp_path_factory, data, how):
    """A store file that is random bytes, or a real store with random bytes written into it:
    history and show give exit 0 or 2 (one line), never a traceback."""
    folder = tmp_path_factory.getbasetemp()
    p = folder / f"st{next(_counter)}.h5"
    if how == 0:
        p.write_bytes(data)
    else:
        write_run(p, _result())
        raw = bytearray(p.read_bytes())
        at = (len(raw) * how) // 4
        raw[at:at + len(data)] = data
        p.write_bytes(bytes(raw[:max(len(raw), 1)]))
    for args in (["history", str(p)], ["show", str(p), "last"]):
        r = CliRunner().invoke(cli, args)
        assert r.exit_code in (0, 2), (args, r.output, repr(r.exception))
        assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
        if r.exit_code == 2:
            assert r.stderr.strip().count("\n") == 0 and r.stderr.startswith("beltid: error:")


number = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.sampled_from(["1e300", "-1e300", "0", "-1", "1e-300", "abc", "", "396", "7e4"]))


@settings(max_examples=25, **SETTINGS)
@given(number, st.sampled_from(["belt.EA_N_per_rib", "belt.EI_Nm2_per_rib",
                                "belt.mass_per_length_kg_m", "rig.center_distance_m", None]),
       number)
def test_simulate_static_on_random_numbers(tension, key, value):
    """simulate static (span, 4 elements) with a random --tension-N and a random config value."""
    args = ["simulate", "static", "--model", "span", "--elements", "4", "--tension-N", tension,
            "--format", "json"]
    if key:
        args += ["--set", f"{key}={value}"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code in (0, 2, 3), (args, r.output, repr(r.exception))
    assert r.exception is None or isinstance(r.exception, SystemExit), (args, repr(r.exception))
    if r.exit_code == 0:
        assert "NaN" not in r.stdout and "Infinity" not in r.stdout, (args, r.stdout[:500])
    else:
        assert r.stderr.strip()


@settings(max_examples=30, **SETTINGS)
@given(st.binary(max_size=2048), st.sampled_from([".uff", ".unv"]))
def test_uff_reader_on_random_bytes(tmp_path_factory, data, ext):
    p = tmp_path_factory.getbasetemp() / f"u{next(_counter)}{ext}"
    p.write_bytes(data)
    try:
        frfs = read_frf(p)
    except InputError:
        return
    for h in frfs:
        assert np.all(np.isfinite(h.H)) and np.all(np.isfinite(h.frequency_Hz))
