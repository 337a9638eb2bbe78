"""A fitted parameter whose 1-sigma exceeds its magnitude is called undetermined on standard
error (and in the JSON warnings) by every fitting command (cli/options.finish); a determined one
or one held fixed is not."""

import json

import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.cli.options import poorly_determined
from beltid.result import FitResult, Parameter
from tests.conftest import DATA


def _r(**params):
    r = FitResult("fit-ei", "span")
    r.parameters = {k: Parameter(k, v, s, "N") for k, (v, s) in params.items()}
    return r


@pytest.mark.parametrize("value,std,warned", [(1.0, 0.5, False), (1.0, 1.0, False),
                                              (1.0, 1.01, True), (-2.0, 3.0, True),
                                              (0.0, 1e-9, True), (5.0, 0.0, False)])
def test_rule(value, std, warned):
    w = poorly_determined(_r(dF_N=(value, std)))
    assert bool(w) is warned
    if warned:
        assert "dF_N" in w[0] and "undetermined" in w[0]


def test_fixed_parameters_are_not_fits():
    r = _r(dF_N=(1.0, 5.0))
    r.extra["fixed"] = {"dF_N": 1.0}
    assert poorly_determined(r) == []


def test_every_fit_goes_through_the_rule():
    # clamp compliance on the published belt-weight table: dL 0.021 +- 0.027 m (issue 25)
    r = CliRunner().invoke(cli, ["fit-longitudinal", str(DATA / "longitudinal_modal.csv"),
                                 "--effect", "clamp-compliance", "--format", "json"])
    assert r.exit_code == 0, r.output
    assert "warning: clamp-compliance.dL_m" in r.stderr and "undetermined" in r.stderr
    assert any("clamp-compliance.dL_m" in w for w in json.loads(r.stdout)["warnings"])
    # the published span table determines EI: no such warning
    r = CliRunner().invoke(cli, ["fit-ei", str(DATA / "span_frequencies.csv"), "--model", "span"])
    assert r.exit_code == 0 and "undetermined" not in r.stderr
