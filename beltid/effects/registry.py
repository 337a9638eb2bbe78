"""The registry of model effects (docs/model.md §5): built-in ones and those other packages install.

An effect is one module (or any object) that defines an :class:`Effect`: its parameters (JSON
names ``<effect>.<parameter>``, unit, start value, bounds, physically plausible range, the neutral
value at which it does nothing), the models it applies to, the quantities it changes, its residual
signature (in words and as pattern keys that :mod:`beltid.identify.diagnose` matches), and the
*hooks* through which it acts on a model. A fit or a model never names an effect: it asks the
enabled effects, through :class:`EffectSet`, for

==========================================  ====================================================
hook (all optional)                         what a model does with it
==========================================  ====================================================
``effective_tension(F, p) -> F'``           span force seen by the model (N), array in, array out
``point_masses(p, ctx) -> [(m_kg, x_m)]``   concentrated masses on the span (x from the left end)
``end_springs(p) -> k_theta``               rotational springs at both span ends (N m/rad)
``effective_length(L, p, F) -> L'``         vibrating length (span m, or belt-weight specimen m;
                                            ``F`` the effective tension, None for belt-weight)
``extra_damping(p) -> eta``                 a frequency-independent loss factor
``matrices(parts, p, ctx) -> {K, M, C}``    matrices added to the model's assembled ones, given
                                            its parts (see "The matrix hook" below)
``defaults(ctx) -> {param: value}``         values held fixed unless the user gives a value or
                                            ``"free"`` (e.g. a mass at the transducer position)
``starts(ctx) -> {param: value}``           context-dependent start values of a fit
``check(p, ctx) -> [warning, ...]``         warnings about the values (e.g. a mass at a support)
==========================================  ====================================================

``p`` is a dict of the effect's own parameters by short name (``{"dF_N": 3.0, "scale": 1.0}``),
every parameter present (neutral values where not fitted). ``ctx`` describes the rig of the fit
(``span_m``, ``rho_kg_m``, ``ribs``, ``excitation_m``, ``transducer_mass_kg``, ``EI_per_rib``,
``model``; belt-weight fits: ``lengths_m``).

The matrix hook
---------------
``matrices(parts, p, ctx)`` returns a dict with any of ``"K"`` (stiffness), ``"M"`` (mass) and
``"C"`` (damping) to add to the model's own matrices, each of the shape of ``parts["M0"]``.
``parts`` describes the model where it is evaluated (docs/model.md §5, "Effects as matrix
perturbations"):

=================  ==========================================================================
``model``          which model built the parts: ``"span-fe"`` (the tensioned-beam FE of
                   :mod:`beltid.models.beam_fe`, for frequencies and damping)
``M0``             belt mass matrix per unit mass per length, integral N^T N dx
``Kb``             bending stiffness per unit EI, integral N''^T N'' dx
``Kg``             geometric stiffness per unit tension, integral N'^T N' dx
``K3``             sym(Kg M0^-1 Kb) per unit EI: a bending energy whose modal value is
                   (k pi/L)^6 (it grows with the square of the wave number)
``EI``, ``F``,     whole-belt EI (N m^2), span force after every effective_tension hook (N),
``rho``, ``L``     mass per length (kg/m), span length (m)
``shape(x)``       the interpolation vector N(x) at x (m from the left end): a point mass m
                   at x adds m N N^T
``ends``           the indices of the two end rotations (end springs add k there)
=================  ==========================================================================

The span models (frequencies: :mod:`beltid.models.span`; damping ratios:
:mod:`beltid.models.span_damping`) apply the hook; the span FRFs (:mod:`beltid.models.span_frf`)
do not yet. The ANCF drive does not: its linearised
matrices have no separate geometric part and every drive solve is a nonlinear static solve, so
an effect reaches the drive through the other hooks only; a drive fit with a matrix effect is
an InputError.

Built-in effects are the modules listed in ``BUILTIN_MODULES``, each defining ``EFFECT``. A module
that still describes its effect the old way (no ``EFFECT``; the table entry in ``_LEGACY`` below)
keeps working. Third-party effects register through the entry-point group ``beltid.effects`` of
their own package::

    [project.entry-points."beltid.effects"]
    support-compliance = "my_package.support:EFFECT"

The entry point may name an :class:`Effect`, a module defining ``EFFECT``, or a callable
returning an :class:`Effect`. ``beltid effects`` lists what is registered.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from beltid.errors import InputError

log = logging.getLogger("beltid")

#: Entry-point group of third-party effects.
ENTRY_POINT_GROUP = "beltid.effects"

#: Modules of beltid.effects that define the built-in effects (``EFFECT``), in listing order.
BUILTIN_MODULES = ("added_mass", "end_restraint", "clamp_compliance", "tension_offset",
                   "hysteretic_damping", "bending_stiffness")

#: Residual pattern keys (see beltid.identify.diagnose.residual_patterns) and what they mean.
PATTERNS = {
    "offset": "every point off by about the same fraction",
    "tension": "relative residual trends with tension",
    "mode": "relative residual trends with mode number",
    "mode_squared": "relative residual grows with mode number squared",
    "length": "the identified value changes with specimen length",
    "damping": "damping residual that alpha/(2 omega) + beta omega/2 cannot follow",
}

#: The word for "fit this parameter" in a given value (``--set 'effects.added-mass={position_m="free"}'``).
FREE = "free"


@dataclass(frozen=True)
class EffectParam:
    name: str          # JSON name without the effect prefix, e.g. 'mass_kg'
    start: float       # start value of a fit
    lower: float
    upper: float
    unit: str
    plausible: tuple = (-float("inf"), float("inf"))  # physically plausible range
    neutral: float = 0.0      # the value at which the effect does nothing
    json_name: str | None = None  # full JSON name if not '<effect>.<name>' (e.g. plain 'EI')
    typical: float | None = None  # scale of the parameter for the optimiser (default |start| or 1)
    #: how a global refit spreads its starts over the plausible range (beltid.identify.multistart):
    #: "log" (a decade grid up to the plausible maximum; stiffness- and mass-like), "signed-log"
    #: (both signs and zero; offsets), "linear" (factors), "position" (a scan along the span,
    #: whose bounds become the span), or None: inferred from the plausible range
    scan: str | None = None


@dataclass(frozen=True)
class Effect:
    name: str
    what: str
    params: tuple
    models: tuple      # models the effect can be added to
    signature: str     # typical residual signature when the effect is missing
    exclusive: tuple = field(default=())  # parameter group of which only one is fitted
    quantities: tuple = ("frequency",)    # what it changes: frequency | damping | longitudinal
    patterns: tuple = ()                  # keys of PATTERNS it makes while missing
    effective_tension: Callable | None = None
    point_masses: Callable | None = None
    end_springs: Callable | None = None
    effective_length: Callable | None = None
    extra_damping: Callable | None = None
    matrices: Callable | None = None      # matrices(parts, p, ctx) -> {"K", "M", "C"} to add
    defaults: Callable | None = None
    starts: Callable | None = None
    check: Callable | None = None
    variants: tuple = ()   # further settings diagnose tries (dicts of given values)
    source: str = "built-in"

    def json_name(self, pname: str) -> str:
        for p in self.params:
            if p.name == pname and p.json_name:
                return p.json_name
        return f"{self.name}.{pname}"

    def param(self, pname: str) -> EffectParam:
        return next(p for p in self.params if p.name == pname)

    def own_values(self, values: dict) -> dict:
        """This effect's parameters by short name from full-JSON-name ``values`` (neutral where absent)."""
        return {p.name: values.get(self.json_name(p.name), p.neutral) for p in self.params}

    def describe(self) -> dict:
        return {"name": self.name, "what": self.what, "models": list(self.models),
                "quantities": list(self.quantities), "signature": self.signature,
                "patterns": list(self.patterns), "source": self.source,
                "parameters": [{"name": self.json_name(p.name), "unit": p.unit, "start": p.start,
                                "bounds": [p.lower, p.upper], "plausible": list(p.plausible),
                                "neutral": p.neutral} for p in self.params],
                "hooks": [h for h in HOOKS if getattr(self, h) is not None]}


