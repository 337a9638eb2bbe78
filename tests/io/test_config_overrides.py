"""``--set section.key=value``: a value that is not TOML, or has the wrong type for its key, is an
InputError (exit 2) naming the option and the key; good values are applied with their types."""

from pathlib import Path

import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.errors import InputError
from beltid.io.config import load_config, parse_value

SPAN_FREQS = str(Path(__file__).resolve().parents[2] / "data" / "paper-5pk1200" / "span_frequencies.csv")


def test_parse_value_is_toml_or_error():
    assert parse_value("5.2e-3") == 5.2e-3
    assert parse_value("true") is True
    assert parse_value("{dF_N=0.0}") == {"dF_N": 0.0}
    assert parse_value('"free"') == "free"
    for bad in ("banana", "{dF_N=0.0", "", "1.2.3"):
        with pytest.raises(ValueError):
            parse_value(bad)


@pytest.mark.parametrize("item,needle", [
    ("effects.tension-offset=banana", "effects.tension-offset must be an inline table"),
    ("effects.tension-offset={dF_N=0.0", "effects.tension-offset must be an inline table"),
    ("effects.tension-offset=3", "effects.tension-offset must be an inline table"),
    ('effects.tension-offset={dF_N="a"}', "effects.tension-offset.dF_N must be a finite number"),
    ("effects.tension-offset={dF_N=true}", "effects.tension-offset.dF_N must be a finite number"),
    ("effects.tension-offset={dF_N=nan}", "effects.tension-offset.dF_N must be a finite number"),
    ("belt.EI_Nm2_per_rib=abc", "belt.EI_Nm2_per_rib must be a number"),
    ("belt.EI_Nm2_per_rib=", "belt.EI_Nm2_per_rib must be a number"),
    ('belt.EI_Nm2_per_rib="5e-3"', "belt.EI_Nm2_per_rib must be a number"),
    ("belt.ribs=5.5", "belt.ribs must be a number (an integer)"),
    ("simulator.gravity=1", "simulator.gravity must be true or false"),
    ("simulator.graded=yes", "simulator.graded must be true or false"),
    ("simulator.pulleys=1", "simulator.pulleys must be a string"),
    ('rig.sensor_positions_m={mid="x"}', "rig.sensor_positions_m must be an inline table of numbers"),
    ("rig.sensor_positions_m=0.2", "rig.sensor_positions_m must be an inline table of numbers"),
])
def test_bad_values_name_option_and_key(item, needle):
    with pytest.raises(InputError) as exc:
        load_config(None, [item])
    msg = str(exc.value)
    assert f"--set '{item}'" in msg and needle in msg


def test_good_values_keep_their_types():
    cfg = load_config(None, ["effects.tension-offset={dF_N=-2.5}", "effects.added-mass={}",
                             'effects.end-restraint={k_theta_Nm_per_rad="free"}',
                             "simulator.pulleys=fixed", 'simulator.friction="none"',
                             "simulator.elements=16", "belt.EA_N_per_rib=30000",
                             "simulator.gravity=true", "rig.sensor_positions_m={mid=0.2575}"])
    assert cfg["effects"] == {"tension-offset": {"dF_N": -2.5}, "added-mass": {},
                              "end-restraint": {"k_theta_Nm_per_rad": "free"}}
    assert cfg["simulator"]["pulleys"] == "fixed" and cfg["simulator"]["friction"] == "none"
    assert cfg["simulator"]["elements"] == 16 and cfg["simulator"]["gravity"] is True
    assert cfg["belt"]["EA_N_per_rib"] == 30000
    assert cfg["rig"]["sensor_positions_m"] == {"mid": 0.2575}


@pytest.mark.parametrize("item,needle", [
    ("effects.tension-offset=banana", "--set 'effects.tension-offset=banana'"),
    ("effects.tension-offset={dF_N=0.0", "--set 'effects.tension-offset={dF_N=0.0'"),
    ("effects.tension-offset={dG_N=1.0}", "unknown parameter 'dG_N'"),   # the effect registry
])
def test_fit_ei_refuses_malformed_set_with_exit_2(tmp_path, item, needle):
    store = tmp_path / "r.h5"
    r = CliRunner().invoke(cli, ["fit-ei", SPAN_FREQS, "--model", "span", "--set", item,
                                 "--store", str(store)])
    assert r.exit_code == 2, r.output
    assert needle in r.stderr and "tension-offset" in r.stderr
    assert r.stdout == "" and not store.exists()
