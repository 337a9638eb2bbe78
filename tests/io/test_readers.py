"""Every failure mode of docs/data.md gives an InputError naming the file, column and row."""

import numpy as np
import pytest

from beltid.errors import InputError
from beltid.io import (load_config, read_damping, read_decay, read_frequencies, read_frf,
                       read_manifest, read_modal, read_timeseries)
from tests.conftest import DATA, ROOT, write_csv


def _write(tmp_path, text, name="x.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_published_tables_read():
    mt = read_modal(DATA / "longitudinal_modal.csv")
    assert list(mt.length_m) == [0.2, 0.3, 0.39] and list(mt.ribs) == [5, 5, 5]
    ft = read_frequencies(DATA / "span_frequencies.csv")
    assert len(ft) == 18 and set(ft.mode) == {1, 2, 3}
    dt = read_damping(DATA / "span_damping.csv")
    assert len(dt) == 36 and set(dt.sensor) == {"quarter", "sixth"}
    import hashlib

    for t, name in ((mt, "longitudinal_modal.csv"), (ft, "span_frequencies.csv"),
                    (dt, "span_damping.csv")):
        assert t.provenance["sha256"] == hashlib.sha256((DATA / name).read_bytes()).hexdigest()
    assert ft.provenance["rows"] == 18 and dt.provenance["rows"] == 36


def test_missing_column(tmp_path):
    p = _write(tmp_path, "time_s,force_N\n0,1\n")
    with pytest.raises(InputError) as e:
        read_decay(p)
    assert str(p) in str(e.value) and "displacement_m" in str(e.value)


def test_nan_names_column_and_line(tmp_path):
    p = _write(tmp_path, "# comment\nlength_m,mass_kg,frequency_Hz,damping_ratio\n0.2,66.4,16.9,0.007\n"
                         "0.3,66.4,NaN,0.0065\n")
    with pytest.raises(InputError) as e:
        read_modal(p)
    msg = str(e.value)
    assert "frequency_Hz" in msg and "row 4" in msg and str(p) in msg


def test_non_numeric(tmp_path):
    p = _write(tmp_path, "tension_N,mode,frequency_Hz\n198,1,45.3\n198,two,90.5\n")
    with pytest.raises(InputError, match=r"column 'mode', row 3: value 'two' is not a number"):
        read_frequencies(p)


def test_empty_file_and_header_only(tmp_path):
    with pytest.raises(InputError, match="is empty"):
        read_modal(_write(tmp_path, ""))
    with pytest.raises(InputError, match="no data rows"):
        read_modal(_write(tmp_path, "# only a comment\nlength_m,mass_kg,frequency_Hz,damping_ratio\n", "h.csv"))


def test_non_increasing_time_axis(tmp_path):
    t = np.arange(100) / 100.0
    t[50] = t[49]
    p = write_csv(tmp_path / "d.csv", {"time_s": t, "displacement_m": np.sin(t)}, comment=None)
    with pytest.raises(InputError) as e:
        read_decay(p)
    assert "time_s" in str(e.value) and "row 52" in str(e.value) and "strictly increase" in str(e.value)


def test_gap_is_error_jitter_is_tolerated(tmp_path):
    t = np.arange(200) / 100.0
    jit = t + np.random.default_rng(0).uniform(-1e-4, 1e-4, t.size)
    read_decay(write_csv(tmp_path / "j.csv", {"time_s": jit, "displacement_m": np.sin(7 * t)}))
    tg = np.concatenate([t[:100], t[103:]])
    with pytest.raises(InputError, match="gap"):
        read_decay(write_csv(tmp_path / "g.csv", {"time_s": tg, "displacement_m": np.sin(tg)}))


def test_ragged_row(tmp_path):
    with pytest.raises(InputError, match="row 3: has 2 fields"):
        read_frequencies(_write(tmp_path, "tension_N,mode,frequency_Hz\n198,1,45\n198,2\n"))


def test_negative_and_zero(tmp_path):
    with pytest.raises(InputError, match="tension_N.*must be positive"):
        read_frequencies(_write(tmp_path, "tension_N,mode,frequency_Hz\n-198,1,45\n"))


def test_frf_groups_and_monotonic(tmp_path):
    f = np.linspace(10, 100, 20)
    rows = ["frequency_Hz,re,im,tension_N,sensor"]
    for F in (198, 297):
        rows += [f"{x},{1 / x},{-1 / x},{F},quarter" for x in f]
    frfs = read_frf(_write(tmp_path, "\n".join(rows) + "\n"))
    assert [fr.tension_N for fr in frfs] == [198.0, 297.0]
    assert frfs[0].H[0] == pytest.approx(0.1 - 0.1j)
    bad = rows[:5] + [rows[3]] + rows[5:]
    with pytest.raises(InputError, match="frequency_Hz.*row 6"):
        read_frf(_write(tmp_path, "\n".join(bad) + "\n", "b.csv"))


def test_timeseries_sensors(tmp_path):
    t = np.arange(64) / 1000.0
    p = write_csv(tmp_path / "s.csv", {"time_s": t, "disp_mid_m": t, "disp_quarter_m": t, "extra": t})
    ts = read_timeseries(p)
    assert set(ts.sensors()) == {"mid", "quarter"}
    p2 = write_csv(tmp_path / "n.csv", {"time_s": t, "force_N": t})
    with pytest.raises(InputError, match="disp_<sensor>_m"):
        read_timeseries(p2)


def test_missing_file():
    with pytest.raises(InputError, match="does not exist"):
        read_modal("/nonexistent/file.csv")


def test_config_file_matches_defaults_and_overrides():
    cfg = load_config(ROOT / "configs" / "5pk1200.toml")
    default = load_config()
    for sec in ("belt", "rig"):
        for k, v in default[sec].items():
            assert cfg[sec][k] == v, (sec, k)
    cfg2 = load_config(None, ["belt.EI_Nm2_per_rib=5.2e-3"])
    assert cfg2["belt"]["EI_Nm2_per_rib"] == 5.2e-3
    with pytest.raises(InputError, match="unknown key 'EJ'"):
        load_config(None, ["belt.EJ=1"])
    with pytest.raises(InputError, match="must be a number"):
        load_config(None, ["belt.ribs=five"])


def test_config_unknown_section(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[pulleys]\nradius = 1\n")
    with pytest.raises(InputError, match=r"unknown section \[pulleys\]"):
        load_config(p)


def test_manifest(tmp_path):
    (tmp_path / "m.toml").write_text('ribs = 5\n[[specimen]]\nfile = "a.csv"\nlength_m = 0.2\n'
                                     'mass_kg = 66.4\n')
    top, specs = read_manifest(tmp_path / "m.toml")
    assert top["ribs"] == 5 and specs[0].file == str(tmp_path / "a.csv") and specs[0].length_m == 0.2
    (tmp_path / "bad.toml").write_text('[[specimen]]\nfile = "a.csv"\nlength_m = -1\n')
    with pytest.raises(InputError, match="length_m must be a positive number"):
        read_manifest(tmp_path / "bad.toml")
