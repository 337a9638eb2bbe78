"""Switchable model effects (docs/model.md §5), registered in :mod:`beltid.effects.registry`."""

from beltid.effects.registry import EFFECTS, Effect, EffectParam, get_effect, resolve_effects

__all__ = ["EFFECTS", "Effect", "EffectParam", "get_effect", "resolve_effects"]
