"""Options shared by every subcommand and the one place where a command's result is plotted,
stored and printed, and where errors become exit statuses (see :mod:`beltid.errors`).

Data goes to standard output; logs, warnings and progress go to standard error.
"""

from __future__ import annotations

from typing import NoReturn

import contextvars
import functools
import logging
import sys
from pathlib import Path

import click

from beltid.errors import CLI, EXIT_INPUT, EXIT_INTERNAL, EXIT_NOT_CONVERGED, BeltidError, ConvergenceError, InputError
from beltid.report.writers import render

log = logging.getLogger("beltid")

#: Set by ``beltid batch`` while it runs a fitting command in a worker: a callable
#: ``sink(result, plotter)`` that :func:`finish` hands the result to instead of plotting, storing
#: and printing it (the coordinating process does those; see beltid/cli/batch.py).
RESULT_SINK: contextvars.ContextVar = contextvars.ContextVar("beltid_result_sink", default=None)


def config_options(f):
    """--config FILE and --set section.key=value (repeatable)."""
    f = click.option("--set", "overrides", multiple=True, metavar="SECTION.KEY=VALUE",
                     help="Override a config value, e.g. --set belt.EI_Nm2_per_rib=5.2e-3 (repeatable).")(f)
    f = click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                     help="Rig and belt description (TOML, see configs/5pk1200.toml). "
                          "Default: the built-in 5PK1200 rig.")(f)
    return f


def output_options(f):
    """--format, --store, --plot."""
    f = click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
                     help="Write a figure (PNG, PDF or SVG by extension).")(f)
    f = click.option("--store", "store_path", type=click.Path(dir_okay=False), default=None,
                     help="Append this run to an HDF5 result store.")(f)
    f = click.option("--format", "fmt", type=click.Choice(["table", "json", "csv"]), default="table",
                     show_default=True, help="Output format on standard output.")(f)
    return f


def command_models(command, models=None) -> tuple:
    """The models a command fits or simulates: ``models`` if given, else the choices of its
    ``--model`` option (empty if it has none)."""
    if models is not None:
        return tuple(models)
    for p in getattr(command, "params", ()):
        if p.name == "model" and isinstance(p.type, click.Choice):
            return tuple(p.type.choices)
    return ()


def applicable_effects(models, quantities=None) -> dict:
    """name -> the models of ``models`` it applies to, for every effect of the registry
    (beltid/effects/registry.py) that applies to at least one of them (and, with ``quantities``,
    changes one of those quantities of a fit: frequency, damping, longitudinal), in registry order."""
    from beltid.effects.registry import EFFECTS

    out = {}
    for name, eff in EFFECTS.items():
        ms = [m for m in models if m in eff.models]
        changes = getattr(eff, "quantities", None)
        if quantities is not None and changes is not None and not set(changes) & set(quantities):
            continue
        if ms:
            out[name] = ms
    return out


