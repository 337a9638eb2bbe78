"""The Python API is whole (issue 25): every operation is in ``import beltid``; circle_fit takes
the result of frf/simulate("frf"); ``.to_frame()`` gives each command's data product by default;
API errors name the function's parameters, never command-line options."""

from __future__ import annotations

import numpy as np
import pytest

import beltid
from beltid.errors import InputError
from tests.structure.test_api import DATA, FREQS

EXAMPLES = DATA.parent / "examples"


@pytest.mark.parametrize("name", ["fit_longitudinal", "fit_ei", "fit_rayleigh", "fit_frf",
                                  "diagnose", "frequencies", "frf", "circle_fit", "simulate",
                                  "load_config"])
def test_every_operation_is_exported(name):
    assert callable(getattr(beltid, name)) and name in beltid.__all__
    assert name in beltid.api.__all__


def test_circle_fit_takes_an_frf_result_and_finds_the_simulated_modes():
    sim = beltid.simulate("frf", model="span", elements=8)
    modes = beltid.simulate("modes", model="span", elements=8, n_modes=2).to_frame("modes")
    cf = beltid.circle_fit(sim, n_modes=2)
    got = cf.to_frame()
    assert set(got["sensor"]) == {"quarter", "sixth"} and set(got["tension_N"]) == {198.0}
    for sensor, grp in got.groupby("sensor"):
        f = np.sort(grp["frequency_Hz"].to_numpy())
        # the circle fit of the linearised FRF recovers the model's own natural frequencies
        np.testing.assert_allclose(f, modes["frequency_Hz"].to_numpy(), rtol=2e-3)
    measured = beltid.frf(str(EXAMPLES / "shaker_396N.csv"), tension_N=396)
    a = beltid.circle_fit(measured, n_modes=2).to_frame()
    b = beltid.circle_fit(measured.to_frame("frf"), n_modes=2).to_frame()  # its FRF table
    np.testing.assert_allclose(a["frequency_Hz"], b["frequency_Hz"], rtol=1e-12)
    with pytest.raises(InputError, match="holds no FRF"):
        beltid.circle_fit(beltid.simulate("static", model="span", elements=8))


def test_to_frame_defaults_are_each_commands_data_product():
    frf = beltid.frf(str(EXAMPLES / "shaker_396N.csv"), tension_N=396).to_frame()
    assert list(frf.columns[:5]) == ["frequency_Hz", "re", "im", "tension_N", "sensor"]
    assert len(frf) > 100 and (frf["tension_N"] == 396).all()
    fr = beltid.frequencies(str(EXAMPLES / "resp_396N.csv"), tension_N=396, n_modes=3).to_frame()
    assert {"tension_N", "mode", "frequency_Hz"} <= set(fr.columns) and len(fr) >= 3
    m = beltid.simulate("modes", model="span", elements=8, n_modes=4)
    assert list(m.to_frame().columns) == ["index", "frequency_Hz", "damping_ratio", "kind"]
    assert m.to_frame("modes").equals(m.to_frame()) and len(m.to_frame()) == 4
    st = beltid.simulate("static", model="span", elements=8).to_frame()
    assert st.set_index("quantity").loc["tension_upper_N", "value"] == pytest.approx(198.0)
    fit = beltid.fit_ei(str(FREQS), model="span").to_frame()
    assert list(fit["name"]) == ["EI"]
    with pytest.raises(KeyError, match="this result has: parameters, modes"):
        m.to_frame("bogus")


def test_diagnose_is_the_fit_with_its_diagnosis():
    d = beltid.diagnose(str(FREQS), model="span")
    assert d.extra["diagnosis"]["verdict"] in ("adequate", "missing-effect", "unexplained")
    assert d.parameters["EI"].value == pytest.approx(
        beltid.fit_ei(str(FREQS), model="span").parameters["EI"].value)
    with pytest.raises(InputError, match="parameter 'fit'"):
        beltid.diagnose(str(FREQS), fit="fit-everything")


@pytest.mark.parametrize("call,param", [
    (lambda: beltid.fit_ei(str(FREQS), model="bogus"), "model"),
    (lambda: beltid.fit_ei(str(FREQS), model="string", method="time"), "method"),
    (lambda: beltid.simulate("modes", model="span", tension_N=-5), "tension_N"),
    (lambda: beltid.simulate("frf", model="span", elements=8, fmax=1e300), "fmax"),
    (lambda: beltid.circle_fit(str(FREQS), tension_N=1e300), "tension_N"),
    (lambda: beltid.fit_rayleigh(str(DATA / "span_damping.csv"), averages=0), "averages"),
    (lambda: beltid.fit_frf(str(FREQS), jobs=0), "jobs"),
])
def test_api_errors_name_parameters_not_options(call, param):
    with pytest.raises(InputError) as exc:
        call()
    msg = str(exc.value)
    assert f"parameter '{param}'" in msg, msg
    assert "--" not in msg and "option '" not in msg, msg