HOOKS = ("effective_tension", "point_masses", "end_springs", "effective_length", "extra_damping",
         "matrices", "defaults", "starts", "check")


# ---- old-style descriptions: used for a built-in module that defines no EFFECT ----------------------

def _legacy_loss_factor(p):
    return float(p.get("eta", 0.0))


_LEGACY = {
    "hysteretic_damping": Effect(
        "hysteretic-damping", "frequency-independent loss factor eta on the linearised stiffness",
        (EffectParam("eta", 0.0, 0.0, 0.5, "1", (0.0, 0.1), typical=0.01),),
        ("span", "drive"),
        "a damping residual pattern alpha/(2 omega) + beta omega/2 cannot follow",
        quantities=("damping",), patterns=("damping",), extra_damping=_legacy_loss_factor),
}


def _as_effect(obj, where: str) -> Effect:
    """An Effect from what a module or entry point provides."""
    if isinstance(obj, Effect):
        return obj
    if hasattr(obj, "EFFECT") and isinstance(obj.EFFECT, Effect):
        return obj.EFFECT
    if callable(obj) and not isinstance(obj, type):
        got = obj()
        if isinstance(got, Effect):
            return got
    raise TypeError(f"{where} provides no beltid.effects.Effect (got {type(obj).__name__})")


