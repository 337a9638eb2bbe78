"""The Python API: the operations of the command line for notebooks and scripts.

Every function takes what a notebook has at hand — a path, a :class:`pandas.DataFrame` with the
columns of docs/data.md, or numpy arrays where a record is meant — and returns a
:class:`beltid.result.FitResult` (``.to_dict()``, ``.to_frame()``). Bad input raises
:class:`beltid.errors.InputError` (a ``ValueError``), a fit or solver that does not converge
:class:`beltid.errors.ConvergenceError`: the same exceptions the CLI maps to exit statuses 2 and 3.
The CLI (:mod:`beltid.cli`) calls these functions and only adds parsing, printing, plots and the
store.

Example::

    import beltid
    r = beltid.fit_ei("data/paper-5pk1200/span_frequencies.csv", model="span")
    r.parameters["EI"].value, r.parameters["EI"].std      # N m^2/rib
    r.to_frame("residuals")                               # measured, model, residual per point

Heavy modules are imported inside the functions, so that ``import beltid`` stays fast.
"""

from __future__ import annotations

import logging
import os

from beltid.errors import ConvergenceError, InputError


def check_arguments(**values):
    """:func:`beltid.io.settings.check_arguments` (imported on first use: ``import beltid``
    stays fast)."""
    from beltid.io.settings import check_arguments as _check

    _check(**values)

_log = logging.getLogger(__name__)

__all__ = ["fit_longitudinal", "fit_ei", "frequencies", "frf", "circle_fit", "simulate",
           "load_config", "fit_rayleigh", "fit_frf", "discover", "new_effect_package",
           "diagnose"]

TWO_PI = 6.283185307179586


def load_config(config=None, set=()):
    """The rig/belt config: defaults (:mod:`beltid.defaults`), a TOML file ``config`` (path) and
    ``set`` overrides ``"section.key=value"`` (docs/data.md 'Rig and belt description'). A config
    object already loaded is returned as it is (with ``set`` applied to a copy). Every value is
    validated here, at the edge (:mod:`beltid.io.settings`; the effects' values against the
    effect registry, :mod:`beltid.effects.values`): a wrong type or a value outside its
    documented range is an InputError naming the key, its range and where the value came from.
    ``cfg.settings`` is the typed config (frozen ``belt``, ``rig``, ``simulator``)."""
    from beltid.effects.values import check_given
    from beltid.io.config import Config, apply_overrides
    from beltid.io.config import load_config as _load

    if isinstance(config, Config):
        import copy

        c = Config(copy.deepcopy(dict(config)), config.text, config.source, config.origins)
        apply_overrides(c, list(set))
    else:
        c = _load(config, list(set))
    s = c.settings
    check_given(s.effects, s.rig.center_distance_m, c.origins)
    return c


def _seq(x):
    """One input or several -> a list (a str/Path/DataFrame is one input)."""
    if x is None:
        return []
    if isinstance(x, (list, tuple)):
        return list(x)
    return [x]


def per_file(values, n, name):
    """An option given once (for all n files) or once per file -> a list of n values (None if absent)."""
    values = _seq(values)
    if not values:
        return [None] * n
    if len(values) == 1:
        return list(values) * n
    if len(values) != n:
        raise InputError(f"{name} given {len(values)} times for {n} files: give it once (for all) "
                         "or once per file", column=name)
    return list(values)


def fit_longitudinal(files=(), *, manifest=None, length_m=(), mass_kg=(), ribs=None, config=None,
                     set=(), effects=(), diagnose=False):
    """EA (N/rib) and cA (N s/rib) by equation (10) of docs/model.md, per specimen and jointly.

    ``files``: decay time series (``time_s`` + ``displacement_m`` | ``velocity_m_s`` |
    ``acceleration_m_s2``; each needs ``length_m`` and ``mass_kg``) or modal tables
    (``length_m,mass_kg,frequency_Hz,damping_ratio[,ribs]``), as paths or DataFrames.
    ``length_m`` (m), ``mass_kg`` (kg): once for all files or once per file. ``manifest``: a TOML
    manifest of decay files. ``ribs``: number of ribs (default: manifest, modal table or config).
    ``config``: a TOML path or a loaded config; ``set``: overrides ``"section.key=value"``;
    ``effects``: effect names added to the config's ``[effects]``. ``diagnose``: rank the
    candidate effects (``result.extra["diagnosis"]``)."""
    from beltid.effects import resolve_effects
    from beltid.identify.longitudinal import SpecimenObs
    from beltid.identify.longitudinal import fit_longitudinal as _fit
    from beltid.io import detect_kind, read_csv, read_decay, read_manifest, read_modal
    from beltid.signal.decay import fit_decay

    check_arguments(length_m=_seq(length_m), mass_kg=_seq(mass_kg), ribs=ribs)
    files = _seq(files)
    cfg = load_config(config, set)
    eff = resolve_effects("belt-weight", tuple(effects), cfg.settings.effects_table())
    entries = []  # (path, length, mass)
    if manifest:
        top, specs = read_manifest(manifest)
        if ribs is None and "ribs" in top:
            ribs = top["ribs"]
        entries += [(s.file, s.length_m, s.mass_kg) for s in specs]
    if files:
        Ls = per_file(length_m, len(files), "--length-m")
        ms = per_file(mass_kg, len(files), "--mass-kg")
        entries += list(zip(files, Ls, ms))
    elif _seq(length_m) or _seq(mass_kg):
        if not manifest:
            raise InputError("--length-m/--mass-kg given but no decay files", column="FILES")
    if not entries:
        raise InputError("no input: give decay CSV files, a modal table or --manifest", column="FILES")
    if sum(1 for e in entries if isinstance(e[0], str) and e[0] == "-") > 1:
        raise InputError("standard input '-' can be read only once", column="FILES")

    specimens, provenance, warnings = [], [], []
    table_ribs = set_()
    for path, L, m in entries:
        tb = read_csv(path)
        kind = detect_kind(tb)
        provenance.append(tb.provenance)
        if kind == "modal":
            mt = read_modal(path, table=tb)
            if mt.ribs is not None:
                table_ribs.update(int(r) for r in mt.ribs)
            for i in range(len(mt.length_m)):
                specimens.append(SpecimenObs(
                    f"{tb.source}:{tb.lines[i]}", float(mt.length_m[i]), float(mt.mass_kg[i]),
                    float(mt.frequency_Hz[i]) * TWO_PI, float(mt.damping_ratio[i])))
        elif kind == "decay":
            if L is None or m is None:
                raise InputError("a decay file needs the specimen's --length-m and --mass-kg "
                                 "(or a --manifest entry with length_m and mass_kg)", path=tb.source)
            if L <= 0 or m <= 0:
                raise InputError(f"--length-m {L:g} and --mass-kg {m:g} must be positive", path=tb.source)
            d = read_decay(path, length_m=L, mass_kg=m, table=tb)
            fit = fit_decay(d.time_s, d.signal, source=tb.source)
            if not fit.success:
                raise ConvergenceError(f"decay fit of '{tb.source}': {fit.message}")
            warnings += fit.warnings
            specimens.append(SpecimenObs(tb.source, L, m, fit.omega0, fit.delta, fit.omega0_std,
                                         fit.delta_std, fit.cov_omega0_delta, fit))
        else:
            raise InputError(f"is neither a decay time series (time_s + displacement_m | velocity_m_s "
                             f"| acceleration_m_s2) nor a modal table (length_m,mass_kg,frequency_Hz,"
                             f"damping_ratio); columns: {', '.join(tb.columns)}", path=tb.source)
    if ribs is None:
        if len(table_ribs) > 1:
            raise InputError(f"modal tables disagree on the number of ribs ({sorted(table_ribs)}); "
                             "give --ribs", column="ribs")
        ribs = table_ribs.pop() if table_ribs else cfg.settings.belt.ribs
    elif table_ribs and table_ribs != {ribs}:
        raise InputError(f"--ribs {ribs} disagrees with the modal table's ribs {sorted(table_ribs)}",
                         column="ribs")
    if ribs < 1:
        raise InputError(f"--ribs must be a positive integer, got {ribs}", column="--ribs")
    _log.info("fit-longitudinal: %d specimen(s), %d rib(s), effects %s", len(specimens), ribs,
              ", ".join(eff) or "none")
    result = _fit(specimens, ribs, eff, input_files=provenance, config_text=cfg.text)
    if diagnose:
        from beltid.identify.diagnose import candidates_for, rank_effects

        result.extra["diagnosis"] = rank_effects(
            lambda e: _fit(specimens, ribs, e), result, eff,
            candidates_for("belt-weight"), result.n_points)
    result.warnings = warnings + result.warnings
    result.input_files = provenance
    result.config_text = cfg.text
    return result


