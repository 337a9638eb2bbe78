"""The text of an installable effect package made from a discovered term (``beltid effects new``,
docs/model.md §5): pyproject.toml with the ``beltid.effects`` entry point, the effect module with
the term's hook (its source copied from :mod:`beltid.effects.terms`, so the plugin computes what
discover refitted), the plausible range from the discovered value and uncertainty, the residual
signature, a README and a test that the package loads and applies.

Plausible range: for a term of one physical sign [0, 2 |v| + 5 sigma]; for either sign
v -/+ (|v| + 5 sigma). Bounds: 1000 times wider (a span force stays positive).
"""

from __future__ import annotations

import inspect
import json
import math
import pprint
import textwrap

from beltid.effects.terms import frequency_library


def _term(row, span_m):
    return next(t for t in frequency_library(span_m) if t.name == row["name"])


def _finite(x):
    """x with every non-finite float replaced by None (the module's literals stay Python)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def module_name(name: str) -> str:
    return "beltid_effect_" + name.replace("-", "_")


def ranges(row) -> dict:
    """start, bounds and plausible range of the package's parameter (module docstring)."""
    v, s = float(row["value"]), float(row["std"] if row["std"] == row["std"] else 0.0)
    if row.get("sign", 0) > 0:
        plaus = (0.0, 2 * abs(v) + 5 * s)
        bounds = (0.0, 1000 * plaus[1])
    else:
        half = abs(v) + 5 * s
        plaus = (v - half, v + half)
        bounds = (v - 1000 * half, v + 1000 * half)
        if row.get("hook") == "effective_tension" and row.get("unit") == "1":
            bounds = (max(bounds[0], -0.9), bounds[1])
    return {"start": v, "bounds": bounds, "plausible": plaus, "typical": max(abs(v), s, 1e-30)}