def _builtin() -> dict:
    out = {}
    for mod_name in BUILTIN_MODULES:
        try:
            mod = importlib.import_module(f"beltid.effects.{mod_name}")
        except ImportError:
            mod = None
        eff = getattr(mod, "EFFECT", None) if mod is not None else None
        if not isinstance(eff, Effect):
            eff = _LEGACY.get(mod_name)
            if eff is None:
                continue
            # an old-style module: take its hooks where it defines them under the hook names
            hooks = {h: getattr(mod, h) for h in HOOKS if mod is not None and callable(getattr(mod, h, None))}
            eff = replace(eff, **hooks) if hooks else eff
        out[eff.name] = eff
    return out


def _entry_points():
    from importlib.metadata import entry_points

    return entry_points(group=ENTRY_POINT_GROUP)


class _Registry(Mapping):
    """name -> Effect: the built-ins, then installed plugins (loaded on first use)."""

    def __init__(self):
        self._effects: dict | None = None
        self._errors: list = []

    @property
    def plugin_errors(self) -> list:
        """Why installed plugins were not loaded (one sentence each)."""
        self._load()
        return self._errors

    def _load(self) -> dict:
        if self._effects is None:
            effects = _builtin()
            self._errors = []
            for ep in _entry_points():
                where = f"entry point '{ep.name} = {ep.value}' ({ENTRY_POINT_GROUP})"
                try:
                    eff = _as_effect(ep.load(), where)
                except Exception as exc:  # a broken plugin must not break beltid
                    self._errors.append(f"{where}: {type(exc).__name__}: {exc}")
                    log.warning("effect plugin not loaded: %s: %s", where, exc)
                    continue
                if eff.name in effects:
                    msg = f"{where}: effect '{eff.name}' is already registered; ignored"
                    self._errors.append(msg)
                    log.warning(msg)
                    continue
                dist = getattr(getattr(ep, "dist", None), "name", None)
                effects[eff.name] = replace(eff, source=f"plugin {dist or ep.value}")
            self._effects = effects
        return self._effects

    def reload(self):
        """Forget what was loaded (tests; after installing a plugin in the same process)."""
        self._effects = None

    @contextmanager
    def transient(self, effects):
        """Register ``effects`` (Effect objects) for the duration of a ``with`` block: how
        :mod:`beltid.identify.discover` refits a discovered term through the same fit code as an
        installed effect. A name that is already registered is a ValueError."""
        known = self._load()
        added = []
        try:
            for eff in effects:
                if eff.name in known:
                    raise ValueError(f"effect '{eff.name}' is already registered")
                known[eff.name] = eff
                added.append(eff.name)
            yield
        finally:
            for n in added:
                known.pop(n, None)

    def __getitem__(self, name):
        return self._load()[name]

    def __iter__(self):
        return iter(self._load())

    def __len__(self):
        return len(self._load())