class EffectOption(click.Option):
    """``--effect NAME`` whose help and validation list only the registry's effects that apply to
    the command's models (its ``--model`` choices, or the ``models`` given)."""

    def __init__(self, *args, models=None, quantities=None, **kwargs):
        self.models = None if models is None else tuple(models)
        self.quantities = None if quantities is None else tuple(quantities)
        super().__init__(*args, **kwargs)

    def effects_for(self, ctx) -> dict:
        return applicable_effects(command_models(ctx.command, self.models), self.quantities)

    def get_help_record(self, ctx):
        eff = self.effects_for(ctx)
        all_models = command_models(ctx.command, self.models)
        names = [n if len(all_models) < 2 else f"{n} ({', '.join(ms)})" for n, ms in eff.items()]
        self.help = ("Add a model effect (repeatable): " + "; ".join(names) + "."
                     if names else "No effect applies to this command's models.")
        return super().get_help_record(ctx)

    def handle_parse_result(self, ctx, opts, args):
        # the model this run uses (its --model, given anywhere on the line, or the default), so
        # that an effect is checked against that model and not only against all of them
        ctx.meta["beltid.effect_model"] = None
        models = command_models(ctx.command, self.models)
        if len(models) == 1:
            ctx.meta["beltid.effect_model"] = models[0]
        else:
            mp = next((p for p in ctx.command.params if p.name == "model"), None)
            if mp is not None:
                m = ctx.params.get("model") or opts.get("model") or mp.get_default(ctx)
                if m in models:
                    ctx.meta["beltid.effect_model"] = m
        return super().handle_parse_result(ctx, opts, args)

    def process_value(self, ctx, value):
        value = super().process_value(ctx, value)
        from beltid.effects.registry import EFFECTS

        model = ctx.meta.get("beltid.effect_model")
        models = (model,) if model else command_models(ctx.command, self.models)
        eff = applicable_effects(models, self.quantities)
        where = f"model '{model}'" if model else "this command"
        for name in value or ():
            if name in eff:
                continue
            known = ", ".join(eff) or "none"
            if name not in EFFECTS:
                why = f"unknown effect '{name}'"
            elif name in applicable_effects(models):
                what = " or ".join(_QUANTITY_WORDS.get(q, q) for q in self.quantities or ())
                why = (f"effect '{name}' does not change {model + ' ' if model else ''}{what}, "
                       "which this command fits (it changes: "
                       + ", ".join(getattr(EFFECTS[name], "quantities", ())) + ")")
            else:
                why = (f"effect '{name}' does not apply to model{'s' if len(models) > 1 else ''} "
                       + ", ".join(f"'{m}'" for m in models)
                       + f" (it applies to: {', '.join(EFFECTS[name].models)})")
            raise click.BadParameter(f"{why}; effects that apply to {where}: {known}",
                                     ctx=ctx, param=self)
        return value


#: How the --effect messages name what a fit compares.
_QUANTITY_WORDS = {"frequency": "natural frequencies", "damping": "damping ratios",
                   "longitudinal": "longitudinal frequencies and damping"}


def effect_option(f=None, *, models=None, quantities=None):
    """--effect NAME (repeatable), limited to the effects that apply to ``models`` (default: the
    command's ``--model`` choices) and, if given, change one of ``quantities`` (what the command
    fits: 'frequency', 'damping', 'longitudinal'). Use as ``@effect_option`` or
    ``@effect_option(models=(...), quantities=(...))``."""
    if f is None:
        return lambda g: effect_option(g, models=models, quantities=quantities)
    return click.option("--effect", "effects", multiple=True, metavar="NAME", cls=EffectOption,
                        models=models, quantities=quantities)(f)


def common_options(f=None, *, models=None, quantities=None):
    """All shared options: --config, --set, --store, --format, --plot, --effect (``models``,
    ``quantities``: see :func:`effect_option`). Use as ``@common_options`` or
    ``@common_options(models=(...), quantities=(...))``."""
    if f is None:
        return lambda g: common_options(g, models=models, quantities=quantities)
    return config_options(output_options(effect_option(f, models=models, quantities=quantities)))


def fail(exc: BaseException) -> "NoReturn":  # noqa: F821
    """Print a one-paragraph error on stderr and exit with the documented status."""
    if isinstance(exc, InputError):
        click.echo(f"beltid: error: {exc}", err=True)
        sys.exit(EXIT_INPUT)
    if isinstance(exc, ConvergenceError):
        click.echo(f"beltid: not converged: {exc}  Nothing was stored.", err=True)
        sys.exit(EXIT_NOT_CONVERGED)
    if isinstance(exc, BeltidError):
        click.echo(f"beltid: error: {exc}", err=True)
        sys.exit(exc.exit_status)
    raise exc