def package_files(name: str, row: dict, discovery: dict, *, source=None) -> dict:
    """{relative path: text} of the package for effect ``name`` from the selected ``row`` of
    ``discovery``."""
    rig = discovery.get("rig", {})
    term = _term(row, float(rig.get("span_m", 1.0)))
    mod = module_name(name)
    dist = f"beltid-effect-{name}"
    rg = ranges(row)
    hook_src = inspect.getsource(term.function)
    params = [f'EffectParam("{term.param}", {rg["start"]!r}, {rg["bounds"][0]!r}, '
              f'{rg["bounds"][1]!r}, "{term.unit}", ({rg["plausible"][0]!r}, '
              f'{rg["plausible"][1]!r}), neutral=0.0, typical={rg["typical"]!r})']
    if term.position_m is not None:
        x = row["position_m"]["value"]
        L = float(rig["span_m"])
        params.append(f'EffectParam("position_m", {x!r}, 0.0, {L!r}, "m", (0.0, {L!r}), '
                      f'neutral={x!r}, typical={0.05 * L!r})')
    refit = discovery.get("refit") or {}
    own = {row["parameter"]} | ({row["parameter"].rsplit(".", 1)[0] + ".position_m"}
                                if term.position_m is not None else set())
    others = {s["effect"] for s in discovery.get("selected", [])}
    base_effects = [e for e in discovery.get("baseline", {}).get("effects", [])]
    base_values = {k: v["value"] for k, v in (refit.get("parameters") or {}).items()
                   if k not in own and k.split(".", 1)[0] not in others}
    shift = [(r["tension_N"], r["mode"], r["df_Hz"]) for r in row.get("shift_Hz", [])]
    discovered = {
        "term": row["term"], "library_term": term.name, "value": row["value"], "std": row["std"],
        "unit": term.unit, "stability": row.get("stability"), "reading": row.get("reading"),
        "source": source or "", "model": discovery.get("model"),
        "rig": rig, "baseline_effects": base_effects, "baseline_values": base_values,
        "config_set": [f"rig.center_distance_m={rig.get('span_m')!r}",
                       f"belt.mass_per_length_kg_m={rig.get('rho_kg_m')!r}",
                       f"belt.ribs={rig.get('ribs')!r}"],
        "rms_after_refit_Hz": refit.get("rms_residual"), "verdict": discovery.get("verdict"),
    }
    if term.position_m is not None:
        discovered["position_m"] = row["position_m"]
    doc = textwrap.fill(
        f"``{name}``: {term.what}. An effect found by ``beltid discover`` (library term "
        f"'{term.name}') and written by ``beltid effects new``" + (f" from {source}" if source else "")
        + f": {row.get('reading', '')}.", 96)
    sig = f"{term.signature}"
    module = f'''"""{doc}

While it is missing the residuals show: {sig}. ``SHIFT_HZ`` lists, per (tension N, mode), the
first-order frequency change (Hz) the discovered value makes on the table it was found in.

The hook is the library's (beltid/effects/terms.py), copied unchanged; the hooks are documented
in beltid/effects/registry.py.
"""

import numpy as np

from beltid.effects import Effect, EffectParam

#: The discovery this effect was made from.
DISCOVERED = {pprint.pformat(_finite(discovered), indent=4, width=96, sort_dicts=False)}

#: (tension_N, mode, first-order frequency change in Hz at the discovered value)
SHIFT_HZ = {pprint.pformat(_finite(shift), width=96, compact=True)}


{hook_src}

EFFECT = Effect(
    "{name}", {json.dumps(term.what)},
    ({", ".join(params)},),
    ("string", "span"),
    {json.dumps(sig)},
    patterns={tuple(term.patterns)!r},
    {term.hook}={term.function.__name__},
)
'''
    pyproject = f'''[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "{dist}"
version = "0.1.0"
description = "beltid effect '{name}': {term.what} (made by beltid effects new)"
requires-python = ">=3.11"
dependencies = ["beltid"]

[project.entry-points."beltid.effects"]
{name} = "{mod}:EFFECT"

[tool.setuptools]
packages = ["{mod}"]
'''
    test = f'''"""The effect loads through beltid's entry point and moves the frequencies as discovered."""

import numpy as np

from {mod} import DISCOVERED, SHIFT_HZ


def test_loads_through_the_entry_point():
    from beltid.effects import EFFECTS

    EFFECTS.reload()
    assert "{name}" in EFFECTS, "not installed: pip install ./{name}"
    eff = EFFECTS["{name}"]
    assert eff.source.startswith("plugin") and eff.{term.hook} is not None


def test_applies_with_its_residual_signature():
    """The span model with the effect at its discovered value, less the model without it, is
    the first-order signature SHIFT_HZ (exact only for small effects: within 30 % of its
    largest value, and the same pattern)."""
    from beltid.api import load_config
    from beltid.identify.span_ei import make_predictor

    cfg = load_config(set=DISCOVERED["config_set"])
    F = np.array([r[0] for r in SHIFT_HZ])
    mode = np.array([r[1] for r in SHIFT_HZ], dtype=int)
    first = np.array([r[2] for r in SHIFT_HZ])
    effects = {{e: {{}} for e in DISCOVERED["baseline_effects"]}}
    effects["{name}"] = {{}}
    predict = make_predictor(DISCOVERED["model"], cfg, {{}}, None, effects)
    base = dict(DISCOVERED["baseline_values"])
    on = {{**base, "{name}.{term.param}": DISCOVERED["value"]}}
    off = {{**base, "{name}.{term.param}": 0.0}}
    if "position_m" in DISCOVERED:
        on["{name}.position_m"] = off["{name}.position_m"] = DISCOVERED["position_m"]["value"]
    exact = predict(on, F, mode) - predict(off, F, mode)
    assert np.all(np.isfinite(exact))
    assert np.max(np.abs(exact - first)) <= 0.3 * np.max(np.abs(first))
    assert np.corrcoef(exact, first)[0, 1] > 0.95
'''
    readme = f'''# beltid effect `{name}`

{term.what}: a model effect for beltid, found by `beltid discover` and written by
`beltid effects new`{(" from " + source) if source else ""}.

{row.get("reading", "")}

| parameter | unit | start | plausible | bounds |
|---|---|---|---|---|
| `{name}.{term.param}` | {term.unit} | {rg["start"]:.4g} | {rg["plausible"][0]:.4g} … {rg["plausible"][1]:.4g} | {rg["bounds"][0]:.4g} … {rg["bounds"][1]:.4g} |

Residual signature while it is missing: {sig}.

```sh
pip install ./{name}
beltid effects                                   # lists {name} [plugin {dist}]
beltid fit-ei FREQS.csv --model span --effect {name} --diagnose
python -m pytest {name}                          # it loads and applies
```

It acts through the `{term.hook}` hook of beltid's effect interface (beltid/effects/registry.py);
the span models apply it, the drive model does not (docs/model.md §5).
'''
    return {"pyproject.toml": pyproject, f"{mod}/__init__.py": module,
            "tests/test_effect.py": test, "README.md": readme}


__all__ = ["module_name", "package_files", "ranges"]