EFFECTS = _Registry()


def get_effect(name: str) -> Effect:
    if name not in EFFECTS:
        raise InputError(f"unknown effect '{name}' (parameter --effect or [effects]); known effects: "
                         + ", ".join(EFFECTS) + " (`beltid effects` lists them)")
    return EFFECTS[name]


def resolve_effects(model: str, cli_effects=(), config_effects=None) -> dict:
    """Effects enabled for ``model``: those of the config's ``[effects]`` table, then ``--effect``.

    Returns name -> dict of given parameter values from the config (a number: held fixed;
    ``"free"``: fitted even where the effect would hold it; empty dict: defaults).
    Unknown names, unknown parameters, or effects that do not apply to ``model`` are an InputError.
    """
    out = {}
    for name, val in (config_effects or {}).items():
        eff = get_effect(name)
        out[name] = dict(val) if isinstance(val, dict) else {}
        for k, v in out[name].items():
            if k not in {p.name for p in eff.params}:
                raise InputError(f"[effects] {name}: unknown parameter '{k}' (known: "
                                 + ", ".join(p.name for p in eff.params) + ")")
            if not (v == FREE or (isinstance(v, (int, float)) and not isinstance(v, bool)
                                  and np.isfinite(v))):
                raise InputError(f"[effects] {name}.{k} = {v!r}: give a number (held fixed) or "
                                 f"\"{FREE}\" (fitted)")
    for name in cli_effects:
        get_effect(name)
        out.setdefault(name, {})
    for name in out:
        if model not in EFFECTS[name].models:
            raise InputError(f"effect '{name}' does not apply to model '{model}' (it applies to: "
                             + ", ".join(EFFECTS[name].models) + ")")
    return out


@dataclass
class FreeParam:
    """A parameter an effect adds to a fit."""
    name: str          # full JSON name
    start: float
    lower: float
    upper: float
    unit: str
    typical: float
    plausible: tuple = (-float("inf"), float("inf"))
    scan: str | None = None
    neutral: float = 0.0


def effect_parameters(effects: dict, ctx: dict, quantity: str):
    """Free parameters and fixed values that the enabled ``effects`` (name -> given values) add to
    a fit of ``quantity`` ('frequency', 'damping', 'longitudinal').

    Per parameter: a given number is held fixed; ``"free"`` is fitted; of an exclusive group one
    member is fitted (the first not given, and only if no member is given as a number), the others
    stay neutral; a value from the effect's ``defaults(ctx)`` is held; everything else is fitted
    from the effect's start (``starts(ctx)`` where it has one). An effect that does not change
    ``quantity`` is an InputError (``quantity=None``: the caller has checked the effects).
    """
    specs, fixed = [], {}
    for name, given in effects.items():
        eff = get_effect(name)
        if quantity is not None and quantity not in eff.quantities:
            raise InputError(f"effect '{name}' does not change the {quantity} of this fit (it "
                             f"changes: {', '.join(eff.quantities)}); use it with another fit",
                             column="--effect")
        held = eff.defaults(ctx) if eff.defaults else {}
        starts = eff.starts(ctx) if eff.starts else {}
        numeric_given = [q for q in eff.exclusive if q in given and given[q] != FREE]
        open_ex = [q for q in eff.exclusive if q not in given or given[q] == FREE]
        fit_ex = open_ex[0] if open_ex and len(numeric_given) < len(eff.exclusive) else None
        if any(given.get(q) == FREE for q in eff.exclusive):
            fit_ex = next(q for q in eff.exclusive if given.get(q) == FREE)
        for p in eff.params:
            full = eff.json_name(p.name)
            g = given.get(p.name)
            if g is not None and g != FREE:
                fixed[full] = float(g)
            elif p.name in eff.exclusive and p.name != fit_ex:
                continue
            elif g is None and p.name in held:
                fixed[full] = float(held[p.name])
            else:
                s = float(starts.get(p.name, p.start))
                typ = p.typical if p.typical else (abs(s) if s else 1.0)
                lo, hi = p.lower, p.upper
                if p.scan == "position" and ctx.get("span_m"):
                    # a point on the span: the span is its range
                    hi = min(hi, float(ctx["span_m"]))
                    s = min(max(s, lo), hi)
                specs.append(FreeParam(full, s, lo, hi, p.unit, typ, tuple(p.plausible), p.scan,
                                       float(p.neutral)))
    return specs, fixed


