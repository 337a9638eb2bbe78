"""``--effect``: each command's help and validation list exactly the registry's effects that apply
to the command's models (beltid/effects/registry.py declares the models of an effect)."""

import re

import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.effects.registry import EFFECTS

# command -> the models it fits or simulates (the --model choices, or the one model it has)
# and the quantities its fit compares (None: any)
COMMANDS = {
    ("fit-ei",): (("string", "span", "drive"), ("frequency",)),
    ("fit-longitudinal",): (("belt-weight",), None),
    ("simulate", "modes"): (("drive", "span", "belt-weight"), None),
    ("simulate", "frf"): (("drive", "span", "belt-weight"), None),
}


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def effect_help(words):
    h = run(*words, "--help").stdout
    block = h[h.index("--effect NAME"):]
    block = block[:re.search(r"\n  -", block[2:]).start() + 2]
    return " ".join(block.split()).replace("- ", "-")


def expected(spec):
    models, quantities = spec
    return {n for n, e in EFFECTS.items() if set(e.models) & set(models)
            and (quantities is None or set(e.quantities) & set(quantities))}


@pytest.mark.parametrize("words, models", list(COMMANDS.items()))
def test_help_lists_only_the_effects_of_the_commands_models(words, models):
    """models = (models, quantities) of the command."""
    text = effect_help(words)
    listed = {n for n in EFFECTS if re.search(rf"\b{re.escape(n)}\b", text)}
    assert listed == expected(models)
    assert listed != set(EFFECTS)  # every one of these commands has an effect that does not apply


@pytest.mark.parametrize("words, models", list(COMMANDS.items()))
def test_an_effect_of_other_models_is_rejected_exit_2(words, models, tmp_path):
    foreign = sorted(set(EFFECTS) - expected(models))[0]
    r = run(*words, "--effect", foreign, tmp_path / "never-read.csv") if words[0] != "simulate" \
        else run(*words, "--effect", foreign)
    assert r.exit_code == 2
    assert foreign in r.stderr and "--effect" in r.stderr and r.stdout == ""


def test_frequencies_and_circle_fit_take_no_effect_or_config():
    """They fit no model: no --effect. frequencies and circle-fit take --config/--set only to
    number the modes by the config's span model (issue 23); frf depends on no config value."""
    for cmd in ("frequencies", "circle-fit", "frf"):
        h = run(cmd, "--help").stdout
        assert "--effect" not in h
        assert ("--config" in h and "--set" in h) == (cmd != "frf"), cmd
        assert ("--config" not in h and "--set" not in h) == (cmd == "frf"), cmd


def test_fit_ei_rejects_an_effect_that_changes_no_frequency():
    """hysteretic-damping applies to the span and drive models but changes only damping."""
    assert "span" in EFFECTS["hysteretic-damping"].models
    r = run("fit-ei", "x.csv", "--effect", "hysteretic-damping")
    assert r.exit_code == 2 and "hysteretic-damping" in r.stderr
    assert "hysteretic-damping" not in effect_help(("fit-ei",))


def test_checked_against_the_model_of_the_run_wherever_model_is_given():
    """end-restraint applies to the span model only: accepted with --model span, refused with
    --model string whether --model comes before or after --effect."""
    from tests.conftest import DATA

    freqs = DATA / "span_frequencies.csv"
    for args in (["--model", "string", "--effect", "end-restraint"],
                 ["--effect", "end-restraint", "--model", "string"]):
        r = run("fit-ei", freqs, *args)
        assert r.exit_code == 2 and r.stdout == ""
        assert "does not apply to model 'string'" in r.stderr
        assert "effects that apply to model 'string': tension-offset, bending-stiffness" in r.stderr
    ok = run("fit-ei", freqs, "--effect", "end-restraint", "--model", "span", "--format", "csv")
    assert ok.exit_code == 0, ok.output
    assert "end-restraint.k_theta_Nm_per_rad" in ok.stdout
