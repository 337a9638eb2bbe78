"""A mode column that contradicts the model is a warning in the fits that read it (issue 23)."""

import io

from click.testing import CliRunner

from beltid.cli.main import cli
from tests.conftest import DATA

# what `beltid frequencies data/examples/resp_396N.csv --tension-N 396` wrote by rank before
# issue 23: 408.2 and 485.8 Hz are modes 6 and 7 (mode 4 is at 258 Hz, mode 5 at 329 Hz)
RANKED = """tension_N,sensor,mode,frequency_Hz,uncertainty_Hz
396,mid,1,62.4959,2e-06
396,mid,2,190.8237,0.0001
396,mid,3,485.7626,0.07
396,quarter,1,62.4959,5e-06
396,quarter,2,125.8304,2e-05
396,quarter,3,190.8231,0.0003
396,quarter,4,408.2358,0.16
"""


def run(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input)


def test_fit_ei_warns_about_rank_numbers_and_names_the_rows():
    r = run("fit-ei", "-", "--model", "span", input=RANKED)
    assert r.exit_code == 0, r.output
    err = r.stderr
    assert "the mode column contradicts the model" in err
    assert "at 3 of 7 point(s)" in err          # 190.8 Hz as 2, 485.8 as 3, 408.2 as 4
    assert "mode 4 at 408.24 Hz" in err and "mode 6 at 403.37 Hz is nearest" in err


def test_no_false_alarm_on_tables_numbered_right():
    for args in (("fit-ei", DATA / "span_frequencies.csv", "--model", "span"),
                 ("fit-rayleigh", DATA / "span_damping.csv", "--model", "span")):
        r = run(*args)
        assert r.exit_code == 0, r.output
        assert "contradicts the model" not in r.stderr


def test_fit_rayleigh_warns_and_points_at_the_transducer_mass():
    table = ("tension_N,sensor,mode,frequency_Hz,damping_ratio,damping_ratio_std\n"
             "396,quarter,1,62.48,0.0037,0.0003\n396,quarter,2,125.8,0.0030,0.0002\n"
             "396,quarter,3,190.7,0.0054,0.0001\n")
    r = run("fit-rayleigh", "-", "--model", "span", input=table)
    assert r.exit_code == 0, r.output
    assert "contradicts the model" in r.stderr and "WITHOUT the 20 g transducer" in r.stderr
    r = run("fit-rayleigh", "-", "--model", "span", "--set", "rig.transducer_mass_kg=0",
            input=table)
    assert "contradicts the model" not in r.stderr