def guarded(f):
    """Decorator: turn beltid errors raised by a command body into their exit statuses.

    Before the body runs, a ``--store`` (``store_path``) is checked: writable by this user and
    intact (exit 2, nothing touched, before a long fit). A numeric overflow is bad input (exit 2);
    Ctrl-C anywhere is exit 130 with a message that says whether the run was stored
    (:mod:`beltid.cli.interrupts`).
    """
    from beltid.cli import interrupts

    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        state = interrupts.STATE
        outer = not state.in_command
        if outer:
            state.reset()
        store = kwargs.get("store_path")
        if store:
            state.store_paths.append(str(store))
        state.in_command = True
        speaks = CLI.set(True)     # errors name options (--tension-N), not API parameters
        try:
            try:
                if store:
                    from beltid.store import check_store

                    check_store(store)
                rv = f(*args, **kwargs)
            except KeyboardInterrupt:
                interrupts.exit_interrupted()
            except BeltidError as exc:
                if state.interrupted:
                    interrupts.exit_interrupted()
                fail(exc)
            except (OverflowError, FloatingPointError) as exc:
                if state.interrupted:
                    interrupts.exit_interrupted()
                fail(InputError(f"a value is outside the range the computation can represent "
                                f"({type(exc).__name__}: {exc}); check the input for values "
                                "that are not physically meaningful (e.g. 1e300)"))
            except Exception:
                if state.interrupted:  # e.g. a worker pool broken by the same Ctrl-C
                    interrupts.exit_interrupted()
                raise
            if state.interrupted and outer:  # an interrupt swallowed on its way up
                interrupts.exit_interrupted()
            return rv
        except KeyboardInterrupt:  # a second Ctrl-C while the first was being handled
            interrupts.exit_interrupted()
        finally:
            CLI.reset(speaks)
            if outer:
                state.in_command = False

    return wrapper


def undetermined(result):
    """The error of a result that must not exit 0 (None if it may): fewer data points than
    parameters is bad input (InputError, exit 2), a parameter whose value or uncertainty is not
    finite otherwise a fit that did not converge (ConvergenceError, exit 3). One rule for a
    command and for the same command as a ``beltid batch`` job."""
    import math

    bad = [k for k, p in result.parameters.items()
           if not (math.isfinite(p.value) and math.isfinite(p.std))]
    if not bad:
        return None
    n, k = result.n_points, len(result.parameters)
    src = next((x.get("path") for x in result.input_files if isinstance(x, dict)), None)
    if n <= k:
        return InputError(f"{n} data point(s) for {k} fitted parameter(s) "
                          f"({', '.join(result.parameters)}): a least-squares fit needs more "
                          "points than parameters to determine them and their uncertainty",
                          path=src)
    return ConvergenceError(f"parameter(s) {', '.join(bad)} not determined by the data (value or "
                            "uncertainty not finite)")


def poorly_determined(result) -> list:
    """Warnings for the fitted parameters whose 1-sigma exceeds their magnitude: the data do not
    determine them (a value of 6e-6 +- 340 % says nothing of the parameter). Parameters held
    fixed (std 0) are not fits."""
    import math

    out = []
    fixed = result.extra.get("fixed", {}) if isinstance(result.extra, dict) else {}
    for k, p in result.parameters.items():
        if k in fixed or not (math.isfinite(p.value) and math.isfinite(p.std)) or p.std == 0:
            continue
        if p.std > abs(p.value):
            rel = (f"{100 * p.std / abs(p.value):.0f} %" if p.value else "an infinite fraction")
            unit = f" {p.unit}" if p.unit and p.unit != "1" else ""
            out.append(f"{k} = {p.value:.3g} +- {p.std:.2g}{unit}: its uncertainty is "
                       f"{rel} of its value, so the data do not determine it (undetermined); "
                       "use more or other data, or hold it fixed")
    return out


def _check_determined(result):
    err = undetermined(result)
    if err is not None:
        fail(err)


def echo_diagnosis(result, *, notes=True):
    """On stderr: the residual-structure notes of a fit (``notes``) and the one-line summary of its
    ``--diagnose`` (the full ranking is in the fit's table/JSON output)."""
    if notes:
        for note in result.extra.get("residual_structure", {}).get("notes", []):
            click.echo("beltid: " + note, err=True)
    click.echo("beltid: diagnosis: " + result.extra["diagnosis"]["summary"], err=True)


