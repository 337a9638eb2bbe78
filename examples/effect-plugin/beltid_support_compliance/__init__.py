"""``support-compliance``: span supports that give way transversely (an example beltid effect).

A support of transverse compliance c (m/N) lets the belt's end move by w = c F w' under the span
force F: the string-like mode shapes reach zero a distance c F beyond each end, so the span
vibrates as if it were L + 2 c F long. The effect is that effective length; its mark on the
residuals is a relative error that grows with tension, which no built-in effect makes.

It uses only the documented hooks of beltid/effects/registry.py and registers through the
entry point ``beltid.effects`` in this package's pyproject.toml.
"""

import numpy as np

from beltid.effects import Effect, EffectParam


def effective_length(length_m, p, tension_N=None):
    """L + 2 c F (m); F the effective span force (N). Belt-weight fits pass no tension."""
    if tension_N is None:
        return np.asarray(length_m, dtype=float)
    return np.asarray(length_m, dtype=float) + 2.0 * p["compliance_m_per_N"] * np.asarray(tension_N)


EFFECT = Effect(
    "support-compliance", "transversely compliant span supports: effective length L + 2 c F",
    (EffectParam("compliance_m_per_N", 1e-6, 0.0, 1e-3, "m/N", (0.0, 1e-4), typical=1e-6),),
    ("string", "span"),
    "relative frequency error growing with tension",
    patterns=("tension",), effective_length=effective_length)