set_ = set  # the builtin, under another name: ``set`` is a parameter name of the API functions


def fit_ei(freqs, *, model="span", method="linear", elements=None, jobs=1, diagnose=False,
           config=None, set=(), effects=(), plan_tensions=None):
    """EI (N m^2/rib) and the enabled effects' parameters by least squares to span natural
    frequencies (docs/model.md §4.2): ``model`` ``string`` | ``span`` (equation (11)) | ``drive``
    (two-pulley ANCF model; ``method`` ``linear`` modes or ``time`` free response, ``elements``,
    ``jobs`` parallel processes). ``freqs``: a frequencies table
    (``tension_N,mode,frequency_Hz[,sensor][,uncertainty_Hz]``), path or DataFrame.
    ``config``/``set``/``effects`` as in :func:`fit_longitudinal`; ``diagnose``: refit with
    each candidate effect and rank them (``result.extra["diagnosis"]``, with the measurement
    that best separates the leading explanations, ``"next_measurement"``, for the string and
    span models); ``plan_tensions``: (low, high) tension range in N of that plan (default: half
    the smallest to 1.5 times the largest measured tension)."""
    cfg = load_config(config, set)
    pool = None
    if model == "drive" and method == "linear":
        from beltid.models.drive import start_pool

        # the workers start up (~1 s: simulator imports, compiled kernels) while this process
        # imports the fitting layer and reads the table
        pool = start_pool(cfg, jobs, elements)
    try:
        return _fit_ei(freqs, cfg, model, method, elements, jobs, diagnose, effects, pool,
                       plan_tensions)
    finally:
        if pool is not None:
            pool.close()


