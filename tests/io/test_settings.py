"""The typed config (beltid/io/settings.py): every key declares unit and range, docs/data.md's
table says the same, and a value outside the range -- from --set, a config file or the API --
is exit 2 naming key, range and origin, before any work (nothing printed, nothing stored)."""

import math
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

import beltid
from beltid.cli.main import cli
from beltid.defaults import DEFAULT_CONFIG
from beltid.errors import InputError
from beltid.io.config import load_config
from beltid.io.settings import KEYS, Belt, Rig, Settings, Simulator

ROOT = Path(__file__).resolve().parents[2]
SPAN_FREQS = str(ROOT / "data" / "paper-5pk1200" / "span_frequencies.csv")
DAMPING = str(ROOT / "data" / "paper-5pk1200" / "span_damping.csv")
LONG = str(ROOT / "data" / "paper-5pk1200" / "longitudinal_modal.csv")


def _doc_rows():
    text = (ROOT / "docs" / "data.md").read_text()
    rows = {}
    for line in text.splitlines():
        m = re.match(r"\| `([a-z]+\.[A-Za-z0-9_]+)` \| ([^|]+) \| ([^|]+) \| .* \|$", line)
        if m:
            rows[m.group(1)] = (m.group(2).strip(), m.group(3).strip())
    return rows


def test_docs_table_is_the_declared_keys():
    rows = _doc_rows()
    assert set(rows) == set(KEYS), set(rows) ^ set(KEYS)
    for k, key in KEYS.items():
        assert rows[k] == (key.unit, key.range_text()), k
    assert set(DEFAULT_CONFIG) - {"effects"} == {k.split(".")[0] for k in KEYS}
    assert {f"{s}.{k}" for s, t in DEFAULT_CONFIG.items() if s != "effects" for k in t} == set(KEYS)


def test_defaults_are_valid_and_typed_objects_are_frozen():
    s = load_config().settings
    assert isinstance(s, Settings) and isinstance(s.belt, Belt) and isinstance(s.rig, Rig)
    assert isinstance(s.simulator, Simulator) and s.belt.ribs == 5
    with pytest.raises(AttributeError):
        s.belt.EI_Nm2_per_rib = 1.0
    with pytest.raises(TypeError):
        s.rig.sensor_positions_m["x"] = 0.1
    # whole-belt material: per rib x ribs (units.py), rho whole-belt already
    wb = s.belt.whole_belt()
    assert wb["EA"] == pytest.approx(30400.0 * 5) and wb["rho"] == 0.096


def _beyond(key):
    """Values just outside a numeric key's range (the first within, for the bound's check)."""
    out = []
    hi = 0.515 if key.hi == math.inf else key.hi
    if key.kind in ("number", "integer"):
        out.append(key.lo if key.lo_open else (key.lo - 1 if key.kind == "integer"
                                                else key.lo - max(abs(key.lo), 1e-3) * 0.5))
        out.append(hi if key.hi_open else (hi + 1 if key.kind == "integer" else hi * 1.5 + 1e-3))
    return out


NUMERIC = [k for k, v in KEYS.items() if v.kind in ("number", "integer")]


@pytest.mark.parametrize("dotted", NUMERIC)
def test_every_numeric_key_refuses_values_beyond_its_range(dotted):
    key = KEYS[dotted]
    for v in _beyond(key):
        if key.kind == "integer":
            v = int(v)
        with pytest.raises(InputError) as exc:
            load_config(None, [f"{dotted}={v!r}"])
        msg = str(exc.value)
        assert f"--set '{dotted}={v!r}'" in msg and dotted in msg and "range" in msg, msg
    # wrong types too: a string, a boolean, nan and inf
    for bad in ('"1.0"', "true", "nan", "inf"):
        with pytest.raises(InputError, match=re.escape(dotted)):
            load_config(None, [f"{dotted}={bad}"])


@pytest.mark.parametrize("dotted", [k for k, v in KEYS.items() if v.kind == "positions"])
def test_positions_must_lie_on_the_span(dotted):
    for v in (0.0, -0.1, 0.515, 5.0):
        with pytest.raises(InputError, match=r"outside its range \(0, 0.515\) m"):
            load_config(None, [f"{dotted}={{quarter={v}}}"])
    # the span is the config's own: a longer span admits the position
    cfg = load_config(None, ["rig.center_distance_m=6.0", f"{dotted}={{quarter=5.0}}"])
    assert cfg.settings.rig.center_distance_m == 6.0


