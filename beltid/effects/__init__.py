"""Switchable model effects (docs/model.md §5): one module each, registered in
:mod:`beltid.effects.registry`, which documents the interface (parameters, models, residual
signature, hooks) and how other packages add effects (entry-point group ``beltid.effects``)."""

from beltid.effects.registry import (EFFECTS, FREE, Effect, EffectParam, EffectSet,
                                     effect_parameters, get_effect, resolve_effects)

__all__ = ["EFFECTS", "FREE", "Effect", "EffectParam", "EffectSet", "effect_parameters",
           "get_effect", "resolve_effects"]
