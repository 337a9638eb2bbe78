"""The effects' matrix hook (beltid/effects/registry.py, docs/model.md §5): an effect that adds
to the span FE's matrices changes frequencies and damping ratios exactly as the closed forms say;
the drive refuses it."""

import numpy as np
import pytest

from beltid.api import load_config
from beltid.effects import EFFECTS, Effect, EffectParam, EffectSet
from beltid.errors import InputError
from beltid.identify.span_ei import effect_context, make_predictor

CFG = load_config()
L, RHO, RIBS, EI_RIB = 0.515, 0.096, 5, 9.6e-3


def _effect(name, hook, pname="c"):
    return Effect(name, "test", (EffectParam(pname, 0.0, -1e9, 1e9, "1"),), ("span", "drive"),
                  "test", matrices=hook, quantities=("frequency", "damping"))


def test_a_foundation_through_the_hook_is_the_closed_form():
    """K += k_f M_0: omega^2 = [EI q^4 + F q^2 + k_f]/rho (pinned span, exact), to the FE's h^4."""
    eff = _effect("test-foundation", lambda parts, p, ctx: {"K": p["c"] * parts["M0"]})
    F = np.repeat([198.0, 693.0], 3)
    mode = np.tile([1, 2, 3], 2)
    with EFFECTS.transient([eff]):
        predict = make_predictor("span", CFG, {}, None, {"test-foundation": {}},
                                 effect_context(CFG, "span"))
        f = predict({"EI": EI_RIB, "test-foundation.c": 250.0}, F, mode)
    q = mode * np.pi / L
    ref = np.sqrt((EI_RIB * RIBS * q**4 + F * q**2 + 250.0) / RHO) / (2 * np.pi)
    assert f == pytest.approx(ref, rel=2e-6)
    assert "test-foundation" not in EFFECTS            # transient: gone after the block


def test_a_damping_matrix_through_the_hook_is_mass_proportional_damping():
    """C += a rho M_0 is Rayleigh's alpha term: the span damping ratios with it equal those with
    alpha + a."""
    from beltid.models.span_damping import SpanDampingModel

    eff = _effect("test-alpha", lambda parts, p, ctx: {"C": p["c"] * parts["rho"] * parts["M0"]})
    m = SpanDampingModel(span_m=L, rho=RHO, EI=EI_RIB * RIBS)
    F = np.repeat([198.0, 495.0], 3)
    mode = np.tile([1, 2, 3], 2)
    with EFFECTS.transient([eff]):
        z = m({"alpha": 2.0, "beta": 1e-4, "test-alpha.c": 1.5}, F, mode)
        z0 = m({"alpha": 2.0, "beta": 1e-4, "test-alpha.c": 0.0}, F, mode)
    ref = m({"alpha": 3.5, "beta": 1e-4}, F, mode)
    assert z == pytest.approx(ref, rel=1e-9)
    assert not np.allclose(z, z0)


def test_effect_set_sums_the_hooks_and_rejects_unknown_keys():
    a = _effect("test-a", lambda parts, p, ctx: {"K": p["c"] * parts["M0"]})
    b = _effect("test-b", lambda parts, p, ctx: {"K": 2 * p["c"] * parts["M0"], "M": parts["M0"]})
    bad = _effect("test-bad", lambda parts, p, ctx: {"X": parts["M0"]})
    parts = {"M0": np.eye(2)}
    with EFFECTS.transient([a, b, bad]):
        es = EffectSet(["test-a", "test-b"], {"test-a.c": 1.0, "test-b.c": 3.0})
        got = es.matrices(parts)
        assert got["K"] == pytest.approx(7 * np.eye(2)) and got["M"] == pytest.approx(np.eye(2))
        with pytest.raises(ValueError, match="K, M or C"):
            EffectSet(["test-bad"], {}).matrices(parts)
        with pytest.raises(ValueError, match="already registered"):
            with EFFECTS.transient([a]):
                pass
        assert "test-a" in EFFECTS            # the failed nested registration left it alone


def test_the_drive_refuses_a_matrix_effect():
    eff = _effect("test-drive", lambda parts, p, ctx: {"K": p["c"] * parts["M0"]})
    with EFFECTS.transient([eff]):
        predict = make_predictor("drive", CFG, {}, lambda *a: None, {"test-drive": {}},
                                 effect_context(CFG, "drive"))
        with pytest.raises(InputError, match="matrix hook"):
            predict({"EI": EI_RIB, "test-drive.c": 1.0}, np.array([198.0]), np.array([1]))