def _fit_ei(freqs, cfg, model, method, elements, jobs, diagnose, effects, pool, plan_tensions=None):
    from beltid.effects import resolve_effects
    from beltid.identify.diagnose import candidates_for, rank_effects
    from beltid.identify.span_ei import FrequencyPlanner
    from beltid.identify.span_ei import fit_ei as _fit
    from beltid.identify.span_ei import fit_ei_time_route
    from beltid.io import read_frequencies

    from beltid.identify.mode_check import mode_label_warnings

    check_arguments(elements=elements, jobs=jobs)
    eff = resolve_effects(model, tuple(effects), cfg.settings.effects_table())
    table = read_frequencies(freqs)
    # issue 23: a mode column numbered past a missing mode is named before the fit trusts it
    label_warnings = mode_label_warnings(table.tension_N, table.mode, table.frequency_Hz, cfg,
                                         shaker=False, source=table.source)
    if method == "time" and model != "drive":
        raise InputError("--method time applies to --model drive only", column="--method")
    solver = time_solver = None
    if model == "drive":
        from beltid.models.drive import DriveFrequencySolver

        solver = DriveFrequencySolver(cfg, elements=elements, jobs=jobs, executor=pool)
        if method == "time":
            from beltid.models.drive_time import FreeResponseSolver

            time_solver = FreeResponseSolver(cfg, elements=elements, jobs=jobs)

    def run_fit(e, starts=None, baseline=None):
        if time_solver is not None:
            return fit_ei_time_route(table, cfg, e, solver, time_solver)
        return _fit(table, model, cfg, e, drive_solver=solver, starts=starts, baseline=baseline)

    _log.info("fit-ei: %d point(s) from %s, model %s%s, effects %s", len(table), table.source,
              model, f" ({method}, {jobs} job(s))" if model == "drive" else "",
              ", ".join(eff) or "none")
    try:
        result = run_fit(eff)
        if model == "drive" and method == "linear" and result.success:
            # the mesh must not pose as physics: the optimum solved on twice the elements
            from beltid.identify import discretisation
            from beltid.identify.span_ei import drive_discretisation

            fine = DriveFrequencySolver(cfg, elements=2 * solver.options["n_elements"],
                                        jobs=jobs, executor=pool, lattice=0)
            try:
                disc = drive_discretisation(result, cfg, fine)
            finally:
                fine.close()
            if disc:
                result.extra["discretisation"] = disc
                w_disc = discretisation.warning(disc)
                if w_disc:
                    result.warnings.append(w_disc)
        if diagnose:
            cands = candidates_for(model, exclude=("hysteretic-damping",))
            refit = run_fit
            if model == "drive" and result.success:
                # a drive refit starts at the span model's optimum of the same effects (as every
                # drive fit); if it ends above the baseline's chi^2 -- a nested model cannot be
                # worse, so that is a local minimum (measured: a tension offset with EI at its
                # bound 0) -- it is repeated from the baseline's optimum and the better kept
                base = {k: p.value for k, p in result.parameters.items()
                        if k not in result.extra.get("fixed", {})}
                chi2_base = result.extra["fit"]["chi2"]

                def refit(e):
                    first = run_fit(e, baseline=(base, chi2_base))
                    if first.success and first.extra["fit"]["chi2"] <= chi2_base:
                        return first
                    again = run_fit(e, starts=base)
                    if not first.success or (again.success and again.extra["fit"]["chi2"]
                                             < first.extra["fit"]["chi2"]):
                        again.warnings.append("refit from the baseline's optimum: from the span "
                                              "model's optimum least squares ended above it")
                        return again
                    return first
            screen = None
            if model == "drive" and result.success and time_solver is None:
                from beltid.identify.span_ei import DriveScreen
                from beltid.models.drive_reduced import reducible

                if reducible(solver.options):
                    def refit_from(e, starts):
                        if starts is None:
                            return refit(e)
                        first = run_fit(e, starts=starts)
                        if first.success and first.extra["fit"]["chi2"] <= chi2_base:
                            return first
                        again = refit(e)
                        return first if (first.success and not again.success) or (
                            first.success and first.extra["fit"]["chi2"]
                            <= again.extra["fit"]["chi2"]) else again

                    # issue 24: candidates screened on a reduced drive, exact refits only for
                    # those that can reach the noise
                    screen = DriveScreen(table, cfg, result, solver, refit_from)
            planner = (FrequencyPlanner(table, cfg, model, plan_tensions)
                       if model in ("string", "span") else None)
            result.extra["diagnosis"] = rank_effects(refit, result, eff, cands, len(table),
                                                     planner=planner, screen=screen)
    finally:
        for sv in (solver, time_solver):
            if sv is not None:
                sv.close()
    result.warnings[:0] = [w for w in label_warnings if w not in result.warnings]
    result.config_text = cfg.text
    if not result.input_files and table.provenance:
        result.input_files = [table.provenance]
    if model == "drive":
        result.extra["method"] = method
    return result


def frequencies(records, *, tension_N=(), manifest=None, n_modes=None, fmin=None, fmax=None,
                numbering=None, sensors=(), t_start=None, p_false_alarm=0.01, config=None,
                set=()):
    """Span natural frequencies (Hz, with 1-sigma) from free-response time series
    (``time_s,disp_<sensor>_m...``; paths, DataFrames or :class:`beltid.io.types.TimeSeries`), one
    tension each (``tension_N``, once for all or once per record, or a ``manifest``).
    ``records``: the records. ``n_modes``: report modes 1..n (default: all above the noise);
    ``fmin``/``fmax``: band in Hz; ``numbering``: ``model`` (by the config's span model,
    equation (11); the default when ``config`` or ``set`` is given), ``harmonic`` (the default
    otherwise) or ``rank`` (:mod:`beltid.signal.mode_numbers`); ``sensors``: only
    these ``disp_<sensor>_m`` channels; ``t_start``: analyse from this time (s);
    ``p_false_alarm``: probability that noise alone passes the detection threshold;
    ``config``/``set``: the rig and belt for model numbering, as in :func:`fit_longitudinal`.
    ``result.extra["frequencies"]`` holds the rows; ``result.artifacts["records"]`` the
    extractions (spectra for plots)."""
    from beltid.io import read_manifest, read_timeseries
    from beltid.io.types import TimeSeries
    from beltid.signal import extract_frequencies, frequencies_result

    check_arguments(tension_N=_seq(tension_N), n_modes=n_modes, fmin=fmin, fmax=fmax,
                    t_start=t_start, p_false_alarm=p_false_alarm)
    records = _seq(records)
    if fmin is not None and fmin < 0:
        raise InputError(f"--fmin must not be negative, got {fmin:g}", column="--fmin")
    if fmin is not None and fmax is not None and fmax <= fmin:
        raise InputError(f"--fmax {fmax:g} must be above --fmin {fmin:g}", column="--fmax")
    entries = []  # (record, tension)
    if manifest:
        _, specs = read_manifest(manifest)
        entries += [(s.file, s.tension_N) for s in specs]
    if records:
        Fs = per_file(tension_N, len(records), "--tension-N")
        entries += [(r, r.tension_N if F is None and isinstance(r, TimeSeries) else F)
                    for r, F in zip(records, Fs)]
    elif _seq(tension_N) and not manifest:
        raise InputError("--tension-N given but no response files", column="FILES")
    if not entries:
        raise InputError("no input: give span free-response CSV files or --manifest", column="FILES")
    if sum(1 for e in entries if isinstance(e[0], str) and e[0] == "-") > 1:
        raise InputError("standard input '-' can be read only once", column="FILES")
    for path, F in entries:
        name = getattr(path, "source", path)
        if F is None:
            raise InputError("needs the span force: give --tension-N or a --manifest entry with tension_N",
                             path=name)
        if not F > 0:
            raise InputError(f"tension {F:g} N must be positive", path=name, column="--tension-N")

    numbering, predict = _numbering(numbering, config, set, shaker=False)
    out, provenance, warnings = [], [], []
    for rec, F in entries:
        ts = rec if isinstance(rec, TimeSeries) else read_timeseries(rec, tension_N=F)
        provenance.append(ts.provenance)
        channels = ts.sensors()
        if sensors:
            missing = [s for s in sensors if s not in channels]
            if missing:
                raise InputError(f"no column disp_{missing[0]}_m (sensors present: "
                                 f"{', '.join(channels) or 'none'})", path=ts.source,
                                 column=f"disp_{missing[0]}_m")
            channels = {s: channels[s] for s in sensors}
        top = fmax if fmax is not None else 0.45 * ts.fs_Hz
        ex = extract_frequencies(ts.time_s, channels, n_modes=n_modes, fmin=fmin, fmax=fmax,
                                 numbering=numbering, source=ts.source, p_false_alarm=p_false_alarm,
                                 t_start=t_start,
                                 predicted_Hz=None if predict is None else predict(F, top))
        warnings += [f"{ts.source}: {w}" for w in ex.warnings]
        out.append((F, ts.source, ex))
    settings = {"modes": n_modes, "fmin_Hz": fmin, "fmax_Hz": fmax, "numbering": numbering,
                "sensors": list(sensors), "false_alarm": p_false_alarm, "t_start_s": t_start}
    if predict is not None:
        settings["numbering_model"] = predict.description
    result = frequencies_result(out, input_files=provenance, warnings=warnings, settings=settings)
    result.artifacts["records"] = out
    return result