@pytest.mark.parametrize("dotted", [k for k, v in KEYS.items() if v.kind == "choice"])
def test_choices(dotted):
    with pytest.raises(InputError, match="is not one of"):
        load_config(None, [f"{dotted}=banana"])
    for c in KEYS[dotted].choices:
        assert getattr(getattr(load_config(None, [f"{dotted}={c}"]).settings,
                               dotted.split(".")[0]), dotted.split(".")[1]) == c


def test_config_file_values_name_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    for body, needle in (('[belt]\nEI_Nm2_per_rib = "abc"\n', "belt.EI_Nm2_per_rib must be a number"),
                         ("[belt]\nmass_per_length_kg_m = 1e300\n",
                          "belt.mass_per_length_kg_m = 1e+300 is outside its range"),
                         ("[effects]\nadded-mass = {mass_kg = -1}\n",
                          "effects.added-mass.mass_kg = -1 kg is outside its range [0, 1] kg")):
        p.write_text(body)
        with pytest.raises(InputError) as exc:
            beltid.load_config(str(p))
        assert f"file '{p}'" in str(exc.value) and needle in str(exc.value)


# the bad values of issue 25, through the command line: exit 2, key and range named, nothing out
BAD = [
    ("fit-ei", ["--model", "span"], "belt.EI_Nm2_per_rib=-1", "range [0, 10] N m^2/rib"),
    ("fit-ei", ["--model", "span"], "belt.ribs=0", "range [1, 100]"),
    ("fit-ei", ["--model", "span"], "belt.mass_per_length_kg_m=-0.1", "range [0.0001, 100] kg/m"),
    ("fit-ei", ["--model", "span"], "effects.tension-offset={scale=-1}", "range [0.1, 10]"),
    ("fit-ei", ["--model", "span"], "effects.added-mass={mass_kg=-1}", "range [0, 1] kg"),
    ("fit-ei", ["--model", "span"], "effects.end-restraint={k_theta_Nm_per_rad=-5}",
     "range [0, 100000] N m/rad"),
    ("fit-ei", ["--model", "span"], "effects.added-mass={position_m=-3}", "range [0, 10] m"),
    ("fit-ei", ["--model", "span"], "effects.added-mass={position_m=0.6}",
     "outside the span [0, 0.515] m"),
    ("fit-ei", ["--model", "span"], "rig.sensor_positions_m={quarter=5.0}", "range (0, 0.515) m"),
    ("fit-ei", ["--model", "span"], "simulator.elements=-1", "range [4, 2000]"),
    ("fit-rayleigh", ["--model", "span"], "belt.mass_per_length_kg_m=1e300", "range [0.0001, 100]"),
    ("fit-longitudinal", [], "belt.ribs=1000", "range [1, 100]"),
    ("simulate", ["modes", "--model", "span", "--elements", "8"], "belt.EA_N_per_rib=0",
     "range [1, 1e9] N/rib"),
]


@pytest.mark.parametrize("command,args,item,needle", BAD, ids=[b[2] for b in BAD])
def test_bad_config_values_exit_2_before_any_work(tmp_path, command, args, item, needle):
    data = {"fit-ei": [SPAN_FREQS], "fit-rayleigh": [DAMPING], "fit-longitudinal": [LONG],
            "simulate": []}[command]
    store = tmp_path / "r.h5"
    extra = [] if command == "simulate" else ["--store", str(store)]
    r = CliRunner().invoke(cli, [command, *args, *data, "--set", item, *extra])
    assert r.exit_code == 2, (r.output, r.exception)
    assert f"--set '{item}'" in r.stderr and needle in r.stderr, r.stderr
    assert r.stdout == "" and not store.exists()


def test_api_arguments_are_validated_the_same_way():
    with pytest.raises(InputError, match=r"belt.ribs = 0 is outside its range \[1, 100\]"):
        beltid.fit_ei(SPAN_FREQS, model="span", set=["belt.ribs=0"])
    cfg = beltid.load_config()
    cfg["belt"]["EI_Nm2_per_rib"] = -1.0          # a mapping edited by hand is checked too
    with pytest.raises(InputError, match=r"belt.EI_Nm2_per_rib = -1.0 is outside"):
        beltid.fit_ei(SPAN_FREQS, model="span", config=cfg)
