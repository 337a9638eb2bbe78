"""``hysteretic-damping`` (docs/model.md §3, §5): a frequency-independent loss factor eta of the
belt (internal friction), in addition to Rayleigh damping: the linearised stiffness becomes
K (1 + i eta). A lightly damped mode of circular frequency omega then has the complex root
lambda = i omega sqrt(1 + i eta) ~ i omega - omega eta/2, i.e. about eta/2 more damping ratio on
every mode, whatever its frequency, which alpha/(2 omega) and the beta term cannot reproduce
together. Meaningful in the frequency domain only (complex modes, FRFs); the time integration
does not include it.

Applied by the damping models (:mod:`beltid.models.span_damping`,
:mod:`beltid.models.drive_damping`, :mod:`beltid.models.modal_damping`) through
:func:`loss_factor`; described in :mod:`beltid.effects.registry` (hook ``extra_damping``).
"""

PARAM = "hysteretic-damping.eta"


def extra_damping(p) -> float:
    """The loss factor eta (1) of the effect's values ``p`` ({"eta": ...})."""
    return float(p.get("eta", 0.0))


def loss_factor(values: dict) -> float:
    """The loss factor eta (1) from fit values by full JSON name (0 when the effect is off)."""
    return float(values.get(PARAM, 0.0))


# the effect's description for the registry (beltid/effects/registry.py)
from beltid.effects.registry import Effect, EffectParam  # noqa: E402

EFFECT = Effect(
    "hysteretic-damping", "frequency-independent loss factor eta on the linearised stiffness",
    (EffectParam("eta", 0.0, 0.0, 0.5, "1", (0.0, 0.1), typical=0.01),),
    ("span", "drive"),
    "a damping residual pattern alpha/(2 omega) + beta omega/2 cannot follow",
    quantities=("damping",), patterns=("damping",), extra_damping=extra_damping)