def _numbering(numbering, config, set, *, shaker):
    """The mode-numbering rule of ``frequencies``/``circle-fit`` and its predictor: ``model``
    (the default when a config or ``--set`` is given) with the config's span modes
    (:class:`beltid.models.span_modes.SpanModes`; ``shaker``: with the transducer mass), else
    ``harmonic``; ``rank`` only when asked for."""
    from beltid.signal.mode_numbers import NUMBERINGS

    given = config is not None or bool(_seq(set))
    if numbering is None:
        numbering = "model" if given else "harmonic"
    if numbering not in NUMBERINGS:
        raise InputError(f"numbering must be one of {', '.join(NUMBERINGS)}, not {numbering!r}",
                         column="--numbering")
    if numbering != "model":
        return numbering, None
    from beltid.models.span_modes import SpanModes

    return numbering, SpanModes(load_config(config, set), shaker=shaker)


def simulate(solution, *, model="drive", config=None, set=(), **options):
    """Run one solution of the ANCF simulator (``static``, ``modes``, ``free``, ``frf``) on
    ``model`` (``span``, ``drive``, ``belt-weight``) built from the config; ``options`` as in
    :mod:`beltid.models.solutions` / :mod:`beltid.models.free` (e.g. ``tension_N``,
    ``elements``, ``n_modes``, ``fmin``, ``fmax``, ``lines``, ``method``); ``config``/``set`` as
    in :func:`fit_longitudinal`."""
    from beltid.models.simulate import simulate as _simulate

    from beltid.io.settings import ARGUMENTS

    check_arguments(**{k: v for k, v in options.items() if k in ARGUMENTS})
    cfg = load_config(config, set)
    _log.info("simulate %s: model %s, options %s", solution, model, options)
    result = _simulate(solution, cfg, model, **options)
    result.config_text = cfg.text
    return result


def _frfs(frf, *, kind=None, tension_N=None):
    """FRFs from a path (frf table or UFF 58), a DataFrame, an :class:`~beltid.io.types.FRF`, a
    list of them, or a tuple ``(frequency_Hz, H)`` of arrays (receptance, m/N)."""
    import numpy as np

    from beltid.io import read_frf
    from beltid.io.types import FRF

    from beltid.result import FitResult

    if isinstance(frf, FitResult):
        frfs = _frfs_of_result(frf)
    elif isinstance(frf, FRF):
        frfs = [frf]
    elif isinstance(frf, list) and frf and all(isinstance(x, FRF) for x in frf):
        frfs = list(frf)
    elif isinstance(frf, tuple) and len(frf) == 2:
        f, H = (np.asarray(x) for x in frf)
        if f.ndim != 1 or f.shape != H.shape:
            raise InputError("(frequency_Hz, H) must be two 1-D arrays of the same length",
                             column="frf")
        frfs = [FRF(f.astype(float), H.astype(complex), "receptance", tension_N, None, None,
                    "<arrays>")]
    elif isinstance(frf, str) and frf.lower().endswith((".uff", ".unv")) and kind is not None:
        from beltid.io.uff import read_uff

        frfs = read_uff(frf, kind=kind)
    else:
        frfs = read_frf(frf)
    if tension_N is not None:
        for fr in frfs:
            if fr.tension_N is None:
                fr.tension_N = tension_N
    return frfs


def _frfs_of_result(result):
    """The FRFs of a result of :func:`frf` or ``simulate("frf")`` (receptance, m/N)."""
    from beltid.io.types import FRF

    got = [fr for fr in result.artifacts.get("frfs", []) or [] if isinstance(fr, FRF)]
    if got:
        return got
    rows = result.to_frame("frf") if any(k.startswith("frf_") for k in result.series) else None
    if rows is None or rows.empty:
        raise InputError(f"the {result.command} result holds no FRF (give the result of "
                         "beltid.frf(...) or beltid.simulate('frf', ...))", param="frf")
    out = []
    for sensor, grp in rows.groupby("sensor", sort=False):
        F = grp["tension_N"].iloc[0]
        out.append(FRF(grp["frequency_Hz"].to_numpy(float),
                       grp["re"].to_numpy(float) + 1j * grp["im"].to_numpy(float), "receptance",
                       None if F is None or F != F else float(F), str(sensor),
                       grp["coherence"].to_numpy(float) if "coherence" in grp else None,
                       f"<{result.command} result>"))
    return out


