"""The effect interface: built-ins describe themselves, fits and models never name an effect,
third-party effects come in through the entry-point group, old-style modules still work."""

import re
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest

from beltid.effects import EFFECTS, Effect, EffectParam, EffectSet, effect_parameters, registry
from beltid.errors import InputError
from beltid.identify.span_ei import fit_ei
from beltid.io import FrequencyTable, load_config

ROOT = Path(__file__).resolve().parents[2]
BUILTIN = ("added-mass", "end-restraint", "clamp-compliance", "tension-offset",
           "hysteretic-damping", "bending-stiffness")


def test_builtins_are_registered_with_hooks():
    assert tuple(EFFECTS)[:6] == BUILTIN
    hooks = {n: EFFECTS[n].describe()["hooks"] for n in BUILTIN}
    assert "point_masses" in hooks["added-mass"] and hooks["end-restraint"] == ["end_springs"]
    assert hooks["tension-offset"] == ["effective_tension"]
    assert hooks["clamp-compliance"] == ["effective_length"]
    assert hooks["hysteretic-damping"] == ["extra_damping"]


def _code_strings(path):
    """String constants of a module's code (f-string parts included), docstrings left out."""
    import ast

    tree = ast.parse((ROOT / path).read_text())
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docs.add(id(body[0].value))
    return [n.value for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs]


FITS_AND_MODELS = sorted(str(p.relative_to(ROOT)) for d in ("identify", "models")
                         for p in (ROOT / "beltid" / d).glob("*.py"))


@pytest.mark.parametrize("path", FITS_AND_MODELS)
def test_no_effect_is_named_in_fits_and_models(path):
    """Fits and models apply effects through the registry's hooks only: no built-in effect's name
    stands in their code (docstrings may describe them)."""
    for text in _code_strings(path):
        for name in BUILTIN:
            assert name not in text, f"{path} names effect {name} in code: {text!r}"


def test_the_name_check_can_fail(tmp_path, monkeypatch):
    bad = tmp_path / "bad.py"
    bad.write_text('"""added-mass in a docstring is fine"""\nX = {"added-mass.mass_kg": 1}\n')
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert any("added-mass" in t for t in _code_strings("bad.py"))
    assert not any("docstring" in t for t in _code_strings("bad.py"))


def test_effect_set_applies_the_hooks_together():
    vals = {"tension-offset.scale": 0.9, "tension-offset.dF_N": 5.0,
            "end-restraint.k_theta_Nm_per_rad": 2.0, "added-mass.mass_kg": 0.01,
            "added-mass.position_m": 0.1}
    es = EffectSet(["tension-offset", "end-restraint", "added-mass"], vals, {"span_m": 0.515})
    np.testing.assert_allclose(es.effective_tension([100.0, 200.0]), [95.0, 185.0])
    assert es.end_springs() == 2.0 and es.point_masses() == [(0.01, 0.1)]
    assert not es.changes_length() and es.warnings() == []
    at_pin = EffectSet(["added-mass"], {"added-mass.mass_kg": 0.02, "added-mass.position_m": 0.0},
                       {"span_m": 0.515})
    assert "sits at a support" in at_pin.warnings()[0]


def test_added_mass_is_held_at_the_excitation_point_or_fitted_free():
    ctx = {"excitation_m": 0.07, "transducer_mass_kg": 0.02, "span_m": 0.515}
    specs, fixed = effect_parameters({"added-mass": {}}, ctx, "frequency")
    assert fixed == {"added-mass.position_m": 0.07} and [s.name for s in specs] == ["added-mass.mass_kg"]
    assert specs[0].start == 0.02
    specs, fixed = effect_parameters({"added-mass": {"position_m": "free"}}, ctx, "frequency")
    assert fixed == {} and [s.name for s in specs] == ["added-mass.mass_kg", "added-mass.position_m"]
    assert specs[1].start == 0.07
    with pytest.raises(InputError, match="does not change the frequency"):
        effect_parameters({"hysteretic-damping": {}}, ctx, "frequency")


def test_fit_places_the_added_mass_by_the_simulate_rule_and_warns():
    """The shipped excitation point is the pin (0 m): the fit moves the mass where simulate puts
    its force (the same function) and says so."""
    from beltid.models.build import default_force_point

    cfg = load_config()
    F = np.repeat([198.0, 396.0, 693.0], 3)
    mode = np.tile([1, 2, 3], 3)
    f = 9.0 * mode * np.sqrt(F)
    r = fit_ei(FrequencyTable(F, mode, f, None, None), "span", cfg, {"added-mass": {}})
    x = default_force_point(cfg, 0.515, [], model="span")
    assert r.parameters["added-mass.position_m"].value == pytest.approx(x)
    if float(cfg["rig"]["excitation_position_m"]) in (0.0, 0.515):
        assert any("tangent point" in w or "support" in w for w in r.warnings)


class _FakeEP:
    def __init__(self, name, obj, dist="fake-dist"):
        self.name, self.value, self._obj = name, f"fake:{name}", obj
        self.dist = type("D", (), {"name": dist})()

    def load(self):
        if isinstance(self._obj, Exception):
            raise self._obj
        return self._obj


def test_entry_point_plugins_register_and_broken_ones_are_reported(monkeypatch):
    good = Effect("wobble", "a test effect", (EffectParam("a_N", 0.0, -1.0, 1.0, "N"),), ("span",),
                  "none", effective_tension=lambda F, p: F + p["a_N"])
    dup = Effect("end-restraint", "impostor", (), ("span",), "none")
    eps = [_FakeEP("wobble", good), _FakeEP("broken", ImportError("no module")),
           _FakeEP("dup", dup), _FakeEP("junk", 42)]
    monkeypatch.setattr(registry, "_entry_points", lambda: eps)
    EFFECTS.reload()
    try:
        assert EFFECTS["wobble"].source == "plugin fake-dist"
        assert EFFECTS["end-restraint"].what != "impostor"
        assert len(EFFECTS.plugin_errors) == 3
        assert registry.resolve_effects("span", ("wobble",)) == {"wobble": {}}
    finally:
        monkeypatch.undo()
        EFFECTS.reload()
    assert "wobble" not in EFFECTS


def test_real_entry_point_object_is_accepted(monkeypatch):
    ep = EntryPoint("tension-offset-2", "beltid.effects.tension_offset:EFFECT", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "_entry_points", lambda: [ep])
    EFFECTS.reload()
    try:
        # a second registration of the same Effect object keeps the built-in one
        assert any("already registered" in e for e in EFFECTS.plugin_errors)
    finally:
        monkeypatch.undo()
        EFFECTS.reload()


def test_old_style_module_without_EFFECT_still_registers(monkeypatch):
    import types

    old = types.ModuleType("beltid.effects.hysteretic_damping")
    old.extra_damping = lambda p: 2 * p["eta"]
    monkeypatch.setitem(__import__("sys").modules, "beltid.effects.hysteretic_damping", old)
    EFFECTS.reload()
    try:
        e = EFFECTS["hysteretic-damping"]
        assert e.extra_damping({"eta": 0.1}) == pytest.approx(0.2)
        assert e.quantities == ("damping",)
    finally:
        monkeypatch.undo()
        EFFECTS.reload()