class EffectSet:
    """The enabled effects applied together: what a model asks of them (see the module docstring).

    ``values`` holds parameter values by full JSON name (fitted and fixed); parameters not in it
    are neutral."""

    def __init__(self, names, values: dict, ctx: dict | None = None):
        self.effects = [get_effect(n) for n in names]
        self.values = values
        self.ctx = ctx or {}

    @classmethod
    def from_values(cls, values: dict, ctx: dict | None = None) -> "EffectSet":
        """The effects whose parameters appear in ``values`` (full JSON names
        ``<effect>.<parameter>``), each parameter not given taken from the effect's ``defaults``
        hook for ``ctx`` (e.g. the added mass at the excitation point), else neutral. For models
        that receive one dict of fitted and fixed values (the damping models)."""
        ctx = ctx or {}
        names = [n for n in dict.fromkeys(k.split(".", 1)[0] for k in values if "." in k)
                 if n in EFFECTS]
        full = dict(values)
        for n in names:
            e = get_effect(n)
            if e.defaults is not None:
                for short, val in (e.defaults(ctx) or {}).items():
                    full.setdefault(e.json_name(short), val)
        return cls(names, full, ctx)

    def places_masses(self) -> bool:
        """True when an enabled effect places point masses (it then owns them, whatever it puts)."""
        return any(e.point_masses is not None for e in self.effects)

    def _p(self, eff):
        return eff.own_values(self.values)

    def effective_tension(self, F):
        F = np.asarray(F, dtype=float)
        for e in self.effects:
            if e.effective_tension is not None:
                F = np.asarray(e.effective_tension(F, self._p(e)), dtype=float)
        return F

    def point_masses(self, keep_zero: bool = False) -> list:
        """[(m_kg, x_m)] of the enabled effects; zero masses dropped unless ``keep_zero`` (for
        the sensitivities of a mass about to appear, where a hook returns its zero masses)."""
        out = []
        for e in self.effects:
            if e.point_masses is None:
                continue
            out += [(float(m), float(x)) for m, x in e.point_masses(self._p(e), self.ctx)
                    if m or keep_zero]
        return out

    def end_springs(self) -> float:
        return float(sum(e.end_springs(self._p(e)) for e in self.effects if e.end_springs is not None))

    def effective_length(self, L, tension_N=None):
        L = np.asarray(L, dtype=float)
        for e in self.effects:
            if e.effective_length is not None:
                L = np.asarray(e.effective_length(L, self._p(e), tension_N), dtype=float)
        return L

    def changes_length(self) -> bool:
        return any(e.effective_length is not None for e in self.effects)

    def extra_damping(self) -> float:
        return float(sum(e.extra_damping(self._p(e)) for e in self.effects
                         if e.extra_damping is not None))

    def has_matrices(self) -> bool:
        """True when an enabled effect adds to the model's matrices (the ``matrices`` hook)."""
        return any(e.matrices is not None for e in self.effects)

    def matrices(self, parts: dict) -> dict:
        """The sum of the enabled effects' ``matrices(parts, p, ctx)``: {"K", "M", "C"} (only the
        keys some effect gave), each an array of the shape of ``parts["M0"]``."""
        out = {}
        for e in self.effects:
            if e.matrices is None:
                continue
            for key, A in (e.matrices(parts, self._p(e), self.ctx) or {}).items():
                if key not in ("K", "M", "C"):
                    raise ValueError(f"effect '{e.name}': its matrices hook gave '{key}' "
                                     "(K, M or C)")
                A = np.asarray(A, dtype=float)
                out[key] = out[key] + A if key in out else A
        return out

    def warnings(self) -> list:
        out = []
        for e in self.effects:
            if e.check is not None:
                out += list(e.check(self._p(e), self.ctx))
        return out