def circle_fit(frf, *, bands=None, n_modes=None, damping="hysteretic", min_coherence=None,
               tension_N=None, kind=None, numbering=None, config=None, set=()):
    """Natural frequency, loss factor, damping ratio and modal constant of each mode of each FRF
    by circle fit (docs/model.md §4.3, equation (12)). ``bands``: [(f_lo, f_hi)] in Hz or
    ``"lo:hi"`` strings (default: automatic peak search, ``n_modes`` peaks). ``frf``: a path (frf
    table, UFF 58), DataFrame, FRF object(s), ``(frequency_Hz, H)`` arrays, or the result of
    :func:`frf` or ``simulate("frf")``; ``damping``:
    ``hysteretic`` (receptance circle) or ``viscous`` (mobility circle); ``min_coherence``: leave
    out lines of lower coherence; ``tension_N``: for FRFs that carry none; ``kind``: UFF FRF kind
    when the file does not say; ``numbering``: mode numbers of automatic peaks, ``model`` (the
    config's span with the transducer mass; the default when ``config`` or ``set`` is given),
    ``harmonic`` (the default otherwise) or ``rank``, pooled over the FRFs of one tension
    (:mod:`beltid.signal.mode_numbers`); ``config``/``set``: as in :func:`fit_longitudinal`.
    The fits are in ``result.artifacts["fits"]``, the FRFs in ``result.artifacts["frfs"]``."""
    import warnings as _warnings

    from beltid.signal.circle_fit import circle_fit as _fit
    from beltid.signal.circle_fit import circle_fit_result, parse_band

    check_arguments(tension_N=tension_N, n_modes=n_modes, min_coherence=min_coherence)
    band_list = None
    if bands:
        band_list = [parse_band(b) if isinstance(b, str) else (float(b[0]), float(b[1]))
                     for b in bands]
    with _warnings.catch_warnings(record=True) as caught:
        _warnings.simplefilter("always")
        frfs = _frfs(frf, kind=kind, tension_N=tension_N)
    read_warnings = [str(w.message) for w in caught]
    numbering, predict = _numbering(numbering, config, set, shaker=True)
    fits = _fit(frfs, band_list, n_modes, damping=damping, min_coherence=min_coherence,
                numbering=numbering, predict=predict)
    from beltid.io.types import frf_provenance

    provenance = frf_provenance(frfs)
    settings = {"damping": damping, "bands_Hz": [list(b) for b in band_list or []],
                "modes": n_modes, "min_coherence": min_coherence, "numbering": numbering}
    if predict is not None:
        settings["numbering_model"] = predict.description
    result = circle_fit_result(fits, input_files=provenance, warnings=read_warnings,
                               settings=settings)
    result.artifacts.update(fits=fits, frfs=frfs)
    return result


def frf(record, *, tension_N=None, sensors=None, estimator="h1", segment_s=None, overlap=0.5,
        window="hann", f_max_Hz=None):
    """Receptance FRFs (m/N) with coherence from a force/response record
    (``time_s,force_N,disp_<sensor>_m...``; path, DataFrame or TimeSeries) by Welch-averaged H1
    (or H2), docs/model.md §4.3. Returns a result of command ``frf`` whose series
    ``frf_<sensor>`` hold frequency_Hz, H and coherence, with the :class:`~beltid.io.types.FRF`
    objects in ``result.artifacts["frfs"]`` and the Welch settings in ``result.extra["welch"]``.
    ``tension_N``: span force (N) written to the FRFs; ``sensors``: only these; ``estimator``:
    ``h1`` or ``h2``; ``segment_s``: Welch segment (s, default 10 segments); ``overlap``: fraction
    in [0, 1); ``window``: a scipy window name; ``f_max_Hz``: drop lines above it."""
    from beltid.io import read_timeseries
    from beltid.io.types import TimeSeries
    from beltid.result import FitResult
    from beltid.signal.h1 import frf_from_timeseries, welch_settings

    check_arguments(tension_N=tension_N, segment_s=segment_s, overlap=overlap, f_max_Hz=f_max_Hz)
    ts = record if isinstance(record, TimeSeries) else read_timeseries(
        record, required=("time_s", "force_N"), tension_N=tension_N, need_sensors=False)
    if tension_N is not None and ts.tension_N is None:
        ts.tension_N = tension_N
    try:
        frfs = frf_from_timeseries(ts, sensors=list(sensors) if sensors else None,
                                   estimator=estimator, segment_s=segment_s, overlap=overlap,
                                   window=window, f_max_Hz=f_max_Hz)
    except ValueError as exc:  # e.g. an unknown window name from scipy
        if isinstance(exc, InputError):
            raise
        raise InputError(f"cannot estimate the FRF: {exc}", path=ts.source) from exc
    st = welch_settings(len(ts.time_s), ts.fs_Hz, segment_s=segment_s, overlap=overlap,
                        window=window, source=ts.source)
    r = FitResult(command="frf", model="measurement",
                  message=f"{estimator.upper()} of {len(frfs)} sensor(s), {st.n_segments} segments, "
                          f"line spacing {st.df_Hz:.4g} Hz")
    r.extra["welch"] = {**st.to_dict(), "estimator": estimator}
    r.input_files = [ts.provenance] if ts.provenance else []
    for fr in frfs:
        ser = {"frequency_Hz": fr.frequency_Hz, "H": fr.H,
               "_units": {"frequency_Hz": "Hz", "H": "m/N"}}
        if fr.coherence is not None:
            ser["coherence"] = fr.coherence
        r.series[f"frf_{fr.sensor or 'response'}"] = ser
    r.artifacts.update(frfs=frfs, welch=st)
    return r


#: The fitting operations :func:`diagnose` runs, by command name.
_FITS = {"fit-ei": "fit_ei", "fit-longitudinal": "fit_longitudinal", "fit-rayleigh": "fit_rayleigh",
         "fit-frf": "fit_frf"}


def diagnose(data, *, fit="fit-ei", **options):
    """Fit ``data`` with the operation ``fit`` (``"fit-ei"``, ``"fit-longitudinal"``,
    ``"fit-rayleigh"``, ``"fit-frf"``; its keyword ``options``, e.g. ``model="span"``,
    ``set=[...]``, ``effects=[...]``) and refit with each candidate effect of docs/model.md §5
    added: the result of the fit, with the verdict (``adequate`` | ``missing-effect`` |
    ``unexplained``), the ranking and the advice in ``result.extra["diagnosis"]`` (what
    ``beltid diagnose`` and ``--diagnose`` print)."""
    if fit not in _FITS:
        raise InputError(f"unknown fit {fit!r}; choose one of {', '.join(_FITS)}", param="fit")
    if "diagnose" in options:
        raise InputError("diagnose() always diagnoses; leave out diagnose=", param="diagnose")
    return globals()[_FITS[fit]](data, diagnose=True, **options)