class lazy_plotter:
    """The plotting function ``module.name``, imported only when a figure is asked for: the
    report modules import matplotlib (~1 s), which a run without ``--plot`` never needs. A
    module-level class, so that ``beltid batch`` can send it to worker processes (pickle)."""

    def __init__(self, module: str, name: str):
        self.module, self.name = module, name
        self.__name__ = name

    def __call__(self, *args, **kwargs):
        import importlib

        return getattr(importlib.import_module(self.module), self.name)(*args, **kwargs)


def finish(result, *, fmt="table", store_path=None, plot_path=None, plotter=None, argv=None,
           config_text="", input_files=None, started_utc=None, stdout_data=None):
    """Plot, store and print ``result`` in that order; a failed fit is printed but never stored.

    ``stdout_data`` replaces the printed rendering (commands whose data product is a table, e.g.
    ``frequencies --format csv``). Returns the run_id (or None).
    """
    from beltid.store import write_run

    if result.success:
        result.warnings.extend(w for w in poorly_determined(result) if w not in result.warnings)
    sink = RESULT_SINK.get()
    if sink is not None:
        return sink(result, plotter)
    for w in result.warnings:
        click.echo(f"beltid: warning: {w}", err=True)
    if not result.success:
        click.echo(render(result, fmt), nl=False)
        fail(ConvergenceError(result.message or "the fit did not converge"))
    _check_determined(result)
    if plot_path:
        if plotter is None:
            raise InputError("this command has no plot", column="--plot")
        try:
            plotter(result, plot_path)
        except ValueError as exc:
            raise InputError(f"cannot write the plot: {exc}", path=plot_path) from exc
        click.echo(f"beltid: wrote figure {plot_path}", err=True)
    run_id = None
    if store_path:
        from beltid.cli import interrupts
        from beltid.errors import StoreError
        from beltid.store import save_side_store

        kw = dict(argv=argv if argv is not None else sys.argv, started_utc=started_utc,
                  config_text=config_text,
                  input_files=input_files if input_files is not None else result.input_files)
        try:
            run_id = write_run(store_path, result, on_commit=interrupts.committed, **kw)
        except StoreError as exc:
            # the answer of a long fit is not lost: print it, keep it in a file of its own
            click.echo(stdout_data if stdout_data is not None else render(result, fmt), nl=False)
            side = save_side_store(store_path, result, **kw)
            where = (f"it was saved as the one-run store {side} (beltid show {side})" if side
                     else "it could not be saved in another file either")
            fail(StoreError(f"{exc}. The result printed above was NOT stored in {store_path}; "
                            f"{where}. Rerun the command to store it in {store_path} once that "
                            "is fixed."))
        result.run_id = run_id
        click.echo(f"beltid: stored run {run_id} in {store_path}", err=True)
    click.echo(stdout_data if stdout_data is not None else render(result, fmt), nl=False)
    return run_id


def parse_range(text, option: str):
    """``LO:HI`` -> (lo, hi) floats, positive and increasing (None stays None); InputError naming
    the option otherwise."""
    if text is None:
        return None
    lo, sep, hi = str(text).partition(":")
    try:
        a, b = float(lo), float(hi)
    except ValueError:
        a = b = float("nan")
    import math

    if not sep or not (math.isfinite(a) and math.isfinite(b) and 0 < a < b):
        raise InputError(f"{option} {text!r}: give LO:HI, two positive numbers with LO < HI",
                         column=option)
    return a, b


def check_plot_path(plot_path):
    """Fail before any work if the figure could not be written (unknown extension, no folder)."""
    if plot_path is None:
        return
    p = Path(plot_path)
    if p.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError("figure must end in .png, .pdf or .svg", path=plot_path, column="--plot")
    if p.parent and not p.parent.exists():
        raise InputError("folder of the figure does not exist", path=plot_path, column="--plot")


__all__ = ["common_options", "config_options", "output_options", "effect_option", "guarded",
           "finish", "fail", "check_plot_path", "parse_range", "EXIT_INTERNAL"]
