"""The human table of a FitResult: fixed parameters say 'fixed', undetermined uncertainties '—'."""

import numpy as np

from beltid.report.writers import FIXED, UNDETERMINED, to_json, to_table
from beltid.result import FitResult, Parameter


def result():
    params = {"EI": Parameter.make("EI", 6.4e-3, 2.1e-3, ribs=5),
              "tension-offset.scale": Parameter.make("tension-offset.scale", 0.983, 0.0071, unit="1"),
              "tension-offset.dF_N": Parameter.make("tension-offset.dF_N", 0.0, 0.0, unit="N")}
    group = {"specimen": "a.csv:3", "length_m": 0.2,
             "parameters": {"EA": Parameter.make("EA", 1.5e5, float("nan"), 5, whole_belt=True)}}
    return FitResult("fit-ei", "span", ["tension-offset"], params, groups=[group],
                     extra={"fixed": {"tension-offset.dF_N": 0.0}})


def line(text, name):
    return next(ln for ln in text.splitlines() if ln.strip().startswith(name + " "))


def test_fixed_parameter_says_fixed_not_zero_plus_minus_zero():
    t = to_table(result())
    ln = line(t, "tension-offset.dF_N")
    assert FIXED in ln and "±" not in ln and "%" not in ln
    assert "± 0.0071" in line(t, "tension-offset.scale")
    assert "± 0.0021" in line(t, "EI") and "(33 %)" in line(t, "EI")


def test_undetermined_uncertainty_is_a_dash_with_a_note():
    t = to_table(result())
    ln = line(t, "EA")
    assert "nan" not in ln and "±" not in ln and ln.count(UNDETERMINED) == 2  # per rib, whole belt
    assert "30000" in ln and "1.5e+05" in ln
    assert f"({UNDETERMINED}: uncertainty not determined" in t


def test_no_note_when_every_uncertainty_is_known_and_json_unchanged():
    r = result()
    r.groups = []
    assert UNDETERMINED not in to_table(r)
    j = to_json(result())
    assert '"std": null' in j  # JSON keeps null for the undetermined uncertainty
    assert np.isclose(r.parameters["tension-offset.dF_N"].std, 0.0)