#: Belt material values a Rayleigh fit can take from a result store: parameter -> config key.
_STORE_MATERIAL = {"EA": "EA_N_per_rib", "cA": "cA_Ns_per_rib", "EI": "EI_Nm2_per_rib"}


def _store_spec(spec):
    """(path, run or None) of a ``STORE[:RUN]`` argument (a path that exists is the store)."""
    from pathlib import Path

    path, run = str(spec), None
    if not Path(path).exists() and ":" in path:
        path, run = path.rsplit(":", 1)
    return path, run


def _latest_run(runs, command, params):
    """The latest of ``runs`` (a store's successful runs, oldest first) of ``command`` that has
    every one of ``params``; None if there is none."""
    return next((r for r in reversed(runs) if r["command"] == command
                 and all(p in r["parameters"] for p in params)), None)


def _material_from_store(cfg, spec, overrides):
    """Put EA, cA (latest fit-longitudinal run) and EI (latest fit-ei run) of the store ``spec``
    (``STORE[:RUN]``; a RUN gives its own parameters, the others come from the latest runs) into
    ``cfg``; ``--set`` of the same key wins. Returns (sources {param: text}, provenance list)."""
    from beltid.store import list_runs, read_run

    path, run = _store_spec(spec)
    runs = [r for r in list_runs(path) if r["success"]]
    chosen = {}
    if run:
        r = read_run(path, run)
        for p in _STORE_MATERIAL:
            if p in r["parameters"]:
                chosen[p] = (r["run_id"], str(r["attrs"].get("command", "")), r["parameters"][p]["value"])
        if not chosen:
            raise InputError(f"run {r['run_id']} of store '{path}' has none of EA, cA, EI",
                             column="--from-store")
    for cmd, params in (("fit-longitudinal", ("EA", "cA")), ("fit-ei", ("EI",))):
        last = _latest_run(runs, cmd, params)
        for p in params:
            if p not in chosen and last is not None:
                chosen[p] = (last["run_id"], cmd, last["parameters"][p]["value"])
    if not chosen:
        raise InputError(f"store '{path}' holds no successful fit-longitudinal or fit-ei run",
                         column="--from-store")
    sources, prov = {}, []
    for p, (rid, cmd, v) in chosen.items():
        key = _STORE_MATERIAL[p]
        if any(o.split("=", 1)[0].strip() == f"belt.{key}" for o in overrides):
            sources[p] = f"--set belt.{key} (over store run {rid})"
            continue
        cfg["belt"][key] = float(v)
        sources[p] = f"store {path} run {rid} ({cmd})"
        prov.append({"store": str(path), "run_id": rid, "command": cmd, "parameter": p,
                     "value_per_rib": float(v)})
        cfg.text += f"\n# --from-store: belt.{key} = {float(v)!r}  ({path} run {rid}, {cmd})"
    return sources, prov


def fit_rayleigh(damping, *, model="span", method="modal", config=None, set=(), effects=(),
                 from_store=None, elements=None, jobs=1, diagnose=False, segment_s=None,
                 averages=None):
    """Rayleigh alpha (1/s), beta (s) of the bending damping (docs/model.md (7), §4.4) and the
    enabled effects' parameters by least squares to a damping table
    (``tension_N,sensor,mode,damping_ratio[,damping_ratio_std][,frequency_Hz]``: a path or '-',
    e.g. the CSV of ``beltid circle-fit``). ``model`` ``span`` | ``drive``; ``method`` ``modal``
    (complex eigenvalues of the linearised model) | ``frf`` (circle fits of the model's expected
    H1 on the virtual rig's lines) | ``frf-time`` (virtual shaker test, H1, circle fit). EA, cA,
    EI from the config, ``set`` or ``from_store`` (``STORE[:RUN]``).
    ``config``/``effects`` as in :func:`fit_longitudinal`; ``elements``: drive belt elements
    (default: config); ``jobs``: tensions in parallel processes; ``diagnose``: refit with each
    candidate effect (hysteretic-damping included) and rank them; ``segment_s``: frf and
    frf-time, the Welch segment length (s, so the line spacing 1/segment_s); ``averages``:
    frf-time only, the number of averages of the virtual shaker record."""
    from beltid.effects import resolve_effects
    from beltid.identify.rayleigh import run_fit_rayleigh
    from beltid.io import read_damping, read_csv

    check_arguments(elements=elements, jobs=jobs, segment_s=segment_s, averages=averages)
    cfg = load_config(config, set)
    set = list(set)
    sources = {p: (f"--set belt.{k}" if any(o.split("=", 1)[0].strip() == f"belt.{k}" for o in set)
                   else "config") for p, k in _STORE_MATERIAL.items()}
    prov = []
    if from_store:
        import copy

        from beltid.io.config import Config

        cfg = Config(copy.deepcopy(dict(cfg)), cfg.text, cfg.source)   # never the caller's
        got, prov = _material_from_store(cfg, from_store, set)
        sources.update(got)
    eff = resolve_effects(model, tuple(effects), cfg.settings.effects_table())
    tb = read_csv(damping)
    table = read_damping(damping, table=tb)
    _log.info("fit-rayleigh: %d point(s) from %s, model %s, method %s, effects %s", len(table),
              table.source, model, method, ", ".join(eff) or "none")
    result = run_fit_rayleigh(table, cfg, model=model, method=method, effects=eff,
                              elements=elements, jobs=jobs, diagnose=diagnose, lines=tb.lines,
                              segment_s=segment_s, averages=averages)
    result.extra["material_source"] = {p: {"value_per_rib": float(getattr(cfg.settings.belt, k)),
                                           "source": sources[p]} for p, k in _STORE_MATERIAL.items()}
    result.input_files = list(result.input_files) + prov
    result.config_text = cfg.text
    return result


#: What ``fit-frf --start-from`` takes from a stored run: command -> its parameters.
_START_FROM = {"fit-ei": ("EI",), "fit-rayleigh": ("alpha", "beta")}


