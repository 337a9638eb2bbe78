"""Property-based test (hypothesis): config values drawn across and beyond their documented
ranges (docs/data.md's table, beltid/io/settings.py; effect parameters within and beyond the
registry's bounds), given by --set to every fitting command, end with exit status 0, 2 or 3 --
never 1 (a traceback). A value outside its range must be exit 2 naming the key.

Few examples per command and small inputs (span/string models, the published tables, a short
simulated FRF; the drive a handful), derandomised: the same examples every run."""

from __future__ import annotations

import math

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from beltid.cli.main import cli
from beltid.effects.registry import EFFECTS
from beltid.io.settings import KEYS
from tests.conftest import DATA

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])

HUGE = [1e300, -1e300, 1e-300, -1e-300, 0, -1, 1e9, -1e9]


def _span_hi(key):
    return 0.515 if key.hi == math.inf else key.hi


def numeric_value(key):
    lo, hi = key.lo, _span_hi(key)
    inside = (st.integers(int(lo), int(min(hi, lo + 200))) if key.kind == "integer" else
              st.floats(lo, hi, allow_nan=False, allow_infinity=False))
    near = st.sampled_from([lo, hi, lo - abs(lo) * 0.01 - 1e-9, hi * 1.01 + 1e-9])
    beyond = st.sampled_from(HUGE)
    out = st.one_of(inside, near, beyond)
    return out.map(lambda v: int(v) if key.kind == "integer" and float(v).is_integer()
                   and abs(v) < 1e15 else v)


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return repr(v)
    return str(v)


@st.composite
def config_item(draw):
    """One --set item: a [belt]/[rig]/[simulator] key or an effect's parameter."""
    if draw(st.integers(0, 2)) == 0:
        eff = draw(st.sampled_from(["added-mass", "end-restraint", "tension-offset"]))
        p = draw(st.sampled_from(EFFECTS[eff].params))
        v = draw(st.one_of(st.floats(p.lower, p.upper), st.sampled_from(
            [p.lower, p.upper, p.lower - 1.0, p.upper * 2 + 1.0, *HUGE])))
        return f"effects.{eff}={{{p.name}={_toml(float(v))}}}"
    dotted = draw(st.sampled_from(sorted(KEYS)))
    key = KEYS[dotted]
    if key.kind in ("number", "integer"):
        v = draw(numeric_value(key))
    elif key.kind == "bool":
        v = draw(st.sampled_from([True, False, 1, "yes"]))
    elif key.kind == "choice":
        v = draw(st.sampled_from([*key.choices, "banana", 3]))
    elif key.kind == "positions":
        x = draw(st.one_of(st.floats(0.0, 0.6), st.sampled_from(HUGE)))
        return f"{dotted}={{quarter={_toml(float(x))}, mid=0.2575}}"
    else:
        v = draw(st.sampled_from(["5PK", "", "x" * 50]))
    return f"{dotted}={_toml(v)}"


#: Exit statuses seen, per command (the property must also reach exit 0, not only refusals).
SEEN: dict = {}


def _check(args, tag=None):
    r = CliRunner().invoke(cli, [str(a) for a in args])
    SEEN.setdefault(tag, []).append(r.exit_code)
    assert r.exit_code in (0, 2, 3), (
        f"beltid {' '.join(map(str, args))} exited {r.exit_code}: {r.exception!r}\n{r.output}")
    if r.exit_code == 2:
        assert "beltid: error:" in r.stderr and "Traceback" not in r.output
    return r


@pytest.fixture(scope="module")
def small_frf(tmp_path_factory):
    p = tmp_path_factory.mktemp("frf") / "frf.csv"
    r = CliRunner().invoke(cli, ["simulate", "frf", "--model", "span", "--elements", "8",
                                 "--lines", "150", "--fmax", "150", "--format", "csv"])
    assert r.exit_code == 0
    p.write_text(r.stdout)
    return p


COMMANDS = {
    "fit-ei-span": lambda: ["fit-ei", DATA / "span_frequencies.csv", "--model", "span"],
    "fit-ei-string": lambda: ["fit-ei", DATA / "span_frequencies.csv", "--model", "string",
                              "--effect", "bending-stiffness"],
    "fit-longitudinal": lambda: ["fit-longitudinal", DATA / "longitudinal_modal.csv"],
    "fit-rayleigh": lambda: ["fit-rayleigh", DATA / "span_damping.csv", "--model", "span"],
}


@pytest.mark.parametrize("command,examples", [("fit-ei-span", 30), ("fit-ei-string", 12),
                                              ("fit-longitudinal", 15), ("fit-rayleigh", 8)])
def test_fitting_commands_never_exit_1(command, examples):
    @settings(max_examples=examples, **SETTINGS)
    @given(items=st.lists(config_item(), min_size=1, max_size=3))
    def prop(items):
        args = COMMANDS[command]()
        for it in items:
            args += ["--set", it]
        _check(args, command)

    prop()
    seen = SEEN.get(command, [])
    # the draws reach fits that run (exit 0) as well as refusals (exit 2)
    assert 0 in seen and 2 in seen, seen


def test_fit_frf_never_exits_1(small_frf):
    @settings(max_examples=6, **SETTINGS)
    @given(items=st.lists(config_item(), min_size=1, max_size=2))
    def prop(items):
        args = ["fit-frf", small_frf, "--model", "span"]
        for it in items:
            args += ["--set", it]
        _check(args)

    prop()


@pytest.mark.slow
def test_drive_fit_never_exits_1():
    @settings(max_examples=3, **SETTINGS)
    @given(item=config_item())
    def prop(item):
        _check(["fit-ei", DATA / "span_frequencies.csv", "--model", "drive", "--elements", "24",
                "--set", item])

    prop()


@pytest.mark.parametrize("dotted", sorted(k for k, v in KEYS.items()
                                          if v.kind in ("number", "integer")))
def test_beyond_the_range_is_exit_2_naming_the_key(dotted):
    key = KEYS[dotted]
    r = _check(["fit-ei", DATA / "span_frequencies.csv", "--model", "string",
                "--set", f"{dotted}={_toml(-1e300 if key.lo >= 0 else 1e300)}"])
    assert r.exit_code == 2 and dotted in r.stderr
    assert f"[{key.range_text().split('[', 1)[1]}" in r.stderr or "range" in r.stderr