def _starts_from_store(specs):
    """Start values of fit-frf from result stores: each of ``specs`` (``STORE[:RUN]``) gives EI
    (per rib) of a fit-ei run and alpha (1/s), beta (s) of a fit-rayleigh run -- those of RUN,
    or of the latest successful runs of the store. Returns ({param: value}, {param: source
    text}, provenance list). A missing store or run, a run of another command, a missing
    parameter or a parameter given twice is an InputError naming store and run."""
    from pathlib import Path

    from beltid.errors import StoreError
    from beltid.store import list_runs, read_run

    values, sources, prov = {}, {}, []
    for spec in specs:
        path, run = _store_spec(spec)
        if not Path(path).is_file():
            raise InputError(f"--start-from {spec}: store '{path}' does not exist",
                             path=path, column="--start-from")
        chosen = []           # (run_id, command, model, {param: value})
        try:
            if run:
                r = read_run(path, run)
                cmd, ok = str(r["attrs"].get("command", "")), bool(r["attrs"].get("success", True))
                if cmd not in _START_FROM:
                    raise InputError(f"--start-from {spec}: run {r['run_id']} of store '{path}' "
                                     f"is a {cmd or 'unknown'} run; EI comes from a fit-ei run, "
                                     "alpha and beta from a fit-rayleigh run",
                                     path=path, column="--start-from")
                if not ok:
                    raise InputError(f"--start-from {spec}: run {r['run_id']} of store '{path}' "
                                     f"({cmd}) did not succeed", path=path, column="--start-from")
                missing = [p for p in _START_FROM[cmd] if p not in r["parameters"]]
                if missing:
                    raise InputError(f"--start-from {spec}: run {r['run_id']} of store '{path}' "
                                     f"({cmd}) has no {', '.join(missing)}",
                                     path=path, column="--start-from")
                chosen.append((r["run_id"], cmd, str(r["attrs"].get("model", "")),
                               {p: r["parameters"][p]["value"] for p in _START_FROM[cmd]}))
            else:
                runs = [r for r in list_runs(path) if r["success"]]
                for cmd, params in _START_FROM.items():
                    last = _latest_run(runs, cmd, params)
                    if last is not None:
                        chosen.append((last["run_id"], cmd, last["model"],
                                       {p: last["parameters"][p]["value"] for p in params}))
                if not chosen:
                    raise InputError(f"--start-from {spec}: store '{path}' holds no successful "
                                     "fit-ei or fit-rayleigh run", path=path,
                                     column="--start-from")
        except StoreError as exc:
            raise InputError(f"--start-from {spec}: {exc}", path=path,
                             column="--start-from") from exc
        for rid, cmd, mdl, got in chosen:
            for p, v in got.items():
                if p in values:
                    raise InputError(f"--start-from {spec}: {p} is given twice ({sources[p]} "
                                     f"and store {path} run {rid})", path=path,
                                     column="--start-from")
                values[p] = float(v)
                sources[p] = f"store {path} run {rid} ({cmd} --model {mdl})"
                prov.append({"store": str(path), "run_id": rid, "command": cmd, "model": mdl,
                             "parameter": p, "start_value": float(v)})
    return values, sources, prov


def fit_frf(frfs, *, model="span", diagnose=False, config=None, set=(), effects=(),
            elements=None, jobs=1, start_from=(), bands=(), min_coherence=None):
    """EI (N m^2/rib), Rayleigh alpha (1/s) and beta (s) and the enabled effects' parameters by
    least squares on the complex logarithm of measured receptance FRFs, over all tensions and
    sensors at once (:mod:`beltid.identify.frf_fit`). ``frfs``: one or several FRF tables
    (``frequency_Hz,re,im,tension_N,sensor[,coherence]``) or UFF 58 files, paths or
    DataFrames, or :class:`~beltid.io.types.FRF` records; ``model``: ``span`` (FE span) |
    ``drive`` (two-pulley ANCF drive linearised about its static equilibrium).
    ``config``/``set``/``effects`` as in :func:`fit_longitudinal`; ``diagnose``: refit with
    each candidate effect and rank them on the FRF misfit (``result.extra["diagnosis"]``);
    ``elements``: drive belt elements (default ``simulator.elements``), or the span model's FE
    elements (default 24: its ``discretisation`` says when more are needed); ``jobs``: drive tensions
    prepared and evaluated in parallel processes (the span fit runs in one); ``start_from``:
    result stores ``STORE[:RUN]`` whose fit-ei run gives the start of EI and whose fit-rayleigh
    run those of alpha and beta, instead of the circle-fit estimates
    (``result.extra["start"]["sources"]``); ``bands``: fit only the lines inside these
    ``(lo, hi)`` Hz bands (or ``"LO:HI"`` strings); ``min_coherence``: leave out lines of lower
    coherence (default 0.5, :data:`beltid.identify.frf_fit.MIN_COHERENCE`; 0 keeps all)."""
    from beltid.effects import resolve_effects
    from beltid.identify.frf_fit import FRFSet, drive_model, frf_lines, start_values
    from beltid.identify.frf_fit import fit_frf as _fit
    from beltid.io.types import FRF

    cfg = load_config(config, set)
    check_arguments(elements=elements, jobs=jobs)
    eff = resolve_effects(model, tuple(effects), cfg.settings.effects_table())
    items = frfs if isinstance(frfs, list) and not all(isinstance(x, FRF) for x in frfs) else [frfs]
    records, lines = [], []
    for item in items:
        got = _frfs(item)
        ln = frf_lines(item) if isinstance(item, (str, os.PathLike)) else None
        records += got
        lines += ln if ln is not None and len(ln) == len(got) else [None] * len(got)
    from beltid.signal.circle_fit import parse_band

    band_list = [parse_band(b) if isinstance(b, str) else (float(b[0]), float(b[1]))
                 for b in (bands or ())]
    data = FRFSet(records, cfg, lines, model, bands=band_list, min_coherence=min_coherence)
    records = data.frfs
    stored, stored_src, prov = _starts_from_store(tuple(start_from or ()))
    starts = start_values(data, cfg)
    starts["sources"] = {p: starts["source"] for p in ("EI", "alpha", "beta")}
    for p, v in stored.items():
        starts[p] = v
        starts["sources"][p] = stored_src[p]
    if len(stored) == 3:
        starts.pop("note", None)          # a failed circle fit no longer matters
    if stored:
        starts["source"] = ("store" if len(stored) == 3
                            else f"store ({', '.join(stored)}), {starts['source']} (the others)")
    drive = drive_model(data, cfg, elements=elements, jobs=jobs) if model == "drive" else None

    span_elements = {"n_elements": int(elements)} if model != "drive" and elements else {}

    def refit(e):
        return _fit(records, cfg, e, model=model, data=data, starts=starts, drive=drive,
                    **span_elements)

    _log.info("fit-frf: %d FRF(s), %d line(s), model %s, effects %s", len(records), data.n_lines,
              model, ", ".join(eff) or "none")
    try:
        result = refit(eff)
        if diagnose:
            from beltid.identify.diagnose import candidates_for, rank_effects

            result.extra["diagnosis"] = rank_effects(refit, result, eff, candidates_for(model),
                                                     result.n_points, pairs=False)
    finally:
        if drive is not None:
            drive.close()
    result.input_files = list(result.input_files) + prov
    result.config_text = cfg.text
    return result


def discover(fit, *, config=None, set=()):
    """Which term outside the catalogue is missing from a ``fit_ei`` result ``fit`` (string or
    span model): the discovery object of docs/model.md §5 ("Beyond the catalogue"), a dict with
    the selected terms (value, 1-sigma, unit, physical reading, bootstrap stability), the exact
    refit's RMS and verdict, the steps and the runner-up subsets. ``config``/``set``: the config
    the fit was made with (as in :func:`fit_ei`). The table is the fit's own (measured values,
    keys and stated uncertainties)."""
    import numpy as np

    from beltid.identify.discover import discover_frequencies
    from beltid.io.types import FrequencyTable

    if getattr(fit, "command", None) != "fit-ei" or "frequency" not in fit.tables:
        raise InputError("discover takes a fit-ei result (span natural frequencies)",
                         column="fit")
    cfg = load_config(config, set)
    t = fit.tables["frequency"]
    sigma = (fit.extra.get("noise") or {}).get("sigma")
    table = FrequencyTable(np.asarray(t.keys["tension_N"], dtype=float),
                           np.asarray(t.keys["mode"], dtype=int), np.asarray(t.measured),
                           t.keys.get("sensor"),
                           None if sigma is None else np.asarray(sigma, dtype=float),
                           source="fit")
    effects = fit.extra.get("effects_given", {e: {} for e in fit.effects})
    _log.info("discover: %d point(s), model %s, effects %s", len(table), fit.model,
              ", ".join(effects) or "none")
    return discover_frequencies(fit, table, cfg, model=fit.model, effects=effects)


def new_effect_package(name, discovery, *, term=None, output=None, source=None):
    """Write an installable effect package for a discovered term (``beltid effects new``):
    ``name`` the effect's name (lower case, digits, '-'); ``discovery`` the object of
    :func:`discover`; ``term`` which selected term (its library name, e.g. ``foundation``, or
    its label; default the first selected); ``output`` the package folder (default ./NAME; it
    must not exist); ``source`` where the discovery came from (text for the package's docs).
    Returns the folder's path. The package is written to a temporary folder beside it and
    renamed, so a failure leaves nothing behind."""
    import re
    import shutil
    import tempfile
    from pathlib import Path

    from beltid.effects import EFFECTS
    from beltid.report.effect_package import package_files

    if not re.fullmatch(r"[a-z][a-z0-9]*(-[a-z0-9]+)*", str(name or "")):
        raise InputError(f"effect name '{name}': use lower-case letters, digits and single '-' "
                         "(e.g. elastic-support)", column="NAME")
    if name in EFFECTS:
        raise InputError(f"an effect '{name}' is already registered ({EFFECTS[name].source}); "
                         "choose another name", column="NAME")
    selected = (discovery or {}).get("selected") or []
    if not selected:
        raise InputError("the discovery selected no term, so there is nothing to turn into an "
                         "effect" + (f" ({discovery.get('summary')})" if discovery else ""),
                         column="--from")
    if term is None:
        row = selected[0]
    else:
        row = next((s for s in selected if term in (s.get("name"), s.get("term"))), None)
        if row is None:
            raise InputError(f"term '{term}' was not selected by the discovery; selected: "
                             + ", ".join(f"{s['name']} ({s['term']})" for s in selected),
                             column="--term")
    out = Path(output) if output is not None else Path(name)
    if out.exists():
        raise InputError("the package folder exists already; give another --output or remove "
                         "it", path=str(out))
    if not out.parent.exists():
        raise InputError("the folder to write the package in does not exist",
                         path=str(out.parent))
    files = package_files(name, row, discovery, source=source)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        for rel, text in files.items():
            f = tmp / rel
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(text, encoding="utf-8")
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return str(out)


# ---- errors that speak of parameters: the API's words, not the command line's -------------------

def _speaks_parameters(fn):
    """``fn`` whose InputErrors name its parameters (``model``, ``tension_N``) where the code
    below speaks of command-line options (``option '--model'``, ``--tension-N``), unless the
    command line is running it (:data:`beltid.errors.CLI`)."""
    import functools
    import inspect
    import re

    from beltid.errors import CLI, option_name

    names = {option_name(p): p for p in inspect.signature(fn).parameters}
    pattern = re.compile(r"(option ')?(?<![\w-])(--[a-zA-Z][a-zA-Z0-9]*(?:-[a-zA-Z0-9]+)*)(')?")

    def word(m):
        p = names.get(m.group(2))
        if p is None:
            return m.group(0)
        return f"parameter '{p}'" if m.group(1) and m.group(3) else \
            f"{m.group(1) or ''}{p}{m.group(3) or ''}"

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        token = CLI.set(False) if not CLI.get() else None
        try:
            return fn(*args, **kwargs)
        except InputError as exc:
            if token is not None and exc.args and isinstance(exc.args[0], str):
                exc.args = (pattern.sub(word, exc.args[0]),) + exc.args[1:]
            raise
        finally:
            if token is not None:
                CLI.reset(token)

    return wrapper


for _name in __all__:
    globals()[_name] = _speaks_parameters(globals()[_name])
del _name
